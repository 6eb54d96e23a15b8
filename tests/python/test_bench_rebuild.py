"""bench/rebuild_criteria.py: its replay of the engine's rebuild rule is the engine's rule, and no
rule it prices ever misses a contact (checked by brute force over every step of the record)."""

import importlib.util
import pathlib

import pytest

pytest.importorskip("scipy")


def _bench():
    path = pathlib.Path(__file__).resolve().parents[2] / "bench" / "rebuild_criteria.py"
    spec = importlib.util.spec_from_file_location("rebuild_criteria", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    return bench


def test_replay_is_the_engines_rule_and_no_rule_misses_a_contact():
    bench = _bench()
    # h = 4, s = 10 (360 grains), one cycle of 400 steps after 5 (the layer in flight and impact).
    t = bench.record(4, 10, 0.5, settle=5, cycles=1)
    actual = bench.engine_builds(t)
    assert len(actual) > 10   # the rule is exercised, not only the cycle's first build
    assert bench.replay(t, "engine") == actual
    assert bench.missed_contacts(t, actual) == []
    for rule in ("circle", "cells", "exact"):
        builds = bench.replay(t, rule)
        assert bench.missed_contacts(t, builds) == [], rule
        # From the same build, each rule keeps every list the engine's rule keeps, so its first
        # rebuild comes no earlier (later ones start from other builds and need not).
        assert builds[1] >= actual[1], rule
