"""The stiff limit (issue 8): the soft engine's flow against its contact time, with the hard
engine's flow under the matched model as the t_c = 0 value.

    python validation/stiff_limit.py --preset quick -o runs/stiff --workers 1

For every thin-layer scene (h, s, f) of the preset it runs three sweeps (``sawflow.sweep`` on
Dask, one LocalCluster of ``--workers`` single-threaded workers for all of them; a run file per
point in ``OUT/<sweep>/points``, finished points reused):

* ``soft_linear``: the soft engine with the linear law (contact.repulsion = "linear", k = 1000,
  gamma_n = gamma_s = 5, mu = 0.5) at contact.stiffness_scale lambda over the preset's values.
  lambda multiplies k by lambda and gamma_n, gamma_s by sqrt(lambda) (and divides soft.dt by
  sqrt(lambda)), so e_n and the tangential outcome of a binary collision stay exactly those of
  lambda = 1 while the contact time t_c = pi / omega, omega = sqrt(k/m_red - eta^2),
  eta = gamma_n / (2 m_red), m_red = 1/2 (two unit grains), falls as 1/sqrt(lambda);
* ``hard_matched``: the event-driven engine with hard.restitution = "soft" and
  hard.tangential = "soft" under the same [contact] (the outcome of the exact binary collision
  of the linear law, tabulated): the t_c -> 0 limit of the soft engine's collision rule;
* ``soft_wca``: the soft engine at the paper's parameters (WCA, gamma = 5, lambda = 1), whose
  contact time depends on the impact speed (computed here by ODE for v = 0.3, 1, 3) and is a
  sizeable fraction of a drive period. It is a marked point, not part of the linear sequence
  (its e_n, about 0.2 at low speed, differs from the linear law's 0.70);
* ``soft_wca_matched`` and ``hard_wca_matched``: the WCA series at fixed restitution. For WCA,
  contact.stiffness_scale alone does not keep e_n: the collision at lambda and impact speed v
  is the lambda = 1 collision at v / sqrt(lambda), so e_n drifts to its low-speed value, 0.19.
  Here, at each lambda of ``wca_lambdas``, contact.gamma_n is solved (bisection on the exact
  binary collision, ``sawflow._core.binary_collision``) so that e_n at the scene's typical
  impact speed v* (``--wca-speed``, default 1, the centre of the speeds above) stays that of
  the paper's parameters at lambda = 1 (0.241); gamma_s keeps the paper's 5 (both scaled by
  sqrt(lambda) with the stiffness). lambda = 1 is the paper's own point (gamma_n = 5). The
  hard engine runs each lambda's contact under the matched model, the t_c -> 0 counterpart of
  that very law (its e_n(v) is the exact collision's at every v, not only at v*).

Writes ``OUT/stiff_limit.md`` (the table with errors, fits and the verdict per scene) and
``OUT/stiff_limit.png`` (flow against t_c per scene, error bars, the hard value as a band at
t_c -> 0), and prints the Markdown. Convergence is judged by (i) the difference soft - hard in
units of the combined standard error at each lambda and (ii) weighted fits
flow(t_c) = a + b t_c^p at p = 1 and p = 2, whose intercept a is compared with the hard value.
Nothing is tuned; failed points are listed as such.
"""

import argparse
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import sawflow  # noqa: E402
from sawflow import plots  # noqa: E402
from sawflow.figures import FLOW_LABEL  # noqa: E402
import xval_common as xc  # noqa: E402

PRESETS = {
    # ~5 min of one core on the project's machine
    "quick": dict(layers=[1, 2], teeth=[10, 30], frequencies=[0.6],
                  lambdas=[1.0, 10.0, 100.0, 1000.0], wca_lambdas=[1.0, 10.0, 100.0, 1000.0],
                  cycles=300, equilibration=30),
    "full": dict(layers=[1, 2, 3], teeth=[10, 20, 30], frequencies=[0.5, 0.6],
                 lambdas=[1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0, 3000.0],
                 wca_lambdas=[1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0, 3000.0], cycles=1000,
                 equilibration=100),
    # for the tests: measures nothing
    "tiny": dict(layers=[1], teeth=[10], frequencies=[0.6], lambdas=[1.0, 10.0, 100.0],
                 wca_lambdas=[1.0, 100.0], cycles=6, equilibration=0),
}
WCA_SPEEDS = (0.3, 1.0, 3.0)   # impact speeds for the WCA contact time (central value: 1)
WCA_MATCH_SPEED = 1.0          # v*: the impact speed whose e_n the WCA series keeps
PAPER_GAMMA = 5.0              # the paper's gamma_n = gamma_s
SWEEPS = ("soft_linear", "hard_matched", "soft_wca", "soft_wca_matched", "hard_wca_matched")


def wca_matched_gamma(lam: float, v: float = WCA_MATCH_SPEED, gamma_ref: float = PAPER_GAMMA,
                      tol: float = 1e-10) -> float:
    """contact.gamma_n at contact.stiffness_scale ``lam`` for which the exact WCA collision at
    impact speed ``v`` has the e_n of (lambda = 1, gamma_n = ``gamma_ref``): bisection (e_n falls
    monotonically as gamma_n grows, from 1 at gamma_n = 0)."""
    target = xc.binary_collision("wca", v, gamma_n=gamma_ref)[1]
    if lam == 1.0:
        return gamma_ref
    lo, hi = 0.0, gamma_ref
    while xc.binary_collision("wca", v, lam=lam, gamma_n=hi)[1] > target:
        lo, hi = hi, 2.0 * hi
    while hi - lo > tol * hi:
        mid = 0.5 * (lo + hi)
        if xc.binary_collision("wca", v, lam=lam, gamma_n=mid)[1] > target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def wca_series(p: dict, v: float = WCA_MATCH_SPEED) -> list[dict]:
    """Per lambda of the WCA series: gamma_n, the contact time and e_n at v* and at
    WCA_SPEEDS (exact binary collision of two unit grains)."""
    out = []
    for lam in p["wca_lambdas"]:
        g = wca_matched_gamma(lam, v)
        tc, e = xc.binary_collision("wca", v, lam=lam, gamma_n=g)
        out.append({"lambda": lam, "gamma_n": g, "t_c": tc, "e_n": e,
                    "e_n_speeds": {u: xc.binary_collision("wca", u, lam=lam, gamma_n=g)[1]
                                   for u in WCA_SPEEDS}})
    return out
KEYS = ("grains.layers", "base.teeth", "drive.frequency")


def sweeps_for(p: dict, columns: int | None = None,
               wca_speed: float = WCA_MATCH_SPEED) -> dict[str, sawflow.Sweep]:
    scene = xc.protocol_scene(p, columns)
    axes = {"grains.layers": p["layers"], "base.teeth": p["teeth"],
            "drive.frequency": p["frequencies"]}
    linear = scene.replace(**{"contact.repulsion": "linear"})
    wca = scene.replace(**{"contact.repulsion": "wca", "contact.gamma_s": PAPER_GAMMA})
    points = [{"grains.layers": h, "base.teeth": t, "drive.frequency": f,
               "contact.stiffness_scale": w["lambda"], "contact.gamma_n": w["gamma_n"]}
              for h in p["layers"] for t in p["teeth"] for f in p["frequencies"]
              for w in wca_series(p, wca_speed)]
    matched = {"hard.restitution": "soft", "hard.tangential": "soft"}
    return {
        "soft_linear": sawflow.Sweep(linear, axes={**axes, "contact.stiffness_scale": p["lambdas"]},
                                     engine="soft"),
        "hard_matched": sawflow.Sweep(linear.replace(**{"hard.restitution": "soft",
                                                        "hard.tangential": "soft"}),
                                      axes=axes, engine="hard"),
        "soft_wca": sawflow.Sweep(scene.replace(**{"contact.repulsion": "wca"}), axes=axes,
                                  engine="soft"),
        "soft_wca_matched": sawflow.Sweep(wca, points=points, engine="soft"),
        "hard_wca_matched": sawflow.Sweep(wca.replace(**matched), points=points, engine="hard"),
    }


def run_all(p: dict, out: str, client=None, progress: bool = False,
            columns: int | None = None, wca_speed: float = WCA_MATCH_SPEED) -> dict:
    specs = sweeps_for(p, columns, wca_speed)
    return {name: sawflow.sweep(spec, os.path.join(out, name), client=client, progress=progress)
            for name, spec in specs.items()}


def _scene_key(rec: dict) -> tuple:
    return tuple(rec[k] for k in KEYS)


def _z(a: dict, b: dict) -> float:
    if not math.isfinite(a["flow"] + b["flow"]):
        return math.nan
    return (a["flow"] - b["flow"]) / math.hypot(a["flow_err"], b["flow_err"])


def _wca_series_analysis(datasets: dict, series: list[dict], scenes: dict) -> None:
    """sc["wca_series"]: per lambda of the series (softest first) its collision, the soft and
    hard records and z = (soft - hard) / combined s.e.; sc["wca_fit"]: soft flow = a + b t_c."""
    by_lam = {w["lambda"]: w for w in series}
    pairs: dict[tuple, dict] = {}
    for name, tag in (("soft_wca_matched", "soft"), ("hard_wca_matched", "hard")):
        for rec in xc.records(datasets[name]):
            lam = float(rec["contact.stiffness_scale"])
            pairs.setdefault((_scene_key(rec), lam), {})[tag] = rec
    for (key, lam), recs in pairs.items():
        sc = scenes.setdefault(key, {"soft": []})
        sc.setdefault("wca_series", []).append(
            {**by_lam[lam], "soft_rec": recs["soft"], "hard_rec": recs["hard"],
             "z": _z(recs["soft"], recs["hard"])})
    for sc in scenes.values():
        ws = sorted(sc.get("wca_series", []), key=lambda w: -w["t_c"])
        sc["wca_series"] = ws
        ok = [w for w in ws if math.isfinite(w["soft_rec"]["flow"])]
        sc["wca_fit"] = None
        if len(ok) >= 3:
            fit = xc.weighted_fit([w["t_c"] for w in ok], [w["soft_rec"]["flow"] for w in ok],
                                  [w["soft_rec"]["flow_err"] for w in ok], 1.0)
            stiff = ws[-1]["hard_rec"]
            fit["z_a"] = ((fit["a"] - stiff["flow"]) / math.hypot(fit["a_err"], stiff["flow_err"])
                          if math.isfinite(stiff["flow"]) else math.nan)
            sc["wca_fit"] = fit


def analyse(datasets: dict, contact: sawflow.Scene, series: list[dict] | None = None) -> dict:
    """{(h, s, f): {"soft": [(lam, t_c, rec)], "hard": rec, "wca": rec, "fits": [...],
    "z": [(lam, z)], "wca_series": [...], "wca_fit": fit}} plus the WCA contact times under key
    "wca_tc" and the WCA series' collisions under "wca_series"."""
    c = contact.contact
    scenes: dict[tuple, dict] = {}
    for rec in xc.records(datasets["soft_linear"]):
        lam = float(rec["contact.stiffness_scale"])
        tc = xc.linear_contact_time(c.k, c.gamma_n, lam)
        scenes.setdefault(_scene_key(rec), {"soft": []})["soft"].append((lam, tc, rec))
    for name, tag in (("hard_matched", "hard"), ("soft_wca", "wca")):
        for rec in xc.records(datasets[name]):
            scenes.setdefault(_scene_key(rec), {"soft": []})[tag] = rec
    wca_tc = {v: xc.binary_collision("wca", v, gamma_n=c.gamma_n) for v in WCA_SPEEDS}
    for key, sc in scenes.items():
        sc["soft"].sort(key=lambda t: -t[1])
        hard = sc.get("hard")
        ok = [(lam, tc, r) for lam, tc, r in sc["soft"] if math.isfinite(r["flow"])]
        hard_ok = hard is not None and math.isfinite(hard["flow"])
        sc["z"] = [(lam, (r["flow"] - hard["flow"]) / math.hypot(r["flow_err"], hard["flow_err"])
                    if hard_ok else math.nan) for lam, tc, r in ok]
        sc["fits"] = []
        if len(ok) >= 3:
            for power in (1.0, 2.0):
                fit = xc.weighted_fit([t for _, t, _ in ok], [r["flow"] for *_, r in ok],
                                      [r["flow_err"] for *_, r in ok], power)
                fit["z_a"] = ((fit["a"] - hard["flow"]) / math.hypot(fit["a_err"], hard["flow_err"])
                              if hard_ok else math.nan)
                sc["fits"].append(fit)
        sc["verdict"] = _verdict(sc, hard_ok)
    if series is not None and "soft_wca_matched" in datasets:
        _wca_series_analysis(datasets, series, scenes)
    return {"scenes": scenes, "wca_tc": wca_tc, "wca_series": series or []}


def wca_verdict(sc: dict) -> str:
    """Where the paper's parameters (the series' lambda = 1 point) sit on the WCA curve."""
    ws = sc.get("wca_series") or []
    if not ws:
        return "no WCA series"
    paper = next((w for w in ws if w["lambda"] == 1.0), None)
    stiff = ws[-1]
    parts = []
    if paper is not None and math.isfinite(paper["soft_rec"]["flow"]):
        ref = stiff["hard_rec"]
        z_lim = _z(paper["soft_rec"], ref)
        ratio = (paper["soft_rec"]["flow"] / ref["flow"]
                 if math.isfinite(ref["flow"]) and ref["flow"] != 0 else math.nan)
        parts.append(f"paper (lambda = 1, t_c = {paper['t_c']:.3f}): {paper['z']:+.1f} s.e. "
                     f"from its own hard counterpart, {z_lim:+.1f} s.e. from the stiffest hard "
                     f"value (flow ratio {ratio:.2f})")
    parts.append(f"stiffest (lambda = {stiff['lambda']:g}, t_c = {stiff['t_c']:.4f}): "
                 f"{stiff['z']:+.1f} s.e. soft - hard")
    within = next((w["lambda"] for i, w in enumerate(ws)
                   if all(abs(v["z"]) < 2 for v in ws[i:])), None)
    parts.append(f"within 2 s.e. for every lambda >= {within:g}" if within is not None
                 else "not within 2 s.e. at the stiffest lambda")
    fit = sc.get("wca_fit")
    if fit:
        parts.append(f"linear fit a = {fit['a']:+.3f} ± {fit['a_err']:.3f} ({fit['z_a']:+.1f} s.e. "
                     f"from the stiffest hard value), b = {fit['b']:+.2f} ± {fit['b_err']:.2f}, "
                     f"chi2/dof = {fit['chi2_dof']:.2f}")
    return "; ".join(parts)


def _verdict(sc: dict, hard_ok: bool) -> str:
    if not hard_ok:
        return "no hard value (failed point)"
    if not sc["z"]:
        return "no soft value"
    z = sc["z"]
    stiffest_lam, stiffest_z = z[-1]
    # the softest lambda from which every stiffer point is within 2 combined errors of hard
    from_lam = None
    for i in range(len(z)):
        if all(abs(v) < 2 for _, v in z[i:]):
            from_lam = z[i][0]
            break
    text = (f"stiffest (lambda = {stiffest_lam:g}): {stiffest_z:+.1f} combined s.e. from hard; "
            + (f"within 2 s.e. for every lambda >= {from_lam:g}" if from_lam is not None
               else "not within 2 s.e. at the stiffest lambda"))
    lin = [f for f in sc["fits"] if f["p"] == 1.0]
    if lin:
        f = lin[0]
        text += (f"; linear fit a = {f['a']:+.3f} ± {f['a_err']:.3f} ({f['z_a']:+.1f} s.e. from "
                 f"hard), slope b = {f['b']:+.2f} ± {f['b_err']:.2f} per unit t_c "
                 f"({abs(f['b']) / f['b_err']:.1f} s.e. from 0), chi2/dof = {f['chi2_dof']:.2f}")
    return text


def report(res: dict, p: dict) -> str:
    wca = res["wca_tc"]
    lines = ["# The stiff limit: soft engine flow against contact time, hard engine at t_c = 0",
             "",
             f"{p['cycles']} measured cycles after {p['equilibration']}; errors: standard error "
             f"of the block means (measure.blocks = {min(10, p['cycles'])}). Soft linear law "
             "k = 1000, gamma_n = gamma_s = 5, mu = 0.5 scaled by contact.stiffness_scale "
             "lambda (e_n = 0.702 and the tangential outcome fixed); t_c = pi/omega for two "
             "unit grains. Hard: hard.restitution = \"soft\", hard.tangential = \"soft\" with the "
             "same [contact]. WCA: the paper's parameters (lambda = 1, gamma = 5); its "
             "grain-grain contact time by ODE is "
             + ", ".join(f"{wca[v][0]:.3f} (e_n {wca[v][1]:.2f}) at v = {v:g}" for v in WCA_SPEEDS)
             + ". z = (soft - hard) / sqrt(err_soft^2 + err_hard^2). The WCA row's z is against the "
             "same hard value (the linear law's matched model): WCA has another e_n(v), so it "
             "says how far the paper's model is from that limit, not whether it converges.", ""]
    rows = []
    for key in sorted(res["scenes"]):
        sc = res["scenes"][key]
        h, s, f = key
        period = 1.0 / f
        hard = sc.get("hard")
        zs = dict(sc["z"])
        for lam, tc, r in sc["soft"]:
            rows.append([h, s, f"{f:g}", f"linear, lambda = {lam:g}", f"{tc:.5f}",
                         f"{tc / period:.4f}", xc.pm(r["flow"], r["flow_err"]),
                         f"{r['fluidization']:.2f}",
                         f"{zs[lam]:+.1f}" if lam in zs and math.isfinite(zs[lam]) else
                         (r["error"][:60] or "-"), f"{r['wall_seconds']:.0f}"])
        for tag, label, tc in (("wca", "WCA (paper), lambda = 1", wca[1.0][0]),
                               ("hard", "hard, matched", 0.0)):
            r = sc.get(tag)
            if r is None:
                continue
            z = "-"
            if tag == "wca" and hard is not None and math.isfinite(r["flow"] + hard["flow"]):
                z = f"{(r['flow'] - hard['flow']) / math.hypot(r['flow_err'], hard['flow_err']):+.1f}"
            if not math.isfinite(r["flow"]):
                z = r["error"][:60]
            rows.append([h, s, f"{f:g}", label, f"{tc:.5f}", f"{tc / period:.4f}",
                         xc.pm(r["flow"], r["flow_err"]), f"{r['fluidization']:.2f}", z,
                         f"{r['wall_seconds']:.0f}" if math.isfinite(r["wall_seconds"]) else "-"])
    lines.append(xc.markdown_table(["h", "s", "f", "model", "t_c", "t_c / T", "flow ± s.e.",
                                    "fluidization", "z vs hard", "wall s"], rows))
    lines += ["", "## Fits flow(t_c) = a + b t_c^p (weighted, linear-law points)", ""]
    frows = []
    for key in sorted(res["scenes"]):
        for fit in res["scenes"][key]["fits"]:
            frows.append([*key[:2], f"{key[2]:g}", f"{fit['p']:g}",
                          xc.pm(fit["a"], fit["a_err"]), f"{fit['b']:+.2f} ± {fit['b_err']:.2f}",
                          f"{fit['chi2_dof']:.2f}", f"{fit['z_a']:+.1f}"])
    lines.append(xc.markdown_table(["h", "s", "f", "p", "a (t_c -> 0)", "b", "chi2/dof",
                                    "(a - hard)/s.e."], frows))
    lines += ["", "## Verdict per scene", ""]
    for key in sorted(res["scenes"]):
        lines.append(f"- h = {key[0]}, s = {key[1]}, f = {key[2]:g}: {res['scenes'][key]['verdict']}")
    if res["wca_series"]:
        lines += _wca_report(res, p)
    return "\n".join(lines) + "\n"


def _wca_report(res: dict, p: dict) -> list[str]:
    series = res["wca_series"]
    v = p.get("wca_speed", WCA_MATCH_SPEED)
    lines = ["", f"## The WCA series at fixed restitution e_n(v* = {v:g})", "",
             f"contact.stiffness_scale lambda with contact.gamma_n solved at each lambda so that "
             f"the exact WCA collision at v* = {v:g} keeps e_n = {series[0]['e_n']:.4f} (the "
             "paper's lambda = 1, gamma = 5); gamma_s = 5; both scaled by sqrt(lambda) with the "
             "stiffness. The other speeds' e_n show how far the law is from a constant e_n. "
             "Hard: the matched model of each lambda's contact (its t_c -> 0 counterpart).", ""]
    rows = [[f"{w['lambda']:g}", f"{w['gamma_n']:.4f}", f"{w['gamma_n'] * math.sqrt(w['lambda']):.3f}",
             f"{w['t_c']:.5f}", f"{w['e_n']:.4f}",
             " / ".join(f"{w['e_n_speeds'][u]:.3f}" for u in WCA_SPEEDS)] for w in series]
    lines.append(xc.markdown_table(["lambda", "contact.gamma_n", "effective gamma_n",
                                    f"t_c (v* = {v:g})", "e_n (v*)",
                                    "e_n at v = " + " / ".join(f"{u:g}" for u in WCA_SPEEDS)],
                                   rows))
    lines.append("")
    rows = []
    for key in sorted(res["scenes"]):
        for w in res["scenes"][key].get("wca_series", []):
            a, b = w["soft_rec"], w["hard_rec"]
            rows.append([*key[:2], f"{key[2]:g}", f"{w['lambda']:g}", f"{w['t_c']:.5f}",
                         f"{w['t_c'] * key[2]:.4f}", xc.pm(a["flow"], a["flow_err"]),
                         xc.pm(b["flow"], b["flow_err"]), f"{a['fluidization']:.2f}",
                         f"{w['z']:+.1f}" if math.isfinite(w["z"]) else
                         (a["error"] or b["error"])[:60] or "-",
                         f"{a['wall_seconds']:.0f} / {b['wall_seconds']:.0f}"
                         if math.isfinite(a["wall_seconds"] + b["wall_seconds"]) else "-"])
    lines.append(xc.markdown_table(["h", "s", "f", "lambda", "t_c", "t_c / T", "soft flow",
                                    "hard flow (matched)", "fluidization (soft)",
                                    "z soft - hard", "wall s (soft / hard)"], rows))
    lines += ["", "Where the paper's parameters sit (lambda = 1 is the paper's own point):", ""]
    for key in sorted(res["scenes"]):
        lines.append(f"- h = {key[0]}, s = {key[1]}, f = {key[2]:g}: "
                     f"{wca_verdict(res['scenes'][key])}")
    return lines


def summary_tables(res: dict, p: dict) -> list[dict]:
    """The verdict tables for ``sawflow report``: the linear law's convergence and the WCA
    series per scene."""
    rows = []
    for key in sorted(res["scenes"]):
        sc = res["scenes"][key]
        z = sc.get("z") or []
        within = next((lam for i, (lam, _) in enumerate(z)
                       if all(abs(v) < 2 for _, v in z[i:])), None)
        lin = next((f for f in sc["fits"] if f["p"] == 1.0), None)
        wca = sc.get("wca")
        hard = sc.get("hard")
        rows.append([*key[:2], f"{key[2]:g}",
                     f"{z[-1][1]:+.1f} (lambda = {z[-1][0]:g})" if z else "-",
                     f"{within:g}" if within is not None else "never",
                     f"{lin['a']:+.3f} ± {lin['a_err']:.3f} ({lin['z_a']:+.1f})" if lin else "-",
                     f"{_z(wca, hard):+.1f}" if wca and hard else "-"])
    tables = [{"caption": "Linear law: soft flow against t_c under contact.stiffness_scale, "
                          f"against the hard engine's (matched model); {p['cycles']} cycles",
               "header": ["h", "s", "f", "z soft - hard at the stiffest", "within 2 s.e. from lambda",
                          "fit a + b t_c: a (z vs hard)", "WCA paper point: z vs linear hard"],
               "rows": rows}]
    if res["wca_series"]:
        tables.append({"caption": "WCA series at fixed e_n(v*): where the paper's parameters "
                                  "sit", "header": ["h", "s", "f", "verdict"],
                       "rows": [[*k[:2], f"{k[2]:g}", wca_verdict(res["scenes"][k])]
                                for k in sorted(res["scenes"])]})
    return tables


def figure(res: dict, path: str) -> None:
    keys = sorted(res["scenes"])
    n = len(keys)
    ncols = 2 if n in (2, 4) else min(n, 3)
    nrows = math.ceil(n / ncols)
    fig = plots.new_figure(figsize=(3.6 * ncols, 3.0 * nrows), layout="constrained")
    wca = res["wca_tc"]
    for i, key in enumerate(keys):
        ax = fig.add_subplot(nrows, ncols, i + 1)
        sc = res["scenes"][key]
        pts = [(tc, r) for _, tc, r in sc["soft"] if math.isfinite(r["flow"])]
        ws = [w for w in sc.get("wca_series", []) if math.isfinite(w["soft_rec"]["flow"])]
        xs = [tc for tc, _ in pts] + [wca[1.0][0]] + [w["t_c"] for w in ws]
        lo, hi = min(xs) / 3.0, max(xs) * 1.5
        hard = sc.get("hard")
        if hard is not None and math.isfinite(hard["flow"]):
            ax.axhspan(hard["flow"] - hard["flow_err"], hard["flow"] + hard["flow_err"],
                       color="C3", alpha=0.25, lw=0, label="hard, matched (t_c → 0) ± s.e.")
            ax.axhline(hard["flow"], color="C3", lw=1.0)
        if pts:
            ax.errorbar([tc for tc, _ in pts], [r["flow"] for _, r in pts],
                        yerr=[r["flow_err"] for _, r in pts], fmt="o-", color="C0", capsize=3,
                        label="soft, linear, λ scaled")
        r = sc.get("wca")
        if r is not None and math.isfinite(r["flow"]):
            x0 = wca[1.0][0]
            ax.errorbar([x0], [r["flow"]], yerr=[r["flow_err"]],
                        xerr=[[x0 - wca[3.0][0]], [wca[0.3][0] - x0]], fmt="*", ms=11,
                        color="C2", capsize=3, label="soft, WCA (paper)")
        if ws:
            ax.errorbar([w["t_c"] for w in ws], [w["soft_rec"]["flow"] for w in ws],
                        yerr=[w["soft_rec"]["flow_err"] for w in ws], fmt="^-", color="C2",
                        capsize=3, ms=4, label="soft, WCA, e_n(v*) fixed")
            hw = [w for w in ws if math.isfinite(w["hard_rec"]["flow"])]
            ax.errorbar([w["t_c"] for w in hw], [w["hard_rec"]["flow"] for w in hw],
                        yerr=[w["hard_rec"]["flow_err"] for w in hw], fmt="s:", color="C1",
                        mfc="none", capsize=3, ms=5, label="hard, matched to each WCA λ")
        ax.set_xscale("log")
        ax.set_xlim(lo, hi)
        ax.set_title(f"h = {key[0]}, s = {key[1]}, f = {key[2]:g}", fontsize=9)
        ax.set_xlabel("grain–grain contact time t_c  (τ)")
        ax.set_ylabel(FLOW_LABEL)
        if i == 0:
            ax.legend(fontsize=7)
    plots.save_figure(fig, path, dpi=90)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    xc.add_run_options(ap, PRESETS, "validation-runs/stiff-limit")
    ap.add_argument("--layers", type=int, nargs="+")
    ap.add_argument("--teeth", type=int, nargs="+")
    ap.add_argument("--frequencies", type=float, nargs="+")
    ap.add_argument("--lambdas", type=float, nargs="+")
    ap.add_argument("--wca-lambdas", type=float, nargs="+", dest="wca_lambdas",
                    help="contact.stiffness_scale values of the WCA series at fixed e_n(v*)")
    ap.add_argument("--wca-speed", type=float, default=WCA_MATCH_SPEED, dest="wca_speed",
                    help="v*, the impact speed whose e_n the WCA series keeps (default 1)")
    ap.add_argument("--cycles", type=int)
    args = ap.parse_args(argv)
    if not args.wca_speed > 0:
        ap.error(f"--wca-speed {args.wca_speed}: must be > 0")
    p = dict(PRESETS[args.preset])
    for k in ("layers", "teeth", "frequencies", "lambdas", "wca_lambdas", "cycles"):
        if getattr(args, k) is not None:
            p[k] = getattr(args, k)
    p["wca_speed"] = args.wca_speed
    os.makedirs(args.output, exist_ok=True)
    with xc.dask_client(args.workers, args.scheduler) as client:
        datasets = run_all(p, args.output, client, args.progress, args.columns, args.wca_speed)
    res = analyse(datasets, sawflow.Scene(), wca_series(p, args.wca_speed))
    text = report(res, p)
    xc.write_report(text, args.output, "stiff_limit")
    xc.write_summary(args.output, "stiff_limit", "The stiff limit", argv, args.preset,
                     summary_tables(res, p))
    figure(res, os.path.join(args.output, "stiff_limit.png"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
