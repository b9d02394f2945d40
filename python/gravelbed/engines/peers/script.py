"""The parts of an input script both backends write the same way: the stage plan, the settle loop,
the refusals they share, gravity and buoyancy, and the final dump."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Plan",
    "steps_of",
    "KEPP_FORMULA",
    "settle_loop",
    "needs_segments",
    "common_refusals",
    "gravity_and_buoyancy",
    "final_dump_commands",
    "script_files",
]


@dataclass
class Plan:
    """What the generated script must do after the starting state: one entry per remaining stage."""

    stages: list[tuple[int, object]]  # (stage index, stage model)
    dt: float
    chunk_steps: int
    thermo_every: int


def steps_of(duration: float, dt: float) -> int:
    """Same rounding as the native driver."""
    return max(1, int(round(duration / dt)))


#: the kinetic energy per grain that the backends' thermo output prints as ``v_kepp`` (J)
KEPP_FORMULA = "(c_ket+c_ker)/(atoms+(atoms==0))"


def settle_loop(i: int, st, plan: Plan, masses) -> list[str]:
    """Chunks of ``chunk_steps``; leave when the settle criterion holds (``SettleStage.thresholds``: mean
    kinetic energy per grain and/or rms speed over the grains below their thresholds) once ``min_time``
    has passed.

    The rms speed is ``sqrt(c_gbv2_i)``, ``compute reduce ave`` of the per-atom ``vx²+vy²+vz²``. LAMMPS
    and LIGGGHTS let a variable use a compute between runs only if the compute ran on the last step,
    so for the stage ``v_kepp`` (printed by thermo at the end of every run) is redefined to invoke it
    (``+0*c_gbv2_i``: same value) and restored after the loop."""
    dt = plan.dt
    chunk = plan.chunk_steps
    total = steps_of(st.max_time, dt)
    nfull, rem = divmod(total, chunk)
    ke_thr, v_thr = st.thresholds(float(np.mean(masses)) if len(masses) else 0.0)
    kmin = max(1, math.ceil((st.min_time - 1e-12) / (chunk * dt))) if st.min_time > 0 else 1
    test = []
    if ke_thr is not None:
        test.append(f"${{kepp}} < {ke_thr:.10g}")
    pre: list[str] = []
    post: list[str] = []
    if v_thr is not None:
        test.append(f"${{gbvrms{i}}} < {v_thr:.10g}")
        pre = [
            f"variable gbv2a{i} atom vx*vx+vy*vy+vz*vz",
            f"compute gbv2_{i} all reduce ave v_gbv2a{i}",
            f"variable gbvrms{i} equal sqrt(c_gbv2_{i})",
            f"variable kepp equal {KEPP_FORMULA}+0*c_gbv2_{i}",
        ]
        post = [
            f"variable kepp equal {KEPP_FORMULA}",
            f"variable gbvrms{i} delete",
            f"uncompute gbv2_{i}",
            f"variable gbv2a{i} delete",
        ]
    cond = " && ".join(test)
    # one set-up run, then chunks without set-up ("pre no"): a run's set-up (neighbour build, force
    # evaluation) costs as much as tens of steps, and the fixes do not change inside the loop
    L = [
        *pre,
        "run 0 post no",
        f"variable sc{i} loop {max(nfull, 1)}",
        f"label settle{i}",
        f"run {chunk if nfull else rem} pre no post no",
    ]
    L.append(f'if "${{sc{i}}} >= {kmin} && {cond}" then "jump SELF settled{i}"')
    L += [f"next sc{i}", f"jump SELF settle{i}"]
    if nfull and rem:
        L.append(f"run {rem} pre no post no")
        L.append(f'if "{cond}" then "jump SELF settled{i}"')
    L += [f'print "GRAVELBED_UNSETTLED {i}"', f"label settled{i}", f"variable sc{i} delete", *post]
    return L


def needs_segments(scenario) -> bool:
    """True if an insert stage follows a settle/vibrate/run stage or inserts at a rate: the grains must
    then be placed while the run is under way (the LIGGGHTS backend runs such scenarios in segments)."""
    from ... import scenario as sc

    seen_dynamic = False
    for st in scenario.stages:
        if isinstance(st, sc.InsertStage):
            if seen_dynamic or st.mode == "rate":
                return True
        else:
            seen_dynamic = True
    return False


def common_refusals(scenario, engine: str, segmented: bool = False) -> list[str]:
    """Features neither peer backend expresses the way gravelbed defines them (with ``segmented``, the
    backend can place grains during the run, so late and rate insertion are not refused)."""
    from ... import scenario as sc

    out: list[str] = []
    seen_dynamic = False
    for i, st in enumerate(scenario.stages):
        if isinstance(st, sc.InsertStage) and not segmented:
            why = (
                "grains placed during the run need a segmented run (restart, insert, continue), which "
                f"gravelbed implements for the LIGGGHTS backend only, not (yet) for {engine}; use "
                "--engine liggghts or native"
            )
            if seen_dynamic:
                out.append(f"stages[{i}] (insert) comes after a settle/vibrate/run stage: {why}")
            if st.mode == "rate":
                out.append(f'stages[{i}].mode = "rate": {why}')
        else:
            seen_dynamic = True
    if scenario.fluid is not None and scenario.fluid.drag:
        out.append(
            "fluid.drag = true: Schiller–Naumann drag in still water has no equivalent command in "
            f"{engine} without CFD coupling; buoyancy alone is supported (drag = false)"
        )
    return out


def gravity_and_buoyancy(scenario) -> tuple[float, tuple[float, float, float], list[float] | None]:
    """(|g_eff|, unit vector, per-material buoyancy factors or None).

    Buoyancy of a fully submerged grain is −ρf V g. If every material has the same density ρ the whole
    effect is a reduced gravity g (1 − ρf/ρ) (exact: inertia keeps the true mass). Otherwise gravity stays
    g and each material gets an extra force +ρf/ρ_k · m g (returned as factors ρf/ρ_k)."""
    g = np.asarray(scenario.simulation.gravity, float)
    mag = float(np.linalg.norm(g))
    unit = tuple(float(x) for x in (g / mag)) if mag > 0 else (0.0, 0.0, -1.0)
    if scenario.fluid is None or mag == 0:
        return mag, unit, None
    rho_f = scenario.fluid.density
    dens = {m.density for m in scenario.materials}
    if len(dens) == 1:
        rho = dens.pop()
        return mag * (1.0 - rho_f / rho), unit, None
    return mag, unit, [rho_f / m.density for m in scenario.materials]


def final_dump_commands(dump_name: str) -> list[str]:
    """The last commands of every peer script: dump the final state in the columns that
    :func:`gravelbed.io.dump.read_lammps_dump` reads back, then print the marker that tells the
    driver the run completed (a crash or early exit never prints it)."""
    return [
        f"write_dump all custom {dump_name} id type x y z vx vy vz omegax omegay omegaz radius mass",
        'print "GRAVELBED_DONE"',
    ]


def script_files(lines: list[str], engine: str, side_files: dict) -> dict:
    """The ``files`` dict :func:`.driver.run_peer` expects: the script ``lines`` ended by the final dump,
    named ``in.ENGINE`` with its dump ``final.dump`` and log ``log.ENGINE``."""
    dump_name = "final.dump"
    return {
        "script": "\n".join(lines + final_dump_commands(dump_name)) + "\n",
        "script_name": f"in.{engine}",
        "dump_name": dump_name,
        "log_name": f"log.{engine}",
        "side_files": side_files,
    }
