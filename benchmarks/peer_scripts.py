"""The LIGGGHTS and LAMMPS input decks of a benchmark case (see :mod:`benchmarks.peers`).

Both read the case's starting state from ``start.data`` (``read_data``) and run the same steps with the
same time step, Table-1 material and contact law: LIGGGHTS ``gran model hertz tangential history``,
LAMMPS ``pair_style granular`` with the coefficients of its exact equivalent
(:func:`gravelbed.engines.lammps.coeffs` of :func:`gravelbed.engines.peers.mix_pair`); walls on the
floor and the four sides, ``run 0`` first so that set-up is outside the measured loop.
"""

from __future__ import annotations

from gravelbed.engines import lammps as _lmp
from gravelbed.engines import peers

from .peer_cases import TABLE1, Case


def _walls_liggghts(case: Case) -> list[str]:
    w = "wall/gran model hertz tangential history primitive type 1"
    return [
        f"fix wz0 all {w} zplane 0.0",
        f"fix wx0 all {w} xplane 0.0",
        f"fix wx1 all {w} xplane {case.box[0]!r}",
        f"fix wy0 all {w} yplane 0.0",
        f"fix wy1 all {w} yplane {case.box[1]!r}",
    ]


def _integration(case: Case) -> list[str]:
    """Time step, integrator and gravity: the same lines in both decks."""
    return [
        f"timestep {case.dt!r}",
        "fix integr all nve/sphere",
        "fix grav all gravity 9.81 vector 0.0 0.0 -1.0",
    ]


def _run(case: Case) -> list[str]:
    """Thermo output and the runs (``run 0`` keeps set-up out of the measured loop), as in both decks."""
    return [
        "thermo_style custom step atoms ke",
        f"thermo {case.steps}",
        "thermo_modify lost error norm no",
        "run 0",
        f"run {case.steps}",
    ]


def _rep(x: float, n: int) -> str:
    return " ".join([repr(float(x))] * n)


def liggghts_script(case: Case, nt: int, skin: float, proc: tuple[int, int, int]) -> str:
    e, mu = TABLE1.restitution, TABLE1.friction
    lines = [
        "atom_style granular",
        "atom_modify map array",
        "boundary f f f",
        "newton off",
        "communicate single vel yes",
        "units si",
        f"processors {proc[0]} {proc[1]} {proc[2]}",
        "read_data start.data",
        f"neighbor {skin!r} bin",
        "neigh_modify delay 0",
        "fix m1 all property/global youngsModulus peratomtype " + _rep(TABLE1.youngs_modulus, nt),
        "fix m2 all property/global poissonsRatio peratomtype " + _rep(TABLE1.poisson_ratio, nt),
        f"fix m3 all property/global coefficientRestitution peratomtypepair {nt} " + _rep(e, nt * nt),
        f"fix m4 all property/global coefficientFriction peratomtypepair {nt} " + _rep(mu, nt * nt),
        "pair_style gran model hertz tangential history",
        "pair_coeff * *",
        *_integration(case),
        *_walls_liggghts(case),
        *_run(case),
    ]
    return "\n".join(lines) + "\n"


def lammps_script(case: Case, nt: int, skin: float, proc: tuple[int, int, int], neighbor: str) -> str:
    p = peers.mix_pair(TABLE1, TABLE1)
    co = _lmp.coeffs(p, False)
    lines = [
        "units si",
        "atom_style sphere",
        "atom_modify map array",
        "boundary f f f",
        "newton off",
        "comm_modify vel yes",
        f"processors {proc[0]} {proc[1]} {proc[2]}",
        "read_data start.data",
        f"neighbor {skin!r} {neighbor}",
    ]
    if neighbor == "multi":
        lines.append("comm_modify mode multi vel yes")
    lines += [
        "neigh_modify delay 0",
        "pair_style granular",
        f"pair_coeff * * {co}",
        *_integration(case),
        f"fix wx all wall/gran granular {co} xplane 0.0 {case.box[0]!r}",
        f"fix wy all wall/gran granular {co} yplane 0.0 {case.box[1]!r}",
        f"fix wz all wall/gran granular {co} zplane 0.0 NULL",
        *_run(case),
    ]
    return "\n".join(lines) + "\n"
