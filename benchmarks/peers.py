"""Side-by-side speed of the native engine against LIGGGHTS and LAMMPS on the same pour.

    python -m benchmarks.peers                 # all cases, writes the table into benchmarks/README.md
    python -m benchmarks.peers --scale 0.1     # quick trial: 10 % of the steps, README untouched
    python -m benchmarks.peers --cases uniform --engines native,liggghts
    python -m benchmarks.peers --repeat 3      # 3 rounds per case in rotated order, median ratios

Fair by construction (shared/reference/peers.md):

- one starting state per case (random sequential insertion by the native engine, seeded), written once
  as a data file that every peer reads with ``read_data`` and handed to the native engine with
  ``add_particles``;
- the same time step, contact law (LIGGGHTS hertz/history; LAMMPS its exact equivalent, see
  docs/engines.md), material constants (Table 1: E 5e6 Pa, ν 0.45, μ 0.35, e 0.4, ρ 2350) and number of
  steps, gravity 9.81 m/s², no fluid;
- the whole workflow in motion: grains start at rest, spread loosely through the lower part of a box,
  and pour/compact onto the floor during the measured steps (neighbour lists are rebuilt often);
- every peer in its best configuration: 2 MPI ranks split across the bed (``processors 2 1 1``),
  LAMMPS both with ``neighbor bin`` and ``neighbor multi`` (fines and coarse grains are two atom types
  with identical constants, so ``multi`` bins them separately); native with 2 threads;
- reported: particle-steps per second (grains × steps / loop time, the engines' own loop timers; for
  native the wall time of ``Simulation.run``), the ratio native / peer, the neighbour share of the
  peers' time, peak memory (peers: the engine's own per-rank figure; native: max RSS of its process).

The machine is shared and noisy (the host takes up to half of the busy CPU time, "steal", varying by the
minute): all engines of a case run back to back in one invocation, ``--repeat K`` runs K rounds in rotated
engine order and reports median ratios taken round by round, and every run records the steal share
measured from /proc/stat during it. Only the ratios within one invocation mean anything.

One module per job: :mod:`.peer_cases` the cases and their starting state, :mod:`.peer_scripts` the
LIGGGHTS and LAMMPS input decks, :mod:`.peer_report` the tables and the README block; this one runs the
engines (:func:`run_case`) and is the command line. Every name that lived here before the split
(``peers.table``, ``peers.CASES``, ...) is importable from here, as :mod:`benchmarks.phases` and
:mod:`benchmarks.scaling` use them.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import subprocess
import sys
import tempfile
import textwrap
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gravelbed.engines import peers

from .peer_cases import (
    CASES,
    DEFAULT_CASES,
    TABLE1,
    Case,
    coarse_diameters,
    n_fines,
    native_config,
    starting_state,
)
from .peer_report import CALM_STEAL, README, ratio_stats, rounds_note, rounds_table, table, write_readme
from .peer_scripts import lammps_script, liggghts_script

__all__ = [
    "CALM_STEAL",
    "CASES",
    "DEFAULT_CASES",
    "ENGINES",
    "README",
    "TABLE1",
    "Case",
    "Prepared",
    "StealMeter",
    "add_run_arguments",
    "coarse_diameters",
    "lammps_script",
    "liggghts_script",
    "main",
    "n_fines",
    "native_config",
    "parse_run_arguments",
    "prepare_case",
    "ratio_stats",
    "rounds_note",
    "rounds_table",
    "run_case",
    "run_engine",
    "starting_state",
    "table",
    "write_readme",
]

ENGINES = ("native", "liggghts", "lammps-bin", "lammps-multi")


_MEM_RE = [
    re.compile(r"Per MPI rank memory allocation \(min/avg/max\) = [0-9.]+ \| [0-9.]+ \| ([0-9.]+) Mbytes"),
    re.compile(r"Memory usage per processor = ([0-9.]+) Mbytes"),
]


def _peak_mem_mb(text: str) -> float | None:
    vals = [float(m.group(1)) for rx in _MEM_RE for m in rx.finditer(text)]
    return max(vals) if vals else None


NATIVE_CHILD = textwrap.dedent(
    """
    import json, resource, sys, time
    import numpy as np
    from gravelbed import _dem
    d = np.load(sys.argv[1])
    cfg = open(sys.argv[2]).read()
    steps, threads = int(sys.argv[3]), int(sys.argv[4])
    sim = _dem.Simulation(cfg, threads)
    sim.add_particles(d["pos"], d["rad"], d["typ"].astype(np.uint32))
    sim.run(1)
    t = time.perf_counter()
    sim.run(steps)
    dt = time.perf_counter() - t
    st = sim.stats()
    print(json.dumps({"seconds": dt, "n": sim.n_particles, "steps": steps,
                      "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
                      "neighbor_builds": st.get("neighbor_builds"), "ke": sim.kinetic_energy()}))
    """
)


class StealMeter:
    """Share of this machine's CPU time taken by the host (``steal`` in /proc/stat, as ``vmstat``'s st)
    between :meth:`start` and :meth:`stop`; None where /proc/stat is missing (not Linux)."""

    def __init__(self) -> None:
        self._t0: list[int] | None = None

    @staticmethod
    def _read() -> list[int] | None:
        try:
            fields = Path("/proc/stat").read_text().splitlines()[0].split()[1:]
        except OSError:
            return None
        return [int(f) for f in fields[:8]]  # user nice system idle iowait irq softirq steal

    def start(self) -> None:
        self._t0 = self._read()

    def stop(self) -> float | None:
        t1 = self._read()
        if self._t0 is None or t1 is None:
            return None
        d = [b - a for a, b in zip(self._t0, t1, strict=True)]
        busy_or_stolen = sum(d) - d[3] - d[4]  # idle and iowait do not compete with steal
        return d[7] / busy_or_stolen if busy_or_stolen > 0 else 0.0


@dataclass
class Prepared:
    """One case's shared starting state written to ``workdir`` (data file, npz, native config)."""

    case: Case
    workdir: Path
    n: int
    nt: int
    skin: float
    proc: tuple[int, int, int]


def prepare_case(case: Case, workdir: Path, mpi: int, skin_factor: float = 1.0) -> Prepared:
    pos, rad, typ = starting_state(case)
    nt = int(typ.max()) + 1
    n = len(rad)
    pad = 2 * float(2 * rad.max())
    lo = [-pad, -pad, -pad]
    hi = [case.box[0] + pad, case.box[1] + pad, case.box[2]]
    peers.write_data_file(
        workdir / "start.data",
        pos,
        rad,
        typ.astype(int) + 1,
        np.full(n, TABLE1.density),
        lo,
        hi,
        n_types=nt,
        title=f"gravelbed benchmark {case.name}",
    )
    np.savez(workdir / "start.npz", pos=pos, rad=rad, typ=typ)
    (workdir / "native.json").write_text(json.dumps(native_config(case, nt)))
    (workdir / "native_child.py").write_text(NATIVE_CHILD)
    proc = peers.processors_grid(hi[0] - lo[0], hi[1] - lo[1], mpi)
    skin = skin_factor * float(rad.min())  # peers: skin = smallest radius (the backends' default)
    return Prepared(case, workdir, n, nt, skin, proc)


def core_round_trip() -> float | None:
    """This machine's core-to-core round trip now, ns (``gravelbed._dem.core_round_trip_ns``; None
    without the native module): on a virtual machine it tells whether the host has put the cores
    near each other (one cache complex) or far apart, which decides what a second thread gains."""
    try:
        from gravelbed import _dem
    except ImportError:
        return None
    return float(_dem.core_round_trip_ns())


def run_engine(p: Prepared, eng: str, mpi: int, threads: int) -> dict:
    """One measured run of ``eng`` from the prepared state: particle-steps/s and the run's details,
    with the core-to-core round trip just before and just after it."""
    rtt0 = core_round_trip()
    r = _run_engine(p, eng, mpi, threads)
    rtt1 = core_round_trip()
    if "error" not in r and rtt0 is not None and rtt1 is not None:
        r["core_rtt_ns"] = [rtt0, rtt1]
    return r


def _run_engine(p: Prepared, eng: str, mpi: int, threads: int) -> dict:
    case, workdir = p.case, p.workdir
    meter = StealMeter()
    t0 = time.perf_counter()
    if eng == "native":
        meter.start()
        out = subprocess.run(
            [
                sys.executable,
                str(workdir / "native_child.py"),
                str(workdir / "start.npz"),
                str(workdir / "native.json"),
                str(case.steps),
                str(threads),
            ],
            capture_output=True,
            text=True,
            check=False,
        )
        steal = meter.stop()
        if out.returncode != 0:
            return {"error": out.stderr.strip().splitlines()[-1:]}
        r = json.loads(out.stdout.strip().splitlines()[-1])
        return {
            "seconds": r["seconds"],
            "psps": r["n"] * r["steps"] / r["seconds"],
            "peak_mb": r["maxrss_mb"],
            "neighbor_builds": r["neighbor_builds"],
            "neigh_share": None,
            "steal": steal,
            "wall": time.perf_counter() - t0,
        }
    if eng == "liggghts":
        script, binary = liggghts_script(case, p.nt, p.skin, p.proc), peers.find_binary("liggghts")
    else:
        nb = eng.split("-")[1]
        script, binary = lammps_script(case, p.nt, p.skin, p.proc, nb), peers.find_binary("lmp")
    name = f"in.{eng}"
    (workdir / name).write_text(script)
    meter.start()
    try:
        text = peers.run_streaming(
            peers.mpi_command(binary, name, mpi) + ["-log", "none"], workdir, workdir / f"log.{eng}", eng
        )
    except peers.PeerRunError as e:
        return {"error": str(e).splitlines()[-3:]}
    steal = meter.stop()
    main = peers.parse_loop_times(text)[-1]
    builds = re.findall(r"Neighbor list builds = (\d+)", text)
    return {
        "seconds": main.seconds,
        "psps": main.particle_steps / main.seconds,
        "peak_mb": _peak_mem_mb(text),
        "neighbor_builds": int(builds[-1]) if builds else None,
        "neigh_share": main.breakdown.get("Neigh", 0.0) / main.seconds if main.seconds else None,
        "steal": steal,
        "wall": time.perf_counter() - t0,
    }


def run_case(
    case: Case,
    engines: list[str],
    workdir: Path,
    mpi: int,
    threads: int,
    skin_factor: float = 1.0,
    repeat: int = 1,
) -> dict:
    """All ``engines`` on one starting state, ``repeat`` rounds. Round r runs the engines in an order
    rotated by r, so that no engine always runs first or last while the host's CPU steal drifts. Each
    engine's figures are those of its median-speed round; ``rounds`` keeps every round, and the ratios
    (see :func:`ratio_stats`) are taken round by round, native against the peer of the same round."""
    p = prepare_case(case, workdir, mpi, skin_factor)
    rounds: list[dict] = []
    for r in range(repeat):
        order = engines[r % len(engines) :] + engines[: r % len(engines)]
        rounds.append({eng: run_engine(p, eng, mpi, threads) for eng in order})
    best: dict = {}
    for eng in engines:
        ok = [rd[eng] for rd in rounds if "error" not in rd[eng]]
        if not ok:
            best[eng] = rounds[0][eng]
            continue
        ok.sort(key=lambda v: v["psps"])
        best[eng] = ok[(len(ok) - 1) // 2]
    return {
        "case": case.name,
        "title": case.title,
        "n": p.n,
        "steps": case.steps,
        "dt": case.dt,
        "engines": best,
        "rounds": rounds,
    }


def add_run_arguments(ap: argparse.ArgumentParser, unit: str) -> None:
    """The options every peer benchmark shares: engines, ranks/threads, rounds, output."""
    ap.add_argument("--engines", default=",".join(ENGINES), help=f"comma list of {', '.join(ENGINES)}")
    ap.add_argument("--mpi", type=int, default=2)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument(
        "--repeat",
        type=int,
        default=1,
        help=f"rounds per {unit} (engines in rotated order; medians reported)",
    )
    ap.add_argument("--no-readme", action="store_true", help="do not write benchmarks/README.md")
    ap.add_argument("--json", type=Path, help="also write the raw results here")


def parse_run_arguments(
    ap: argparse.ArgumentParser, argv: list[str] | None
) -> tuple[argparse.Namespace, list[str]]:
    """Parsed options and the engine list, with a clear error for a bad engine or round count."""
    a = ap.parse_args(argv)
    if a.repeat < 1:
        ap.error(f"--repeat: {a.repeat} must be >= 1")
    engines = [e for e in a.engines.split(",") if e]
    bad = [e for e in engines if e not in ENGINES]
    if bad:
        ap.error(f"unknown engine(s) {bad}; choose from {ENGINES}")
    return a, engines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.peers", description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", default=",".join(DEFAULT_CASES), help=f"comma list of {', '.join(CASES)}")
    ap.add_argument("--scale", type=float, default=1.0, help="fraction of the steps (quick trials)")
    ap.add_argument("--skin-factor", type=float, default=1.0, help="peers' skin in smallest radii")
    add_run_arguments(ap, "case")
    a, engines = parse_run_arguments(ap, argv)
    results = []
    for name in a.cases.split(","):
        case = CASES[name]
        if a.scale != 1.0:
            case = Case(**{**case.__dict__, "steps": max(10, int(math.ceil(case.steps * a.scale)))})
        with tempfile.TemporaryDirectory(prefix=f"gb-bench-{name}-") as tmp:
            r = run_case(case, engines, Path(tmp), a.mpi, a.threads, a.skin_factor, a.repeat)
        results.append(r)
        print(table([r], engines), flush=True)
    if a.json:
        a.json.write_text(json.dumps(results, indent=2))
    if not a.no_readme and a.scale == 1.0:
        args = sys.argv[1:] if argv is None else argv
        cmd = "python -m benchmarks.peers" + (f" {' '.join(args)}" if args else "")
        write_readme(results, engines, cmd, a.mpi, a.threads)
        print(f"wrote {README}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
