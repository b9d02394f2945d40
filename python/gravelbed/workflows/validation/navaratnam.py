"""Case-2 of the validation (Bui et al. 2019, section 3.2): bulk porosity of uniform 8 mm gravel in water
against Run 1 of Navaratnam et al. (2018, Water 10:561) as quoted by Bui et al.; the simulated
porosity-vs-depth profile (20 slabs) is reported too (the measured profiles exist only in figures and are not
shipped). Measured: interior bulk porosity, margins 2 x d50 from the walls, the floor and the surface (the
flume is 41 D wide, the simulated window 7.5 D). The scenario is the shipped example
``examples/case2_navaratnam_flume_small.toml``, run or reused by scenario fingerprint.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import pandas as pd

from ..stages import run_or_reuse
from ._shared import CaseResult, figure, md_table, write_csv, write_png
from .references import ReferenceMissing, load_reference, provenance_md, score_table

__all__ = ["NAVARATNAM_SCENARIO", "validate_navaratnam"]

NAVARATNAM_SCENARIO = "case2_navaratnam_flume_small.toml"


def validate_navaratnam(
    report: Path,
    examples: Path,
    search: Sequence[Path] = (),
    progress_factory: Callable | None = None,
    log=print,
    reference_directory: Path | None = None,
) -> CaseResult:
    """Case-2: run (or reuse) the small flume window; bulk porosity against Run 1, profile reported."""
    from ...analysis.slabs import bulk_porosity, slab_profile
    from ...scenario import load_scenario

    ref = load_reference("navaratnam", reference_directory)
    table = ref.require_table()
    scn = load_scenario(examples / NAVARATNAM_SCENARIO)
    prog = progress_factory() if progress_factory else None
    snap, path, _ = run_or_reuse(scn, report / "runs" / "navaratnam", search, prog, log)
    bulk = bulk_porosity(snap)
    whole = bulk_porosity(snap, wall_margin=0.0, bottom_margin=0.0, top_margin=0.0)
    prof = slab_profile(snap, slabs=20)
    prof["depth"] = bulk["z_surface"] - prof["location"]
    files = []
    p_csv = report / "navaratnam_profile.csv"
    write_csv(prof[["z_lo", "z_hi", "location", "depth", "porosity"]], p_csv)
    files.append(p_csv)
    run1 = table[(table["run"] == "run1") & (table["quantity"] == "bulk")]
    if run1.empty:
        raise ReferenceMissing("navaratnam: the reference table has no bulk value of run1")
    measured = float(run1["porosity"].iloc[0])
    paper_dem = ref.meta.get("paper_dem", {}).get("bulk_porosity")
    sc = score_table(
        [
            {
                "case": "navaratnam",
                "label": "bulk porosity, Run 1",
                "sim": [bulk["porosity"]],
                "ref": [measured],
                "paper": "Case-2 Navaratnam Run 1",
                "paper_n": "depth profile (Fig. 7b)",
            }
        ]
    )
    fig, (a0, a1) = figure(2)
    a0.plot(prof["porosity"], prof["depth"], "D-", color="#8b008b", ms=3, label="gravelbed (20 slabs)")
    a0.axvline(measured, color="k", ls="--", label=f"Run 1 bulk, measured ({measured:g})")
    if paper_dem is not None:
        a0.axvline(paper_dem, color="#d62728", ls=":", label=f"Bui et al. DEM bulk ({paper_dem:g})")
    a0.invert_yaxis()
    a0.set_xlabel("porosity")
    a0.set_ylabel("depth below the bed surface (m)")
    a0.set_title("Case-2, uniform 8 mm gravel (measured profile not available)")
    a0.legend(fontsize=7)
    from ...plots.parity import parity_axes

    parity_axes(a1, [bulk["porosity"]], [measured], "bulk, Run 1")
    p_png = report / "navaratnam.png"
    write_png(fig, p_png)
    files.append(p_png)
    summary = pd.DataFrame(
        [
            {
                "quantity": "bulk porosity",
                "gravelbed interior": bulk["porosity"],
                "gravelbed whole bed": whole["porosity"],
                "measured Run 1": measured,
                "Bui et al. DEM": paper_dem if paper_dem is not None else float("nan"),
                "grains": len(snap),
            }
        ]
    )
    md = "\n\n".join(
        [
            "## Case-2: Navaratnam et al. (2018) uniform gravel flume",
            provenance_md(ref),
            f"Simulation: `examples/{NAVARATNAM_SCENARIO}` (snapshot `{path}`). Interior = margins of "
            "2 x d50 from the walls, the floor and the surface.",
            md_table(summary),
            md_table(sc.drop(columns=["case"])),
            "The paper's Run 1/Run 2 scores compare depth profiles, ours one bulk value (n = 1, so R is "
            "undefined). Profile: `navaratnam_profile.csv`; figure: `navaratnam.png`.",
        ]
    )
    return CaseResult("navaratnam", sc, md, files)
