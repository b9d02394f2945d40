"""LIGGGHTS backend: run a gravelbed scenario on LIGGGHTS-PUBLIC 3.8 (Debian ``liggghts``) under MPI.

Translation (see docs/engines.md for the reasoning and what is refused):

- starting state: gravelbed places the grains of the leading insert stages (native insertion code) and
  writes them as a data file, ``read_data`` (``atom_style granular``: id type diameter density x y z);
  grains placed during the run (insert after settling, ``mode = "rate"``, or a region that is full)
  make it a *segmented* run: LIGGGHTS invocations joined by (bit-exact) restart files, gravelbed placing
  the new grains between them with the native insertion into the current state (:class:`_Segments`);
- contact law: ``pair_style gran model hertz tangential history`` — the model the native engine copies —
  with the per-type-pair restitution and friction mixed as the native engine mixes them; ``limitForce
  on`` for ``simulation.limit_force``; ``rolling_friction cdt`` for ``rolling_model = "cdt"``;
- walls: primitive ``fix wall/gran ... primitive type W xplane|yplane|zplane|zcylinder`` with the wall
  material's type; a container that vibrates gets mesh walls instead (an STL of the box faces, or of a
  cylinder with facets within 1 % of the smallest grain radius; ``fix mesh/surface``) moved by
  ``fix move/mesh ... wiggle`` (displacement A sin(2π t/T), as in the native engine);
- gravity ``fix gravity``; buoyancy as reduced gravity g(1 − ρf/ρ) when all materials share one density,
  else ``fix buoyancy`` (LIGGGHTS' own, water level above everything);
- settle: chunks of ``simulation.chunk_time`` in an input-script loop, leaving it when the mean kinetic
  energy (translational + rotational) per grain is below the threshold, after ``min_time``;
- output: ``write_dump ... custom`` of id type x y z vx vy vz omegax omegay omegaz radius mass, read back
  into a :class:`~gravelbed.snapshot.Snapshot` with the input script in its provenance.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from ..io.atomic import atomic_write_text
from ..scenario import BoxContainer, RunStage, SettleStage, VibrateStage
from .peers.backend import run_backend
from .peers.box import boundary_line, domain_bounds, wrap_periodic
from .peers.contact import PairConstants, mix_pair
from .peers.errors import EngineNotFoundError, PeerRunError, ScenarioRefused
from .peers.launch import processors_grid
from .peers.script import (
    KEPP_FORMULA,
    Plan,
    common_refusals,
    gravity_and_buoyancy,
    needs_segments,
    script_files,
    settle_loop,
    steps_of,
)
from .peers.segments import SegmentedRun
from .peers.start import InitialState, write_starting_data

__all__ = ["run", "build_script", "refusals", "EngineNotFoundError", "PeerRunError", "ScenarioRefused"]

ENGINE = "liggghts"
BINARY = "liggghts"
BINARY_ENV = "GRAVELBED_LIGGGHTS"
EXTRA_ARGS = ["-log", "none"]


def refusals(scenario) -> list[str]:
    """Why this scenario cannot run on LIGGGHTS without changing its physics (empty: it can)."""
    out = common_refusals(scenario, ENGINE, segmented=True)
    return out


def _fmt(x: float) -> str:
    return repr(float(x))


def _stl_box(lo, hi, open_top: bool, periodic: tuple[bool, bool, bool] = (False, False, False)) -> str:
    """The faces of a box as an ASCII STL (two triangles each); none on a ``periodic`` axis."""
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    faces = [[(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0)]]  # floor
    if not periodic[0]:
        faces += [
            [(x0, y0, z0), (x0, y1, z0), (x0, y1, z1), (x0, y0, z1)],  # x lo
            [(x1, y0, z0), (x1, y1, z0), (x1, y1, z1), (x1, y0, z1)],  # x hi
        ]
    if not periodic[1]:
        faces += [
            [(x0, y0, z0), (x1, y0, z0), (x1, y0, z1), (x0, y0, z1)],  # y lo
            [(x0, y1, z0), (x1, y1, z0), (x1, y1, z1), (x0, y1, z1)],  # y hi
        ]
    if not open_top:
        faces.append([(x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)])
    tris = [tri for q in faces for tri in ((q[0], q[1], q[2]), (q[0], q[2], q[3]))]
    return _stl(tris, "gravelbed_box")


def _min_radius(scenario) -> float:
    from ..grains import distributions as _gsd
    from ..scenario import InsertStage

    return 0.5 * min(_gsd.d_min(st.gsd) for st in scenario.stages if isinstance(st, InsertStage))


def cylinder_facets(radius: float, r_min: float, tol: float = 0.01) -> int:
    """Facets of a mesh cylinder whose flat faces stay within ``tol`` × the smallest grain radius of the
    true surface: the sagitta R (1 − cos(π/N)) ≤ tol · r_min (at least 64)."""
    c = 1.0 - tol * r_min / radius
    return max(64, math.ceil(math.pi / math.acos(c))) if c > -1 else 64


def _stl_cylinder(center, radius: float, z_lo: float, z_hi: float, open_top: bool, n: int) -> str:
    """A vertical cylinder (side of ``n`` flat facets, bottom disk, top disk unless open) as ASCII STL."""
    cx, cy = center
    ang = [2 * math.pi * k / n for k in range(n + 1)]
    ring = [(cx + radius * math.cos(a), cy + radius * math.sin(a)) for a in ang]
    tris = []
    for k in range(n):
        (x0, y0), (x1, y1) = ring[k], ring[k + 1]
        tris += [
            ((x0, y0, z_lo), (x1, y1, z_lo), (x1, y1, z_hi)),
            ((x0, y0, z_lo), (x1, y1, z_hi), (x0, y0, z_hi)),
        ]
        tris.append(((cx, cy, z_lo), (x1, y1, z_lo), (x0, y0, z_lo)))
        if not open_top:
            tris.append(((cx, cy, z_hi), (x0, y0, z_hi), (x1, y1, z_hi)))
    return _stl(tris, "gravelbed_cylinder")


def _stl(tris, name: str) -> str:
    out = [f"solid {name}"]
    for tri in tris:
        a, b, c = (np.array(p, float) for p in tri)
        nv = np.cross(b - a, c - a)
        nv = nv / np.linalg.norm(nv)
        out.append(f"  facet normal {nv[0]:.6g} {nv[1]:.6g} {nv[2]:.6g}")
        out.append("    outer loop")
        for p in tri:
            out.append(f"      vertex {_fmt(p[0])} {_fmt(p[1])} {_fmt(p[2])}")
        out.append("    endloop")
        out.append("  endfacet")
    out.append(f"endsolid {name}")
    return "\n".join(out) + "\n"


def _matrix(values: list[list[float]]) -> str:
    return " ".join(_fmt(v) for row in values for v in row)


def build_script(scenario, state: InitialState, plan: Plan, masses, outdir: Path, mpi: int = 2) -> dict:
    """The LIGGGHTS input script (and its side files, written into ``outdir``)."""
    vib = [st for _, st in plan.stages if isinstance(st, VibrateStage)]
    amp = max((st.amplitude for st in vib), default=0.0)
    lo, hi = domain_bounds(scenario, state, extra=amp)
    data_name, skin = write_starting_data(outdir, scenario, state, lo, hi, "LIGGGHTS atom_style granular")
    L, side_files = _setup(scenario, f"read_data {data_name}", lo, hi, mpi, skin, plan, bool(vib), outdir)
    L += _stage_commands(scenario, plan, masses)
    return script_files(L, "liggghts", side_files)


def preamble(boundary: str) -> list[str]:
    """The first commands of every LIGGGHTS script: atom style, ``boundary``, communication, units."""
    return [
        "atom_style granular",
        "atom_modify map array",
        boundary,
        "newton off",
        "communicate single vel yes",
        "units si",
    ]


def impact_preamble() -> list[str]:
    """The preamble of the head-on impact check (:mod:`.peers.calibration`): walls on every axis."""
    return preamble("boundary f f f")


def impact_contact(material, pair: PairConstants) -> tuple[list[str], str]:
    """Contact law of the impact check and its wall at z = 0 (:class:`~.peers.backend.PeerBackend`)."""
    return [
        f"fix m1 all property/global youngsModulus peratomtype {material.youngs_modulus:.17g}",
        f"fix m2 all property/global poissonsRatio peratomtype {material.poisson_ratio:.17g}",
        f"fix m3 all property/global coefficientRestitution peratomtypepair 1 {pair.restitution:.17g}",
        f"fix m4 all property/global coefficientFriction peratomtypepair 1 {pair.friction:.17g}",
        "pair_style gran model hertz tangential history",
        "pair_coeff * *",
    ], "fix w all wall/gran model hertz tangential history primitive type 1 zplane 0.0"


def _setup(scenario, source: str, lo, hi, mpi: int, skin: float, plan: Plan, mesh: bool, outdir: Path):
    """Everything before the stages: atoms from ``source`` (read_data or read_restart), contact law,
    walls (mesh walls if ``mesh``), gravity/buoyancy, kinetic-energy output."""
    c = scenario.container
    mats = scenario.materials
    nt = len(mats)
    wt = scenario.wall_material_index() + 1
    px, py, pz = processors_grid(hi[0] - lo[0], hi[1] - lo[1], mpi)
    pairs = [[mix_pair(a, b) for b in mats] for a in mats]
    s = scenario.simulation
    model = "model hertz tangential history"
    if s.rolling_model in ("cdt", "epsd"):
        model += f" rolling_friction {s.rolling_model}"
    keywords = " limitForce on" if s.limit_force else ""
    g_mag, g_unit, buoy = gravity_and_buoyancy(scenario)
    L: list[str] = [
        f"# gravelbed -> LIGGGHTS 3.8 input script; scenario seed {s.seed}; generated, do not edit",
        *preamble(boundary_line(c)),
        f"processors {px} {py} {pz}",
        source,
        f"neighbor {_fmt(skin)} bin",
        "neigh_modify delay 0",
        "fix m1 all property/global youngsModulus peratomtype "
        + " ".join(_fmt(m.youngs_modulus) for m in mats),
        "fix m2 all property/global poissonsRatio peratomtype "
        + " ".join(_fmt(m.poisson_ratio) for m in mats),
        f"fix m3 all property/global coefficientRestitution peratomtypepair {nt} "
        + _matrix([[p.restitution for p in row] for row in pairs]),
        f"fix m4 all property/global coefficientFriction peratomtypepair {nt} "
        + _matrix([[p.friction for p in row] for row in pairs]),
    ]
    if s.rolling_model in ("cdt", "epsd"):
        L.append(
            f"fix m5 all property/global coefficientRollingFriction peratomtypepair {nt} "
            + _matrix([[p.rolling_friction for p in row] for row in pairs])
        )
    if s.rolling_model == "epsd":
        damp = [[0.5 * (a.rolling_damping + b.rolling_damping) for b in mats] for a in mats]
        L.append(
            f"fix m6 all property/global coefficientRollingViscousDamping peratomtypepair {nt} "
            + _matrix(damp)
        )
    L += [
        f"pair_style gran {model}{keywords}",
        "pair_coeff * *",
        f"timestep {_fmt(plan.dt)}",
        "fix integr all nve/sphere",
    ]
    if g_mag > 0:
        L.append(f"fix grav all gravity {_fmt(g_mag)} vector {' '.join(_fmt(x) for x in g_unit)}")
    if buoy is not None:
        # fix buoyancy needs gravity along an axis; level far above the bed = fully submerged
        ax = int(np.argmax(np.abs(g_unit)))
        if sum(1 for x in g_unit if abs(x) > 1e-12) != 1:
            raise ScenarioRefused(ENGINE, ["buoyancy with mixed densities needs gravity along x, y or z"])
        level = hi[ax] + 1.0 if g_unit[ax] < 0 else lo[ax] - 1.0
        L.append(
            f"fix buoy all buoyancy level {_fmt(level)} dim {'xyz'[ax]} "
            f"density {_fmt(scenario.fluid.density)}"
        )
    wall = f"wall/gran {model}{keywords}"
    side_files: dict[str, str] = {}
    if mesh:
        if isinstance(c, BoxContainer):
            stl = _stl_box(c.lo, c.hi, c.open_top, c.periodic_axes())
        else:
            n = cylinder_facets(c.radius, _min_radius(scenario))
            stl = _stl_cylinder(c.center, c.radius, c.z_lo, c.z_hi, c.open_top, n)
        atomic_write_text(outdir / "walls.stl", stl)
        side_files["walls.stl"] = stl
        L += [
            f"fix cad all mesh/surface file walls.stl type {wt}",
            f"fix walls all {wall} mesh n_meshes 1 meshes cad",
        ]
    elif isinstance(c, BoxContainer):
        per = c.periodic_axes()
        L.append(f"fix wz0 all {wall} primitive type {wt} zplane {_fmt(c.lo[2])}")
        if not per[0]:  # no walls across a periodic axis
            L += [
                f"fix wx0 all {wall} primitive type {wt} xplane {_fmt(c.lo[0])}",
                f"fix wx1 all {wall} primitive type {wt} xplane {_fmt(c.hi[0])}",
            ]
        if not per[1]:
            L += [
                f"fix wy0 all {wall} primitive type {wt} yplane {_fmt(c.lo[1])}",
                f"fix wy1 all {wall} primitive type {wt} yplane {_fmt(c.hi[1])}",
            ]
        if not c.open_top:
            L.append(f"fix wz1 all {wall} primitive type {wt} zplane {_fmt(c.hi[2])}")
    else:
        cx, cy = c.center
        L += [
            f"fix wz0 all {wall} primitive type {wt} zplane {_fmt(c.z_lo)}",
            f"fix wcyl all {wall} primitive type {wt} zcylinder {_fmt(c.radius)} {_fmt(cx)} {_fmt(cy)}",
        ]
        if not c.open_top:
            L.append(f"fix wz1 all {wall} primitive type {wt} zplane {_fmt(c.z_hi)}")
    L += [
        "compute ket all ke",
        "compute ker all erotate/sphere",
        f"variable kepp equal {KEPP_FORMULA}",
        "thermo_style custom step atoms c_ket c_ker v_kepp",
        f"thermo {plan.thermo_every}",
        "thermo_modify norm no lost error",
    ]
    return L, side_files


def _stage_commands(scenario, plan: Plan, masses) -> list[str]:
    """Stage bodies, shared in form with the LAMMPS backend (same loop and variable names)."""
    L: list[str] = []
    dt = plan.dt
    for i, st in plan.stages:
        L.append(f'print "GRAVELBED_STAGE {i}"')
        if isinstance(st, SettleStage):
            L += settle_loop(i, st, plan, masses)
        elif isinstance(st, RunStage):
            L.append(f"run {steps_of(st.duration, dt)}")
        elif isinstance(st, VibrateStage):
            ax = st.axis_vector()
            a = [st.amplitude * x for x in ax]
            periods = math.ceil(st.duration / st.period - 1e-9)
            n = steps_of(periods * st.period, dt)
            L += [
                f"fix vib{i} all move/mesh mesh cad wiggle amplitude {' '.join(_fmt(x) for x in a)} "
                f"period {_fmt(st.period)}",
                f"run {n}",
                f"unfix vib{i}",
            ]
    return L


def run(scenario, outdir, resume: bool = False, progress=None, mpi: int | None = None):
    """Run ``scenario`` on LIGGGHTS with ``mpi`` ranks (default 2, or ``$GRAVELBED_MPI``); returns the
    final :class:`~gravelbed.snapshot.Snapshot` (also saved as ``output.snapshot`` in ``outdir``).

    Raises :class:`ScenarioRefused` for features LIGGGHTS cannot express, :class:`EngineNotFoundError`
    if ``liggghts`` (or ``mpirun``) is not installed, :class:`PeerRunError` (with the log tail) if the
    engine fails — no snapshot is written then. ``resume=True`` returns the finished snapshot of the same
    scenario in ``outdir`` if there is one; the peers keep no mid-run checkpoints, so anything else
    reruns from the start."""
    return run_backend(
        sys.modules[__name__],  # this module is the PeerBackend
        scenario,
        outdir,
        refusals=refusals(scenario),
        segmented=needs_segments(scenario),
        build_script=build_script,
        seg_class=_Segments,
        resume=resume,
        progress=progress,
        mpi=mpi,
    )


# ---------------------------------------------------------------------------------------------------------
# segmented runs: grains placed while the run is under way (insert after settling, rate insertion)


class _Segments(SegmentedRun):
    """LIGGGHTS segments joined by (bit-exact) restart files: positions, velocities and contact history
    carry over; new grains are created with ``create_atoms ... single`` + ``set atom``."""

    engine = ENGINE
    extra_args = EXTRA_ARGS

    def __init__(self, *args):
        super().__init__(*args)
        self.mesh = any(isinstance(st, VibrateStage) for st in self.scn.stages)

    def setup_lines(self, k: int) -> list[str]:
        if k == 0:  # an empty box (read_data refuses a file without atoms)
            b = " ".join(_fmt(v) for pair in zip(self.lo, self.hi, strict=True) for v in pair)
            source = f"region gbdomain block {b} units box\ncreate_box {len(self.scn.materials)} gbdomain"
        else:
            source = f"read_restart seg{k - 1}.restart"
        L, _ = _setup(self.scn, source, self.lo, self.hi, self.mpi, self.skin, self.plan, self.mesh, self.out)
        return L

    def addition_lines(self, k: int, first_id: int) -> list[str]:
        L: list[str] = []
        next_id = first_id
        for pos, rad, typ, vel in self.pending:
            pos = wrap_periodic(self.scn.container, pos)
            first = next_id
            for j in range(len(rad)):
                x, y, z = pos[j]
                m = self.scn.materials[int(typ[j])]
                L.append(f"create_atoms {int(typ[j]) + 1} single {_fmt(x)} {_fmt(y)} {_fmt(z)} units box")
                L.append(f"set atom {next_id} diameter {_fmt(2 * rad[j])} density {_fmt(m.density)}")
                next_id += 1
            if any(v != 0.0 for v in vel):
                L.append(f"group gbnew{k} id {first}:{next_id - 1}")
                L.append(f"velocity gbnew{k} set {_fmt(vel[0])} {_fmt(vel[1])} {_fmt(vel[2])} units box")
                L.append(f"group gbnew{k} delete")
        return L

    def stage_commands(self, i: int, st) -> list[str]:
        plan = Plan([(i, st)], self.dt, self.chunk, self.chunk)
        return _stage_commands(self.scn, plan, self.masses())[1:]  # the driver printed the stage marker
