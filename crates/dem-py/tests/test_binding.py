"""Tests of the thin binding `gravelbed._dem` (conversions and error mapping).

Run with `pytest crates/dem-py/tests` after `pip install -e . --no-build-isolation --no-deps`.
The physics is tested in Rust (crates/dem/tests).
"""

import json
import threading
import time

import numpy as np
import pytest

from gravelbed import _dem

MAT = dict(youngs_modulus=5e6, poisson_ratio=0.45, restitution=0.4, friction=0.35, density=2350.0)
BOX = dict(kind="box", lo=[0.0, 0.0, 0.0], hi=[0.06, 0.06, 0.3], open_top=True)


def config(**kw):
    cfg = dict(materials=[MAT], container=BOX, dt=5e-5, seed=1)
    cfg.update(kw)
    return json.dumps(cfg)


def poured(n=200, threads=1):
    sim = _dem.Simulation(config(), threads=threads)
    region = json.dumps(dict(kind="box", lo=[0, 0, 0], hi=[0.06, 0.06, 0.3]))
    assert sim.insert_random(np.full(n, 0.004), np.zeros(n, np.uint32), region, 2000) == n
    return sim


def test_run_arrays_and_properties():
    sim = poured()
    sim.run(200)
    assert sim.step == 200 and sim.time == pytest.approx(200 * 5e-5) and sim.dt == 5e-5
    assert sim.n_particles == 200 == len(sim)
    a = sim.arrays()
    assert a["id"].dtype == np.uint64 and (np.diff(a["id"]) == 1).all()
    assert a["material"].dtype == np.uint32
    for k in ("position", "velocity", "angular_velocity"):
        assert a[k].shape == (200, 3) and a[k].dtype == np.float64
    assert a["radius"].shape == (200,) and a["mass"].shape == (200,)
    assert sim.kinetic_energy() > 0
    st = sim.stats()
    assert {"n_contacts", "n_wall_contacts", "neighbor_builds", "max_overlap_ratio"} <= set(st)


def test_add_particles_accepts_lists_and_checks_shapes():
    sim = _dem.Simulation(config())
    sim.add_particles([[0.03, 0.03, 0.01]], [0.004], [0], velocities=[[0.0, 0.0, -1.0]])
    assert sim.n_particles == 1
    with pytest.raises(_dem.ConfigError, match="positions"):
        sim.add_particles(np.zeros((2, 2)), [0.004, 0.004], [0, 0])
    with pytest.raises(_dem.ConfigError, match="materials"):
        sim.add_particles([[0.03, 0.03, 0.1]], [0.004], [-1])
    with pytest.raises(_dem.ConfigError, match="outside the container"):
        sim.add_particles([[1.0, 0.03, 0.1]], [0.004], [0])


def test_config_errors():
    with pytest.raises(_dem.ConfigError, match="restitution"):
        _dem.Simulation(config(materials=[{**MAT, "restitution": 1.5}]))
    with pytest.raises(_dem.ConfigError, match="unknown field"):
        _dem.Simulation(config(bogus=1))
    sim = _dem.Simulation(config(dt=1e-3))
    with pytest.raises(_dem.ConfigError, match="safe limit"):
        sim.add_particles([[0.03, 0.03, 0.1]], [0.004], [0])
    assert issubclass(_dem.ConfigError, ValueError)


def test_blow_up_error():
    sim = _dem.Simulation(config())
    sim.add_particles([[0.03, 0.03, 0.05], [0.03, 0.03, 0.052]], [0.004, 0.004], [0, 0])
    with pytest.raises(_dem.BlowUpError, match="particle id 1.*insertion overlap"):
        sim.run(10)
    assert issubclass(_dem.BlowUpError, _dem.EngineError)
    assert issubclass(_dem.EngineError, RuntimeError)


def test_checkpoint_restore_and_threads_identical():
    sim = poured(threads=2)
    sim.run(300)
    data = sim.checkpoint()
    a = _dem.Simulation.restore(data, threads=1)
    b = _dem.Simulation.restore(data, threads=2)
    a.run(300)
    b.run(300)
    sim.run(300)
    assert a.checkpoint() == b.checkpoint() == sim.checkpoint()
    with pytest.raises(_dem.EngineError):
        _dem.Simulation.restore(b"junk")


def test_run_releases_the_gil():
    sim = poured(n=300)
    ticks = 0
    t = threading.Thread(target=sim.run, args=(4000,))
    t.start()
    while t.is_alive():
        ticks += 1
        time.sleep(0.002)
    t.join()
    assert ticks > 1


def test_vibration_and_rayleigh():
    sim = poured(n=50)
    sim.set_vibration((0.0, 0.0, 1.0), 0.001, 0.06)
    sim.run(300)  # quarter period
    assert sim.wall_offset()[2] == pytest.approx(0.001, rel=1e-9)
    sim.clear_vibration()
    with pytest.raises(_dem.ConfigError, match="axis"):
        sim.set_vibration((0.0, 0.0, 0.0), 0.001, 0.06)
    t = _dem.rayleigh_time(0.004, 2350.0, 5e6, 0.45)
    assert t == pytest.approx(4.8836e-4, rel=1e-4)
    assert _dem.max_time_step(0.004, 2350.0, 5e6, 0.45) == pytest.approx(0.2 * t)
    assert isinstance(_dem.ENGINE_VERSION, str)


def test_periodic_box_passes_through():
    per = dict(BOX, periodic=["x", "y"])
    sim = _dem.Simulation(config(container=per))
    assert json.loads(sim.config_json)["container"]["periodic"] == ["x", "y"]
    # a centre beyond a periodic face is wrapped into the period, not refused
    sim.add_particles([[0.061, -0.001, 0.01]], [0.004], [0])
    x = sim.arrays()["position"][0]
    assert 0.0 <= x[0] < 0.06 and 0.0 <= x[1] < 0.06
    assert x[0] == pytest.approx(0.001) and x[1] == pytest.approx(0.059)
    with pytest.raises(_dem.ConfigError, match="container.periodic"):
        _dem.Simulation(config(container=dict(BOX, periodic=["z"])))
    with pytest.raises(_dem.ConfigError, match=r"2 \(d_max \+ skin\)"):
        sim.add_particles([[0.03, 0.03, 0.1]], [0.014], [0])
    with pytest.raises(_dem.ConfigError, match="periodic"):
        _dem.Simulation(
            config(
                container=dict(kind="cylinder", center=[0, 0], radius=0.03, z_lo=0, z_hi=0.1, periodic=["x"])
            )
        )


def test_core_round_trip_is_a_positive_time_and_rejects_empty_counts():
    """The host probe of the benchmarks: a finite, positive round trip (under a millisecond on any
    machine with two cores free: the threads spin); zero round trips or batches are refused."""
    rtt = _dem.core_round_trip_ns(2000, 3)
    assert np.isfinite(rtt) and 0.0 < rtt < 1e6
    for bad in (dict(round_trips=0), dict(batches=0)):
        with pytest.raises(ValueError, match="must be >= 1"):
            _dem.core_round_trip_ns(**bad)
