"""gravelbed.workflows.stages: the one manifest and run-or-reuse implementation.

Manifests written by earlier runs are persisted (``gravelbed reproduce`` folders), so the tests write them
the way those runs did, by hand (``hashlib`` over sorted JSON, not the module's own helper), and check that
such a folder is reused and nothing in it is rewritten. The run-or-reuse tests use synthetic packings whose
provenance names a scenario; the native engine is replaced by a stub that records its calls, so a reuse
that would run the DEM fails loudly.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from gravelbed._version import __version__
from gravelbed.analysis.synthetic import lattice_packing
from gravelbed.engines import native
from gravelbed.scenario import Scenario
from gravelbed.snapshot import Snapshot
from gravelbed.workflows import reproduce as R
from gravelbed.workflows import stages

SCENARIO = {
    "simulation": {"seed": 3, "threads": 1},
    "container": {"kind": "box", "lo": [0.0, 0.0, 0.0], "hi": [0.05, 0.05, 0.1]},
    "stages": [{"type": "insert", "gsd": {"kind": "uniform", "d": 0.008}, "count": 10}],
}


def scenario(seed: int = 3) -> Scenario:
    return Scenario.from_dict({**SCENARIO, "simulation": {"seed": seed, "threads": 1}})


def as_run(scn: Scenario, path: Path, engine: str = "native") -> Path:
    """A synthetic packing saved as if ``engine`` had run ``scn``."""
    snap = lattice_packing("sc", 3, 0.01)
    snap.provenance = {"engine": engine, "scenario": scn.to_json_dict(), "seed": 0}
    path.parent.mkdir(parents=True, exist_ok=True)
    snap.save(path)
    return path


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def old_manifest(folder: Path, name: str, inputs: dict, outputs: list[str]) -> Path:
    """A manifest as the runs before this module wrote it (same keys, same input hash definition)."""
    inputs = {**inputs, "gravelbed_version": __version__}
    ihash = hashlib.sha256(json.dumps(inputs, sort_keys=True, default=str).encode()).hexdigest()
    manifest = {
        "stage": name,
        "input_hash": ihash,
        "inputs": inputs,
        "outputs": {o: sha(folder / o) for o in outputs},
        "wall_s": 1.5,
        "finished": "2026-12-01T10:00:00+00:00",
        "info": {"n_grains": 27},
    }
    path = folder / "manifest.json"
    path.write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
    return path


@pytest.fixture
def no_dem(monkeypatch):
    """native.run replaced by a recorder that fails the test if called."""
    calls = []

    def fake_run(scn, outdir, resume=False, progress=None):
        calls.append((outdir, resume))
        raise AssertionError(f"the DEM ran in {outdir} (resume={resume})")

    monkeypatch.setattr(native, "run", fake_run)
    return calls


# ------------------------------------------------------------------------ manifests


def test_an_earlier_manifest_is_recognised_and_the_stage_skipped(tmp_path):
    folder = tmp_path / "stage"
    folder.mkdir()
    (folder / "out.txt").write_text("result\n")
    mpath = old_manifest(folder, "s", {"a": 1, "b": [2, 3]}, ["out.txt"])
    before = {p: p.stat().st_mtime_ns for p in folder.iterdir()}
    lines = []
    runner = stages.Stages(tmp_path, lines.append, lambda: None)
    res = runner.stage("s", folder, {"b": [2, 3], "a": 1}, ["out.txt"], lambda f: pytest.fail("stage ran"))
    assert not res.ran and res.manifest["info"] == {"n_grains": 27}
    assert lines == ["· s: up to date, skipped"]
    assert {p: p.stat().st_mtime_ns for p in folder.iterdir()} == before
    assert json.loads(mpath.read_text())["finished"] == "2026-12-01T10:00:00+00:00"


def test_changed_input_or_output_reruns_and_rewrites_the_manifest(tmp_path):
    folder = tmp_path / "stage"
    folder.mkdir()
    (folder / "out.txt").write_text("result\n")
    old_manifest(folder, "s", {"a": 1}, ["out.txt"])

    def run(f: Path) -> dict:
        (f / "out.txt").write_text("result\n")
        return {"k": 1}

    lines = []
    runner = stages.Stages(tmp_path, lines.append, lambda: None)
    assert runner.stage("s", folder, {"a": 2}, ["out.txt"], run).ran
    new = json.loads((folder / "manifest.json").read_text())
    assert set(new) == {"stage", "input_hash", "inputs", "outputs", "wall_s", "finished", "info"}
    assert new["inputs"] == {"a": 2, "gravelbed_version": __version__} and new["info"] == {"k": 1}
    assert lines[0] == "▶ s" and lines[1].startswith("✓ s ")
    # the manifest just written is recognised; a damaged output is not
    assert not runner.stage("s", folder, {"a": 2}, ["out.txt"], run).ran
    (folder / "out.txt").write_text("damaged\n")
    assert runner.stage("s", folder, {"a": 2}, ["out.txt"], run).ran
    with pytest.raises(RuntimeError, match="did not write"):
        runner.stage("t", tmp_path / "t", {}, ["missing.txt"], lambda f: None)


def test_an_earlier_reproduce_dem_folder_is_reused_not_rerun(tmp_path, no_dem):
    """dem/<regime> folders with a snapshot and the manifest earlier runs wrote: both DEM stages skip."""
    out = tmp_path / "run"
    scns = {"bridging": scenario(1), "percolation": scenario(2)}
    for regime, scn in scns.items():
        folder = out / "dem" / regime
        as_run(scn, folder / "snapshot.h5")
        inputs = {
            "scenario_fingerprint": scn.fingerprint(),
            "engine": "native",
            "snapshot_name": "snapshot.h5",
            "scenario": scn.fingerprint_content(),
        }
        old_manifest(folder, f"dem/{regime}", inputs, ["snapshot.h5"])
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*")}
    res = R.reproduce(scns["bridging"], scns["percolation"], out, until="dem", quiet=True)
    assert [(r.name, r.ran) for r in res] == [("dem/bridging", False), ("dem/percolation", False)]
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*")} == before
    assert no_dem == []


# ------------------------------------------------------------------------ run or reuse


def test_run_or_reuse_takes_a_finished_run_of_the_same_scenario(tmp_path, no_dem):
    scn = scenario()
    found = as_run(scn, tmp_path / "runs" / "deep" / "x" / "snapshot.h5")
    as_run(scenario(9), tmp_path / "runs" / "other" / "snapshot.h5")
    as_run(scn, tmp_path / "runs" / "lammps" / "snapshot.h5", engine="lammps")  # not native: not taken
    before = found.stat().st_mtime_ns
    lines = []
    got = stages.run_or_reuse(scn, tmp_path / "out", [tmp_path / "runs"], log=lines.append)
    snap, path, reused = got  # unpacks as the validation cases always had it
    assert reused and path == found and got.source == found and not got.resumed
    assert isinstance(snap, Snapshot) and len(snap) == 27
    assert lines == [f"reusing {found}"] and found.stat().st_mtime_ns == before
    # one level only (reproduce --runs): the deep run is not seen there
    assert stages.find_snapshot(scn, [tmp_path / "runs"], recursive=False) is None
    assert stages.find_snapshot(scn, [tmp_path / "runs" / "deep"], recursive=False) == found
    assert stages.find_snapshot(scenario(4), [tmp_path / "runs"]) is None


def test_run_or_reuse_reuses_its_own_run_folder_and_can_copy_a_seed(tmp_path, no_dem):
    scn = scenario()
    own = as_run(scn, tmp_path / "out" / "snapshot.h5")
    got = stages.run_or_reuse(scn, tmp_path / "out", log=lambda m: None)
    assert got.reused and got.path == own
    seed = as_run(scn, tmp_path / "runs" / "a" / "snapshot.h5")
    got = stages.run_or_reuse(
        scn, tmp_path / "fresh", [tmp_path / "runs"], log=lambda m: None, copy_into_outdir=True
    )
    assert got.path == tmp_path / "fresh" / "snapshot.h5" and got.source == seed
    assert sha(got.path) == sha(seed)
    # a damaged snapshot whose provenance still reads is not a finished run
    (tmp_path / "runs" / "a" / "snapshot.h5").write_bytes(b"not hdf5")
    assert stages.find_snapshot(scn, [tmp_path / "runs"]) is None


def test_run_or_reuse_runs_and_resumes_only_from_a_checkpoint_of_the_same_scenario(tmp_path, monkeypatch):
    scn = scenario()
    calls = []

    def fake_run(s, outdir, resume=False, progress=None):
        calls.append(resume)
        return lattice_packing("sc", 2, 0.01)

    monkeypatch.setattr(native, "run", fake_run)
    monkeypatch.setattr(native, "read_checkpoint", lambda p: (None, Path(p).read_text(), b""))
    out = tmp_path / "out"
    out.mkdir()
    lines = []
    got = stages.run_or_reuse(scn, out, log=lines.append)
    assert not got.reused and not got.resumed and lines == [f"running {out}"]
    (out / scn.output.checkpoint).write_text(scn.fingerprint())
    assert stages.run_or_reuse(scn, out, log=lines.append).resumed and lines[-1] == f"running {out} (resumed)"
    (out / scn.output.checkpoint).write_text(scenario(5).fingerprint())
    assert not stages.run_or_reuse(scn, out, log=lines.append).resumed

    def damaged(p):
        raise native.NativeRunError(f"{p}: corrupt checkpoint")

    monkeypatch.setattr(native, "read_checkpoint", damaged)
    lines.clear()
    assert not stages.run_or_reuse(scn, out, log=lines.append).resumed
    assert lines[0].startswith("not resuming: ") and "corrupt checkpoint" in lines[0]
    assert calls == [False, True, False, False]
