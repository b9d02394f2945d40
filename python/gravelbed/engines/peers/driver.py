"""The common driver of a run in one piece: scenario -> (data file, input script) -> engine -> Snapshot,
with the provenance every peer snapshot carries."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...io.atomic import atomic_write_text
from .box import wrap_periodic
from .errors import PeerRunError
from .launch import mpi_command, run_streaming
from .logs import ThermoProgress, engine_banner, parse_loop_times
from .script import Plan, steps_of
from .start import initial_state

__all__ = [
    "final_snapshot",
    "finished_snapshot",
    "peer_provenance",
    "report_unsettled",
    "run_peer",
    "settle_log",
]


def settle_log(scenario, unsettled) -> list[dict]:
    """One entry per settle stage, as the native engine records it: whether its criterion was reached
    (the peer's script reports the stages that hit ``max_time`` first)."""
    from ...scenario import SettleStage

    missed = {int(i) for i in unsettled}
    return [
        {"stage": i, "label": scenario.stage_label(i), "reached": i not in missed, "time": None}
        for i, st in enumerate(scenario.stages)
        if isinstance(st, SettleStage)
    ]


def peer_provenance(engine: str, scenario, snap, text: str, dt: float, **extra) -> dict:
    """The provenance a peer run's snapshot carries: scenario, seed, engine and versions, time step, the
    step reached and the engine's own loop timings (parsed from its output ``text``), plus ``extra`` (input
    script, command, ranks, ...)."""
    import datetime as _dt

    from ..._version import __version__

    loops = parse_loop_times(text)
    prov = {
        "scenario": scenario.to_json_dict(),
        "seed": scenario.simulation.seed,
        "engine": engine,
        "engine_version": engine_banner(text) or "unknown",
        "gravelbed_version": __version__,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        **extra,
        "dt": dt,
        "step": int(snap.provenance.get("timestep", 0)),
        "loop_seconds": float(sum(lp.seconds for lp in loops)),
        "particle_steps": int(sum(lp.particle_steps for lp in loops)),
    }
    return prov


def finished_snapshot(path: Path, engine: str, fingerprint: str):
    """The snapshot at ``path`` if it is a finished run of this scenario (``fingerprint``) by ``engine``,
    else None (missing, unreadable, another engine or scenario): what ``resume=True`` returns at once."""
    from ...snapshot import Snapshot

    if not path.exists():
        return None
    try:
        old = Snapshot.load(path)
        if old.provenance.get("engine") == engine and old.provenance.get("fingerprint") == fingerprint:
            return old
    except Exception:  # noqa: BLE001 - an unreadable old snapshot just means: run again
        pass
    return None


def report_unsettled(
    scenario, labels, unsettled, progress, engine: str, log_path: Path | None = None
) -> None:
    """Each stage that reached ``max_time`` before its kinetic-energy threshold (``unsettled``, stage
    indices): a :class:`PeerRunError` where the stage sets ``fail_if_unsettled``, else a yellow message."""
    for i in unsettled:
        st = scenario.stages[i]
        msg = f"{labels[i]}: max_time {st.max_time:g} s reached before the kinetic-energy threshold"
        if getattr(st, "fail_if_unsettled", False):
            raise PeerRunError(engine, 0, msg, log_path)
        progress.message(f"[yellow]{msg}")


def final_snapshot(scenario, dump_path: Path, dt: float):
    """The final dump of a peer run read back in the scenario's container (time = step × ``dt``, s), its
    positions wrapped into a periodic box: the peers remap atoms into it only when they rebuild
    neighbour lists."""
    from ...io.dump import read_lammps_dump
    from ...snapshot import Container

    snap = read_lammps_dump(dump_path, container=Container.from_scenario(scenario.container), dt=dt)
    snap.positions = wrap_periodic(scenario.container, snap.positions)
    return snap


def run_peer(
    engine: str,
    scenario,
    outdir,
    *,
    binary: str,
    build_script,
    resume: bool,
    progress,
    mpi: int,
    extra_args: list[str] | None = None,
) -> object:
    """A run in one piece (:func:`.backend.run_backend`): place the grains, write the data file and the
    script (``build_script(scenario, state, plan, masses, outdir)``), run under MPI with streamed
    progress, read the dump back into a Snapshot."""
    import json

    from ...progress import NullProgress, planned_time
    from ...scenario import ScenarioError

    problems = scenario.cross_check()
    if problems:
        raise ScenarioError(problems)
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    snap_path = out / scenario.output.snapshot
    fp = scenario.fingerprint()
    if resume and (old := finished_snapshot(snap_path, engine, fp)) is not None:
        return old
    progress = progress or NullProgress()
    state = initial_state(scenario, engine)
    dt = scenario.time_step()
    chunk = steps_of(scenario.simulation.chunk_time, dt)
    plan = Plan(
        stages=[(i, st) for i, st in enumerate(scenario.stages) if i >= state.n_leading_inserts],
        dt=dt,
        chunk_steps=chunk,
        thermo_every=chunk,
    )
    dens = np.array([scenario.materials[int(m)].density for m in state.materials])
    masses = dens * 4.0 / 3.0 * math.pi * state.radii**3
    files = build_script(scenario, state, plan, masses, out)
    script_path = out / files["script_name"]
    atomic_write_text(script_path, files["script"])
    dump_path = out / files["dump_name"]
    if dump_path.exists():
        dump_path.unlink()
    log_path = out / files["log_name"]
    labels = [scenario.stage_label(i) for i in range(len(scenario.stages))]
    tp = ThermoProgress(progress, labels, dt)
    cmd = mpi_command(binary, files["script_name"], mpi)
    if extra_args:
        cmd += extra_args
    progress.start(planned_time(scenario), labels)
    try:
        text = run_streaming(cmd, out, log_path, engine, on_line=tp)
    finally:
        progress.finish()
    if not dump_path.exists():
        raise PeerRunError(
            engine, 0, "\n".join(text.splitlines()[-40:]) + "\n(no final dump written)", log_path
        )
    report_unsettled(scenario, labels, tp.unsettled, progress, engine, log_path)
    snap = final_snapshot(scenario, dump_path, dt)
    snap.provenance = peer_provenance(
        engine,
        scenario,
        snap,
        text,
        dt,
        fingerprint=fp,
        settle=settle_log(scenario, tp.unsettled),
        input_script=files["script"],
        command=" ".join(cmd),
        mpi_ranks=int(mpi),
        starting_state=state.method,
        refusal_policy="docs/engines.md",
    )
    json.dumps(snap.provenance, default=str)
    snap.save(snap_path)
    return snap
