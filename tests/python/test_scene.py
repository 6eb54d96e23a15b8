"""Scene dataclasses, TOML, dotted replace, type checks and the C++ range checks."""

import math
import re

import pytest

import sawflow
from sawflow import _core
from sawflow.scene import parse_assignment

# shared/DESIGN.md "Interfaces" (plus soft.skin and soft.spatial_order_grains, core/scene.hpp).
DESIGN_DEFAULTS = {
    "gravity": 5.0,
    "box": {"width": 90.0, "height": 80.0, "periodic_y": False},
    "grains": {"columns": 90, "layers": 4, "diameter_min": 0.9, "diameter_max": 1.0,
               "initial_speed": 0.1, "seed": 1},
    "base": {"kind": "sawtooth", "teeth": 10, "height": 2.0, "asymmetry": 0.99,
             "surface": "disks", "disk_diameter": 0.33, "disk_spacing": 0.165},
    "drive": {"amplitude": 1.0, "frequency": 0.5},
    "contact": {"repulsion": "wca", "gamma_n": 5.0, "gamma_s": 5.0, "mu": 0.5, "k": 1000.0,
                "stiffness_scale": 1.0},
    "soft": {"dt": 0.005, "skin": 0.6, "spatial_order_grains": 1},
    "hard": {"restitution": 0.9, "mu": 0.5, "beta0": 0.3, "tangential": "walton", "tc": 1e-4,
             "velocity_threshold": 1e-3, "max_event_rate": 1e6},
    "measure": {"cycles": 1000, "blocks": 10, "stratum": 1.2, "equilibration": 0},
}

# (dotted key, a value C++ rejects). Every one must be rejected naming the key.
INVALID = [
    ("gravity", -1.0),
    ("box.width", 0.0), ("box.height", -5.0), ("box.height", 3.0), ("box.width", math.inf),
    ("box.periodic_y", True),
    ("grains.columns", 0), ("grains.columns", 100), ("grains.layers", 0),
    ("grains.diameter_min", 0.0), ("grains.diameter_min", 1.5), ("grains.diameter_max", -1.0),
    ("grains.diameter_max", 1.2), ("grains.initial_speed", -0.1), ("grains.seed", -1),
    ("grains.seed", 4294967296),
    ("base.kind", "zigzag"), ("base.surface", "bumps"), ("base.teeth", 0), ("base.height", 0.0),
    ("base.asymmetry", 1.0), ("base.asymmetry", 0.0), ("base.disk_diameter", 0.0),
    ("base.disk_spacing", 0.0), ("base.disk_spacing", 0.5),
    ("drive.amplitude", -1.0), ("drive.frequency", 0.0),
    ("contact.repulsion", "hertz"), ("contact.gamma_n", -1.0), ("contact.gamma_s", -1.0),
    ("contact.mu", -0.5), ("contact.k", 0.0),
    ("soft.dt", 0.0), ("soft.dt", math.nan), ("soft.skin", 0.0),
    ("hard.restitution", 0.0), ("hard.restitution", 1.5), ("hard.mu", -1.0),
    ("hard.beta0", 2.0), ("hard.tc", -1.0), ("hard.velocity_threshold", -1e-3),
    ("hard.max_event_rate", 0.0),
    ("measure.cycles", 0), ("measure.blocks", 0), ("measure.blocks", 2000),
    ("measure.stratum", 0.0), ("measure.equilibration", -1),
]


def test_defaults_are_the_design_values():
    assert sawflow.Scene().to_dict() == DESIGN_DEFAULTS


def test_python_defaults_equal_cpp_defaults():
    core, py = _core.Scene(), sawflow.Scene()
    assert core.gravity == py.gravity
    for table, fields in DESIGN_DEFAULTS.items():
        if table == "gravity":
            continue
        for key in fields:
            assert getattr(getattr(core, table), key) == getattr(getattr(py, table), key), \
                f"{table}.{key}"


def test_default_scene_validates():
    assert sawflow.Scene().validate() == sawflow.Scene()


def test_dataclasses_are_frozen():
    s = sawflow.Scene()
    with pytest.raises(AttributeError):
        s.gravity = 1.0
    with pytest.raises(AttributeError):
        s.base.teeth = 3


def test_toml_round_trip(tmp_path):
    s = sawflow.Scene().replace(**{"base.teeth": 20, "gravity": 4.0, "contact.repulsion": "linear",
                                   "hard.tc": 3e-7, "soft.dt": 0.0031})
    assert sawflow.Scene.from_toml_string(s.to_toml()) == s
    p = tmp_path / "s.toml"
    p.write_text(s.to_toml())
    assert sawflow.Scene.from_toml(p) == s
    assert sawflow.Scene.from_dict(s.to_dict()) == s


def test_every_table_optional():
    assert sawflow.Scene.from_toml_string("") == sawflow.Scene()
    s = sawflow.Scene.from_toml_string("[base]\nteeth = 40\n")
    assert s.base.teeth == 40 and s.base.height == 2.0 and s.grains == sawflow.Scene().grains


def test_integers_accepted_for_floats():
    s = sawflow.Scene.from_toml_string("gravity = 4\n[box]\nwidth = 60\n")
    assert s.gravity == 4.0 and isinstance(s.gravity, float)
    assert s.box.width == 60.0 and isinstance(s.box.width, float)
    assert s.to_toml() == s.replace(**{"box.width": 60.0}).to_toml()


def test_replace_dotted():
    s = sawflow.Scene()
    t = s.replace(**{"base.teeth": 20, "gravity": 4.0, "grains.layers": 8})
    assert (t.base.teeth, t.gravity, t.grains.layers) == (20, 4.0, 8)
    assert s.base.teeth == 10   # unchanged original
    assert t.base.height == s.base.height


@pytest.mark.parametrize("key, table", [("base.tooth", "base"), ("measure.cylces", "measure")])
def test_replace_unknown_key_lists_valid_keys(key, table):
    with pytest.raises(ValueError) as exc:
        sawflow.Scene().replace(**{key: 1})
    msg = str(exc.value)
    assert key in msg
    for valid in sawflow.Scene().to_dict()[table]:
        assert valid in msg


def test_replace_unknown_table():
    with pytest.raises(ValueError, match="bases"):
        sawflow.Scene().replace(**{"bases.teeth": 1})
    with pytest.raises(ValueError, match="gravityy"):
        sawflow.Scene().replace(gravityy=1.0)


def test_unknown_table_and_key_in_toml():
    with pytest.raises(ValueError, match=r"unknown table 'drives'.*valid tables: box, grains"):
        sawflow.Scene.from_toml_string("[drives]\nfrequency = 0.5\n")
    with pytest.raises(ValueError, match=r"drive\.freq.*valid keys of \[drive\]: amplitude, frequency"):
        sawflow.Scene.from_toml_string("[drive]\nfreq = 0.5\n")
    with pytest.raises(ValueError, match="gravit"):
        sawflow.Scene.from_toml_string("gravit = 5.0\n")


@pytest.mark.parametrize("text, key", [
    ('[base]\nteeth = "ten"\n', "base.teeth"),
    ("[base]\nteeth = 10.0\n", "base.teeth"),
    ("[base]\nteeth = true\n", "base.teeth"),
    ('gravity = "5"\n', "gravity"),
    ("gravity = true\n", "gravity"),
    ("[box]\nperiodic_y = 1\n", "box.periodic_y"),
    ("[base]\nkind = 3\n", "base.kind"),
    ("[measure]\ncycles = 1e3\n", "measure.cycles"),
    ("base = 3\n", "base"),
    ("[grains]\nseed = [1, 2]\n", "grains.seed"),
])
def test_type_errors_name_the_key(text, key):
    with pytest.raises(ValueError) as exc:
        sawflow.Scene.from_toml_string(text)
    assert key in str(exc.value)


def test_type_errors_on_construction():
    with pytest.raises(ValueError, match="grains.layers"):
        sawflow.scene.Grains(layers=2.5)
    with pytest.raises(ValueError, match="base.teeth"):
        sawflow.Scene().replace(**{"base.teeth": "20"})


@pytest.mark.parametrize("key, value", INVALID, ids=[f"{k}={v}" for k, v in INVALID])
def test_invalid_values_rejected(key, value):
    s = sawflow.Scene().replace(**{key: value})   # types are fine: only C++ knows the ranges
    with pytest.raises(ValueError) as exc:
        s.validate()
    assert key in str(exc.value)


# Restitution tables that are well formed but out of range (C++ validate); kept out of INVALID,
# which the CLI tests also run, one subprocess each.
INVALID_TABLES = [
    ((), r"at least one \[v, e\] point"),
    (((1.0, 0.9), (0.5, 0.8)), r"hard\.restitution\[1\] speed = 0\.5 .*speeds must increase"),
    (((0.0, 1.5),), r"hard\.restitution\[0\] value = 1\.5 .*\(0, 1\]"),
    (((-1.0, 0.9),), r"hard\.restitution\[0\] speed = -1 "),
]


@pytest.mark.parametrize("table, message", INVALID_TABLES)
def test_restitution_table_ranges_checked_in_cpp(table, message):
    s = sawflow.Scene().replace(**{"hard.restitution": table})
    with pytest.raises(ValueError, match=message):
        s.validate()


@pytest.mark.parametrize("value, stored, core", [
    (0.5, 0.5, {"restitution_law": "constant", "restitution": 0.5}),
    (1, 1.0, {"restitution_law": "constant", "restitution": 1.0}),
    ("soft", "soft", {"restitution_law": "soft"}),
    ([[0, 0.9], [2.5, 0.6]], ((0.0, 0.9), (2.5, 0.6)),
     {"restitution_law": "table", "restitution_speed": [0.0, 2.5],
      "restitution_value": [0.9, 0.6]}),
])
def test_restitution_forms(value, stored, core):
    s = sawflow.Scene().replace(**{"hard.restitution": value})
    assert s.hard.restitution == stored and type(s.hard.restitution) is type(stored)
    assert hash(s) == hash(sawflow.Scene().replace(**{"hard.restitution": stored}))
    hard = s.validate().to_core().hard
    for name, expected in core.items():
        assert getattr(hard, name) == expected, name
    assert (hard.velocity_threshold, hard.max_event_rate) == (1e-3, 1e6)
    assert sawflow.Scene.from_toml_string(s.to_toml()) == s


def test_restitution_from_toml():
    s = sawflow.Scene.from_toml_string('[hard]\nrestitution = [[0, 0.9], [1, 0.7]]\n'
                                       'velocity_threshold = 1e-4\nmax_event_rate = 5e5\n')
    assert s.hard.restitution == ((0.0, 0.9), (1.0, 0.7))
    assert (s.hard.velocity_threshold, s.hard.max_event_rate) == (1e-4, 5e5)
    assert sawflow.Scene.from_toml_string('[hard]\nrestitution = "soft"\n').hard.restitution == "soft"


@pytest.mark.parametrize("text, shown", [
    ("restitution = true", "True"),
    ('restitution = "hard"', "'hard'"),
    ("restitution = [0.9, 0.5]", "point 0 is 0.9"),
    ("restitution = [[0, 0.9], [1]]", "point 1 is [1]"),
    ('restitution = [[0, "high"]]', "point 0 is [0, 'high']"),
    ("restitution = [[0, 0.9, 1]]", "point 0 is [0, 0.9, 1]"),
    ("restitution = {v = 1}", "{'v': 1}"),
])
def test_restitution_type_errors(text, shown):
    with pytest.raises(ValueError) as exc:
        sawflow.Scene.from_toml_string(f"[hard]\n{text}\n")
    msg = str(exc.value)
    assert msg.startswith("hard.restitution = ") and shown in msg
    assert '"soft"' in msg and "[[v, e], ...]" in msg and "(0, 1]" in msg


def test_invalid_scene_writes_nothing(tmp_path):
    out = tmp_path / "r.h5"
    with pytest.raises(ValueError, match="measure.cycles"):
        sawflow.run(sawflow.Scene().replace(**{"measure.cycles": 0}), output=out, progress=False)
    assert list(tmp_path.iterdir()) == []


def test_time_step_above_stability_limit():
    s = sawflow.Scene().replace(**{"soft.dt": 0.05})
    with pytest.raises(ValueError, match="soft.dt"):
        sawflow.run(s, progress=False)
    assert sawflow.SoftEngine.max_stable_dt(s) < 0.05


@pytest.mark.parametrize("text, expected", [
    ("base.teeth=20", ("base.teeth", 20)),
    ("contact.repulsion=linear", ("contact.repulsion", "linear")),
    ('contact.repulsion="linear"', ("contact.repulsion", "linear")),
    ("box.periodic_y=true", ("box.periodic_y", True)),
    ("box.periodic_y=False", ("box.periodic_y", False)),
    ("gravity=4", ("gravity", 4.0)),
    ("soft.dt = 1e-3", ("soft.dt", 1e-3)),
    ("hard.restitution=soft", ("hard.restitution", "soft")),
    ("hard.restitution='soft'", ("hard.restitution", "soft")),
    ("hard.restitution=0.5", ("hard.restitution", 0.5)),
    ("hard.restitution=1", ("hard.restitution", 1.0)),
    ("hard.restitution=[[0, 0.9], [2, 0.5]]", ("hard.restitution", ((0.0, 0.9), (2.0, 0.5)))),
    ("hard.max_event_rate=2e6", ("hard.max_event_rate", 2e6)),
])
def test_parse_assignment(text, expected):
    key, value = parse_assignment(text)
    assert (key, value) == expected
    assert type(value) is type(expected[1])


@pytest.mark.parametrize("text, key", [
    ("base.teeth=2.5", "base.teeth"), ("box.periodic_y=yes", "box.periodic_y"),
    ("gravity=strong", "gravity"), ("base.tooth=3", "base.tooth"), ("teeth", "key=value"),
    ("hard.restitution=true", "hard.restitution = True"),
    ("hard.restitution=elastic", "hard.restitution = 'elastic'"),
    ("hard.restitution=[[0, 0.9], [1]", "hard.restitution = '[[0, 0.9], [1]'"),
])
def test_parse_assignment_errors(text, key):
    with pytest.raises(ValueError, match=re.escape(key)):
        parse_assignment(text)
