"""Segmented runs: grains placed while the run is under way (insert after settling, rate insertion).

A segmented run is a chain of engine invocations joined by restart files; between two segments gravelbed
places the new grains with the native engine's insertion into the current state. :class:`SegmentedRun`
is the contract a backend fills in (its set-up and its way of creating grains); :func:`run_segmented`
carries a scenario out with it."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...io.atomic import atomic_write_text
from .box import domain_bounds
from .driver import final_snapshot, finished_snapshot, peer_provenance, report_unsettled, settle_log
from .errors import NoRoomRefused, PeerRunError
from .launch import mpi_command, run_streaming
from .logs import ThermoProgress
from .script import Plan, final_dump_commands, steps_of
from .start import InitialState, native_insertion, peer_skin

__all__ = ["SegmentedRun", "run_segmented"]


class SegmentedRun:
    """Runs a scenario as a chain of engine invocations joined by restart files. Between two segments
    gravelbed places new grains with the native engine's insertion into the current state, exactly as the
    native driver does (same grain lists, same region rule, retries after settling chunks, rate batches),
    and the next segment creates them. An engine backend subclasses this and provides
    :meth:`setup_lines` (everything before the stages: atoms from an empty box or the last restart,
    contact law, walls, output) and :meth:`addition_lines` (create the pending grains); it may override
    :meth:`stage` (a non-insert stage) and :meth:`closing_lines`."""

    engine = "peer"
    extra_args: list[str] = []

    def __init__(self, scenario, outdir: Path, mpi: int, binary: str, tp: ThermoProgress):
        from ...grains import distributions as _gsd
        from ...scenario import InsertStage, VibrateStage

        self.scn, self.out, self.mpi, self.binary, self.tp = scenario, outdir, mpi, binary, tp
        self.dt = scenario.time_step()
        self.chunk = steps_of(scenario.simulation.chunk_time, self.dt)
        self.plan = Plan(stages=[], dt=self.dt, chunk_steps=self.chunk, thermo_every=self.chunk)
        ins = [st for st in scenario.stages if isinstance(st, InsertStage)]
        self.d_max = max(_gsd.d_max(st.gsd) for st in ins)
        self.d_min = min(_gsd.d_min(st.gsd) for st in ins)
        amp = max((st.amplitude for st in scenario.stages if isinstance(st, VibrateStage)), default=0.0)
        c = scenario.container
        z0 = np.array([[0.0, 0.0, c.z_lo]])  # one stand-in grain of the largest size sets the padding
        stand_in = InitialState(z0, np.array([self.d_max / 2]), np.zeros(1, np.uint32), np.zeros((1, 3)), 0)
        self.lo, self.hi = domain_bounds(scenario, stand_in, extra=amp)
        self.skin = peer_skin(scenario, self.d_min)
        self.k = 0
        self.pos = np.zeros((0, 3))
        self.rad = np.zeros(0)
        self.typ = np.zeros(0, np.uint32)
        self.pending: list[tuple[np.ndarray, np.ndarray, np.ndarray, tuple]] = []
        self.body: list[str] = []
        self.scripts: list[str] = []
        self.texts: list[str] = []
        self.calls = 0
        self.step = 0  # the engine's time step counter at the end of the last segment
        self.last_dump: Path | None = None

    # ---------------------------------------------------------------- engine hooks
    def setup_lines(self, k: int) -> list[str]:  # pragma: no cover - every backend overrides it
        raise NotImplementedError

    def addition_lines(self, k: int, first_id: int) -> list[str]:  # pragma: no cover - idem
        raise NotImplementedError

    def stage_commands(self, i: int, st) -> list[str]:  # pragma: no cover - idem
        raise NotImplementedError

    def stage(self, i: int, st) -> None:
        """Append a settle/run/vibrate stage to the current segment."""
        self.body += self.stage_commands(i, st)

    def closing_lines(self, k: int) -> list[str]:
        """Commands after the segment body, before its restart file and dump."""
        return []

    # ---------------------------------------------------------------- state
    def masses(self) -> np.ndarray:
        r = np.concatenate([self.rad] + [p[1] for p in self.pending])
        t = np.concatenate([self.typ] + [p[2] for p in self.pending]).astype(int)
        dens = np.array([self.scn.materials[k].density for k in t])
        return dens * 4.0 / 3.0 * np.pi * r**3

    def body_runs(self) -> bool:
        """True if the current segment body advances time (new grains must then wait for a new segment)."""
        return any(ln.startswith(("run", "label")) for ln in self.body)

    def _sim_with_current(self):
        import json

        from ... import _dem

        cfg = self.scn.engine_config()
        self.calls += 1
        cfg["seed"] = int(
            np.random.SeedSequence([int(self.scn.simulation.seed), self.calls]).generate_state(1)[0]
        )
        sim = _dem.Simulation(json.dumps(cfg), 1)
        pos = np.concatenate([self.pos] + [p[0] for p in self.pending])
        rad = np.concatenate([self.rad] + [p[1] for p in self.pending])
        typ = np.concatenate([self.typ] + [p[2] for p in self.pending]).astype(np.uint32)
        if len(rad):
            sim.add_particles(np.ascontiguousarray(pos), np.ascontiguousarray(rad), np.ascontiguousarray(typ))
        return sim

    def region_for(self, i: int, st, radii) -> dict:
        from ...scenario import region_engine_json
        from .. import native

        if st.region is not None:
            return region_engine_json(st.region, self.scn.container)
        return native._default_region(self._sim_with_current(), self.scn, i, float(radii.max()))

    def insert(self, radii, mats, region: dict, st) -> int:
        """Place as many of ``radii`` (a prefix) as fit now; they are created at the next segment start."""
        import json

        if len(radii) == 0:
            return 0
        sim = self._sim_with_current()
        n0 = sim.n_particles
        r, m = np.ascontiguousarray(radii), np.ascontiguousarray(mats)
        got = int(sim.insert_random(r, m, json.dumps(region), st.max_attempts, tuple(st.velocity)))
        if got:
            a = sim.arrays()
            new = (np.asarray(a["position"])[n0:], np.asarray(radii[:got]), np.asarray(mats[:got], np.uint32))
            self.pending.append((*new, tuple(st.velocity)))
        return got

    # ---------------------------------------------------------------- segments
    def flush(self) -> None:
        """Run one segment: create the pending grains, run the body, write restart and dump."""
        from ...io.dump import read_lammps_dump

        k = self.k
        L = [f"# gravelbed -> {self.engine} segment {k}", *self.setup_lines(k)]
        if self.pending:
            if k > 0:
                # fixes claim their per-atom restart data at the first run set-up: create grains after it
                L.append("run 0 post no")
            L += self.addition_lines(k, len(self.rad) + 1)
        L += self.body
        L += self.closing_lines(k)
        dump = f"seg{k}.dump"
        L += [f"write_restart seg{k}.restart", *final_dump_commands(dump)]
        script = "\n".join(L) + "\n"
        name = f"in.seg{k}.{self.engine}"
        atomic_write_text(self.out / name, script)
        self.scripts.append(script)
        cmd = mpi_command(self.binary, name, self.mpi) + list(self.extra_args)
        log = self.out / f"log.seg{k}.{self.engine}"
        self.texts.append(run_streaming(cmd, self.out, log, self.engine, on_line=self.tp))
        snap = read_lammps_dump(self.out / dump)
        self.pos, self.rad, self.typ = snap.positions, snap.radii, snap.types
        self.step = int(snap.provenance.get("timestep", 0))
        self.last_dump = self.out / dump
        self.pending, self.body = [], []
        self.k += 1


def _leading_inserts(seg: SegmentedRun, scenario, engine: str) -> int:
    """Queue the grains of the leading insert stages exactly as a native run places them (same random
    stream: :func:`.start.initial_state` in the native order) and return how many stages that covers; 0 (the
    stages are then inserted one by one, waiting for room) if they do not all fit at once or the
    extension lacks the insertion."""
    from ... import scenario as sc
    from .. import native

    try:
        state = native_insertion(scenario, engine)
    except NoRoomRefused:
        return 0
    if state is None:
        return 0
    k0 = 0
    for i in range(state.n_leading_inserts):
        st = scenario.stages[i]
        assert isinstance(st, sc.InsertStage)
        n = len(native.grain_list(scenario, i)[0])
        sl = slice(k0, k0 + n)
        seg.pending.append((state.positions[sl], state.radii[sl], state.materials[sl], tuple(st.velocity)))
        k0 += n
    return state.n_leading_inserts


def run_segmented(
    engine: str, seg_class, scenario, outdir, progress, mpi: int, binary: str, resume: bool = False
):
    """Carry out ``scenario`` as a segmented run (``seg_class``, a :class:`SegmentedRun`) and return the
    final Snapshot (saved in ``outdir``) with every segment's script in its provenance. ``resume=True``
    returns the finished snapshot of the same scenario and engine in ``outdir`` if there is one."""

    from ...progress import NullProgress, planned_time
    from ...scenario import InsertStage
    from .. import native

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    fp = scenario.fingerprint()
    if resume and (old := finished_snapshot(out / scenario.output.snapshot, engine, fp)) is not None:
        return old
    progress = progress or NullProgress()
    labels = [scenario.stage_label(i) for i in range(len(scenario.stages))]
    dt = scenario.time_step()
    tp = ThermoProgress(progress, labels, dt)
    seg = seg_class(scenario, out, mpi, binary, tp)
    progress.start(planned_time(scenario), labels)
    try:
        first = _leading_inserts(seg, scenario, engine)
        for i, st in enumerate(scenario.stages):
            seg.body.append(f'print "GRAVELBED_STAGE {i}"')
            if i < first:
                continue
            if not isinstance(st, InsertStage):
                seg.stage(i, st)
                continue
            if seg.body_runs():
                seg.flush()  # the grains must be placed into the state *after* the preceding stages
            radii, mats = native.grain_list(scenario, i)
            n = len(radii)
            region = seg.region_for(i, st, radii)
            done = 0
            if st.mode == "rate":
                nb = st.n_batches()
                per = steps_of(st.duration / nb, dt)
                for b in range(1, nb + 1):
                    done += seg.insert(radii[done : b * n // nb], mats[done : b * n // nb], region, st)
                    seg.body.append(f"run {per}")
                    seg.flush()
            retries = 0
            while done < n:
                got = seg.insert(radii[done:], mats[done:], region, st)
                done += got
                if done >= n:
                    break
                retries = 0 if got else retries + 1
                if retries > st.max_retries:
                    raise PeerRunError(
                        engine,
                        0,
                        f"stages[{i}] ({labels[i]}): {n - done} of {n} grains could not be inserted after "
                        f"{st.max_retries} settling chunks without progress; the region {region} is full",
                    )
                seg.body.append(f"run {seg.chunk}")
                seg.flush()
        if seg.body_runs() or seg.pending or seg.last_dump is None:
            seg.flush()
    finally:
        progress.finish()
    report_unsettled(scenario, labels, tp.unsettled, progress, engine)
    snap = final_snapshot(scenario, seg.last_dump, dt)
    text = "".join(seg.texts)
    snap.provenance = peer_provenance(
        engine,
        scenario,
        snap,
        text,
        dt,
        fingerprint=fp,
        settle=settle_log(scenario, tp.unsettled),
        input_script="".join(f"# ===== segment {k} =====\n{s}" for k, s in enumerate(seg.scripts)),
        segments=seg.k,
        command=" ".join(mpi_command(binary, f"in.segK.{engine}", mpi) + list(seg.extra_args)),
        mpi_ranks=int(mpi),
        starting_state="segmented: native engine insertion into the current state between segments",
    )
    snap.save(out / scenario.output.snapshot)
    return snap
