"""The cases of the peer benchmarks and their one starting state (see :mod:`benchmarks.peers`).

A :class:`Case` is a pour in an open box: grain sizes (a coarse class, optionally log-normal, and an
optional fine class by mass fraction), how many, the box, the height the grains start below, time step
and steps. :func:`starting_state` places the grains once, by the native engine's seeded random
sequential insertion; every engine of a case starts from that state. :func:`native_config` is the native
engine's configuration of a case with the Table-1 material (:data:`TABLE1`) for every grain type.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from gravelbed.scenario import Material

TABLE1 = Material(name="gravel")  # E 5e6, nu 0.45, mu 0.35, e 0.4, rho 2350


@dataclass
class Case:
    name: str
    title: str
    d_coarse: float
    d_fine: float | None
    fines_mass_fraction: float
    n_coarse: int
    box: tuple[float, float, float]  # container size (open top); grains start in its lower part
    fill_height: float  # grains are inserted between z = 0 and this height
    dt: float
    steps: int
    coarse_sigma_g: float = 1.0  # > 1: coarse diameters log-normal (median d_coarse), truncated to [D/2, 2D]


CASES = {
    "uniform": Case(
        "uniform",
        "uniform 8 mm pour",
        0.008,
        None,
        0.0,
        4000,
        (0.1, 0.1, 0.6),
        0.45,
        5e-5,
        6000,
    ),
    "binary014": Case(
        "binary014",
        "binary d/D = 0.14 (D 10 mm, d 1.4 mm, 30 % fines by mass)",
        0.010,
        0.0014,
        0.30,
        100,
        (0.06, 0.06, 0.2),
        0.075,
        1e-5,
        8000,
    ),
    "binary005": Case(
        "binary005",
        "binary d/D = 0.05 (D 10 mm, d 0.5 mm, 5 % fines by mass)",
        0.010,
        0.0005,
        0.05,
        50,
        (0.05, 0.05, 0.2),
        0.05,
        5e-6,
        12000,
    ),
}

CASES["lognormal"] = Case(
    "lognormal",
    "log-normal gravel (d50 8 mm, σg 1.4, 4–16 mm) + 1 mm fines, 10 % by mass (percolation case, scaled)",
    0.008,
    0.001,
    0.10,
    200,
    (0.08, 0.08, 0.2),
    0.09,
    1e-5,
    8000,
    coarse_sigma_g=1.4,
)
# the whole workflow campaigns spend their time in: a binary pour to rest, most of its 40 000 steps in the
# dense, slowly percolating phase (issue 13: parity with LIGGGHTS there, where the first sparse steps
# show 2.5x); not in the default set (~3 min per engine on 2 cores): --cases mixture_pour
CASES["mixture_pour"] = Case(
    "mixture_pour",
    "whole binary pour to rest (D 10 mm, d 1.4 mm, 30 % fines by mass, 40 000 steps)",
    0.010,
    0.0014,
    0.30,
    100,
    (0.05, 0.05, 0.3),
    0.25,
    1e-5,
    40000,
)
# a single-size pour from the start state to rest: the grains fall, compact and come to rest by step
# ~16 000 (native kinetic energy 1.7e-2 J after 4000 steps, 3.6e-7 J after 12 000, 7e-10 J after 20 000),
# so a third of the steps are the dense, resting phase; 1400 grains, where the second thread helps least
# (issue 13); not in the default set: --cases uniform_pour
CASES["uniform_pour"] = Case(
    "uniform_pour",
    "whole uniform 8 mm pour to rest (1400 grains, 20 000 steps)",
    0.008,
    None,
    0.0,
    1400,
    (0.08, 0.08, 0.42),
    0.3,
    5e-5,
    20000,
)
# the campaign's other size ratio (issue 13: >= 3x on mixtures at d/D 0.14 and 0.3): D 10 mm with 3 mm
# fines, 30 % by mass, 800 coarse grains (about 13 500 grains, as many as the campaign's packings), a box of
# the same bed height as mixture_pour's, poured to rest over the same 0.4 s; dt 2e-5 s = 0.11 Rayleigh times
# of the fines (mixture_pour: 1e-5 s = 0.12 of its 1.4 mm fines); not in the default set:
# --cases mixture_pour_d03
CASES["mixture_pour_d03"] = Case(
    "mixture_pour_d03",
    "whole binary pour to rest (D 10 mm, d 3 mm, 30 % fines by mass, 20 000 steps)",
    0.010,
    0.003,
    0.30,
    800,
    (0.1414, 0.1414, 0.3),
    0.25,
    2e-5,
    20000,
)
DEFAULT_CASES = ("uniform", "binary014", "binary005", "lognormal")


def coarse_diameters(case: Case) -> np.ndarray:
    if case.coarse_sigma_g <= 1.0:
        return np.full(case.n_coarse, case.d_coarse)
    rng = np.random.default_rng(20211)
    out = np.empty(0)
    while len(out) < case.n_coarse:
        d = case.d_coarse * np.exp(np.log(case.coarse_sigma_g) * rng.standard_normal(4 * case.n_coarse))
        out = np.concatenate([out, d[(d >= case.d_coarse / 2) & (d <= 2 * case.d_coarse)]])
    return np.sort(out[: case.n_coarse])[::-1]


def n_fines(case: Case) -> int:
    if case.d_fine is None:
        return 0
    f = case.fines_mass_fraction
    coarse_volume = float(np.sum(coarse_diameters(case) ** 3))
    return int(round(f / (1 - f) * coarse_volume / case.d_fine**3))


def native_config(case: Case, n_types: int) -> dict:
    m = {
        "youngs_modulus": TABLE1.youngs_modulus,
        "poisson_ratio": TABLE1.poisson_ratio,
        "restitution": TABLE1.restitution,
        "friction": TABLE1.friction,
        "rolling_friction": 0.0,
        "density": TABLE1.density,
    }
    return {
        "materials": [m] * n_types,
        "wall_material": 0,
        "container": {"kind": "box", "lo": [0.0, 0.0, 0.0], "hi": list(case.box), "open_top": True},
        "gravity": [0.0, 0.0, -9.81],
        "fluid": None,
        "dt": case.dt,
        "seed": 7,
    }


def starting_state(case: Case) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(positions, radii, types 0-based): coarse grains first (type 0), then fines (type 1)."""
    from gravelbed import _dem

    nt = 1 if case.d_fine is None else 2
    sim = _dem.Simulation(json.dumps(native_config(case, nt)), 1)
    region = json.dumps(
        {"kind": "box", "lo": [0.0, 0.0, 0.0], "hi": [case.box[0], case.box[1], case.fill_height]}
    )
    rc = coarse_diameters(case) / 2
    got = sim.insert_random(rc, np.zeros(case.n_coarse, np.uint32), region, 5000)
    nf = n_fines(case)
    if nf:
        got += sim.insert_random(np.full(nf, case.d_fine / 2), np.ones(nf, np.uint32), region, 5000)
    want = case.n_coarse + nf
    if got != want:
        raise RuntimeError(f"{case.name}: only {got} of {want} grains fit the starting region")
    a = sim.arrays()
    return np.asarray(a["position"]), np.asarray(a["radius"]), np.asarray(a["material"], dtype=np.uint32)
