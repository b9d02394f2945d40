"""The DEM campaign runner: design draw and validation, resume/skip, failures and budget recorded, dask on a
LocalCluster giving the local table, and porosity invariant under absolute size with the groups held."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from gravelbed.cli import app
from gravelbed.engines import native
from gravelbed.workflows.campaign import (
    DesignError,
    build_scenario,
    draw_points,
    load_design,
    run_campaign,
)
from gravelbed.workflows.campaign.design import design_from_text
from gravelbed.workflows.campaign.packing import measure

ROOT = Path(__file__).resolve().parents[1]
SIEVES = ROOT / "examples" / "samples" / "sieve_example.csv"

# three cheap points (300-700 grains each) and one far out of a 1000-grain budget
SMALL = f"""
name = "small"
seed = 3
seeds = 1
[budget]
max_grains = 1000
[protocol]
settle_max_time = 40.0
settle_min_time = 4.0
vibration_cycles = 2
[factors]
protocols = ["poured"]
[[families]]
kind = "lognormal"
points = 2
sigma_g = [1.0, 1.1]
[[families]]
kind = "natural"
points = 1
tables = ["{SIEVES}"]
stretch = [0.1, 0.12]
d_min_ratio = [0.7, 0.8]
d_max_ratio = 1.3
[[families]]
kind = "fuller"
points = 1
exponent = [0.4, 0.5]
size_range = [20.0, 30.0]
"""


def _design(tmp_path, text=SMALL, name="d.toml"):
    p = tmp_path / name
    p.write_text(text)
    return load_design(p)


WIDE = """
name = "wide"
seed = 11
sampler = "{sampler}"
[[families]]
kind = "lognormal"
points = 40
sigma_g = [1.0, 2.5]
[[families]]
kind = "bimodal"
points = 40
size_ratio = [0.1, 0.5]
fines_fraction = [0.0, 0.45]
[[families]]
kind = "fuller"
points = 40
exponent = [0.3, 0.8]
size_range = [4.0, 16.0]
"""


@pytest.mark.parametrize("sampler", ["sobol", "lhs"])
def test_design_draw_is_reproducible_and_inside_the_ranges(sampler):
    text = WIDE.format(sampler=sampler)
    a = draw_points(design_from_text(text))
    b = draw_points(design_from_text(text))
    c = draw_points(design_from_text(text.replace("seed = 11", "seed = 12")))
    assert [p.to_dict() for p in a] == [p.to_dict() for p in b]
    assert [p.params for p in a] != [p.params for p in c]
    assert len(a) == 120 and len({p.point_id for p in a}) == 120
    ranges = {
        "sigma_g": (1.0, 2.5),
        "size_ratio": (0.1, 0.5),
        "fines_fraction": (0.0, 0.45),
        "exponent": (0.3, 0.8),
        "size_range": (4.0, 16.0),
    }
    for p in a:
        assert 0.2 <= p.friction <= 0.6 and p.protocol in ("poured", "vibrated")
        assert 4.0 <= p.nominal_d50_mm <= 64.0
        for k, (lo, hi) in ranges.items():
            if k in p.params:
                assert lo <= p.params[k] <= hi
    # space-filling: every family covers each half of each of its ranges and both protocols
    for fam, keys in (("lognormal", ["sigma_g"]), ("bimodal", ["size_ratio", "fines_fraction"])):
        pts = [p for p in a if p.family == fam]
        assert {p.protocol for p in pts} == {"poured", "vibrated"}
        for k in keys:
            lo, hi = ranges[k]
            v = np.array([p.params[k] for p in pts])
            assert (v < (lo + hi) / 2).sum() >= 10 and (v > (lo + hi) / 2).sum() >= 10


@pytest.mark.parametrize(
    "edit, field, allowed",
    [
        (("size_ratio = [0.1, 0.5]", "size_ratio = [0.1, 0.7]"), "families[1].size_ratio[1] = 0.7", "≤ 0.5"),
        (
            ("points = 40\nsigma_g", "points = 40\nsigmag = 2.0\nsigma_g"),
            "families[0].sigmag",
            "unknown field",
        ),
        (("exponent = [0.3, 0.8]", "exponent = [0.3, nan]"), "families[2].exponent[1]", "finite"),
        (('name = "wide"', 'name = "wide"\nseeds = 0'), "seeds = 0", "≥ 1"),
        (('[[families]]\nkind = "fuller"', '[[families]]\nkind = "sieve"'), "families[2]", "kind"),
        (
            ("size_range = [4.0, 16.0]", "size_range = [4.0, 16.0]\n[box]\nlateral = 4.0"),
            "box.lateral = 4",
            "≥ 6",
        ),
        (
            ("size_range = [4.0, 16.0]", "size_range = [4.0, 16.0]\n[factors]\nfriction = [0.6, 0.2]"),
            "factors.friction",
            "lower bound",
        ),
    ],
)
def test_design_errors_name_the_file_field_and_range(tmp_path, edit, field, allowed):
    text = WIDE.format(sampler="sobol").replace(*edit)
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(DesignError) as e:
        load_design(p)
    msg = str(e.value)
    assert str(p) in msg and field in msg and allowed in msg, msg


def test_periodic_box_rule_is_one_switch(tmp_path):
    text = WIDE.format(sampler="sobol") + '\n[box]\nboundary = "periodic"\n'
    loaded = design_from_text(text)
    p = draw_points(loaded)[0]
    scn = build_scenario(loaded.design, p, 1)
    assert list(scn.container.periodic) == ["x", "y"]


def test_cli_bad_design_one_line_exit_2_nothing_written(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text(
        WIDE.format(sampler="sobol").replace("fines_fraction = [0.0, 0.45]", "fines_fraction = [0.0, 0.6]")
    )
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["campaign", str(p), "-o", str(out)])
    assert r.exit_code == 2
    assert "families[1].fines_fraction[1] = 0.6" in r.output and "≤ 0.45" in r.output
    assert not out.exists()


def test_failed_packing_recorded_others_finish_budget_recorded_rerun_runs_nothing(tmp_path, monkeypatch):
    from gravelbed import _dem

    loaded = _design(tmp_path)
    out = tmp_path / "camp"
    real_run = native.run
    victim = "lognormal-0001"

    def flaky(scn, outdir, resume=False, progress=None):
        if scn.materials[0].friction == target_friction:
            raise _dem.BlowUpError("particle 7 left the box at step 12 (test)")
        return real_run(scn, outdir, resume=resume, progress=progress)

    target_friction = next(p.friction for p in draw_points(loaded) if p.point_id == victim)
    monkeypatch.setattr(native, "run", flaky)
    seen = []
    store = tmp_path / "store"
    res = run_campaign(
        loaded,
        out,
        executor="inline",
        progress=lambda s: seen.append(s.done),
        log=lambda m: None,
        store=store,
    )
    # the points table was written before any packing
    pts = pd.read_parquet(out / "points.parquet")
    assert len(pts) == 4 and seen[-1] == 4
    t = pd.read_parquet(res.table).set_index("point_id")
    assert t.loc[victim, "status"] == "failed"
    assert "BlowUpError" in t.loc[victim, "reason"] and "particle 7" in t.loc[victim, "reason"]
    fuller = t.loc["fuller-0000"]
    assert fuller["status"] == "out_of_budget" and fuller["n_estimated"] > 1000
    assert fuller["descriptors_from"] == "design" and fuller["dmax_dmin"] > 19
    ok = t[t["status"] == "ok"]
    assert len(ok) == 2
    assert ((ok["porosity"] > 0.3) & (ok["porosity"] < 0.5)).all()
    assert (ok["n_grains"] > 100).all() and (ok["wall_time_s"] > 0).all()
    assert (ok["engine"] == "native").all() and (ok["engine_version"] != "").all()
    assert ((ok["coordination"] > 3) & (ok["coordination"] < 8)).all()
    # fractions on the ½-φ grid sum to 1
    frac = t[[c for c in t.columns if c.startswith("frac_psi_")]]
    np.testing.assert_allclose(frac.sum(axis=1), 1.0, atol=1e-9)
    prof = pd.read_parquet(res.profiles)
    assert set(prof["packing_id"]) == set(ok["packing_id"])

    # a second invocation runs nothing, and keeps every recorded outcome
    def refuse(*a, **k):
        raise AssertionError("a finished packing was run again")

    monkeypatch.setattr(native, "run", refuse)
    res2 = run_campaign(loaded, out, executor="inline", log=lambda m: None)
    s2 = res2.status
    assert (s2.skipped, s2.failed, s2.ok, s2.out_of_budget) == (3, 1, 2, 1)  # the budget is checked again
    pd.testing.assert_frame_equal(pd.read_parquet(res2.table), pd.read_parquet(res.table))
    # the budget may change for an existing folder (nothing finished is rerun)
    looser = _design(
        tmp_path, SMALL.replace("max_grains = 1000", "max_grains = 1000\nmax_cpu_seconds = 50.0")
    )
    assert run_campaign(looser, out, executor="inline", log=lambda m: None).status.skipped == 3
    # the results store carries the campaign to a fresh folder (another session or machine): nothing reruns
    fresh = run_campaign(loaded, tmp_path / "elsewhere", executor="inline", log=lambda m: None, store=store)
    assert (fresh.status.skipped, fresh.status.failed, fresh.status.ok) == (3, 1, 2)
    cols = ["packing_id", "status", "porosity", "fingerprint"]
    pd.testing.assert_frame_equal(pd.read_parquet(fresh.table)[cols], pd.read_parquet(res.table)[cols])
    assert len(pd.read_parquet(fresh.profiles)) == len(prof)
    # --collect: the tables from the store alone, no DEM (native.run still refuses); the budget is decided
    # again; a packing the store lacks is pending
    collected = run_campaign(
        loaded, tmp_path / "collected", executor="inline", log=lambda m: None, store=store, collect_only=True
    )
    pd.testing.assert_frame_equal(pd.read_parquet(collected.table)[cols], pd.read_parquet(res.table)[cols])
    assert len(pd.read_parquet(collected.profiles)) == len(prof)
    bare = run_campaign(
        loaded,
        tmp_path / "bare",
        executor="inline",
        log=lambda m: None,
        store=tmp_path / "none",
        collect_only=True,
    )
    assert pd.read_parquet(bare.table)["status"].value_counts().to_dict() == {
        "pending": 3,
        "out_of_budget": 1,
    }
    # a different design into the same folder is refused before anything is touched
    other = _design(tmp_path, SMALL.replace("seed = 3", "seed = 4"), "e.toml")
    with pytest.raises(ValueError, match="different design"):
        run_campaign(other, out, executor="inline", log=lambda m: None)


ONE = """
name = "one"
seed = 5
seeds = 1
[protocol]
settle_max_time = 40.0
settle_min_time = 4.0
[factors]
protocols = ["poured"]
[[families]]
kind = "lognormal"
points = 1
sigma_g = [1.0, 1.1]
"""


def test_killed_packing_resumes_from_its_checkpoint_to_the_same_bed(tmp_path, monkeypatch):
    from gravelbed.workflows.campaign import packing

    loaded = _design(tmp_path, ONE)
    whole = run_campaign(loaded, tmp_path / "whole", executor="inline", log=lambda m: None)
    real = packing._Budget.update

    def kill_in_settle(self, *, stage, **kw):
        if stage == "settle":
            raise KeyboardInterrupt
        return real(self, stage=stage, **kw)

    monkeypatch.setattr(packing._Budget, "update", kill_in_settle)
    out = tmp_path / "killed"
    with pytest.raises(KeyboardInterrupt):
        run_campaign(loaded, out, executor="inline", log=lambda m: None)
    t = pd.read_parquet(out / "campaign.parquet")
    assert list(t["status"]) == ["pending"]  # recorded as not done, not dropped
    assert list(out.glob("runs/*/checkpoint.gbck"))
    monkeypatch.setattr(packing._Budget, "update", real)
    res = run_campaign(loaded, out, executor="inline", log=lambda m: None)
    a, b = pd.read_parquet(whole.table), pd.read_parquet(res.table)
    assert bool(b.loc[0, "resumed"]) and not bool(a.loc[0, "resumed"])
    assert a.loc[0, "porosity"] == b.loc[0, "porosity"]  # the engine resumes bit-identically
    assert a.loc[0, "n_grains"] == b.loc[0, "n_grains"]


def test_timeout_recorded(tmp_path):
    loaded = _design(
        tmp_path, SMALL.replace("max_grains = 1000", "max_grains = 1000\nmax_cpu_seconds = 0.01")
    )
    res = run_campaign(loaded, tmp_path / "c", executor="inline", log=lambda m: None)
    t = pd.read_parquet(res.table)
    ran = t[t["status"] != "out_of_budget"]
    assert (ran["status"] == "timeout").all() and ran["reason"].str.contains("CPU budget 0.01 s").all()


def test_dask_local_cluster_gives_the_local_table(tmp_path):
    from dask.distributed import Client, LocalCluster

    loaded = _design(tmp_path)
    loc = run_campaign(loaded, tmp_path / "local", jobs=1, threads=1, log=lambda m: None)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cl:
        with Client(cl) as client:
            dk = run_campaign(loaded, tmp_path / "dask", scheduler=client, threads=1, log=lambda m: None)
    a, b = pd.read_parquet(loc.table), pd.read_parquet(dk.table)
    assert (a["status"] == "ok").sum() == 3
    drop = ["wall_time_s", "cpu_time_s", "host"]
    pd.testing.assert_frame_equal(a.drop(columns=drop), b.drop(columns=drop))
    pd.testing.assert_frame_equal(pd.read_parquet(loc.profiles), pd.read_parquet(dk.profiles))


def test_porosity_does_not_depend_on_absolute_size_with_the_groups_held(tmp_path):
    """One GSD (log-normal σg 1.2, ~1060 grains) at D50 = 8 mm and 16 mm (E doubled: ρgD50/E held).
    Measured scatter of the interior porosity over 8 seeds: s = 0.0030 (8 mm) and 0.0040 (16 mm), means
    0.3924 and 0.3905. The difference of two 3-seed means has a standard error s·sqrt(2/3) ≈ 0.0029 with
    s = 0.0035; the tolerance is 3 of these (0.009). Holding nothing else would still pass for tiny
    overlaps, so the test also checks that the two beds are the same bed in D50 units (grain count,
    depth)."""
    loaded = design_from_text('name = "scale"\n[[families]]\nkind = "lognormal"\npoints = 1\n')
    d = loaded.design
    pt = {
        "point_id": "x",
        "kind": "lognormal",
        "params": {"sigma_g": 1.2, "truncate_sigma": 2.0},
        "friction": 0.4,
        "protocol": "poured",
        "nominal_d50_mm": 8.0,
    }
    phi = {}
    depth = {}
    for d50 in (0.008, 0.016):
        vals, deps = [], []
        for seed in range(3):
            scn = build_scenario(d, pt, seed, d50=d50)
            assert scn.materials[0].youngs_modulus == pytest.approx(d.reference.youngs_modulus * d50 / 0.008)
            snap = native.run(scn, tmp_path / f"{d50}-{seed}")
            g = scn.stages[0].gsd
            from gravelbed.grains.distributions import d_max, d_min

            res, _ = measure(snap, d, pt, d_max(g), d_min(g))
            vals.append(res["porosity"])
            deps.append(res["bed_depth_over_dmax"])
        phi[d50], depth[d50] = np.array(vals), np.array(deps)
    assert abs(phi[0.008].mean() - phi[0.016].mean()) < 0.009, phi
    assert np.all((phi[0.008] > 0.35) & (phi[0.008] < 0.45))
    np.testing.assert_allclose(depth[0.008], depth[0.016], rtol=0.02)


def test_shipped_designs_load_and_meet_the_campaign_size():
    from gravelbed.workflows.campaign import plan_campaign

    tiny = load_design(ROOT / "examples" / "campaign_tiny.toml")
    assert len(draw_points(tiny)) == 6
    v1 = load_design(ROOT / "python" / "gravelbed" / "data" / "campaign" / "design-v1.toml")
    assert v1.design.seeds >= 2
    assert {f.kind for f in v1.design.families} == {"lognormal", "bimodal", "fuller", "natural"}
    _, pts = plan_campaign(v1, "unused")
    inside = pts[pts["in_budget"]]
    assert inside["point_id"].nunique() >= 150 and len(pts) >= 300
    assert set(inside["protocol"]) == {"poured", "vibrated"}
    assert inside["friction"].min() < 0.25 and inside["friction"].max() > 0.55
    assert pts["fingerprint"].nunique() == len(pts)


def test_order_cheapest_runs_the_fewest_grains_first(tmp_path, monkeypatch):
    from gravelbed.workflows.campaign import runner

    loaded = _design(tmp_path)
    ran = []

    def record(task, retry_failed=False):
        ran.append(task)
        return {"packing_id": task.packing_id, "status": "out_of_budget", "skipped": True}

    monkeypatch.setattr(runner, "run_packing", record)
    run_campaign(loaded, tmp_path / "c", executor="inline", log=lambda m: None, order="cheapest")
    n = [t.n_estimated for t in ran]
    assert (
        len(ran) == 4
        and n == sorted(n)
        and n != [t.n_estimated for t in sorted(ran, key=lambda t: t.packing_id)]
    )
    with pytest.raises(ValueError, match="order"):
        run_campaign(loaded, tmp_path / "d", executor="inline", log=lambda m: None, order="random")


def test_families_runs_only_those_packings_and_tables_hold_every_packing(tmp_path, monkeypatch):
    from gravelbed.workflows.campaign import runner

    loaded = _design(tmp_path)
    ran = []

    def record(task, retry_failed=False):
        ran.append(task)
        return {"packing_id": task.packing_id, "status": "out_of_budget", "skipped": True}

    monkeypatch.setattr(runner, "run_packing", record)
    res = run_campaign(loaded, tmp_path / "c", executor="inline", log=lambda m: None, families=["lognormal"])
    assert len(ran) == 2 and {t.point["family"] for t in ran} == {"lognormal"}
    table = pd.read_parquet(res.table)
    assert len(table) == 4 and set(table["family"]) == {"lognormal", "natural", "fuller"}
    for bad in (["gravel"], []):
        with pytest.raises(ValueError, match="families .* must be names of the design's families"):
            run_campaign(loaded, tmp_path / "d", executor="inline", log=lambda m: None, families=bad)
    assert not (tmp_path / "d").exists()


def test_a_second_campaign_into_the_same_folder_is_refused_while_the_first_runs(tmp_path):
    """Two runs at once into one folder would run the same packings twice and race on their folders: the
    second is refused at once (one line, exit 2 in the CLI), naming the holder; nothing of the first is
    touched."""
    import subprocess
    import sys

    from gravelbed.io.lock import OutputLockedError

    loaded = _design(tmp_path)
    out = tmp_path / "camp"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\nfrom gravelbed.io.lock import output_lock\n"
         f"with output_lock({str(out)!r}):\n    print('held', flush=True)\n    time.sleep(60)"],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(OutputLockedError, match="another gravelbed run"):
            run_campaign(loaded, out, executor="inline", log=lambda m: None)
        assert not (out / "points.parquet").exists()
        r = CliRunner().invoke(app, ["campaign", str(loaded.path), "-o", str(out), "--collect"])
        assert r.exit_code == 2 and "another gravelbed run" in r.output
    finally:
        holder.kill()
        holder.wait()


def test_overlap_limit_is_opt_in_and_the_shipped_designs_keep_theirs(tmp_path):
    """A design without ``max_overlap_fraction`` packs under the engine's default safety test (no overlap
    limit: docs/campaign.md, "Why three design-v2 packings failed"); design-v1 and v2 keep their 1.0, which
    is in every stored packing's fingerprint."""
    from gravelbed.workflows.campaign import plan_campaign

    tasks, _ = plan_campaign(_design(tmp_path), tmp_path / "small")
    assert {t.scenario["simulation"]["max_overlap_fraction"] for t in tasks} == {None}
    for v in ("design-v1.toml", "design-v2.toml"):
        loaded = load_design(ROOT / "python" / "gravelbed" / "data" / "campaign" / v)
        assert loaded.design.reference.max_overlap_fraction == 1.0
    edited = SMALL.replace("[budget]", "[reference]\nmax_overlap_fraction = 1.0\n[budget]")
    tasks1, _ = plan_campaign(_design(tmp_path, edited, "e.toml"), tmp_path / "e")
    assert {t.scenario["simulation"]["max_overlap_fraction"] for t in tasks1} == {1.0}
