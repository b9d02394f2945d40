"""Scenario validation, property-based: every invalid document is refused with its field named, every valid
one is accepted (and, run through the engine's own validation, fails only with the engine's error types).

Generators build a valid scenario document (as TOML parses it: dicts, lists, ints, floats, strings, bools),
then optionally corrupt one field with a value that breaks a stated rule: a wrong type (``true``, ``"100"``
for a count), NaN/inf, a value past a bound, ``min_time > max_time``, a zero vibration axis, an output name
outside the folder. The refusal must be a :class:`ScenarioError` whose message names the corrupted field.
Also tested by example: the UTF-8 BOM of Windows editors, a mix whose count loses a component, requests
through mass/bed_height estimated and refused before numpy allocates.
"""

from __future__ import annotations

import copy
import json
import math
import tomllib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gravelbed import _dem
from gravelbed.scenario import MAX_GRAINS, Scenario, ScenarioError

finite = st.floats(allow_nan=False, allow_infinity=False)


@st.composite
def valid_docs(draw):
    w = draw(st.floats(0.05, 0.2))
    h = draw(st.floats(0.1, 0.4))
    d = draw(st.floats(0.002, 0.01))
    container = draw(
        st.sampled_from(
            [
                {"kind": "box", "size": [w, w, h]},
                {"kind": "box", "lo": [0.0, 0.0, 0.0], "hi": [w, w, h]},
                {"kind": "cylinder", "radius": w / 2, "height": h},
            ]
        )
    )
    gsd = draw(
        st.sampled_from(
            [
                {"kind": "uniform", "d": d},
                {"kind": "sizes", "diameters": [d, d / 2], "fractions": [0.6, 0.4]},
                {"kind": "lognormal", "d_m": d, "sigma_g": 1.3},
            ]
        )
    )
    amount = draw(
        st.sampled_from([{"count": draw(st.integers(50, 500))}, {"mass": 0.01}, {"bed_height": 0.01}])
    )
    doc = {
        "simulation": {"seed": draw(st.integers(0, 2**40)), "gravity": [0.0, 0.0, -9.81]},
        "materials": [{"name": "gravel", "density": draw(st.floats(1000, 3000))}],
        "container": container,
        "stages": [
            {"type": "insert", "gsd": gsd, **amount},
            {"type": "settle", "max_time": 1.0, "min_time": draw(st.floats(0, 1.0))},
            {"type": "vibrate", "duration": 0.1, "axis": draw(st.sampled_from(["z", [1.0, 0.0, 1.0]]))},
        ],
        "output": {"snapshot": "snap.h5", "checkpoint": "ck.gbck"},
    }
    return doc


# (path in the document, bad value, what the message must name)
_BAD = [
    (("stages", 0, "count"), True, "stages[0].count"),
    (("stages", 0, "count"), "100", "stages[0].count"),
    (("stages", 0, "count"), 10.0, "stages[0].count"),
    (("stages", 0, "count"), 0, "stages[0].count"),
    (("stages", 0, "count"), MAX_GRAINS + 1, "stages[0].count"),
    (("stages", 0, "mass"), 1e9, "stages[0].mass"),
    (("stages", 0, "bed_height"), 1e5, "stages[0].bed_height"),
    (("simulation", "gravity", 2), math.nan, "simulation.gravity[2]"),
    (("simulation", "gravity", 0), math.inf, "simulation.gravity[0]"),
    (("simulation", "gravity"), [0.0, -9.81], "simulation.gravity"),
    (("simulation", "seed"), -1, "simulation.seed"),
    (("simulation", "seed"), 1.5, "simulation.seed"),
    (("simulation", "threads"), False, "simulation.threads"),
    (("materials", 0, "density"), math.nan, "materials[0].density"),
    (("materials", 0, "density"), "2650", "materials[0].density"),
    (("materials", 0, "name"), 7, "materials[0].name"),
    (("container", "open_top"), 1, "container.open_top"),
    (("stages", 1, "min_time"), 2.0, "stages[1].min_time"),
    (("stages", 1, "max_time"), -math.inf, "stages[1].max_time"),
    (("stages", 2, "axis"), [0.0, 0.0, 0.0], "stages[2].axis"),
    (("stages", 2, "axis"), [0.0, math.nan, 1.0], "stages[2].axis"),
    (("output", "snapshot"), "../x.h5", "output.snapshot"),
    (("output", "snapshot"), "/abs/x.h5", "output.snapshot"),
    (("output", "checkpoint"), "a/b", "output.checkpoint"),
    (("output", "checkpoint"), "snap.h5", "output.checkpoint"),
    (("output", "snapshot"), "..", "output.snapshot"),
]


def _set(doc, path, value):
    d = doc
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value
    return doc


def _applies(doc, path) -> bool:
    d = doc
    for k in path[:-1]:
        if isinstance(d, dict) and k in d or isinstance(d, list) and isinstance(k, int) and k < len(d):
            d = d[k]
        else:
            return False
    last = path[-1]
    if path[:2] == ("stages", 0) and last in ("count", "mass", "bed_height"):
        return last in d  # the amount given is the one corrupted
    if path[0] == "container" and last == "open_top":
        return True
    return True


@settings(max_examples=60, deadline=None)
@given(doc=valid_docs())
def test_valid_documents_are_accepted(doc):
    scn = Scenario.from_dict(doc)
    assert scn.engine_config()["dt"] > 0
    if hasattr(_dem, "Simulation"):  # the engine's own validation: passes, or only its ConfigError
        try:
            _dem.Simulation(json.dumps(scn.engine_config()), 1)
        except _dem.ConfigError:
            pass


@settings(max_examples=120, deadline=None)
@given(doc=valid_docs(), bad=st.sampled_from(_BAD))
def test_invalid_documents_are_refused_naming_the_field(doc, bad):
    path, value, field = bad
    if not _applies(doc, path):
        return
    doc = _set(copy.deepcopy(doc), path, value)
    with pytest.raises(ScenarioError) as ei:
        Scenario.from_dict(doc, source="fuzz.toml")
    assert field in str(ei.value), str(ei.value)
    assert str(ei.value).startswith("invalid scenario fuzz.toml")


_leaf = st.one_of(st.none(), st.booleans(), st.integers(-(2**70), 2**70), st.floats(), st.text(max_size=6))
_any = st.recursive(
    _leaf,
    lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=5), c, max_size=3),
    max_leaves=8,
)


@settings(max_examples=150, deadline=None)
@given(
    doc=valid_docs(),
    section=st.sampled_from(["simulation", "container", "output", "stages", "materials"]),
    junk=_any,
)
def test_arbitrary_junk_is_refused_or_accepted_never_a_traceback(doc, section, junk):
    doc = copy.deepcopy(doc)
    doc[section] = junk
    try:
        Scenario.from_dict(doc)
    except ScenarioError as e:
        assert e.problems and all(isinstance(p, str) and p for p in e.problems)


@settings(max_examples=100, deadline=None)
@given(text=st.text(max_size=300))
def test_arbitrary_toml_text_only_scenario_errors(text):
    try:
        tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        pass
    with pytest.raises(ScenarioError):
        Scenario.from_toml_string(text, source="x.toml")


MIN = (
    '[container]\nkind = "box"\nsize = [0.1, 0.1, 0.2]\n[[stages]]\ntype = "insert"\ngsd = {gsd}\n{amount}\n'
)


def test_utf8_bom_is_accepted(tmp_path):
    p = tmp_path / "bom.toml"
    p.write_bytes(
        b"\xef\xbb\xbf" + MIN.format(gsd='{ kind = "uniform", d = 0.008 }', amount="count = 5").encode()
    )
    assert Scenario.from_toml(p).stages[0].count == 5


def test_not_utf8_is_refused_naming_the_file(tmp_path):
    p = tmp_path / "latin1.toml"
    p.write_bytes("# d\xe9j\xe0\n".encode("latin-1") + b"[container]\n")
    with pytest.raises(ScenarioError, match="latin1.toml.*not UTF-8"):
        Scenario.from_toml(p)


def test_mix_losing_a_component_is_refused_with_the_numbers():
    gsd = '{ kind = "sizes", diameters = [2e-5, 0.02], fractions = [0.5, 0.5] }'
    with pytest.raises(ScenarioError) as ei:
        Scenario.from_toml_string(MIN.format(gsd=gsd, amount="count = 100"))
    msg = str(ei.value)
    assert "stages[0].gsd.fractions[1] = 0.5" in msg and "of the 100 grains" in msg


def test_huge_mass_is_refused_before_sampling(monkeypatch):
    import gravelbed.grains.distributions as g

    def boom(*a, **k):  # sampling must not even start
        raise AssertionError("sampled")

    monkeypatch.setattr(g, "sample_volume", boom)
    with pytest.raises(ScenarioError, match=r"stages\[0\]\.mass = 1e\+06 kg: about .* grains"):
        Scenario.from_toml_string(MIN.format(gsd='{ kind = "uniform", d = 0.008 }', amount="mass = 1e6"))
