"""Facts with one home: the scenario fingerprint, file/JSON SHA-256 and the atomic writers.

The fingerprint and the file digest are persisted (checkpoints, manifests, model cards, the campaign's
results store names its folders by fingerprint), so these tests pin them to the values gravelbed 0.1.0
computed before they moved to :meth:`Scenario.fingerprint` and :mod:`gravelbed.io.hashing`."""

import hashlib
import importlib
import json
import sys
from pathlib import Path

import pytest

from gravelbed.io.atomic import atomic_path, atomic_write, atomic_write_text, stale_temporaries
from gravelbed.io.hashing import file_sha256, json_sha256
from gravelbed.scenario import Scenario
from gravelbed.workflows.campaign.design import load_design
from gravelbed.workflows.campaign.runner import plan_campaign

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGN = ROOT / "python" / "gravelbed" / "data" / "campaign"


def test_fingerprint_of_the_small_example_is_unchanged():
    # digest computed by gravelbed.engines.native.scenario_fingerprint before the move
    scn = Scenario.from_toml(ROOT / "examples" / "pour_uniform_small.toml")
    assert scn.fingerprint() == "e8409381ce34c2ec6f16eda1daa70c2b58f97651ff72b366aac2722a07392f0a"


def test_fingerprint_ignores_threads_and_output_only():
    scn = Scenario.from_toml(ROOT / "examples" / "pour_uniform_small.toml")
    fp = scn.fingerprint()
    more = scn.model_copy(update={"simulation": scn.simulation.model_copy(update={"threads": 7})})
    other = scn.model_copy(update={"output": scn.output.model_copy(update={"snapshot": "elsewhere.h5"})})
    seeded = scn.model_copy(update={"simulation": scn.simulation.model_copy(update={"seed": 12345})})
    assert more.fingerprint() == fp and other.fingerprint() == fp
    assert seeded.fingerprint() != fp
    content = scn.fingerprint_content()
    assert "output" not in content and "threads" not in content["simulation"]
    assert fp == hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()


def test_the_committed_results_store_is_still_found_by_fingerprint(tmp_path):
    """Every folder of the shipped results store is named by the fingerprint of one packing the newest
    design plans (design-v3 plans every packing of design-v2, which plans every packing of design-v1): a
    changed digest would orphan the store."""
    _, points = plan_campaign(load_design(CAMPAIGN / "design-v3.toml"), tmp_path)
    store = sorted(p.name for p in (CAMPAIGN / "results").iterdir() if p.is_dir())
    assert len(store) > 100
    assert set(store) <= set(points["fingerprint"])


def test_deprecated_fingerprint_function_warns_and_agrees():
    from gravelbed.engines import native

    scn = Scenario.from_toml(ROOT / "examples" / "pour_uniform_small.toml")
    with pytest.warns(DeprecationWarning, match="Scenario.fingerprint"):
        assert native.scenario_fingerprint(scn) == scn.fingerprint()


def test_file_sha256_streams_the_bytes(tmp_path):
    p = tmp_path / "big.bin"
    data = bytes(range(256)) * 10_000  # more than one 1 MiB block
    p.write_bytes(data)
    assert file_sha256(p) == hashlib.sha256(data).hexdigest()
    with pytest.warns(DeprecationWarning, match="gravelbed.surrogate"):
        import gravelbed.surrogate as old  # the old path, kept one release for users

        importlib.reload(old)
    assert old.file_sha256 is file_sha256


def test_json_sha256_is_key_order_free():
    assert json_sha256({"a": 1, "b": [Path("x")]}) == json_sha256({"b": ["x"], "a": 1})
    assert json_sha256({"a": 1}) != json_sha256({"a": 2})


def test_both_conventions_leave_no_temporary_and_keep_the_old_file(tmp_path):
    p = tmp_path / "out.txt"
    atomic_write_text(p, "one")
    with atomic_path(p) as tmp:
        assert tmp.parent == tmp_path and tmp.name.startswith(".out.txt.") and tmp.name.endswith(".tmp")
        tmp.write_text("two")
    assert p.read_text() == "two"

    def half(tmp):
        Path(tmp).write_text("half")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError) as ei:
        atomic_write(p, half)
    assert str(ei.value) == f"[Errno 28] No space left on device: '{p}'"
    assert p.read_text() == "two"
    assert [q.name for q in tmp_path.iterdir()] == ["out.txt"]


def test_stale_temporaries_finds_both_namings(tmp_path):
    for name in (
        ".a.h5.x1.tmp",
        "a.h5.x2.tmp",
        "b.h5.x3.tmp",
        "a.h5",
        "frame_1.vtu.y.tmp",
        ".frame_2.vtu.z.tmp",
    ):
        (tmp_path / name).write_text("")
    assert sorted(p.name for p in stale_temporaries(tmp_path, "a.h5")) == [".a.h5.x1.tmp", "a.h5.x2.tmp"]
    found = sorted(p.name for p in stale_temporaries(tmp_path, "frame_*.vtu", pattern=True))
    assert found == [".frame_2.vtu.z.tmp", "frame_1.vtu.y.tmp"]


@pytest.mark.parametrize(
    ("module", "name"), [("gravelbed.fileio", "atomic_write"), ("gravelbed.snapshot", None)]
)
def test_old_atomic_paths_warn(module, name):
    if name is not None:
        sys.modules.pop(module, None)
        with pytest.warns(DeprecationWarning, match="gravelbed.io.atomic"):
            mod = importlib.import_module(module)
        assert getattr(mod, name) is atomic_write
    else:
        mod = importlib.import_module(module)
        with pytest.warns(DeprecationWarning, match="atomic_path"):
            assert mod.atomic_write is atomic_path


def test_the_paper_class_edges_have_one_home():
    """Data-classification-1 and -2 edges live in gravelbed.grains.classes; the datasets, the surrogate, the
    section profiles' default and the CLI's ``--class-edges`` default are that one value."""
    import inspect

    from gravelbed import plots, surrogate
    from gravelbed.analysis import sections
    from gravelbed.cli import sections as cli_sections
    from gravelbed.grains import classes
    from gravelbed.learn import datasets

    assert classes.PAPER_CLASS_EDGES_MM == (0.125, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)
    assert classes.C2_EDGE_MM == 2.0 and classes.C2_EDGE_MM in classes.PAPER_CLASS_EDGES_MM
    assert surrogate.PAPER_CLASS_EDGES_MM is classes.PAPER_CLASS_EDGES_MM
    assert datasets.C1_EDGES_MM is classes.PAPER_CLASS_EDGES_MM and datasets.C2_EDGE_MM == classes.C2_EDGE_MM
    for fn in (sections.profile, plots.plot_classify_by):
        assert inspect.signature(fn).parameters["class_edges_mm"].default is classes.PAPER_CLASS_EDGES_MM
    cli_default = inspect.signature(cli_sections.sections_cmd).parameters["class_edges"].default
    assert cli_default == "0.125,0.25,0.5,1,2,4,8,16"  # what --help shows, unchanged
    assert classes.class_labels([2.0]) == ["d < 2 mm", "d >= 2 mm"]


def test_examples_dir_is_the_repository_folder():
    """reproduce and validation find the examples through io.paths.examples_dir, not by counting their own
    parent folders (which changes when a module moves one level deeper)."""
    from gravelbed.io.paths import examples_dir
    from gravelbed.workflows import reproduce
    from gravelbed.workflows.validation import report as validation

    assert examples_dir() == ROOT / "examples"
    assert (examples_dir() / "pour_uniform_small.toml").is_file()
    assert validation.default_examples() == ROOT / "examples"
    assert reproduce.examples_dir is examples_dir and validation.examples_dir is examples_dir


def test_the_family_of_a_campaign_row_has_one_home():
    """A campaign row's GSD family is its design family's kind (design-v3's bimodal_corner counts as
    bimodal), or ``family`` in a table written before the kind column: learn.campaign_data.row_families,
    which CampaignData.family and the campaign-skill figure both use; no other module spells the rule."""
    import pandas as pd

    from gravelbed.learn.campaign_data import row_families

    t = pd.DataFrame({"family": ["lognormal", "bimodal_corner"], "kind": ["lognormal", "bimodal"]})
    assert row_families(t).tolist() == ["lognormal", "bimodal"]
    assert row_families(t.drop(columns=["kind"])).tolist() == ["lognormal", "bimodal_corner"]
    spelled = [
        p.relative_to(ROOT)
        for p in sorted((ROOT / "python" / "gravelbed").rglob("*.py"))
        if '"kind" in ' in p.read_text() and '["family"]' in p.read_text()
    ]
    assert spelled == [Path("python/gravelbed/learn/campaign_data.py")]
