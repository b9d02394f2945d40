"""Head-on impact of two spheres (or one onto a wall): the restitution check of the contact translation.

The shared part writes the impact and reads the velocities back; the backend (:class:`~.backend.
PeerBackend`, the ``liggghts`` or ``lammps`` module) supplies its own set-up and wall command."""

from __future__ import annotations

import math
import os
from pathlib import Path

from ...io.atomic import atomic_write_text
from .backend import PeerBackend
from .contact import mix_pair
from .launch import find_binary, run_streaming

__all__ = ["impact_script", "impact_restitution"]


def impact_script(
    backend: PeerBackend, material, wall: bool, speed: float = 0.5, diameter: float = 0.008
) -> str:
    """Input script of a head-on impact without gravity: two equal spheres at ±``speed`` along x, or one
    sphere at −``speed`` onto the plane z = 0; prints ``GRAVELBED_V_BEFORE``/``_AFTER`` of sphere 1.

    Parameters
    ----------
    backend : PeerBackend
        The engine (the ``liggghts`` or ``lammps`` module): its preamble, contact law and wall command.
    material : Material
        The material of both spheres (and of the wall).
    wall : bool
        One sphere onto the plane z = 0 instead of two spheres head on.
    speed : float
        Impact speed of each sphere, m/s.
    diameter : float
        Sphere diameter, m.
    """
    p = mix_pair(material, material)
    r = diameter / 2
    dt = (
        0.01
        * math.pi
        * r
        * math.sqrt(material.density / (material.youngs_modulus / (2 * (1 + material.poisson_ratio))))
    )
    m = material.density * 4.0 / 3.0 * math.pi * r**3
    m_eff, r_eff, v_rel = (m, r, speed) if wall else (m / 2, r / 2, 2 * speed)
    # the wall is of the same material, so its pair Y* is p.y_eff too
    t_hertz = 2.87 * (m_eff**2 / (r_eff * p.y_eff**2 * v_rel)) ** 0.2
    steps = int(math.ceil((0.5 * r / speed + 3.0 * t_hertz) / dt))
    contact, wall_cmd = backend.impact_contact(material, p)
    head = [
        *backend.impact_preamble(),
        "region reg block -0.05 0.05 -0.05 0.05 -0.05 0.05 units box",
        "create_box 1 reg",
        f"neighbor {r / 2:.17g} bin",
        "neigh_modify delay 0",
        *contact,
    ]
    L = head + [f"timestep {dt:.17g}", "fix integr all nve/sphere"]
    gap = 0.5 * r
    if wall:
        L += [
            wall_cmd,
            f"create_atoms 1 single 0 0 {r + gap:.17g} units box",
            f"set atom 1 diameter {diameter:.17g} density {material.density:.17g} vz {-speed:.17g}",
            "variable v equal vz[1]",
        ]
    else:
        L += [
            f"create_atoms 1 single {-(r + gap / 2):.17g} 0 0 units box",
            f"create_atoms 1 single {r + gap / 2:.17g} 0 0 units box",
            f"set atom 1 diameter {diameter:.17g} density {material.density:.17g} vx {speed:.17g}",
            f"set atom 2 diameter {diameter:.17g} density {material.density:.17g} vx {-speed:.17g}",
            "variable v equal vx[1]",
        ]
    L += [
        "thermo_style custom step v_v",
        f"thermo {steps}",
        'print "GRAVELBED_V_BEFORE ${v}"',
        f"run {steps}",
        'print "GRAVELBED_V_AFTER ${v}"',
    ]
    return "\n".join(L) + "\n"


def impact_restitution(backend: PeerBackend, material, wall: bool, workdir: str | os.PathLike) -> float:
    """Measured restitution |v_after / v_before| of a head-on impact (:func:`impact_script`) run on
    ``backend`` with one rank in ``workdir``."""
    binary = find_binary(backend.BINARY)
    wd = Path(workdir)
    wd.mkdir(parents=True, exist_ok=True)
    name = f"impact_{'wall' if wall else 'pair'}.in"
    atomic_write_text(wd / name, impact_script(backend, material, wall))
    text = run_streaming([binary, "-in", name, "-log", "none"], wd, wd / (name + ".log"), backend.ENGINE)
    vals = {}
    for line in text.splitlines():
        if line.startswith("GRAVELBED_V_"):
            k, v = line.split()
            vals[k] = float(v)
    return abs(vals["GRAVELBED_V_AFTER"] / vals["GRAVELBED_V_BEFORE"])
