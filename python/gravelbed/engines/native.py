"""The native engine: runs a scenario's stages on gravelbed's Rust DEM (``gravelbed._dem``).

The driver advances the simulation in *ticks*: one tick is at most one chunk of steps
(``simulation.chunk_time`` of simulated time), plus the insertion that precedes it. What a tick does depends
only on the driver state (stage index, steps done in the stage, grains inserted, batch index) and the engine
state, never on the wall clock, so a run resumed from a checkpoint takes exactly the same ticks as an
uninterrupted run and ends in a bit-identical state.

Stages:

* ``insert`` — the grain list is sampled from ``stage_rng(seed, stage index)`` (so a resumed run recomputes
  it). ``at_once``: random sequential insertion of the whole list into the region; the grains that did not
  fit are retried after each settling chunk, and the run stops with an error after ``max_retries`` chunks
  without progress. ``rate``: the list is cut into ``batches`` equal batches, batch b inserted at stage time
  b·duration/batches (grains that did not fit are carried over to the next batch); after the duration,
  left-overs are retried as for ``at_once``.
* ``settle`` — chunks until the settle criterion holds (``SettleStage``: by default mean kinetic energy per
  grain below the mean-mass grain's at 1 mm/s *and* rms speed over the grains below 1 mm/s; checked after
  each chunk once ``min_time`` has passed) or ``max_time``.
* ``vibrate`` — walls move sinusoidally; the duration is rounded up to whole periods so that the walls
  end where they started.
* ``run`` — a fixed duration.

A checkpoint file (``output.checkpoint`` in the output folder) holds the engine's exact state (contact
history and random state included) and the driver state; it is written atomically every
``output.checkpoint_interval`` (wall-clock or simulated seconds) and at every stage end. Its format, and the
recognition of the run's own outputs, are :mod:`gravelbed.engines.native_files`.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import time as _time
from pathlib import Path

import numpy as np

from .._version import __version__
from ..grains import distributions as _gsd
from ..io.atomic import stale_temporaries
from ..io.lock import output_lock
from ..io.vtu import VtuSeries, VtuSeriesError
from ..progress import NullProgress, stage_spans
from ..scenario import (
    BoxContainer,
    InsertStage,
    RunStage,
    Scenario,
    ScenarioError,
    SettleStage,
    VibrateStage,
    region_engine_json,
)
from ..snapshot import Container, Snapshot
from .native_files import (
    DriverState,
    NativeRunError,
    _is_checkpoint,
    _is_snapshot,
    _refuse_foreign,
    read_checkpoint,
    write_checkpoint,
)

__all__ = ["run", "NativeRunError", "grain_list", "read_checkpoint"]

# ---------------------------------------------------------------------------------------------------------
# helpers


def _dem():
    from .. import _dem

    if not hasattr(_dem, "Simulation"):
        raise NativeRunError(
            "gravelbed._dem has no Simulation: the Rust extension is out of date; rebuild it with "
            "`pip install -e . --no-build-isolation --no-deps`"
        )
    return _dem


def scenario_fingerprint(scn: Scenario) -> str:
    """Deprecated for one release: :meth:`gravelbed.scenario.Scenario.fingerprint` (its one home)."""
    import warnings

    warnings.warn(
        "gravelbed.engines.native.scenario_fingerprint is deprecated and will be removed: "
        "use Scenario.fingerprint()",
        DeprecationWarning,
        stacklevel=2,
    )
    return scn.fingerprint()


def grain_list(scn: Scenario, index: int) -> tuple[np.ndarray, np.ndarray]:
    """(radii, material indices) of insert stage ``index``; a function of (seed, index) only."""
    st = scn.stages[index]
    assert isinstance(st, InsertStage)
    mi = scn.material_index(st.material)
    rng = _gsd.stage_rng(scn.simulation.seed, index)
    if st.count is not None:
        d = _gsd.sample_count(st.gsd, st.count, rng)
    elif st.mass is not None:
        d = _gsd.sample_mass(st.gsd, st.mass, scn.materials[mi].density, rng)
    else:
        d = _gsd.sample_bed_height(
            st.gsd, st.bed_height, scn.container.cross_section_area(), rng, st.assumed_porosity
        )
    return np.ascontiguousarray(d / 2.0, dtype=np.float64), np.full(d.shape, mi, dtype=np.uint32)


def _bed_top(sim, scn: Scenario) -> float:
    if sim.n_particles == 0:
        return float(scn.container.z_lo)
    a = sim.arrays()
    return float(np.max(a["position"][:, 2] + a["radius"]))


def _default_region(sim, scn: Scenario, index: int, r_max: float) -> dict:
    c = scn.container
    z0 = _bed_top(sim, scn)
    z1 = c.z_hi
    if z1 - z0 < 2.0 * r_max:
        raise NativeRunError(
            f"stages[{index}]: no room to insert above the bed: bed top at z = {z0:.4g} m, container top "
            f"at {z1:.4g} m, largest grain {2 * r_max:.4g} m; give a region or a taller container"
        )
    if isinstance(c, BoxContainer):
        return {"kind": "box", "lo": [c.lo[0], c.lo[1], z0], "hi": [c.hi[0], c.hi[1], z1]}
    return {"kind": "cylinder", "center": list(c.center), "radius": c.radius, "z_lo": z0, "z_hi": z1}


def place_at_once(sim, radii: np.ndarray, mats: np.ndarray, region: dict, st: InsertStage) -> bool:
    """Place a whole insert stage in one go: the grains in their drawn order if they all fit, else
    largest first (a random order leaves no hole for a coarse grain among many fines), each try all or
    nothing from the same random state. True if one of the two orders placed every grain; False (nothing
    placed, random stream unchanged) otherwise. The native driver and the peer backends both start an
    at-once stage with this, so they start from one state."""
    for largest_first in (False, True):
        r, m = radii, mats
        if largest_first:
            o = np.argsort(-radii, kind="stable")
            r, m = np.ascontiguousarray(radii[o]), np.ascontiguousarray(mats[o])
        got = sim.insert_random(
            r, m, json.dumps(region), st.max_attempts, tuple(st.velocity), all_or_nothing=True
        )
        if got == len(r):
            return True
    return False


def _steps(duration: float, dt: float) -> int:
    return max(1, int(round(duration / dt)))


# ---------------------------------------------------------------------------------------------------------
# the run


class _Driver:
    def __init__(self, scn: Scenario, sim, state: DriverState, dem):
        self.scn, self.sim, self.state, self.dem = scn, sim, state, dem
        self.dt = sim.dt
        self.chunk = _steps(scn.simulation.chunk_time, self.dt)
        self._lists: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._mean_mass: tuple[int, float] | None = None
        self.container = Container.from_scenario(scn.container)

    def grains(self, i):
        if i not in self._lists:
            self._lists = {i: grain_list(self.scn, i)}  # only the current stage's list is kept
        return self._lists[i]

    def steps_in_stage(self) -> int:
        return self.sim.step - self.state.stage_step0

    # each returns True when the stage is complete
    def tick(self) -> bool:
        st = self.scn.stages[self.state.stage]
        if isinstance(st, InsertStage):
            return self._insert(st)
        if isinstance(st, SettleStage):
            return self._settle(st)
        if isinstance(st, VibrateStage):
            return self._vibrate(st)
        if isinstance(st, RunStage):
            return self._run_for(_steps(st.duration, self.dt))
        raise NativeRunError(f"unknown stage type {st.type!r}")  # pragma: no cover

    def _run_for(self, total: int) -> bool:
        left = total - self.steps_in_stage()
        if left > 0:
            self.sim.run(min(self.chunk, left))
        return self.steps_in_stage() >= total

    def _try_insert(self, st: InsertStage, upto: int) -> int:
        s = self.state
        radii, mats = self.grains(s.stage)
        if upto <= s.inserted:
            return 0
        k = self.sim.insert_random(
            radii[s.inserted : upto],
            mats[s.inserted : upto],
            json.dumps(s.region),
            st.max_attempts,
            tuple(st.velocity),
        )
        s.inserted += int(k)
        return int(k)

    def _insert(self, st: InsertStage) -> bool:
        s = self.state
        radii, _ = self.grains(s.stage)
        n = len(radii)
        if s.region is None:
            r_max = float(radii.max()) if n else 0.0
            s.region = (
                region_engine_json(st.region, self.scn.container)
                if st.region is not None
                else _default_region(self.sim, self.scn, s.stage, r_max)
            )
        if st.mode == "rate":
            nb = st.n_batches()
            per = _steps(st.duration / nb, self.dt)
            k = self.steps_in_stage()
            # batch b is due at stage step b·per; grains that did not fit are carried over
            while s.batch < nb and s.batch * per <= k:
                s.batch += 1
                self._try_insert(st, s.batch * n // nb)
            if s.batch < nb or k < nb * per:
                next_at = s.batch * per if s.batch < nb else nb * per
                self.sim.run(max(1, min(self.chunk, next_at - k)))
                return False
        if s.inserted >= n:
            return True
        if s.inserted == 0 and n and place_at_once(self.sim, *self.grains(s.stage), s.region, st):
            s.inserted = n
            return True
        # the whole list does not fit at once: insert what fits, in the drawn order, and the rest as
        # room frees up
        got = self._try_insert(st, n)
        if s.inserted >= n:
            return True
        s.retries = 0 if got else s.retries + 1
        if s.retries > st.max_retries:
            raise NativeRunError(
                f"stages[{s.stage}] ({self.scn.stage_label(s.stage)}): {n - s.inserted} of {n} grains could "
                f"not be inserted after {st.max_retries} settling chunks without progress; the region "
                f"{s.region} is full. Enlarge the region or the container, reduce the amount, or use "
                'mode = "rate"'
            )
        self.sim.run(self.chunk)
        return False

    def _mean_grain_mass(self) -> float:
        n = self.sim.n_particles
        if self._mean_mass is None or self._mean_mass[0] != n:  # arrays() copies: once per grain count
            m = self.sim.arrays()["mass"]
            self._mean_mass = (n, float(m.mean()) if m.size else 0.0)
        return self._mean_mass[1]

    def settle_thresholds(self, st: SettleStage) -> tuple[float | None, float | None]:
        """(kinetic energy per grain J, rms speed m/s) to get below (``SettleStage.thresholds``)."""
        return st.thresholds(self._mean_grain_mass())

    def rms_speed(self) -> float:
        """Root-mean-square translational speed over the grains, unweighted by mass (m/s)."""
        v = self.sim.arrays()["velocity"]
        return float(np.sqrt(np.mean(np.einsum("ij,ij->i", v, v)))) if len(v) else 0.0

    def is_settled(self, st: SettleStage) -> bool:
        n = self.sim.n_particles
        return st.at_rest(self._mean_grain_mass(), self.sim.kinetic_energy() / n, self.rms_speed())

    def _settle(self, st: SettleStage) -> bool:
        total = _steps(st.max_time, self.dt)
        done = self._run_for(total)
        n = self.sim.n_particles
        elapsed = self.steps_in_stage() * self.dt
        if n and elapsed >= st.min_time - 1e-12:
            if self.is_settled(st):
                self.state.settled = True
                return True
        if done:
            self.state.settled = False
            if st.fail_if_unsettled:
                ke_thr, v_thr = self.settle_thresholds(st)
                got = []
                if ke_thr is not None:
                    ke = self.sim.kinetic_energy() / max(n, 1)
                    got.append(f"kinetic energy per grain {ke:.3g} J (needs < {ke_thr:.3g} J)")
                if v_thr is not None:
                    got.append(f"rms speed {self.rms_speed():.3g} m/s (needs < {v_thr:.3g} m/s)")
                raise NativeRunError(
                    f"stages[{self.state.stage}] ({self.scn.stage_label(self.state.stage)}): not settled "
                    f"after max_time = {st.max_time:g} s: {', '.join(got)}"
                )
        return done

    def check_lost(self) -> None:
        """Stop with an error when grains have left the container (as LAMMPS' ``thermo_modify lost
        error``): a porosity measured afterwards would be one of empty space."""
        a = self.sim.arrays()
        # relative to the walls where they are now (a vibrating floor carries its grains below z_lo)
        shift = np.asarray(self.sim.wall_offset(), dtype=np.float64)
        why = self.container.describe_outside(a["id"], a["position"] - shift, a["radius"])
        if why:
            g = self.scn.simulation.gravity
            hints = []
            if g[2] >= 0:
                hints.append(f"simulation.gravity = {list(g)} does not point down (-z)")
            f = self.scn.fluid
            if f is not None and f.density >= min(m.density for m in self.scn.materials):
                hints.append(
                    f"fluid.density = {f.density:g} kg/m3 is not below the grains' density: they float"
                )
            raise NativeRunError(
                f"stages[{self.state.stage}] ({self.scn.stage_label(self.state.stage)}): lost grains at "
                f"t = {self.sim.time:.4g} s: {why}" + (f"; likely cause: {'; '.join(hints)}" if hints else "")
            )

    def _vibrate(self, st: VibrateStage) -> bool:
        if not self.state.started:
            self.sim.set_vibration(st.axis_vector(), st.amplitude, st.period)
            self.state.started = True
        periods = math.ceil(st.duration / st.period - 1e-9)
        done = self._run_for(_steps(periods * st.period, self.dt))
        if done:
            self.sim.clear_vibration()
        return done


def run(
    scenario: Scenario,
    outdir: str | Path,
    resume: bool = False,
    progress=None,
    vtk_every: float | None = None,
) -> Snapshot:
    """Run ``scenario`` on the native engine; write checkpoints and the final snapshot into ``outdir``.

    ``resume=True`` continues from the checkpoint in ``outdir`` (refused if it was written by a different
    scenario). Engine errors (``gravelbed._dem.BlowUpError``, ``ConfigError``) propagate unchanged and no
    snapshot is written.

    Nothing is lost: everything is validated (the scenario, the engine's acceptance of its configuration,
    the checkpoint to resume from) before any file in ``outdir`` is touched; the outputs of an earlier run
    are replaced only by new ones (atomically), never deleted first; a file of the user's that is not a
    gravelbed output is never overwritten; and the folder is locked against a second run
    (:func:`gravelbed.io.lock.output_lock`). Grains that leave the container stop the run with an error.

    ``vtk_every`` (s of simulated time): also write a ParaView time series, ``outdir/frames/*.vtu`` and
    ``outdir/series.pvd`` (:class:`gravelbed.io.vtu.VtuSeries`), a frame at the end of the first chunk at
    or after each multiple of ``vtk_every`` and one at the end; a resumed run continues the series."""
    dem = _dem()
    scn = scenario
    problems = scn.cross_check()
    if problems:
        raise ScenarioError(problems)
    progress = progress or NullProgress()
    out = Path(outdir)
    if out.exists() and not out.is_dir():
        raise NativeRunError(f"{out}: the output folder is a file")
    ckpt_path = out / scn.output.checkpoint
    snap_path = out / scn.output.snapshot
    fp = scn.fingerprint()
    threads = scn.simulation.threads
    series = None
    if vtk_every is not None:
        try:
            series = VtuSeries(out, vtk_every)
            series.check()
        except VtuSeriesError as e:
            raise NativeRunError(str(e)) from None

    with output_lock(out):
        # temporary files of a run killed while writing (SIGKILL, power loss): ours alone, as we hold the lock
        for name in (scn.output.checkpoint, scn.output.snapshot):
            for tmp in stale_temporaries(out, name):
                tmp.unlink(missing_ok=True)
        if resume and ckpt_path.exists():
            state, fp_old, blob = read_checkpoint(ckpt_path)
            if fp_old != fp:
                raise NativeRunError(
                    f"{ckpt_path}: the checkpoint was written by a different scenario; resume needs the same "
                    "scenario (only threads and output settings may change)"
                )
            try:
                sim = dem.Simulation.restore(blob, threads)
            except (dem.EngineError, dem.ConfigError) as e:
                raise NativeRunError(f"{ckpt_path}: {e}") from None
        elif resume:
            raise NativeRunError(f"{ckpt_path}: no checkpoint to resume from (run without --resume)")
        else:
            # the engine accepts the configuration before anything in the folder changes; the earlier
            # run's outputs stay until this run's replace them
            sim = dem.Simulation(json.dumps(scn.engine_config()), threads)
            _refuse_foreign(ckpt_path, "checkpoint", _is_checkpoint)
            _refuse_foreign(snap_path, "snapshot", _is_snapshot)
            state = DriverState()
        if series is not None:
            try:
                series.open(sim.time, sim.dt, resume)
            except VtuSeriesError as e:
                raise NativeRunError(str(e)) from None
        return _run_loop(scn, sim, state, dem, fp, ckpt_path, snap_path, progress, series)


def _run_loop(scn, sim, state, dem, fp, ckpt_path, snap_path, progress, series=None) -> Snapshot:
    drv = _Driver(scn, sim, state, dem)
    labels = [scn.stage_label(i) for i in range(len(scn.stages))]
    o = scn.output
    last_wall = _time.monotonic()
    last_sim = sim.time
    spans = stage_spans(scn)
    progress.start(float(sum(spans)), labels)
    try:
        while state.stage < len(scn.stages):
            cur = state.stage
            done = drv.tick()
            drv.check_lost()
            # where the run stands in the plan: a stage that ended early (a settle stage at rest) counts
            # whole, so a finished run reports the planned total
            into = spans[cur] if done else min(sim.time - state.stage_time0, spans[cur])
            completed = float(sum(spans[:cur]) + into)
            inserted = None
            if isinstance(scn.stages[cur], InsertStage):
                inserted = (int(state.inserted), len(drv.grains(cur)[0]))
            if done:
                st = scn.stages[state.stage]
                if isinstance(st, SettleStage):
                    state.settle_log = [
                        *(state.settle_log or []),
                        {
                            "stage": state.stage,
                            "label": labels[state.stage],
                            "reached": bool(state.settled),
                            "time": float(sim.time - state.stage_time0),
                        },
                    ]
                    if state.settled is False:
                        progress.message(
                            f"[yellow]{labels[state.stage]}: max_time {st.max_time:g} s reached before the "
                            "settle criterion"
                        )
                state.stage += 1
                state.stage_step0 = sim.step
                state.stage_time0 = sim.time
                state.inserted = state.batch = state.retries = 0
                state.region = None
                state.started = False
                state.settled = None
            due = (
                (_time.monotonic() - last_wall >= o.checkpoint_interval)
                if o.checkpoint_clock == "wall"
                else (sim.time - last_sim >= o.checkpoint_interval - 1e-12)
            )
            if series is not None and series.due(sim.time):
                # before the checkpoint: a run resumed from it finds every frame up to its time
                series.write(sim.time, sim.arrays())
            if done or due:
                write_checkpoint(ckpt_path, state, fp, sim.checkpoint())
                last_wall, last_sim = _time.monotonic(), sim.time
            progress.update(
                stage=labels[cur],
                sim_time=sim.time,
                step=sim.step,
                kinetic_energy=sim.kinetic_energy(),
                n=sim.n_particles,
                completed=completed,
                inserted=inserted,
            )
    finally:
        progress.finish()

    if series is not None:
        series.close(sim.time, sim.arrays)
    snap = snapshot_of(sim, scn)
    snap.provenance["settle"] = list(state.settle_log or [])
    snap.save(snap_path)
    return snap


def snapshot_of(sim, scn: Scenario) -> Snapshot:
    a = sim.arrays()
    return Snapshot(
        ids=a["id"],
        types=a["material"],
        positions=a["position"],
        velocities=a["velocity"],
        angular_velocities=a["angular_velocity"],
        radii=a["radius"],
        masses=a["mass"],
        container=Container.from_scenario(scn.container),
        time=sim.time,
        provenance={
            "scenario": scn.to_json_dict(),
            "seed": scn.simulation.seed,
            "engine": "native",
            "engine_version": getattr(_dem(), "ENGINE_VERSION", "unknown"),
            "gravelbed_version": __version__,
            "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "step": int(sim.step),
            "dt": float(sim.dt),
        },
    )
