#!/usr/bin/env python3
"""How long the soft engine's neighbour list lives, and how long it would live under other rebuild
rules: a ceiling for work on the rebuild criterion.  A developer tool; it changes nothing.

It records a paper layer step by step (every grain's position after each step and the engine's
count of list builds), replays the engine's own rule on the record -- which must give the
engine's builds at exactly the same steps, else the tool stops -- and then replays other rules on
the same positions.  A rebuild changes no trajectory (the forces are summed in an order of the
indices alone, soft/neighbour_list.hpp), so the positions are the same whatever rule decides.

Rules (d_i: grain i's displacement since the build; R: the list's range, contact range + skin;
every rule also rebuilds at each cycle's first step, as the engine does):

  engine   max |d_i - c| <= skin / 2 for c = 0 or for c = the mean displacement
           (soft_engine.cpp, within_skin_of_mean)
  circle   the same with the best common reference, the centre of the displacements' smallest
           enclosing circle (the ceiling of any one-reference rule)
  cells    the engine's rule, or else: displacement boxes of cells at least 2 R wide (the
           build's positions), every two neighbouring cells' boxes closer than the skin, and
           2 max |d_i - mean| below 2 R - contact range (pairs two cells apart)
  exact    rebuild only when a pair that was not within R at the build is in contact now:
           what no cheaper test can beat

Prints steps per build for each rule and their ratio to the engine's.

    python3 bench/rebuild_criteria.py [--scene H,S[,F]]... [--settle 100] [--cycles 4]

2026-12-17 (`--scene 12,20 --scene 16,20 --scene 4,10`, settle 100, 4 cycles), steps per build:
h = 12, s = 20: engine 9.1, circle 10.3, cells 11.5, exact 22.9; h = 16, s = 20: 8.2, 9.2, 10.8,
22.9; h = 4, s = 10: 12.2, 13.8, 14.7, 30.2.  A build costs about 1.7 steps at h = 12 (the
search, the canonical order and the cell sort: 18.5 % of the step in `perf`), so even the exact
rule, were its test free, would save about 11 %; the cells rule's 1.26x about 4 % before its test.
"""

import argparse
import sys

import numpy as np

import sawflow

RANGE_FACTOR = 2.0 ** (1.0 / 6.0)   # the WCA contact range over the pair's mean diameter


def record(h: int, s: int, f: float, settle: int, cycles: int) -> dict:
    scene = sawflow.Scene().replace(**{"grains.layers": h, "base.teeth": s, "drive.frequency": f})
    engine = sawflow.SoftEngine(scene, threads=1)
    engine.advance_cycles(settle)
    dt = engine._engine.dt
    steps_per_cycle = int(round(engine.period / dt))
    xs, ys, builds = [], [], []
    for _ in range(cycles * steps_per_cycle):
        engine._engine.advance_to(engine.time + 1.0000001 * dt)   # one step
        xs.append(engine.x_unwrapped.copy())
        ys.append(engine.positions[:, 1].copy())
        builds.append(engine._engine.neighbour_rebuilds)
    d = engine.diameters
    contact_max = RANGE_FACTOR * float(d.max())
    return {"x": np.array(xs), "y": np.array(ys), "builds": np.array(builds), "diameter": d,
            "width": scene.box.width, "skin": scene.soft.skin, "contact_max": contact_max,
            "list_range": contact_max + scene.soft.skin, "steps_per_cycle": steps_per_cycle}


def _engine_valid(t: dict, d: np.ndarray) -> bool:
    limit2 = 0.25 * t["skin"] ** 2
    if (d * d).sum(1).max() <= limit2:
        return True
    e = d - d.mean(0)
    return (e * e).sum(1).max() <= limit2


def _enclosing_radius(points: np.ndarray, rng) -> float:
    """The smallest enclosing circle's radius (Welzl's incremental algorithm, expected O(n))."""
    p = points[rng.permutation(len(points))]
    eps = 1e-12

    def two(a, b):
        c = 0.5 * (a + b)
        return c, float(np.hypot(*(a - c)))

    def three(a, b, c):
        d = 2.0 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
        if d == 0.0:
            return None
        aa, bb, cc = a @ a, b @ b, c @ c
        u = np.array([aa * (b[1] - c[1]) + bb * (c[1] - a[1]) + cc * (a[1] - b[1]),
                      aa * (c[0] - b[0]) + bb * (a[0] - c[0]) + cc * (b[0] - a[0])]) / d
        return u, float(np.hypot(*(a - u)))

    c, r = p[0].copy(), 0.0
    for i in range(1, len(p)):
        if np.hypot(*(p[i] - c)) <= r + eps:
            continue
        c, r = p[i].copy(), 0.0
        for j in range(i):
            if np.hypot(*(p[j] - c)) <= r + eps:
                continue
            c, r = two(p[i], p[j])
            for k in range(j):
                if np.hypot(*(p[k] - c)) <= r + eps:
                    continue
                found = three(p[i], p[j], p[k])
                if found:
                    c, r = found
    return r


def _cells_valid(t: dict, b: int, d: np.ndarray) -> bool:
    if _engine_valid(t, d):
        return True
    skin, width, contact_max = t["skin"], t["width"], t["contact_max"]
    side = 2.0 * t["list_range"]
    e = d - d.mean(0)
    if 2.0 * np.sqrt((e * e).sum(1).max()) >= side - contact_max:
        return False
    ncx = int(width // side)
    if ncx < 3:
        return False
    xb, yb = np.mod(t["x"][b], width), t["y"][b]
    cx = np.minimum((xb / (width / ncx)).astype(int), ncx - 1)
    cy = ((yb - yb.min()) / side).astype(int)
    ncy = int(cy.max()) + 1
    lo = np.full((2, ncx, ncy), np.inf)
    hi = np.full((2, ncx, ncy), -np.inf)
    for a in range(2):
        np.minimum.at(lo[a], (cx, cy), d[:, a])
        np.maximum.at(hi[a], (cx, cy), d[:, a])
    occupied = np.isfinite(lo[0])
    for ox, oy in ((0, 0), (1, -1), (1, 0), (1, 1), (0, 1)):
        lo_b, hi_b = np.roll(lo, -ox, 1), np.roll(hi, -ox, 1)
        occ_b = np.roll(occupied, -ox, 0)
        rows_a = slice(max(0, -oy), ncy - max(0, oy))
        rows_b = slice(max(0, oy), ncy - max(0, -oy))
        both = occupied[:, rows_a] & occ_b[:, rows_b]
        gap = np.maximum(hi[:, :, rows_a] - lo_b[:, :, rows_b], hi_b[:, :, rows_b] - lo[:, :, rows_a])
        dist2 = (gap * gap).sum(0)
        if np.any(dist2[both] >= skin * skin):
            return False
    return True


def _pairs_in_contact(t: dict, k: int) -> np.ndarray:
    from scipy.spatial import cKDTree
    width = t["width"]
    x, y = np.mod(t["x"][k], width), t["y"][k]
    tree = cKDTree(np.c_[x, y - y.min()], boxsize=[width, 1e12])
    p = tree.query_pairs(t["contact_max"], output_type="ndarray")
    if len(p) == 0:
        return p
    r = _separation(t, k, p)
    sigma = 0.5 * (t["diameter"][p[:, 0]] + t["diameter"][p[:, 1]])
    return p[r < RANGE_FACTOR * sigma]


def _separation(t: dict, k: int, p: np.ndarray) -> np.ndarray:
    width = t["width"]
    dx = t["x"][k][p[:, 0]] - t["x"][k][p[:, 1]]
    dx -= width * np.round(dx / width)
    return np.hypot(dx, t["y"][k][p[:, 0]] - t["y"][k][p[:, 1]])


def replay(t: dict, rule: str) -> list[int]:
    """The steps (indices into the record) at which `rule` builds the list."""
    rng = np.random.default_rng(1)
    x, y, spc = t["x"], t["y"], t["steps_per_cycle"]
    builds, b = [0], 0   # the record starts at a cycle's first step: a build
    for k in range(1, len(x)):
        if k % spc == 0:
            builds.append(k)
            b = k
            continue
        d = np.c_[x[k] - x[b], y[k] - y[b]]
        if rule == "engine":
            valid = _engine_valid(t, d)
        elif rule == "circle":
            valid = _engine_valid(t, d) or _enclosing_radius(d, rng) <= 0.5 * t["skin"]
        elif rule == "cells":
            valid = _cells_valid(t, b, d)
        elif rule == "exact":
            p = _pairs_in_contact(t, k)
            valid = len(p) == 0 or bool((_separation(t, b, p) < t["list_range"]).all())
        else:
            raise ValueError(f"rule: {rule!r} is not one of engine, circle, cells, exact")
        if not valid:
            builds.append(k)
            b = k
    return builds


def missed_contacts(t: dict, builds: list[int]) -> list[int]:
    """The steps at which a pair is in contact that was not within the list's range at the last
    build before it (by brute force over the record): none, for any safe rule."""
    missed, b = [], 0
    starts = set(builds)
    for k in range(len(t["x"])):
        if k in starts:
            b = k
        p = _pairs_in_contact(t, k)
        if len(p) and not bool((_separation(t, b, p) < t["list_range"]).all()):
            missed.append(k)
    return missed


def engine_builds(t: dict) -> list[int]:
    """The record's steps at which the engine built its list (the first step of the record is a
    cycle's first, where the engine always builds)."""
    return [0] + [int(k) for k in np.nonzero(np.diff(t["builds"]))[0] + 1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", action="append", default=None, metavar="H,S[,F]",
                    help="layers, teeth and frequency (default 12,20,0.5; repeatable)")
    ap.add_argument("--settle", type=int, default=100, help="cycles run before the record (default 100)")
    ap.add_argument("--cycles", type=int, default=4, help="cycles recorded (default 4)")
    ap.add_argument("--rules", default="engine,circle,cells,exact")
    args = ap.parse_args(argv)
    for text in args.scene or ["12,20"]:
        parts = text.split(",")
        h, s = int(parts[0]), int(parts[1])
        f = float(parts[2]) if len(parts) > 2 else 0.5
        t = record(h, s, f, args.settle, args.cycles)
        steps = len(t["x"])
        actual = engine_builds(t)
        replayed = replay(t, "engine")
        if replayed != actual:
            print(f"h = {h}, s = {s}, f = {f:g}: the replay of the engine's rule built at other steps "
                  f"than the engine ({len(replayed)} against {len(actual)} builds): the tool no longer "
                  "matches soft_engine.cpp's rule", file=sys.stderr)
            return 1
        line = [f"h = {h:2d}, s = {s:2d}, f = {f:g}, N = {t['x'].shape[1]}, {steps} steps:"]
        base = steps / len(actual)
        for rule in args.rules.split(","):
            life = base if rule == "engine" else steps / len(replay(t, rule))
            line.append(f"{rule} {life:.1f} ({life / base:.2f}x)")
        print("  ".join(line), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
