"""What the LIGGGHTS and LAMMPS backends share, one module per job: the errors (:mod:`.errors`),
finding and launching the binaries under MPI (:mod:`.launch`), reading their logs (:mod:`.logs`), the
contact-constant translation (:mod:`.contact`), the simulation box (:mod:`.box`), the starting state
(:mod:`.state` the data, :mod:`.start` the placing), the script parts both write alike (:mod:`.script`),
the run in one piece (:mod:`.driver`), segmented runs (:mod:`.segments`), bed metrics (:mod:`.metrics`) and
the head-on impact check (:mod:`.calibration`, which takes the backend by the :class:`~.backend.PeerBackend`
contract).

The peers get the *same starting state* as any other engine: gravelbed places the grains of the leading
insert stages itself (random sequential insertion, seeded by the scenario) and hands them to the engine
as a LAMMPS data file (``read_data``). Everything after that — settling, vibration, plain runs — is done
by the engine's own integrator, driven by a generated input script. Grains placed while the run is under
way make it a segmented run (:class:`SegmentedRun`, :func:`run_segmented`): engine invocations joined by
restart files, gravelbed placing the new grains between them.

Nothing in this package imports a backend module: a backend imports from here and passes in what is its
own (its script builder, its :class:`SegmentedRun` subclass, itself as a :class:`PeerBackend`).
"""

from __future__ import annotations

from .backend import PeerBackend, run_backend
from .box import boundary_line, domain_bounds, periodic_axes, periodic_images, wrap_periodic
from .calibration import impact_restitution, impact_script
from .contact import (
    PairConstants,
    liggghts_damping_alpha,
    mix_pair,
    tsuji_alpha,
    tsuji_equivalent_restitution,
)
from .driver import peer_provenance, run_peer, settle_log
from .errors import (
    INSTALL_HINT,
    EngineNotFoundError,
    NoRoomRefused,
    PeerEngineError,
    PeerRunError,
    ScenarioRefused,
)
from .launch import find_binary, mpi_command, processors_grid, run_streaming
from .logs import LoopTime, ThermoProgress, engine_banner, parse_loop_times, parse_timing_breakdown
from .metrics import bed_metrics
from .script import (
    KEPP_FORMULA,
    Plan,
    common_refusals,
    final_dump_commands,
    gravity_and_buoyancy,
    needs_segments,
    script_files,
    settle_loop,
    steps_of,
)
from .segments import SegmentedRun, run_segmented
from .start import (
    InitialState,
    initial_state,
    native_insertion,
    peer_skin,
    random_sequential_insertion,
    write_data_file,
    write_starting_data,
)

__all__ = [
    "PeerEngineError",
    "EngineNotFoundError",
    "ScenarioRefused",
    "NoRoomRefused",
    "PeerRunError",
    "INSTALL_HINT",
    "find_binary",
    "mpi_command",
    "processors_grid",
    "run_streaming",
    "LoopTime",
    "parse_loop_times",
    "parse_timing_breakdown",
    "engine_banner",
    "ThermoProgress",
    "PairConstants",
    "mix_pair",
    "liggghts_damping_alpha",
    "tsuji_alpha",
    "tsuji_equivalent_restitution",
    "periodic_axes",
    "boundary_line",
    "wrap_periodic",
    "periodic_images",
    "domain_bounds",
    "InitialState",
    "initial_state",
    "native_insertion",
    "random_sequential_insertion",
    "peer_skin",
    "write_starting_data",
    "write_data_file",
    "Plan",
    "steps_of",
    "KEPP_FORMULA",
    "settle_loop",
    "needs_segments",
    "common_refusals",
    "gravity_and_buoyancy",
    "final_dump_commands",
    "script_files",
    "PeerBackend",
    "run_backend",
    "run_peer",
    "peer_provenance",
    "settle_log",
    "SegmentedRun",
    "run_segmented",
    "bed_metrics",
    "impact_script",
    "impact_restitution",
]
