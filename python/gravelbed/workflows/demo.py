"""``gravelbed demo``: pack a small poured gravel bed in water, print its porosity and draw it.

About 2500 log-normal gravel grains (geometric mean 6 mm, σg = 1.25, truncated at 2σg: 3.8–9.4 mm) with the
paper's Table-1 materials are dropped in water (buoyancy and drag) into a 7 × 7 cm box and settle. The
interior porosity is measured in a box one largest-grain diameter away from the walls, the floor and the
bed surface (volume of the spheres clipped to that box / its volume; :func:`measure_porosity`). Takes about
15 s on 2 cores (11–13 s measured). Writes ``scenario.toml``, ``snapshot.h5``, the checkpoint and ``demo.png``
into the output folder and names every file it wrote.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..progress import Progress
from .demo_scenario import DEMO_GRAINS, DEMO_SCENARIO

__all__ = ["DEMO_GRAINS", "DEMO_SCENARIO", "measure_porosity", "planar_porosity_profile", "draw", "run_demo"]


def measure_porosity(snap, margin: float) -> float:
    """Interior porosity ``margin`` from the side walls, the floor and the bed surface: the exact
    :func:`gravelbed.analysis.slabs.bulk_porosity` when that module is present, else the simpler
    :func:`gravelbed.analysis.bed.interior_porosity` (top of the highest grain as the surface). Raises
    ValueError when the bed is too small for that margin."""
    try:
        from ..analysis.slabs import bulk_porosity
    except ImportError:
        bulk_porosity = None
    if bulk_porosity is not None:
        r = bulk_porosity(snap, wall_margin=margin, top_margin=margin, bottom_margin=margin)
        return float(r["porosity"])
    from ..analysis.bed import interior_porosity

    return interior_porosity(snap, margin=margin)


def planar_porosity_profile(snap, z: np.ndarray) -> np.ndarray:
    """Porosity of horizontal planes at heights z: 1 − Σ π(r² − (z − z_c)²) / A over cut spheres."""
    zc = snap.positions[:, 2]
    r = snap.radii
    a = snap.container.cross_section_area()
    out = np.empty(len(z))
    for k, zz in enumerate(z):
        h2 = r**2 - (zz - zc) ** 2
        out[k] = 1.0 - math.pi * h2[h2 > 0].sum() / a
    return out


def draw(snap, path: Path, porosity: float | None = None) -> None:
    """Side view (x–z in mm, grains as discs shaded by their distance from the viewer, with its colour
    bar), the grain-size curve of the grains as an inset, and the planar porosity profile."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    from ..analysis.bed import bed_top

    mm = 1000.0
    p, r = snap.positions * mm, snap.radii * mm
    lo, hi = (np.asarray(b) * mm for b in snap.container.bounds())
    top = bed_top(snap) * mm
    fig, (ax, ax2) = plt.subplots(
        1, 2, figsize=(9, 6), gridspec_kw={"width_ratios": [1.6, 1]}, constrained_layout=True
    )
    order = np.argsort(-p[:, 1])  # far grains first, near ones painted over them
    y_far = p[order, 1] - lo[1]
    patches = [Circle((p[i, 0], p[i, 2]), r[i]) for i in order]
    pc = PatchCollection(patches, cmap="copper_r", edgecolor="k", linewidth=0.2)
    pc.set_array(y_far)
    pc.set_clim(0.0, float(hi[1] - lo[1]))
    ax.add_collection(pc)
    cb = fig.colorbar(pc, ax=ax, shrink=0.6, pad=0.01)
    cb.set_label("distance from the viewer, y (mm)")
    ax.set_xlim(lo[0], hi[0])
    z_top = max(top, lo[2] + 1.0)
    ax.set_ylim(lo[2], lo[2] + 1.5 * (z_top - lo[2]))  # room above the bed for the grain-size inset
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("z (mm)")
    title = f"{len(snap)} grains, side view"
    if porosity is not None:
        title += f" — interior porosity {porosity:.3f}"
    ax.set_title(title)
    # the grain-size curve of the bed (by mass), an inset above the bed
    d = np.sort(2.0 * r)
    m = np.cumsum(d**3) / np.sum(d**3)
    ins = ax.inset_axes([0.30, 0.80, 0.55, 0.15])  # above the bed surface (at 2/3 of the height)
    ins.semilogx(d, 100 * m, color="C0", lw=1.2)
    ins.set_xlabel("d (mm)", fontsize=8, labelpad=1)
    ins.set_ylabel("% finer", fontsize=8, labelpad=1)
    ins.set_ylim(0, 100)
    ins.tick_params(which="both", labelsize=7)
    ins.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda x, _: f"{x:g}"))
    ins.xaxis.set_minor_formatter(
        matplotlib.ticker.FuncFormatter(lambda x, _: f"{x:g}" if x in (4, 6, 8) else "")
    )
    ins.grid(alpha=0.3, which="both")
    ins.set_title("grain sizes (by mass)", fontsize=8, pad=2)
    z = np.linspace(lo[2], top, 300)
    ax2.plot(planar_porosity_profile(snap, z / mm), z, lw=1)
    if porosity is not None:
        ax2.axvline(porosity, color="C3", ls="--", lw=1, label=f"interior {porosity:.3f}")
        ax2.legend(loc="upper right")
    ax2.set_xlim(0, 1)
    ax2.set_ylim(ax.get_ylim())
    ax2.set_xlabel("planar porosity")
    ax2.set_ylabel("z (mm)")
    ax2.set_title("porosity of horizontal planes")
    from ..plots.save import save_figure

    save_figure(fig, path, dpi=120, bbox_inches=None)


def run_demo(
    outdir: str | Path,
    threads: int | None = None,
    grains: int | None = None,
    progress: Progress | None = None,
    log: Callable[[str], None] = print,
):
    """Pack the demo bed in ``outdir``, draw it and return ``(snapshot, interior porosity)``.

    Parameters
    ----------
    outdir : folder of the snapshot, the scenario and ``demo.png``
    threads : worker threads (default: the scenario's)
    grains : number of grains (default :data:`DEMO_GRAINS`)
    progress : progress sink of the packing (default: silent)
    log : receives the two lines the demo reports (what it pours; the porosity and the files written)
    """
    import time

    from ..engines import native
    from ..io.atomic import atomic_write_text
    from ..progress import NullProgress
    from ..scenario import Scenario

    out = Path(outdir)
    started = time.time() - 1.0  # file times have a coarse resolution on some file systems
    text = DEMO_SCENARIO if grains is None else _with_count(DEMO_SCENARIO, grains)
    scn = Scenario.from_toml_string(text, source="demo")
    if threads is not None:
        scn = scn.model_copy(update={"simulation": scn.simulation.model_copy(update={"threads": threads})})
    target = out / "scenario.toml"
    if target.exists() and not _is_demo_scenario(target):
        # a user's own scenario in the folder: the run below refuses foreign checkpoints and snapshots, but
        # this file was replaced before it got there
        raise ValueError(
            f"{target}: exists and is not a demo scenario; refusing to overwrite it (give -o another folder)"
        )
    out.mkdir(parents=True, exist_ok=True)  # only now: a refused grain count left an empty folder
    atomic_write_text(target, text)
    log(
        f"gravelbed demo: pouring {scn.stages[0].count} log-normal gravel grains into water "
        f"(dt = {scn.time_step():.3g} s) …"
    )
    snap = native.run(scn, out, progress=progress or NullProgress())
    phi = None
    for k in (1.0, 0.5, 0.25):  # one largest diameter from the boundaries, less for very small beds
        margin = k * float(snap.diameters.max())
        try:
            phi = measure_porosity(snap, margin)
            break
        except ValueError:
            continue
    if phi is None:
        raise ValueError(f"bed of {len(snap)} grains too thin to measure an interior porosity")
    draw(snap, out / "demo.png", porosity=phi)
    written = sorted(f for f in out.iterdir() if f.is_file() and f.stat().st_mtime >= started)
    log(
        f"interior porosity {phi:.4f} ({len(snap)} grains; box {margin * 1e3:.1f} mm from the walls, floor "
        f"and top)\nwrote {', '.join(str(f) for f in written)}"
    )
    return snap, phi


def _is_demo_scenario(path: Path) -> bool:
    """Whether ``path`` holds a scenario the demo wrote (its text, with any grain count)."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return False
    return _with_count(text, DEMO_GRAINS) == DEMO_SCENARIO


def _with_count(text: str, grains: int) -> str:
    """``text`` with its first ``count = N`` line's N replaced by ``grains``."""
    import re

    return re.sub(r"count = \d+", f"count = {grains}", text, count=1)
