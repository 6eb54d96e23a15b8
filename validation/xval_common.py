"""Shared pieces of the cross-validation scripts (issue 8): a preset's protocol scene, a Dask
client of N single-threaded workers, the points of a sweep dataset as plain records, the binary-collision contact time, and
Markdown tables.

The scripts import it as a sibling module (``validation/`` is put on ``sys.path`` by each)."""

import itertools
import json
import math
import os
import shlex
import sys
from contextlib import contextmanager

import numpy as np

import sawflow

# Values a record carries from a sweep dataset (NaN where the point failed).
RECORD_VARIABLES = ("flow", "flow_err", "fluidization", "wall_seconds", "dissipated",
                    "kinetic_lowest", "work_base", "dissipated_normal_grain",
                    "dissipated_tangential_grain", "dissipated_normal_base",
                    "dissipated_tangential_base", "work_walls")


def columns_box(columns: int | None) -> dict:
    """The scene keys of a box of ``columns`` grains per layer, as wide (the tests' narrower box),
    or none for the paper's box."""
    return {} if columns is None else {"grains.columns": columns, "box.width": float(columns)}


def protocol_blocks(p: dict) -> int:
    """The blocks of a study preset's runs: 10, or one per cycle below 10 cycles."""
    return min(10, p["cycles"])


def protocol_scene(p: dict, columns: int | None = None, **changes) -> "sawflow.Scene":
    """The default scene with ``changes`` (dotted keys), under a study preset's protocol (its
    ``cycles`` and ``equilibration``, protocol_blocks(p) blocks), in columns_box(columns)."""
    return sawflow.Scene().replace(**{**changes, "measure.cycles": p["cycles"],
                                      "measure.equilibration": p["equilibration"],
                                      "measure.blocks": protocol_blocks(p), **columns_box(columns)})


@contextmanager
def dask_client(workers: int = 1, scheduler: str | None = None):
    """A dask.distributed Client: on ``scheduler`` if given, else on a LocalCluster of
    ``workers`` single-threaded worker processes (one cluster for all of a script's sweeps)."""
    from distributed import Client, LocalCluster
    if scheduler:
        with Client(scheduler) as c:
            yield c
        return
    with LocalCluster(n_workers=workers, threads_per_worker=1, dashboard_address=":0",
                      processes=True) as cluster, Client(cluster) as c:
        yield c


def records(ds) -> list[dict]:
    """One dict per grid point of a sweep dataset: the swept keys' values (for a sweep of
    explicit points, each point's keys too), the variables of RECORD_VARIABLES (floats) and
    ``error`` (the failure message, "" for a finished point)."""
    keys = [k for k in ds["flow"].dims]
    point_keys = [c for c in ds.coords if c not in keys and ds[c].dims
                  and set(ds[c].dims) <= set(keys)]
    out = []
    for combo in itertools.product(*(range(ds.sizes[k]) for k in keys)):
        sel = dict(zip(keys, combo))
        point = ds.isel(sel)
        rec = {k: point[k].values.item() for k in [*keys, *point_keys]}
        for v in RECORD_VARIABLES:
            rec[v] = float(point[v].values) if v in point else math.nan
        rec["error"] = str(point["error"].values)
        out.append(rec)
    return out


def linear_contact_time(k: float, gamma_n: float, lam: float = 1.0, m_red: float = 0.5) -> float:
    """t_c = pi / omega of the linear spring-dashpot, omega = sqrt(k'/m_red - eta^2),
    eta = gamma_n' / (2 m_red), with k' = lam k and gamma_n' = sqrt(lam) gamma_n (the scaling of
    contact.stiffness_scale); m_red = 1/2 for two unit grains. Infinite when overdamped."""
    eta = math.sqrt(lam) * gamma_n / (2.0 * m_red)
    w2 = lam * k / m_red - eta * eta
    return math.pi / math.sqrt(w2) if w2 > 0 else math.inf


def binary_collision(repulsion: str, v: float, lam: float = 1.0, gamma_n: float = 5.0,
                     k: float = 1000.0, m_red: float = 0.5, sigma: float = 1.0) -> tuple[float, float]:
    """Head-on binary collision of the soft engine's normal law: contact time (time spent within
    the law's range) and normal restitution e_n at impact speed v, from the exact reference the
    C++ tests and the hard engine's tables use (``sawflow._core.binary_collision``: GSL rk8pd on
    core/soft_collision, with contact.stiffness_scale = lam applied). Infinite time and e_n = 0
    when the contact is overdamped and the grains never separate."""
    from sawflow import _core

    contact = sawflow.Scene().replace(**{"contact.repulsion": repulsion, "contact.gamma_n": gamma_n,
                                         "contact.k": k, "contact.stiffness_scale": lam}
                                      ).to_core().contact
    try:
        r = _core.binary_collision(contact, v, sigma=sigma, m_red=m_red)
    except (ValueError, RuntimeError):   # overdamped: the pair never leaves the law's range
        return math.inf, 0.0
    return float(r.contact_time), float(r.restitution)


def weighted_fit(x, y, err, powers) -> dict:
    """Weighted least squares of y = a + b x^p at fixed p: a, b, their errors, chi^2/dof."""
    x, y, err = (np.asarray(v, float) for v in (x, y, err))
    w = 1.0 / np.maximum(err, 1e-12) ** 2
    A = np.column_stack([np.ones_like(x), x ** powers])
    cov = np.linalg.inv(A.T @ (A * w[:, None]))
    a, b = cov @ (A.T @ (w * y))
    resid = y - (a + b * x ** powers)
    dof = max(len(x) - 2, 1)
    return {"p": powers, "a": float(a), "b": float(b), "a_err": float(math.sqrt(cov[0, 0])),
            "b_err": float(math.sqrt(cov[1, 1])), "chi2_dof": float(np.sum(w * resid ** 2) / dof)}


def block_error(per_cycle: np.ndarray, blocks: int) -> float:
    """The standard error of the means of ``blocks`` consecutive blocks of a per-cycle series
    (NaN with fewer than two blocks)."""
    means = [b.mean() for b in np.array_split(per_cycle, blocks) if len(b)]
    return float(np.std(means, ddof=1) / math.sqrt(len(means))) if len(means) > 1 else math.nan


def significant_sign(rec: dict) -> int | None:
    """+1 / -1 when a record's |flow| > 2 s.e., 0 when not significant, None for a failed
    point (the sign convention of every cross-validation table)."""
    if not math.isfinite(rec["flow"]):
        return None
    if abs(rec["flow"]) > 2.0 * rec["flow_err"]:
        return 1 if rec["flow"] > 0 else -1
    return 0


def add_hard_cost_cap(ap) -> None:
    """``--hard-max-event-rate``: hard.max_event_rate for the hard sweeps, a cost cap that stops
    a point whose bed rests on the base (an event storm, recorded as a failed point)."""
    ap.add_argument("--hard-max-event-rate", type=float, default=None,
                    help="hard.max_event_rate for the hard sweeps (a cost cap; default the "
                         "engine's)")


def markdown_table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def pm(value: float, err: float, digits: int = 3) -> str:
    if not math.isfinite(value):
        return "failed"
    return f"{value:+.{digits}f} ± {err:.{digits}f}"


def add_run_options(ap, presets, default_output: str) -> None:
    """The options every cross-validation script shares: the preset, the grains per layer, where
    the sweeps run, the output directory and progress bars."""
    ap.add_argument("--preset", choices=sorted(presets), default="quick")
    ap.add_argument("--columns", type=int, default=None,
                    help="grains per layer (and box width); default the paper's 90")
    ap.add_argument("--workers", type=int, default=1, help="local Dask workers (default 1)")
    ap.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="a running Dask scheduler instead of a local cluster")
    ap.add_argument("-o", "--output", default=default_output)
    ap.add_argument("--progress", action="store_true")


def write_report(text: str, output: str, name: str) -> None:
    """The script's Markdown table as OUTPUT/NAME.md, and on stdout."""
    with open(os.path.join(output, f"{name}.md"), "w") as fh:
        fh.write(text)
    print(text)


SUMMARY_FORMAT = 1   # the key "sawflow_validation_summary" of OUT/NAME.json (sawflow report reads it)


def write_summary(output: str, name: str, title: str, argv: list[str] | None,
                  preset: str, tables: list[dict]) -> str:
    """OUT/NAME.json: the script's verdict tables for ``sawflow report`` (its "Cross-validation
    of the engines" section): the title, the command that made it, the preset, and tables
    ``{"caption": str, "header": [str], "rows": [[str]]}`` of plain strings."""
    args = list(sys.argv[1:] if argv is None else argv)
    summary = {"sawflow_validation_summary": SUMMARY_FORMAT, "study": name, "title": title,
               "command": shlex.join(["python", f"validation/{name}.py", *args]),
               "preset": preset, "sawflow_version": sawflow.__version__,
               "tables": [{"caption": t["caption"], "header": [str(c) for c in t["header"]],
                           "rows": [[str(c) for c in row] for row in t["rows"]]}
                          for t in tables]}
    path = os.path.join(output, f"{name}.json")
    with open(path, "w") as fh:
        json.dump(summary, fh, indent=1, ensure_ascii=False)
    return path
