"""Scenarios of the validation cases, generated in code (paper section 3.1, Cases 1 and 2).

Case-1 (McGeary 1961): a binary mixture of coarse spheres D = 10 mm and fine spheres d = 1.4 mm
(d/D = 0.14, the paper's Figure 6; its text says "d = 0.14 mm", which would be d/D = 0.014 and contradicts
the stated ratio) in a vertical cylinder, vibrated with amplitude 1 mm and period 0.06 s as in the paper.
As in McGeary's experiments the coarse skeleton is packed first and the fines are fed from above and
vibrated into it (d/D = 0.14 is below the 0.155 throat ratio of a sphere packing, so they can pass).
:func:`mcgeary_scenario` builds one mixture from a fine volume fraction; :func:`mcgeary_fractions` gives
the 13 mixtures (the paper's count; its fractions are only shown in its Figure 6c and are not known here).

The small scale (``scale="small"``, the default) is about 73 coarse grains in a cylinder of diameter 4.5 D
(radius 22.5 mm, coarse bed about 4 D high), far from the paper's 0.18 m x 0.5 m cylinder (about 15 000
coarse grains, with fines in the millions): 13 mixtures up to a fine fraction of 0.30 took 6.5 min
on two cores with 0.15 s of final settling (session 2); with the default of up to 1 s now the f = 0.273
mixture takes 143 s. ``scale="paper"`` builds the paper's
geometry (days of CPU here).

Case-2 (Navaratnam et al. 2018): uniform 8 mm gravel in water: the shipped example
``examples/case2_navaratnam_flume_small.toml`` (a 12 x 12 cm window of the 78.1 x 32.9 cm flume), compared
in :mod:`gravelbed.workflows.validation.navaratnam`.

:func:`validate_mcgeary` is the case: run (or reuse, by scenario fingerprint) the mixtures and score their
interior porosity, one coarse diameter D away from the side wall, the floor and the bed surface, against
McGeary's stated values (the single-size packing and the binary limit). McGeary's values are bulk values
of containers wide enough (>= about 10 shot diameters) for the wall layer to be negligible, while the small
simulated cylinder is 4.5 D across, where the wall layer would dominate. The porosity up to the surface
(which keeps fines left above the coarse skeleton, but also the half-empty rough top layer) and the
whole-container value are reported alongside.

All lengths in metres, masses in kg.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ...scenario import Scenario
from ..stages import run_or_reuse
from ._shared import CaseResult, figure, md_table, write_csv, write_png
from .references import ReferenceMissing, load_reference, provenance_md, score_table

__all__ = [
    "MCGEARY_COARSE_D",
    "MCGEARY_FINE_D",
    "MCGEARY_SCALES",
    "MCGEARY_PROTOCOLS",
    "mcgeary_fractions",
    "mcgeary_scenario",
    "validate_mcgeary",
]

MCGEARY_COARSE_D = 0.010
MCGEARY_FINE_D = 0.0014
#: density of Table 1 (kg/m3); one density for both sizes, so mass fractions equal volume fractions
_DENSITY = 2350.0

#: geometry per scale: cylinder radius (m), coarse bed height (m, at an assumed porosity of 0.40)
MCGEARY_SCALES: dict[str, dict[str, float]] = {
    "small": {"radius": 0.0225, "coarse_bed_height": 0.040},
    "paper": {"radius": 0.09, "coarse_bed_height": 0.50},
}


#: vibration protocols (amplitude m, period s, number of periods). ``paper``: Bui et al.'s 1 mm / 0.06 s
#: (peak acceleration A(2π/T)² = 1.1 g), 3 periods. ``mcgeary``: McGeary's frequency and acceleration,
#: about 250 cycles/s at 5-10 g (the reference's ``experiment`` field): T = 4 ms and 7.5 g, so
#: A = 7.5 g / (2π·250 Hz)² = 29.8 µm, for 100 periods (0.4 s; McGeary vibrated until the volume stopped
#: changing, which is not known in time here). Friction is not part of a protocol (``friction``).
MCGEARY_PROTOCOLS: dict[str, dict[str, float]] = {
    "paper": {"amplitude": 0.001, "period": 0.06, "periods": 3},
    "mcgeary": {"amplitude": 7.5 * 9.81 / (2 * math.pi * 250.0) ** 2, "period": 0.004, "periods": 100},
}


def mcgeary_fractions(n: int = 13, f_max: float = 0.30, include=(0.273,)) -> list[float]:
    """``n`` fine volume fractions from 0 to ``f_max``: an even grid, with every value of ``include``
    (fractions at which a reference value exists) put in place of its nearest grid point."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 2:
        raise ValueError(f"n: {n!r} must be an integer >= 2")
    if not 0.0 < f_max < 1.0:
        raise ValueError(f"f_max: {f_max} must be in (0, 1)")
    grid = [f_max * i / (n - 1) for i in range(n)]
    for f in include:
        if 0.0 < f <= f_max:
            k = min(range(1, n), key=lambda i: abs(grid[i] - f))
            grid[k] = float(f)
    return sorted(round(g, 6) for g in grid)


def mcgeary_scenario(
    fine_fraction: float,
    scale: str = "small",
    seed: int = 1,
    vibration_periods: int = 3,
    friction: float = 0.35,
    final_settle: float = 1.0,
    vibration_amplitude: float = 0.001,
    vibration_period: float = 0.06,
) -> Scenario:
    """One Case-1 mixture: coarse D = 10 mm packed in a cylinder, then fines d = 1.4 mm (volume fraction
    ``fine_fraction`` of all solid) fed from above, vibrated along z (amplitude ``vibration_amplitude`` m,
    period ``vibration_period`` s, ``vibration_periods`` periods; default the paper's 1 mm / 0.06 s, see
    :data:`MCGEARY_PROTOCOLS`) and settled until at rest (the default settle criterion), at most
    ``final_settle`` s. ``friction`` is the grain-grain friction coefficient (Table 1: 0.35)."""
    if not 0.0 <= fine_fraction < 1.0:
        raise ValueError(f"fine_fraction: {fine_fraction} must be in [0, 1)")
    if scale not in MCGEARY_SCALES:
        raise ValueError(f"scale: {scale!r} is not allowed (allowed: {', '.join(MCGEARY_SCALES)})")
    if isinstance(vibration_periods, bool) or not isinstance(vibration_periods, int) or vibration_periods < 0:
        raise ValueError(f"vibration_periods: {vibration_periods!r} must be an integer >= 0")
    if not 0.0 < vibration_amplitude <= 0.01:
        raise ValueError(f"vibration_amplitude: {vibration_amplitude} must be in (0, 0.01] m")
    if not 0.0 < vibration_period <= 10.0:
        raise ValueError(f"vibration_period: {vibration_period} must be in (0, 10] s")
    geo = MCGEARY_SCALES[scale]
    radius, h_coarse = geo["radius"], geo["coarse_bed_height"]
    area = math.pi * radius**2
    coarse_mass = h_coarse * area * (1.0 - 0.40) * _DENSITY
    fine_mass = coarse_mass * fine_fraction / (1.0 - fine_fraction)
    # room above the bed for the feed: the fines' loose volume (porosity 0.45) plus one coarse layer
    fine_height = fine_mass / _DENSITY / (1.0 - 0.45) / area
    feed_lo = h_coarse + fine_height + 2 * MCGEARY_COARSE_D
    feed_hi = feed_lo + max(fine_height, 3 * MCGEARY_COARSE_D)
    height = feed_hi + 1e-3
    stages: list[dict] = [
        {
            "type": "insert",
            "name": "coarse",
            "gsd": {"kind": "uniform", "d": MCGEARY_COARSE_D},
            "bed_height": h_coarse,
            "assumed_porosity": 0.40,
            "region": {"kind": "slab", "z_lo": 0.0, "z_hi": height},
        },
        {"type": "settle", "name": "settle coarse", "max_time": 0.5, "min_time": 0.1},
    ]
    if fine_fraction > 0:
        stages += [
            {
                "type": "insert",
                "name": "fines",
                "gsd": {"kind": "uniform", "d": MCGEARY_FINE_D},
                "mass": fine_mass,
                "region": {"kind": "slab", "z_lo": feed_lo, "z_hi": feed_hi},
                "mode": "rate",
                "duration": 0.1,
            },
            {"type": "settle", "name": "settle fines", "max_time": 0.15, "min_time": 0.05},
        ]
    if vibration_periods > 0:
        stages.append(
            {
                "type": "vibrate",
                "name": "vibrate",
                "amplitude": vibration_amplitude,
                "period": vibration_period,
                "axis": "z",
                "duration": vibration_period * vibration_periods,
            }
        )
    if not final_settle > 0:
        raise ValueError(f"final_settle: {final_settle} must be > 0 s")
    stages.append({"type": "settle", "name": "final settle", "max_time": final_settle, "min_time": 0.05})
    data = {
        "simulation": {
            "seed": seed,
            # 0.2 T_R (the scenario's upper limit) instead of the default 0.15: the fines set the step
            "rayleigh_fraction": 0.2,
            # soft (E 5 MPa) fines squeezed under 10 mm grains overlap by up to ~their radius (scenario.py)
            "max_overlap_fraction": 1.0,
        },
        "materials": [{"name": "sphere", "friction": friction}],
        "container": {"kind": "cylinder", "radius": radius, "height": height, "open_top": True},
        "stages": stages,
        "output": {"snapshot": "snapshot.h5", "checkpoint_interval": 60.0},
    }
    return Scenario.from_dict(data, source=f"mcgeary_scenario(fine_fraction={fine_fraction}, scale={scale})")


# ------------------------------------------------------------------------------------ the case


def _mcgeary_measures(snap, d_coarse: float) -> dict[str, float]:
    from ...analysis.slabs import bulk_porosity

    interior = bulk_porosity(snap, wall_margin=d_coarse, bottom_margin=d_coarse, top_margin=d_coarse)
    to_surface = bulk_porosity(snap, wall_margin=d_coarse, bottom_margin=d_coarse, top_margin=0.0)
    whole = bulk_porosity(snap, wall_margin=0.0, bottom_margin=0.0, top_margin=0.0)
    return {
        "porosity": interior["porosity"],
        "porosity_to_surface": to_surface["porosity"],
        "porosity_container": whole["porosity"],
        "bed_height": interior["z_surface"],
    }


def _rotational(snap) -> np.ndarray:
    """Per-grain I ω² (solid spheres, I = 0.4 m r²): twice the rotational kinetic energy (J)."""
    return 0.4 * snap.masses * snap.radii**2 * (snap.angular_velocities**2).sum(axis=1)


def validate_mcgeary(
    report: Path,
    search: Sequence[Path] = (),
    fractions: Sequence[float] | None = None,
    scale: str = "small",
    friction: float = 0.35,
    vibration_periods: int = 3,
    final_settle: float = 1.0,
    vibration_amplitude: float = 0.001,
    vibration_period: float = 0.06,
    progress_factory: Callable | None = None,
    log=print,
    reference_directory: Path | None = None,
) -> CaseResult:
    """Case-1: run (or reuse) the mixtures, measure their porosity, score against McGeary's values."""
    paper = MCGEARY_PROTOCOLS["paper"]  # run folders of the paper's vibration keep their short names

    ref = load_reference("mcgeary", reference_directory)
    table = ref.require_table()
    fr = list(fractions) if fractions is not None else mcgeary_fractions()
    rows = []
    runs = report / "runs" / "mcgeary"
    for i, f in enumerate(fr):
        scn = mcgeary_scenario(
            f,
            scale=scale,
            friction=friction,
            vibration_periods=vibration_periods,
            final_settle=final_settle,
            vibration_amplitude=vibration_amplitude,
            vibration_period=vibration_period,
        )
        tag = f"f{f:.3f}_{scale}_mu{friction:g}_v{vibration_periods}" + (
            "" if final_settle == 1.0 else f"_s{final_settle:g}"
        )
        if (vibration_amplitude, vibration_period) != (paper["amplitude"], paper["period"]):
            tag += f"_A{vibration_amplitude * 1e6:.3g}um_T{vibration_period * 1e3:.3g}ms"
        log(f"[{i + 1}/{len(fr)}] McGeary mixture, fine fraction {f:.3f}")
        prog = progress_factory() if progress_factory else None
        t0 = time.monotonic()
        snap, path, reused = run_or_reuse(scn, runs / tag, search, prog, log)
        log(f"    {len(snap)} grains, {time.monotonic() - t0:.0f} s" + (" (reused)" if reused else ""))
        fine = snap.radii * 2 < 0.5 * (MCGEARY_COARSE_D + MCGEARY_FINE_D)
        vf = float(np.sum(snap.radii[fine] ** 3) / np.sum(snap.radii**3))
        row = {"fine_fraction": f, "fine_fraction_actual": vf, "n_coarse": int((~fine).sum())}
        row["n_fine"] = int(fine.sum())
        speed = np.linalg.norm(snap.velocities, axis=1)
        # how settled the run ended: median speed of the fines (m/s), 0 when there are none
        row["fine_speed_median"] = float(np.median(speed[fine])) if fine.any() else 0.0
        # the default settle criterion on the final state (SettleStage.thresholds): did the run end at rest?
        row["rms_speed"] = float(np.sqrt(np.mean(speed**2))) if len(speed) else 0.0
        ke = 0.5 * float((snap.masses * speed**2 + _rotational(snap)).sum()) / max(len(snap), 1)
        mean_mass = float(np.mean(snap.masses)) if len(snap) else 0.0
        row["at_rest"] = scn.stages[-1].at_rest(mean_mass, ke, row["rms_speed"])
        row.update(_mcgeary_measures(snap, MCGEARY_COARSE_D))
        row["snapshot"] = str(path)
        row["reused"] = reused
        rows.append(row)
    sim = pd.DataFrame(rows)
    ref_f = table["fine_fraction"].to_numpy(float)
    ref_n = table["porosity"].to_numpy(float)
    sim["reference_porosity"] = np.nan
    matched_sim, matched_ref = [], []
    for f, n in zip(ref_f, ref_n, strict=True):
        k = np.flatnonzero(np.isclose(sim["fine_fraction"].to_numpy(float), f, atol=1e-6))
        if k.size:
            sim.loc[k[0], "reference_porosity"] = n
            matched_sim.append(float(sim.loc[k[0], "porosity"]))
            matched_ref.append(n)
    files = []
    p_csv = report / "mcgeary.csv"
    write_csv(sim, p_csv)
    files.append(p_csv)
    if not matched_ref:
        raise ReferenceMissing(
            "mcgeary: none of the simulated fine fractions matches a reference fraction "
            f"({', '.join(f'{f:g}' for f in ref_f)}); include them in --fractions"
        )
    sc = score_table(
        [
            {
                "case": "mcgeary",
                "label": "bulk porosity vs fine fraction (stated values)",
                "sim": matched_sim,
                "ref": matched_ref,
                "paper": "Case-1 McGeary",
                "paper_n": "13 (Fig. 6c)",
            }
        ]
    )
    fig, (a0, a1) = figure(2)
    x = sim["fine_fraction"]
    a0.plot(x, sim["porosity"], "D-", color="#8b008b", ms=4, label="gravelbed: interior (compared)")
    a0.plot(x, sim["porosity_to_surface"], "s:", color="#1f77b4", ms=3, label="gravelbed: up to the surface")
    a0.plot(x, sim["porosity_container"], "^:", color="#2ca02c", ms=3, label="gravelbed: whole container")
    a0.plot(ref_f, ref_n, "o", color="k", ms=7, mfc="none", label="McGeary (1961), stated values")
    a0.set_xlabel("fine volume fraction")
    a0.set_ylabel("porosity")
    a0.set_title(f"Case-1, d/D = 0.14 ({scale} scale)")
    a0.legend(fontsize=7)
    from ...plots.parity import parity_axes

    parity_axes(a1, matched_sim, matched_ref, "McGeary points")
    p_png = report / "mcgeary.png"
    write_png(fig, p_png)
    files.append(p_png)
    show = sim[
        [
            "fine_fraction",
            "n_coarse",
            "n_fine",
            "porosity",
            "porosity_to_surface",
            "porosity_container",
            "fine_speed_median",
            "rms_speed",
            "at_rest",
        ]
    ].copy()
    show["McGeary"] = sim["reference_porosity"]
    md = "\n\n".join(
        [
            "## Case-1: McGeary (1961) binary packing, d/D = 0.14",
            provenance_md(ref),
            f"Simulation: {len(fr)} mixtures, scale `{scale}`, friction {friction:g}, vibration "
            f"{vibration_amplitude * 1e3:.4g} mm / {vibration_period:g} s for {vibration_periods} periods "
            f"(peak {vibration_amplitude * (2 * np.pi / vibration_period) ** 2 / 9.81:.2g} g), "
            "final settling "
            f"at most {final_settle:g} s (`gravelbed.validation_cases.mcgeary_scenario`). "
            "`porosity` = interior, one D from the side wall, the floor and the surface (the compared "
            "value); `porosity_to_surface` = the same up to the surface; `porosity_container` = whole bed; "
            "`fine_speed_median` = median speed of the fines at the end (m/s; mm/s or more: not at rest); "
            "`rms_speed` = rms speed of all grains (m/s); `at_rest` = the default settle criterion holds "
            "at the end (else the final settling reached its longest time).",
            md_table(show),
            md_table(sc.drop(columns=["case"])),
            "R is not given for fewer than 3 points (it is ±1 by construction). Figure: `mcgeary.png`.",
        ]
    )
    return CaseResult("mcgeary", sc, md, files)
