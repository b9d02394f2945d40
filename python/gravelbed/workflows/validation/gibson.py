"""Cases 3 and 4 of the validation (Bui et al. 2019, section 3.3): fine fraction against depth after
infiltration in the bridging and the percolation regime (Gibson et al. 2009, Sedimentology 56:661-676). No
measured values could be verified; the simulated profiles, the regime signature and the paper's own DEM
values are reported. Measured: fine fraction (volume = mass, one density) of 10 equal horizontal slabs from
the floor to the bed surface (Bui et al. reduced their profiles to 10 points); fines = grains finer than
2 mm. The scenarios are the shipped examples ``examples/case3_bridging_small.toml`` and
``examples/case4_percolation_small.toml``, run or reused by scenario fingerprint.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ..stages import run_or_reuse
from ._shared import CaseResult, figure, md_table, write_csv, write_png
from .references import PAPER_SCORES, ReferenceMissing, load_reference, provenance_md

__all__ = ["FINES_MM", "GIBSON_SCENARIOS", "validate_gibson"]

#: grains finer than this are fines in the Gibson comparison (mm; sand/gravel boundary)
FINES_MM = 2.0
#: scenario files of the Gibson cases (helper D's examples), keyed by regime
GIBSON_SCENARIOS = {
    "bridging": "case3_bridging_small.toml",
    "percolation": "case4_percolation_small.toml",
}


def _gibson_profile(snap, slabs: int = 10) -> pd.DataFrame:
    from ...analysis.slabs import slab_profile

    prof = slab_profile(snap, slabs=slabs, fines_mm=FINES_MM)
    z_s = prof.attrs["gravelbed"]["geometry"]["z_surface"]
    prof["depth"] = z_s - prof["location"]
    return prof[["slab", "z_lo", "z_hi", "location", "depth", "porosity", "fine"]]


def _regime_signature(prof: pd.DataFrame) -> dict[str, float | str]:
    fine = prof["fine"].to_numpy(float)
    n = len(fine)
    top, bottom = float(fine[-1]), float(fine[0])
    upper, lower = float(np.nanmean(fine[n // 2 :])), float(np.nanmean(fine[: n // 2]))
    kind = "surface clogging (bridging)" if upper > lower else "filled from the bottom (percolation)"
    k = int(np.nanargmax(fine))
    return {
        "max_slab": float(fine[k]),
        "max_slab_depth": float(prof["depth"].iloc[k]),
        "top_slab": top,
        "bottom_slab": bottom,
        "upper_half_mean": upper,
        "lower_half_mean": lower,
        "sublayer_mean": float(np.nanmean(fine[:-1])),
        "signature": kind,
    }


def validate_gibson(
    report: Path,
    examples: Path,
    search: Sequence[Path] = (),
    progress_factory: Callable | None = None,
    log=print,
    reference_directory: Path | None = None,
) -> CaseResult:
    """Cases 3 and 4: fine-fraction profiles of the bridging and percolation runs (run or reused)."""
    from ...scenario import load_scenario

    ref = load_reference("gibson", reference_directory)
    pdem = ref.meta.get("paper_dem", {})
    files: list[Path] = []
    sig_rows = []
    profiles = {}
    for regime, name in GIBSON_SCENARIOS.items():
        scn_path = examples / name
        if not scn_path.is_file():
            raise ReferenceMissing(f"gibson: scenario {scn_path} not found (give --examples DIR)")
        scn = load_scenario(scn_path)
        prog = progress_factory() if progress_factory else None
        log(f"Gibson {regime}: {scn_path}")
        snap, path, _ = run_or_reuse(scn, report / "runs" / f"gibson_{regime}", search, prog, log)
        prof = _gibson_profile(snap)
        profiles[regime] = prof
        p_csv = report / f"gibson_{regime}.csv"
        write_csv(prof, p_csv)
        files.append(p_csv)
        sig = _regime_signature(prof)
        sig_rows.append({"regime": regime, "snapshot": str(path), **sig})
    sig = pd.DataFrame(sig_rows)
    paper_vals = pd.DataFrame(
        [
            {
                "quantity": "bridging: highest fine fraction (in the top layer)",
                "gravelbed": float(sig.loc[sig.regime == "bridging", "max_slab"].iloc[0]),
                "Bui et al. DEM": pdem.get("bridging_top_layer_fine_fraction", float("nan")),
            },
            {
                "quantity": "percolation: sublayer mean fine fraction",
                "gravelbed": float(sig.loc[sig.regime == "percolation", "sublayer_mean"].iloc[0]),
                "Bui et al. DEM": pdem.get("percolation_sublayer_mean_fine_fraction", float("nan")),
            },
            {
                "quantity": "percolation: surface-layer fine fraction",
                "gravelbed": float(sig.loc[sig.regime == "percolation", "top_slab"].iloc[0]),
                "Bui et al. DEM": pdem.get("percolation_surface_layer_mean_fine_fraction", float("nan")),
            },
        ]
    )
    p_sig = report / "gibson_signature.csv"
    write_csv(sig, p_sig)
    files.append(p_sig)
    fig, axes = figure(2)
    for ax, (regime, prof) in zip(axes, profiles.items(), strict=True):
        ax.plot(prof["fine"], prof["depth"], "D-", color="#8b008b", ms=4, label="gravelbed (10 slabs)")
        ax.invert_yaxis()
        ax.set_xlabel("fine fraction (< 2 mm, by volume)")
        ax.set_ylabel("depth below the bed surface (m)")
        ax.set_title(f"{regime} (measured profile not available)")
        ax.legend(fontsize=7)
    p_png = report / "gibson.png"
    write_png(fig, p_png)
    files.append(p_png)
    table4 = pd.DataFrame(
        [{"paper case": k, **v} for k, v in PAPER_SCORES.items() if k.startswith(("Case-3", "Case-4"))]
    )
    md = "\n\n".join(
        [
            "## Cases 3 and 4: Gibson et al. (2009) infiltration, bridging and percolation",
            provenance_md(ref),
            "Regime signature of the simulated profiles (fine fraction of 10 slabs, floor to surface):",
            md_table(sig.drop(columns=["snapshot"])),
            "Against the paper's own DEM values (Bui et al. section 3.3; not measurements; 'surface layer' "
            "taken as the top slab, 'sublayer' as the other nine; depths in m below the surface):",
            md_table(paper_vals),
            "The paper's Table 4 (its DEM vs Gibson's measurements) cannot be recomputed without the "
            "measured profiles:",
            md_table(table4),
            "Profiles: `gibson_bridging.csv`, `gibson_percolation.csv`; figure: `gibson.png`.",
        ]
    )
    empty = pd.DataFrame(columns=["case", "comparison", "n", "R", "RMSE", "MAE"])
    return CaseResult("gibson", empty, md, files)
