"""The validation report: the paper's figures, the data behind them, and the paper's statements
checked against that data.

    sawflow report -d DIR [-o REPORT.md] [--validation PATH ...]

covers every figure whose sweep exists in ``DIR/<name>/`` (made by ``sawflow figure``). It
writes one Markdown file (default ``DIR/report.md``) and, next to it, one PNG per figure
(``<report name>_<figure>.png``, redrawn from the sweeps). For each figure: the image, the
command, the preset, the grid, the protocol (engine, cycles, blocks), the simulation time,
failed points, the table of flow ± standard error per point (profiles: v ± err per stratum),
the base scene (the sweep's TOML), and the paper's statements, each evaluated from the data.

Each statement gets one verdict: "agrees", "does not agree" or "not measurable in this sweep",
with the evidence. A value counts as positive (negative) when it lies more than 2 standard
errors of its block means above (below) zero; nothing else is tuned. The rules, stated once:

- "low s" / "low f": the lowest quarter of the sampled range of the axis;
- "high s": teeth with room for a single grain, tooth width L/s <= 2.25 (s >= 40 at L = 90);
- majority statements (negative at low s; typical profile shape; negative at the top) tally
  the points or profiles that agree and disagree: agrees when more agree than disagree, not
  measurable when none decides either way;
- a profile's maximum is the stratum with the highest v - 2 err (a sparsely visited top
  stratum with a large error is not its maximum); "drops" and "negative again" look at the
  strata above it;
- existence statements (negative flow for some f at high s; reversals along a cut): agrees
  when at least one point (cut) shows it at 2 standard errors;
- comparisons between sweeps use the points both sweeps share.

The cross-validation of the two engines (issue 8) joins the report as its own section when
its results are there: each script under ``validation/`` (``stiff_limit.py``,
``thin_layers.py``, ``thin_layer_reversal.py``, ``dissipation_trends.py``,
``tangential_damping.py``) writes, beside its Markdown, ``OUT/<study>.json``, its verdict tables
(the stiff-limit and thin-layer verdicts, the dissipation trends' directions, the sign pattern
and dissipation without tangential damping) with the command that made them. The report takes every
such file in ``DIR`` or in a directory one level below it (``DIR/<anything>/<study>.json``),
and those named by ``sawflow report --validation PATH`` (a directory searched the same way,
or a file); the tables are copied as the scripts computed them.
"""

import datetime as _dt
import json
import os
from dataclasses import dataclass

import numpy as np

from sawflow import figures as _fg
from sawflow.plots import save_figure

__all__ = ["Statement", "AGREES", "DISAGREES", "NOT_MEASURABLE", "available_figures",
           "validation_summaries", "evaluate", "build_report", "SIGMAS", "LOW_SHARE",
           "SINGLE_GRAIN_WIDTH", "VALIDATION_STUDIES"]

AGREES = "agrees"
DISAGREES = "does not agree"
NOT_MEASURABLE = "not measurable in this sweep"
SIGMAS = 2.0                # significance: 2 standard errors
LOW_SHARE = 0.25            # "low s", "low f": the lowest quarter of the sampled range
SINGLE_GRAIN_WIDTH = 2.25   # "high s": tooth width (sigma) with room for a single grain
NEAR_Z = 4.0                # "strong positive maxima near z = 4"
# the cross-validation studies (validation/<study>.py writes OUT/<study>.json), in report order
VALIDATION_STUDIES = ("stiff_limit", "thin_layers", "thin_layer_reversal", "dissipation_trends",
                      "tangential_damping")
VALIDATION_FORMAT = 1

F, S, H = _fg.F, _fg.S, _fg.H


@dataclass(frozen=True)
class Statement:
    """One of the paper's statements, evaluated on the data."""
    figure: str
    claim: str
    verdict: str
    evidence: str


def available_figures(directory) -> list[str]:
    """The figures whose sweep (``DIR/<name>/sweep.nc``) exists, in order."""
    return [n for n in _fg.FIGURES
            if os.path.exists(os.path.join(_fg.figure_directory(directory, n), "sweep.nc"))]


def _read_summary(path: str) -> dict:
    try:
        with open(path, encoding="utf-8") as fh:
            summary = json.load(fh)
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a readable validation summary ({exc})") from None
    version = summary.get("sawflow_validation_summary") if isinstance(summary, dict) else None
    if version != VALIDATION_FORMAT:
        raise ValueError(f"{path}: sawflow_validation_summary = {version!r}, expected "
                         f"{VALIDATION_FORMAT} (written by validation/<study>.py)")
    for key in ("study", "title", "command", "tables"):
        if key not in summary:
            raise ValueError(f"{path}: validation summary without {key!r}")
    summary["path"] = os.path.abspath(path)
    return summary


def validation_summaries(directory, extra=()) -> list[dict]:
    """The cross-validation summaries (``<study>.json``, study in VALIDATION_STUDIES) in
    ``directory`` and one level below it, then in each of ``extra`` (a directory searched the
    same way, or a summary file), in study order; a file named twice is read once."""
    paths: list[str] = []

    def search(d: str) -> None:
        subdirs = sorted(os.path.join(d, n) for n in os.listdir(d)
                         if os.path.isdir(os.path.join(d, n)))
        for where in (d, *subdirs):
            paths.extend(os.path.join(where, f"{n}.json") for n in VALIDATION_STUDIES
                         if os.path.isfile(os.path.join(where, f"{n}.json")))

    search(os.fspath(directory))
    for item in extra:
        item = os.fspath(item)
        if os.path.isdir(item):
            search(item)
        elif os.path.isfile(item):
            paths.append(item)
        else:
            raise ValueError(f"--validation {item}: no such file or directory")
    seen, out = set(), []
    for path in paths:
        real = os.path.realpath(path)
        if real not in seen:
            seen.add(real)
            out.append(_read_summary(path))
    order = {n: i for i, n in enumerate(VALIDATION_STUDIES)}
    return sorted(out, key=lambda s: order.get(s["study"], len(order)))


def _validation_section(summaries: list[dict]) -> list[str]:
    lines = ["## Cross-validation of the engines (issue 8)", "",
             "Copied from the summaries the validation scripts wrote (their verdicts at 2 "
             "standard errors, as measured; nothing tuned). The full tables are in each "
             "script's Markdown beside its summary.", ""]
    for s in summaries:
        lines += [f"### {s['title']}", "",
                  f"- command: `{s['command']}` (preset {s.get('preset', '?')}, sawflow "
                  f"{s.get('sawflow_version', '?')})",
                  f"- summary: `{s['path']}`", ""]
        for t in s["tables"]:
            header, rows = t["header"], t["rows"]
            lines += [t.get("caption", ""), "",
                      "| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
            lines += ["| " + " | ".join(str(c).replace("|", "/") for c in row) + " |"
                      for row in rows]
            lines.append("")
    return lines


def _tally(n_agree: int, n_disagree: int) -> str:
    if n_agree == 0 and n_disagree == 0:
        return NOT_MEASURABLE
    return AGREES if n_agree > n_disagree else DISAGREES


def _pm(v: float, e: float) -> str:
    return f"{v:+.4f} ± {e:.4f}"


def _sign_word(sign: int) -> str:
    return {1: "positive", -1: "negative", 0: "within 2 s.e. of zero"}[int(sign)]


# -- maps -----------------------------------------------------------------------------------

class _Map:
    """A map's points: x, y values, (y, x) flow, err, failed and the significant sign."""

    def __init__(self, ds, name: str):
        d = _fg.FIGURES[name]
        self.xkey, self.ykey = list(d.grids["paper"])
        self.x, self.y, self.flow, self.err, self.failed = _fg.map_arrays(ds, self.xkey,
                                                                         self.ykey)
        self.sign = np.where(self.failed, 0, _fg.significant_sign(self.flow, self.err, SIGMAS))
        self.width = float(_fg.scene_value(ds, "box.width", None))

    def short(self, key):
        return {F: "f", S: "s", H: "h"}[key]

    def point(self, iy, ix) -> str:
        return (f"{self.short(self.xkey)} = {self.x[ix]:g}, {self.short(self.ykey)} = "
                f"{self.y[iy]:g}: {_pm(self.flow[iy, ix], self.err[iy, ix])}")


def _low(values: np.ndarray) -> np.ndarray:
    lo, hi = float(values.min()), float(values.max())
    return values <= lo + LOW_SHARE * (hi - lo)


def _negative_at_low_s(m: _Map, figure: str, h: str) -> Statement:
    rows = _low(m.y)
    sel = np.zeros_like(m.failed)
    sel[rows, :] = True
    sel &= ~m.failed
    n_neg = int((m.sign[sel] < 0).sum())
    n_pos = int((m.sign[sel] > 0).sum())
    n = int(sel.sum())
    s_text = ", ".join(f"{v:g}" for v in m.y[rows])
    evidence = (f"low s = {{{s_text}}} (lowest quarter of the sampled s): of {n} points, "
                f"{n_neg} negative and {n_pos} positive at 2 s.e., "
                f"{n - n_neg - n_pos} within 2 s.e. of zero; mean flow "
                f"{np.nanmean(m.flow[sel]) if n else float('nan'):+.4f}")
    return Statement(figure, f"The flow is negative at low s ({h}).",
                     _tally(n_neg, n_pos), evidence)


def _high_rows(m: _Map) -> np.ndarray:
    return m.width / m.y <= SINGLE_GRAIN_WIDTH


def _negative_at_high_s(m: _Map, figure: str, h: str) -> Statement:
    rows = _high_rows(m)
    claim = (f"For certain f the flow is also negative at high s, where the gaps between teeth "
             f"hold a single grain ({h}).")
    if not rows.any():
        return Statement(figure, claim, NOT_MEASURABLE,
                         f"no sampled s has tooth width L/s <= {SINGLE_GRAIN_WIDTH:g} "
                         f"(L = {m.width:g}, largest s = {m.y.max():g})")
    sub = m.sign[rows]
    ok = ~m.failed[rows]
    neg = [m.point(iy, ix) for iy in np.flatnonzero(rows) for ix in range(len(m.x))
           if m.sign[iy, ix] < 0]
    n_pos = int((sub[ok] > 0).sum())
    s_text = ", ".join(f"{v:g}" for v in m.y[rows])
    evidence = (f"high s = {{{s_text}}} (tooth width <= {SINGLE_GRAIN_WIDTH:g}): "
                f"{len(neg)} of {int(ok.sum())} points negative at 2 s.e."
                + (f" ({'; '.join(neg)})" if neg else "") + f", {n_pos} positive")
    if neg:
        verdict = AGREES
    elif n_pos:
        verdict = DISAGREES
    else:
        verdict = NOT_MEASURABLE
    return Statement(figure, claim, verdict, evidence)


def _reversals(m: _Map, figure: str, along: str, claim: str, only=None) -> Statement:
    """Cuts at fixed value of the other axis; a reversal is a cut with points of both signs at
    2 s.e. ``only``: restrict to the cut at this fixed value."""
    if along == m.xkey:       # cuts are rows (fixed y), varying x
        cuts = [(m.y[i], m.sign[i, :], m.flow[i, :], m.err[i, :]) for i in range(len(m.y))]
        fixed, var, values = m.ykey, m.xkey, m.x
    else:
        cuts = [(m.x[j], m.sign[:, j], m.flow[:, j], m.err[:, j]) for j in range(len(m.x))]
        fixed, var, values = m.xkey, m.ykey, m.y
    if only is not None:
        cuts = [c for c in cuts if c[0] == only]
        if not cuts:
            return Statement(figure, claim, NOT_MEASURABLE,
                             f"the sweep has no cut at {m.short(fixed)} = {only:g}")
    found, decided = [], 0
    for value, sign, flow, err in cuts:
        if (sign != 0).sum() >= 2:
            decided += 1
        if (sign > 0).any() and (sign < 0).any():
            neg = values[sign < 0]
            pos = values[sign > 0]
            found.append(f"{m.short(fixed)} = {value:g}: negative at {m.short(var)} = "
                         f"{{{', '.join(f'{v:g}' for v in neg)}}}, positive at "
                         f"{{{', '.join(f'{v:g}' for v in pos)}}}")
    evidence = (f"{len(found)} of {len(cuts)} cuts at fixed {m.short(fixed)} change sign along "
                f"{m.short(var)} at 2 s.e." + (": " + "; ".join(found) if found else ""))
    if found:
        verdict = AGREES
    elif decided:
        verdict = DISAGREES
    else:
        verdict = NOT_MEASURABLE
        evidence += " (no cut has two points significant at 2 s.e.)"
    return Statement(figure, claim, verdict, evidence)


def _common(a: _Map, b: _Map):
    """Indices of the (x, y) points present in both maps: ((iya, ixa), (iyb, ixb)) lists."""
    xs = [(i, int(np.flatnonzero(b.x == v)[0])) for i, v in enumerate(a.x) if v in b.x]
    ys = [(i, int(np.flatnonzero(b.y == v)[0])) for i, v in enumerate(a.y) if v in b.y]
    return xs, ys


def _stronger_at_low_f(m4: _Map, m10: _Map) -> Statement:
    claim = "At h = 10 the flow is stronger at low f than at h = 4 (Fig. 3 against Fig. 2)."
    xs, ys = _common(m4, m10)
    low_f = _low(m4.x)
    pairs = [(iy4, ix4, iy10, ix10) for ix4, ix10 in xs if low_f[ix4] for iy4, iy10 in ys
             if not m4.failed[iy4, ix4] and not m10.failed[iy10, ix10]]
    if not pairs:
        return Statement("fig3", claim, NOT_MEASURABLE, "no low-f point in both sweeps")
    a4 = np.array([abs(m4.flow[p[0], p[1]]) for p in pairs])
    e4 = np.array([m4.err[p[0], p[1]] for p in pairs])
    a10 = np.array([abs(m10.flow[p[2], p[3]]) for p in pairs])
    e10 = np.array([m10.err[p[2], p[3]] for p in pairs])
    diff = a10.mean() - a4.mean()
    sigma = np.sqrt((e4 ** 2).sum() + (e10 ** 2).sum()) / len(pairs)
    f_text = ", ".join(f"{m4.x[ix]:g}" for ix, _ in xs if low_f[ix])
    evidence = (f"low f = {{{f_text}}}, {len(pairs)} common points: mean |v| = "
                f"{a10.mean():.4f} at h = 10 against {a4.mean():.4f} at h = 4, difference "
                f"{_pm(diff, sigma)}")
    if diff > SIGMAS * sigma:
        verdict = AGREES
    elif diff < -SIGMAS * sigma:
        verdict = DISAGREES
    else:
        verdict = NOT_MEASURABLE
        evidence += " (within 2 s.e.)"
    return Statement("fig3", claim, verdict, evidence)


def _larger_negative_region(m4: _Map, m10: _Map) -> Statement:
    claim = "At h = 10 the negative region at high s is larger than at h = 4."
    xs, ys = _common(m4, m10)
    high = _high_rows(m4)
    pairs = [(iy4, ix4, iy10, ix10) for ix4, ix10 in xs for iy4, iy10 in ys if high[iy4]]
    if not pairs:
        return Statement("fig3", claim, NOT_MEASURABLE,
                         "no high-s point (tooth width <= 2.25) in both sweeps")
    n4 = sum(int(m4.sign[p[0], p[1]] < 0) for p in pairs)
    n10 = sum(int(m10.sign[p[2], p[3]] < 0) for p in pairs)
    s_text = ", ".join(f"{m4.y[iy]:g}" for iy, _ in ys if high[iy])
    evidence = (f"high s = {{{s_text}}}, {len(pairs)} common points: {n10} negative at 2 s.e. "
                f"at h = 10 against {n4} at h = 4")
    if n4 == 0 and n10 == 0:
        verdict = NOT_MEASURABLE
    else:
        verdict = AGREES if n10 > n4 else DISAGREES
    return Statement("fig3", claim, verdict, evidence)


# -- profiles -------------------------------------------------------------------------------

def _peak(v, e) -> int:
    """The profile's maximum: the stratum whose value is highest at 2 s.e. below it (argmax
    of v - 2 err), so that a sparsely visited top stratum with a large error is not taken
    for the maximum."""
    return int(np.argmax(v - SIGMAS * e))


def _profile_shape(z, v, e):
    """(verdict, text) for one profile against the paper's typical shape."""
    if len(v) < 3:
        return None, "fewer than 3 strata"
    if not (np.abs(v) > SIGMAS * e).any():
        return None, "no stratum differs from zero by 2 s.e."
    i = _peak(v, e)
    vm, em = v[i], e[i]
    j = i + int(np.argmin(v[i:]))          # the lowest stratum at or above the maximum
    checks = {
        "bottom near zero or negative": v[0] <= max(SIGMAS * e[0], 0.25 * vm),
        "rises to the maximum": vm - v[0] > SIGMAS * np.hypot(em, e[0]),
        "positive maximum inside the layer": vm - SIGMAS * em > 0 and 0 < i < len(v) - 1,
        "drops above it": j > i and vm - v[j] > SIGMAS * np.hypot(em, e[j]),
    }
    failed = [k for k, ok in checks.items() if not ok]
    text = (f"bottom {_pm(v[0], e[0])}, maximum {_pm(vm, em)} at z = {z[i]:g}, lowest above "
            f"it {_pm(v[j], e[j])} at z = {z[j]:g}")
    if failed:
        return False, text + "; fails: " + ", ".join(failed)
    return True, text


def _profiles(ds):
    return [p for p in _fg.profile_points(ds) if not p[7] and len(p[2])]


def _typical_shape(ds, figure: str, h: str) -> Statement:
    claim = (f"A typical profile starts slightly negative or near zero at the bottom, rises to "
             f"a positive maximum and then drops ({h}).")
    verdicts, lines = [], []
    for f, s, z, v, e, *_ in _profiles(ds):
        ok, text = _profile_shape(z, v, e)
        verdicts.append(ok)
        lines.append(f"f = {f:g}, s = {s}: {'yes' if ok else 'no' if ok is False else 'undecided'}"
                     f" ({text})")
    n_yes = sum(1 for x in verdicts if x is True)
    n_no = sum(1 for x in verdicts if x is False)
    evidence = f"{n_yes} of {len(verdicts)} profiles have that shape, {n_no} not: " + "; ".join(lines)
    return Statement(figure, claim, _tally(n_yes, n_no), evidence)


def _negative_top(ds, figure: str, h: str) -> Statement:
    claim = (f"In most cases the profile eventually becomes negative again in the upper "
             f"levels ({h}).")
    n_neg = n_pos = 0
    lines = []
    for f, s, z, v, e, *_ in _profiles(ds):
        i = _peak(v, e)
        above = _fg.significant_sign(v[i:], e[i:], SIGMAS)
        if (above < 0).any():
            k = i + int(np.flatnonzero(above < 0)[0])
            n_neg += 1
            lines.append(f"f = {f:g}, s = {s}: negative from z = {z[k]:g} "
                         f"({_pm(v[k], e[k])})")
        else:
            # a profile with every stratum above its maximum significantly positive disagrees
            positive = bool((above > 0).all())
            n_pos += positive
            lines.append(f"f = {f:g}, s = {s}: no stratum above the maximum (z = {z[i]:g}) "
                         f"negative at 2 s.e." + ("; all positive" if positive else ""))
    evidence = (f"{n_neg} of {len(lines)} profiles turn negative above their maximum, "
                f"{n_pos} stay positive: " + "; ".join(lines))
    return Statement(figure, claim, _tally(n_neg, n_pos), evidence)


def _upper_levels(profiles):
    """Per profile (s -> (u, sigma)): the mean v over the top two strata that every profile of
    the set reaches."""
    depth = min(len(p[2]) for p in profiles)
    top = list(range(max(depth - 2, 0), depth))
    out = {}
    for f, s, z, v, e, *_ in profiles:
        out[s] = (float(np.mean(v[top])), float(np.sqrt(np.sum(e[top] ** 2)) / len(top)))
    return out, [float(profiles[0][2][i]) for i in top]


def _extremes_most_negative(ds, figure: str, h: str) -> Statement:
    profiles = _profiles(ds)
    teeth = sorted({p[1] for p in profiles})
    claim = (f"The curves for the smallest and largest s (the paper: s = 10, wide teeth, and "
             f"s = 40, narrow teeth) are the most negative at the upper levels ({h}).")
    if len(teeth) < 3:
        return Statement(figure, claim, NOT_MEASURABLE, "fewer than 3 tooth counts")
    ext = (teeth[0], teeth[-1])
    n_yes = n_no = 0
    lines = []
    for f in sorted({p[0] for p in profiles}):
        at_f = [p for p in profiles if p[0] == f]
        if {p[1] for p in at_f} != set(teeth):
            continue
        u, zs = _upper_levels(at_f)
        inner = [s for s in teeth if s not in ext]
        below = all(u[a][0] < u[b][0] for a in ext for b in inner)
        sig = [(a, b) for a in ext for b in inner
               if abs(u[a][0] - u[b][0]) > SIGMAS * np.hypot(u[a][1], u[b][1])]
        against = [(a, b) for a, b in sig if u[a][0] > u[b][0]]
        if against:
            verdict = "no"
            n_no += 1
        elif below and sig:
            verdict = "yes"
            n_yes += 1
        else:
            verdict = "undecided"
        lines.append(f"f = {f:g} (z = {', '.join(f'{v:g}' for v in zs)}): "
                     + ", ".join(f"s = {s}: {_pm(*u[s])}" for s in teeth) + f" -> {verdict}")
    evidence = (f"mean v over the top two strata every profile reaches, s = {ext[0]} and "
                f"{ext[1]} against the others: " + "; ".join(lines))
    return Statement(figure, claim, _tally(n_yes, n_no), evidence)


def _intermediate_maxima(ds, figure: str, h: str) -> Statement:
    profiles = _profiles(ds)
    teeth = sorted({p[1] for p in profiles})
    claim = (f"Intermediate s show strong positive maxima near z = {NEAR_Z:g} ({h}).")
    inner = teeth[1:-1]
    if not inner:
        return Statement(figure, claim, NOT_MEASURABLE, "no intermediate tooth count")
    n_yes = n_no = 0
    lines = []
    stratum = float(_fg.scene_value(ds, "measure.stratum", None))
    for f, s, z, v, e, *_ in profiles:
        if s not in inner:
            continue
        i = _peak(v, e)
        positive = v[i] - SIGMAS * e[i] > 0
        near = abs(z[i] - NEAR_Z) <= stratum
        ok = positive and near
        if not (np.abs(v) > SIGMAS * e).any():
            verdict = "undecided"
        else:
            verdict = "yes" if ok else "no"
            n_yes += ok
            n_no += not ok
        lines.append(f"f = {f:g}, s = {s}: maximum {_pm(v[i], e[i])} at z = {z[i]:g} "
                     f"-> {verdict}")
    evidence = (f"maximum significantly positive and within one stratum ({stratum:g}) of "
                f"z = {NEAR_Z:g}: " + "; ".join(lines))
    return Statement(figure, claim, _tally(n_yes, n_no), evidence)


# -- all statements ---------------------------------------------------------------------------

def evaluate(datasets: dict) -> list[Statement]:
    """The paper's statements for the figures present (``{name: dataset}``), in figure order."""
    out: list[Statement] = []
    maps = {n: _Map(datasets[n], n) for n in ("fig2", "fig3", "fig4") if n in datasets}
    for n, h in (("fig2", "h = 4"), ("fig3", "h = 10")):
        if n not in maps:
            continue
        m = maps[n]
        out.append(_negative_at_low_s(m, n, h))
        out.append(_negative_at_high_s(m, n, h))
        out.append(_reversals(m, n, F, f"Cuts at fixed s show reversals as a function of f "
                                       f"({h})."))
        out.append(_reversals(m, n, S, f"Cuts at fixed f show reversals as a function of s "
                                       f"({h})."))
    if "fig2" in maps and "fig3" in maps:
        out.append(_stronger_at_low_f(maps["fig2"], maps["fig3"]))
        out.append(_larger_negative_region(maps["fig2"], maps["fig3"]))
    elif "fig3" in maps:
        for claim in ("At h = 10 the flow is stronger at low f than at h = 4 (Fig. 3 against "
                      "Fig. 2).", "At h = 10 the negative region at high s is larger than at "
                      "h = 4."):
            out.append(Statement("fig3", claim, NOT_MEASURABLE, "fig2's sweep is not in DIR"))
    if "fig4" in maps:
        m = maps["fig4"]
        out.append(_reversals(m, "fig4", S, "At f = 0.5 the flow reverses as a function of s "
                                            "(cuts at fixed h)."))
        out.append(_reversals(m, "fig4", H, "At f = 0.5 the flow reverses as a function of h "
                                            "(cuts at fixed s)."))
        out.append(_reversals(m, "fig4", S, "The h = 1 monolayer shows a reversal as a "
                                            "function of s.", only=1.0))
    for n, h in (("fig5", "h = 8"), ("fig6", "h = 12")):
        if n in datasets:
            ds = datasets[n]
            out.append(_typical_shape(ds, n, h))
            out.append(_negative_top(ds, n, h))
            out.append(_extremes_most_negative(ds, n, h))
            out.append(_intermediate_maxima(ds, n, h))
    return out


# -- the document -----------------------------------------------------------------------------

def _map_table(m: _Map) -> str:
    head = (f"| {m.short(m.ykey)} \\ {m.short(m.xkey)} | "
            + " | ".join(f"{v:g}" for v in m.x) + " |")
    lines = [head, "|" + "---|" * (len(m.x) + 1)]
    for iy in range(len(m.y))[::-1]:
        cells = []
        for ix in range(len(m.x)):
            if m.failed[iy, ix]:
                cells.append("FAILED")
            else:
                mark = {1: " (+)", -1: " (−)", 0: ""}[int(m.sign[iy, ix])]
                cells.append(_pm(m.flow[iy, ix], m.err[iy, ix]) + mark)
        lines.append(f"| {m.y[iy]:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _profile_tables(ds) -> str:
    points = _fg.profile_points(ds)
    out = []
    for f in sorted({p[0] for p in points}):
        at_f = [p for p in points if p[0] == f]
        zc = max((p[2] for p in at_f), key=len, default=np.zeros(0))
        out.append(f"f = {f:g}:\n")
        out.append("| z | " + " | ".join(f"s = {p[1]}" for p in at_f) + " |")
        out.append("|" + "---|" * (len(at_f) + 1))
        for i, z in enumerate(zc):
            cells = [("FAILED" if p[7] else "") if i >= len(p[2]) else _pm(p[3][i], p[4][i])
                     for p in at_f]
            out.append(f"| {z:g} | " + " | ".join(cells) + " |")
        out.append("| flow | " + " | ".join("FAILED" if p[7] else _pm(p[5], p[6])
                                            for p in at_f) + " |\n")
    return "\n".join(out)


def _grid_text(ds) -> str:
    dims = [d for d in ds["flow"].dims]
    return " × ".join(f"{d} = [{', '.join(f'{v:g}' for v in ds[d].values)}]" for d in dims)


def _failures(ds) -> list[str]:
    failed = _fg.failed_mask(ds)
    if not failed.any():
        return []
    out = []
    dims = list(ds["flow"].dims)
    for idx in zip(*np.nonzero(failed)):
        where = ", ".join(f"{d} = {ds[d].values[i]}" for d, i in zip(dims, idx))
        out.append(f"{where}: {np.asarray(ds['error'].values)[idx] or 'no result'}")
    return out


def build_report(directory, output=None, validation=()) -> str:
    """Write the report for the figures present in ``directory`` and the cross-validation
    summaries found there or named in ``validation`` (see ``validation_summaries``); returns
    its path."""
    import sawflow

    directory = os.fspath(directory)
    names = available_figures(directory)
    summaries = validation_summaries(directory, validation)
    if not names and not summaries:
        raise ValueError(f"{directory}: no figure sweep found (expected one of "
                         f"{', '.join(n + '/sweep.nc' for n in _fg.FIGURES)}; make them with "
                         f"`sawflow figure NAME -d {directory}`) and no validation summary "
                         f"({', '.join(n + '.json' for n in VALIDATION_STUDIES)}, written by "
                         "validation/<study>.py)")
    output = os.fspath(output) if output is not None else os.path.join(directory, "report.md")
    out_dir = os.path.dirname(os.path.abspath(output))
    if not os.path.isdir(out_dir):
        raise ValueError(f"{output}: directory {out_dir} does not exist")
    stem = os.path.splitext(os.path.basename(output))[0]
    datasets = {n: _fg.load_figure_sweep(n, directory) for n in names}
    statements = evaluate(datasets)

    engines = sorted({str(ds.attrs.get("engine", "?")) for ds in datasets.values()})
    versions = sorted({str(ds.attrs.get("sawflow_version", "?")) for ds in datasets.values()})
    presets = {n: _fg.preset_of(n, ds) for n, ds in datasets.items()}
    lines = [
        "# sawflow validation report: Levanon & Rapaport, PRE 64, 011304 (2001)", "",
        f"Generated {_dt.datetime.now().isoformat(timespec='seconds')} by sawflow "
        f"{sawflow.__version__} from the sweeps in `{os.path.abspath(directory)}`; "
        f"engine(s): {', '.join(engines)}; the sweeps were made by sawflow "
        f"{', '.join(versions)}.", "",
        "Figures present: " + (", ".join(f"{n} ({presets[n]} preset)" for n in names) or "none")
        + ". Missing: " + (", ".join(n for n in _fg.FIGURES if n not in names) or "none") + ".",
        "",
        "Verdicts are computed from the data: a flow counts as positive or negative when it "
        "lies more than 2 standard errors of its block means from zero. The rules are in "
        "`sawflow/report.py`'s docstring; nothing was tuned.", "",
        "## Summary", ""]
    if statements:
        lines += ["| figure | the paper says | verdict |", "|---|---|---|"]
    else:
        lines.append("No figure sweep in this directory.")
    for st in statements:
        lines.append(f"| {st.figure} | {st.claim} | **{st.verdict}** |")
    if summaries:
        lines += ["", "Cross-validation of the engines: "
                  + ", ".join(s["title"] for s in summaries) + " (section below)."]
    lines += ["", "## Commands", "", "```"]
    for n in names:
        preset = presets[n] if presets[n] != "custom" else "<custom sweep>"
        lines.append(f"sawflow figure {n} -d {directory} --preset {preset}")
    lines += [s["command"] for s in summaries]
    lines += [f"sawflow report -d {directory}" + (f" -o {output}" if output != os.path.join(
        directory, "report.md") else "")
        + (" --validation " + " ".join(map(os.fspath, validation)) if validation else ""),
        "```", ""]
    if summaries:
        lines += _validation_section(summaries)

    for n in names:
        ds = datasets[n]
        d = _fg.FIGURES[n]
        where = _fg.figure_directory(directory, n)
        image = f"{stem}_{n}.png"
        save_figure(_fg.draw(n, ds, where), os.path.join(out_dir, image))
        scene = _fg.point_scene(ds, where)
        wall = float(np.nansum(ds["wall_seconds"].values))
        fixed = ", ".join(_fg._fmt(k, _fg.scene_value(ds, k, scene)) for k in d.fixed)
        lines += [f"## Fig. {d.number}: {d.subject}, {fixed}", "",
                  f"![{n}]({image})", "",
                  f"- preset: {presets[n]}; sweep: `{where}`; grid: {_grid_text(ds)} "
                  f"({int(np.prod(ds['flow'].shape))} points)",
                  f"- protocol: {_fg.protocol_text(ds, scene)}; engine "
                  f"{ds.attrs.get('engine', '?')}, sawflow {ds.attrs.get('sawflow_version', '?')}",
                  f"- simulation time: {wall:.1f} s summed over the points "
                  f"(estimated {_fg.estimated_cpu_seconds(n, presets[n]):.0f} s)"
                  if presets[n] != "custom" else
                  f"- simulation time: {wall:.1f} s summed over the points"]
        failures = _failures(ds)
        lines.append(f"- failed points: {len(failures)}" + ("" if not failures else
                     "\n" + "\n".join(f"  - {t}" for t in failures)))
        lines.append("")
        mine = [st for st in statements if st.figure == n]
        if mine:
            lines += ["### The paper's statements", ""]
            for st in mine:
                lines += [f"- {st.claim} **{st.verdict}**: {st.evidence}"]
            lines.append("")
        if d.kind == "map":
            lines += ["### Flow ± standard error per point (σ/τ; (+)/(−): beyond 2 s.e.)", "",
                      _map_table(_Map(ds, n)), ""]
        elif d.kind == "profiles":
            lines += ["### Stratum flow v ± standard error (σ/τ)", "", _profile_tables(ds), ""]
        else:
            result = _fg.snapshot_result(ds, where)
            low = abs(result.base_offset + result.scene.drive.amplitude) <= 1e-9
            lines += [f"The frame is the run's last, at t = {result.time:.6g}, base offset "
                      f"{result.base_offset:+.6f} ({'its lowest point' if low else 'NOT its lowest point'}"
                      f", amplitude {result.scene.drive.amplitude:g}). Overall flow "
                      f"{_pm(result.flow, result.flow_err)}.", "",
                      "```", result.profile.table(), "```", ""]
        lines += ["<details><summary>sweep TOML (the base scene and the axes)</summary>", "",
                  "```toml", str(ds.attrs.get("sweep_toml", "")).rstrip(), "```", "",
                  "</details>", ""]
    text = "\n".join(lines) + "\n"
    from sawflow.io import replace_atomically

    def _write(tmp):
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
    replace_atomically(output, _write)
    return output
