"""Single-grain terminal settling velocity of the native engine (buoyancy + Schiller–Naumann drag) against
the exact terminal velocity of that drag law and against Ferguson & Church (2004).

One grain of the paper's Table-1 material (2350 kg/m³) falls from rest in still water (1000 kg/m³,
μ = 1 mPa s) in a tall box whose walls it never reaches; after 12 relaxation times τ = w/g' (g' the submerged
gravity; τ is the Stokes response time ρ_s d²/18μ in the Stokes limit and drag is stiffer above it) the
velocity has converged to better than e⁻¹² ≈ 6·10⁻⁶ of w.

Tolerances:
* engine vs the exact Schiller–Naumann terminal velocity (scipy brentq on the same law): 0.2 %. Both solve
  the same force balance; what is left is the time integration (dt = 0.1 T_R, velocity Verlet) and the
  relaxation, both ≪ 0.1 %.
* engine vs Ferguson & Church (C1 = 18, C2 = 0.4, smooth spheres): the two laws are different fits to the
  standard drag curve of a sphere, and where they differ is known in closed form. In the Stokes limit
  (Re < 1) both reduce to Stokes' law with small corrections: 3 %. In Newton's regime (Re > 1000) the
  engine uses C_D = 0.44 and F&C the asymptote C2 = 0.4, so w differs by sqrt(0.44/0.40) − 1 = 4.9 %: 6 %.
  In between,
  F&C's sum of a viscous and a constant-C_D term gives a lower drag coefficient than the standard curve
  (at Re = 40, 1.3 against 1.9 from Schiller–Naumann, which Clift, Grace & Weber (1978, "Bubbles, Drops and
  Particles", Table 5.2) list as within about ±5 % of the standard curve for Re < 800 — that accuracy figure
  is quoted from memory, unverified), so F&C settles up to 20.4 % faster at d = 0.5 mm: 22 %.
"""

import json
import math

import numpy as np
import pytest

from gravelbed import _dem
from gravelbed.analysis.infiltration import ferguson_church_velocity, schiller_naumann_velocity
from gravelbed.scenario import rayleigh_time

RHO_S, RHO_F, MU, G = 2350.0, 1000.0, 1.0e-3, 9.81
MAT = dict(youngs_modulus=5e6, poisson_ratio=0.45, restitution=0.4, friction=0.35, density=RHO_S)
DIAMETERS_MM = [0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0]


def engine_terminal_velocity(d: float) -> tuple[float, float]:
    """(settling speed after 12 relaxation times, particle Reynolds number) of one grain of diameter d."""
    w_ref = schiller_naumann_velocity(d, RHO_S, RHO_F, MU, G)
    tau = w_ref / (G * (1.0 - RHO_F / RHO_S))
    t_run = 12.0 * tau
    height = 12.0 * w_ref * t_run + 10 * d
    dt = 0.1 * rayleigh_time(d / 2, RHO_S, MAT["youngs_modulus"], MAT["poisson_ratio"])
    cfg = dict(
        materials=[MAT],
        container=dict(kind="box", lo=[0.0, 0.0, 0.0], hi=[20 * d, 20 * d, height], open_top=True),
        fluid=dict(density=RHO_F, dynamic_viscosity=MU, drag=True),
        gravity=[0.0, 0.0, -G],
        dt=dt,
        seed=1,
    )
    sim = _dem.Simulation(json.dumps(cfg), threads=1)
    sim.add_particles(np.array([[10 * d, 10 * d, height - 2 * d]]), np.array([d / 2]), np.zeros(1, np.uint32))
    sim.run(int(math.ceil(t_run / dt)))
    a = sim.arrays()
    assert a["position"][0, 2] > a["radius"][0], "the grain reached the floor: the box is too short"
    w = -float(a["velocity"][0, 2])
    return w, RHO_F * w * d / MU


@pytest.fixture(scope="module")
def measured():
    return {dm: engine_terminal_velocity(dm * 1e-3) for dm in DIAMETERS_MM}


@pytest.mark.parametrize("d_mm", DIAMETERS_MM)
def test_engine_matches_exact_schiller_naumann(measured, d_mm):
    w, _ = measured[d_mm]
    w_sn = schiller_naumann_velocity(d_mm * 1e-3, RHO_S, RHO_F, MU, G)
    assert w == pytest.approx(w_sn, rel=2e-3)


@pytest.mark.parametrize("d_mm", DIAMETERS_MM)
def test_engine_agrees_with_ferguson_church(measured, d_mm):
    w, re = measured[d_mm]
    w_fc = ferguson_church_velocity(d_mm * 1e-3, RHO_S, RHO_F, MU, G, c1=18.0, c2=0.4)
    tol = 0.03 if re < 1.0 else (0.06 if re > 1000.0 else 0.22)
    assert abs(w / w_fc - 1.0) <= tol, f"d = {d_mm} mm, Re = {re:.3g}: engine {w:.5g} m/s, F&C {w_fc:.5g} m/s"


def test_ferguson_church_limits():
    """The formula by hand: Stokes' law for a 1 µm grain, Newton's law with C_D = C2 for a 1 m boulder."""
    r, nu = (RHO_S - RHO_F) / RHO_F, MU / RHO_F
    d = 1e-6
    assert ferguson_church_velocity(d) == pytest.approx(r * G * d * d / (18 * nu), rel=2e-3)
    d = 1.0
    assert ferguson_church_velocity(d) == pytest.approx(math.sqrt(4 * r * G * d / (3 * 0.4)), rel=2e-3)
    # 0.353 mm (the paper's Case-3 fines), by hand: R g d² = 13.2435 · 1.24609e-7 = 1.65026e-6;
    # sqrt(0.75 · 0.4 · 13.2435 · 4.39870e-11) = 1.32198e-5; w = 1.65026e-6 / (1.8e-5 + 1.32198e-5)
    assert ferguson_church_velocity(0.353e-3) == pytest.approx(0.052859, rel=1e-4)


def test_schiller_naumann_stokes_limit():
    d = 1e-5
    w = schiller_naumann_velocity(d)
    stokes = (RHO_S - RHO_F) * G * d * d / (18 * MU)
    re = RHO_F * w * d / MU
    assert w == pytest.approx(stokes / (1 + 0.15 * re**0.687), rel=1e-9)
