"""One packing of the campaign: its scenario, its budget check, its run and its measurement.

Scale. Every point is packed at the design's reference D50 (8 mm by default, Table-1 gravel: ρ 2350 kg/m³,
E 5 MPa, ν 0.45, e 0.4). A packing of spheres under gravity depends on absolute size only through the
dimensionless groups, which the campaign holds fixed:

* Π_E = ρ g D50 / E — contact stiffness against the grains' weight (3.69e-5 at the reference);
* μ (the point's friction), e (restitution), ν (Poisson's ratio), shape of the GSD in D/D50;
* dt / T_R(d_min) = ``rayleigh_fraction`` (0.15);
* the protocol in units of D50 and t0 = sqrt(D50 / g): box and fill heights (× D_max), settle times and
  the settle speed (× sqrt(g D50)), vibration amplitude (× D50), peak acceleration (× g), cycles.

:func:`build_scenario` takes the D50 to build at; another D50 with E scaled by D50 / D50_ref gives the
same groups (``tests/test_campaign.py`` checks that porosity does not move beyond the seed scatter).

Box rule: a box ``lateral`` × ``lateral`` D_max wide, filled by random sequential insertion into the whole
container (``fill_height`` × bed depth) with the grains of a bed ``depth`` D_max deep at an assumed porosity
of 0.4; the grains fall, settle, and for the ``vibrated`` protocol the walls shake for a whole number of
cycles before a second settle. The measurement excludes the wall zone, the floor zone and the surface zone
(multiples of D_max, from the design's ``[box]``).
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ...grains.descriptors import PSI_EDGES, scale_free_descriptors
from ...grains.distributions import d_max as gsd_d_max
from ...grains.distributions import d_min as gsd_d_min
from ...grains.distributions import mean_grain_volume
from ...io.atomic import atomic_write, atomic_write_text
from .design import Design, Point
from .shapes import design_sample, point_gsd

__all__ = [
    "PackingTask",
    "build_scenario",
    "estimate_grains",
    "run_packing",
    "result_from_store",
    "measure",
    "PSI_EDGES",
    "dimensionless_groups",
]

G = 9.81
ASSUMED_POROSITY = 0.40


@dataclass(frozen=True)
class PackingTask:
    """Everything a worker needs to run one packing (picklable, no open files)."""

    packing_id: str
    point: dict
    replicate: int
    seed: int
    design: dict  # Design as JSON
    scenario: dict  # the scenario at the reference D50, as JSON
    fingerprint: str
    n_estimated: int
    folder: str
    threads: int
    store: str | None = None  # a results store (see ``store_result``): consulted first, filled after


def dimensionless_groups(design: Design, friction: float) -> dict:
    r = design.reference
    return {
        "pi_E": r.density * G * r.d50 / r.youngs_modulus,
        "friction": friction,
        "restitution": r.restitution,
        "poisson_ratio": r.poisson_ratio,
        "dt_over_TR": r.rayleigh_fraction,
    }


def build_scenario(
    design: Design, point: Point | dict, seed: int, curves: list | None = None, d50: float | None = None
):
    """The scenario of one packing at D50 ``d50`` (m; default the reference), groups held (module doc)."""
    from ...scenario import Scenario

    p = point.to_dict() if isinstance(point, Point) else point
    ref = design.reference
    d50 = ref.d50 if d50 is None else float(d50)
    k = d50 / ref.d50
    t0 = math.sqrt(d50 / G)
    gsd = point_gsd(p["kind"], p["params"], d50, curves)
    dmax = gsd_d_max(gsd)
    box, prot = design.box, design.protocol
    L = box.lateral * dmax
    depth = box.depth * dmax
    v = prot.settle_speed * math.sqrt(G * d50)
    mean_mass = ref.density * mean_grain_volume(gsd)
    settle = {
        "type": "settle",
        "max_time": prot.settle_max_time * t0,
        "min_time": prot.settle_min_time * t0,
        "rms_speed": v,
        "ke_per_particle": 0.5 * mean_mass * v * v,
    }
    stages = [
        {"type": "insert", "name": "fill", "gsd": gsd.model_dump(), "bed_height": depth},
        {**settle, "name": "settle"},
    ]
    if p["protocol"] == "vibrated":
        amp = prot.vibration_amplitude * d50
        omega = math.sqrt(prot.vibration_acceleration * G / amp)
        period = 2 * math.pi / omega
        stages += [
            {
                "type": "vibrate",
                "name": "vibrate",
                "amplitude": amp,
                "period": period,
                "axis": "z",
                "duration": prot.vibration_cycles * period,
            },
            {**settle, "name": "settle2"},
        ]
    container: dict = {"kind": "box", "size": [L, L, box.fill_height * depth], "open_top": True}
    if box.boundary == "periodic":
        container["periodic"] = ["x", "y"]
    data = {
        "simulation": {
            "seed": int(seed),
            "rayleigh_fraction": ref.rayleigh_fraction,
            "max_overlap_fraction": ref.max_overlap_fraction,
            "chunk_time": prot.chunk_time * t0,
        },
        "materials": [
            {
                "name": "grain",
                "density": ref.density,
                "youngs_modulus": ref.youngs_modulus * k,
                "poisson_ratio": ref.poisson_ratio,
                "restitution": ref.restitution,
                "friction": float(p["friction"]),
            }
        ],
        "container": container,
        "stages": stages,
        "output": {"checkpoint_interval": 30.0},
    }
    return Scenario.from_dict(data, source=p["point_id"])


def estimate_grains(scenario) -> int:
    """Expected grain count of the fill: bed volume · (1 − 0.4) / mean grain volume (the engine samples
    exactly this solid volume, see :func:`gravelbed.grains.distributions.sample_bed_height`)."""
    st = scenario.stages[0]
    area = scenario.container.cross_section_area()
    return int(round(st.bed_height * area * (1 - st.assumed_porosity) / mean_grain_volume(st.gsd)))


# ---------------------------------------------------------------------------------------------------------
# measurement


def _sample_of_grains(d_m: np.ndarray):
    """The packed grains as a mass-weighted sample (mm) in 1/16-φ classes."""
    from ...grains.sample import GrainSizeSample

    d = 1000.0 * np.asarray(d_m, dtype=float)
    lo, hi = float(d.min()), float(d.max())
    step = 2.0**0.0625
    n = max(1, math.ceil(math.log(hi / lo) / math.log(step) - 1e-9)) if hi > lo * 1.0000001 else 1
    edges = lo / math.sqrt(step) * step ** np.arange(n + 2)
    m = np.bincount(np.clip(np.searchsorted(edges, d, side="right") - 1, 0, n), weights=d**3, minlength=n + 1)
    return GrainSizeSample.from_class_masses(edges, m)


def gsd_descriptors(sample, d50_ref: float, nominal_d50_mm: float, d_min: float, d_max: float) -> dict:
    """Scale-free descriptors of a sample at the reference scale (:func:`scale_free_descriptors`), plus the
    packed D50 over the reference, D50 and the fraction finer than 2 mm in the user's mm, and D_max/D_min."""
    free = scale_free_descriptors(sample)
    d50 = sample.percentiles((50,))["D50"]
    out = {"d50_packed_over_ref": d50 / (1000.0 * d50_ref)}
    out.update({k: v for k, v in free.items() if not k.startswith("frac_psi")})
    # at the point's nominal D50: 2 mm in the user's units is 2 · d50/nominal mm here
    if math.isfinite(nominal_d50_mm) and nominal_d50_mm > 0:
        out["d50_mm"] = nominal_d50_mm * d50 / (1000.0 * d50_ref)
        out["fines_lt_2mm"] = float(sample.fraction_finer(2.0 * d50 / out["d50_mm"]))
    else:
        out["d50_mm"] = out["fines_lt_2mm"] = float("nan")
    out["dmax_dmin"] = d_max / d_min
    out.update({k: v for k, v in free.items() if k.startswith("frac_psi")})
    return out


def coordination(pos: np.ndarray, rad: np.ndarray, inside: np.ndarray, tol: float = 1e-9) -> float:
    """Mean number of grain–grain contacts (overlap > −tol · r) of the grains flagged ``inside``; each pair
    is searched between radius classes a factor 2 apart, so that fines do not make a large search ball."""
    from scipy.spatial import cKDTree

    n = len(rad)
    if n < 2 or not inside.any():
        return float("nan")
    cls = np.floor(np.log2(rad / rad.min()) + 1e-12).astype(int)
    counts = np.zeros(n, dtype=np.int64)
    groups = [np.nonzero(cls == c)[0] for c in np.unique(cls)]
    trees = [cKDTree(pos[g]) for g in groups]
    for a, ga in enumerate(groups):
        for b in range(a, len(groups)):
            gb = groups[b]
            reach = rad[ga].max() + rad[gb].max()
            sp = trees[a].sparse_distance_matrix(trees[b], reach, output_type="ndarray")
            i, j, dist = ga[sp["i"]], gb[sp["j"]], sp["v"]
            keep = dist < (rad[i] + rad[j]) * (1 + tol)
            if a == b:
                keep &= i < j
            i, j = i[keep], j[keep]
            np.add.at(counts, i, 1)
            np.add.at(counts, j, 1)
    return float(counts[inside].mean())


def measure(snapshot, design: Design, point: dict, d_max: float, d_min: float) -> tuple[dict, pd.DataFrame]:
    """Bulk interior porosity, slab spread, coordination and GSD descriptors of a packed bed, and its
    interior depth profile (slabs ½ D50 thick from the floor to the surface, wall zone excluded)."""
    from ...analysis.slabs import bulk_porosity, slab_profile

    box = design.box
    d50 = design.reference.d50
    wz = lateral_zone(design, d_max)
    b = bulk_porosity(
        snapshot, wall_margin=wz, bottom_margin=box.floor_zone * d_max, top_margin=box.surface_zone * d_max
    )
    n_slab = max(2, int((b["z_hi"] - b["z_lo"]) / (box.slab * d_max)))
    slabs = slab_profile(snapshot, edges=np.linspace(b["z_lo"], b["z_hi"], n_slab + 1), wall_margin=wz)
    pos = np.asarray(snapshot.positions, dtype=float)
    rad = np.asarray(snapshot.radii, dtype=float)
    c = snapshot.container
    inside = (pos[:, 2] > b["z_lo"]) & (pos[:, 2] < b["z_hi"])
    for ax in (0, 1):
        inside &= (pos[:, ax] > c.lo[ax] + wz) & (pos[:, ax] < c.hi[ax] - wz)
    res = {
        "porosity": b["porosity"],
        "porosity_slab_std": float(slabs["porosity"].std(ddof=1)),
        "n_slabs": n_slab,
        "coordination": coordination(pos, rad, inside),
        "n_interior": int(inside.sum()),
        "z_floor_m": float(b["z_lo"] - box.floor_zone * d_max),
        "z_surface_m": float(b["z_surface"]),
        "interior_z_lo_m": float(b["z_lo"]),
        "interior_z_hi_m": float(b["z_hi"]),
        "bed_depth_over_dmax": float((b["z_surface"] - c.lo[2]) / d_max),
    }
    sample = _sample_of_grains(2 * rad)
    res.update(
        gsd_descriptors(sample, d50, point["nominal_d50_mm"], float(2 * rad.min()), float(2 * rad.max()))
    )
    z0 = float(c.lo[2])
    zs = float(b["z_surface"])
    n_prof = max(1, int((zs - z0) / (0.5 * d50)))
    prof = slab_profile(
        snapshot, edges=np.linspace(z0, zs, n_prof + 1), wall_margin=wz, fines_mm=1000.0 * d50 / 10.0
    )
    prof = pd.DataFrame(
        {
            "slab": prof["slab"].to_numpy(),
            "z_lo_over_d50": (prof["z_lo"].to_numpy() - z0) / d50,
            "z_hi_over_d50": (prof["z_hi"].to_numpy() - z0) / d50,
            "depth_below_surface_over_d50": (zs - prof["location"].to_numpy()) / d50,
            "porosity": prof["porosity"].to_numpy(),
            "fines_lt_d50_10": prof["fine"].to_numpy(),
        }
    )
    return res, prof


# ---------------------------------------------------------------------------------------------------------
# one task


def lateral_zone(design: Design, d_max: float) -> float:
    """Width (m) kept out of the measurement at each side: the wall zone for walls; none for periodic sides
    (the sections count a grain across the seam once, whole: no wall, no wall layer)."""
    if design.box.boundary == "periodic":
        return 0.0
    return design.box.wall_zone * d_max


class CpuBudgetExceeded(RuntimeError):
    pass


class _Budget:
    """Progress sink that stops the run once its CPU time passes the budget."""

    def __init__(self, limit: float):
        self.limit = limit
        self.t0 = time.process_time()
        self.unsettled: list[str] = []  # settle stages that hit max_time (the driver's message)

    def start(self, total_time, stages):
        pass

    def update(self, *, stage, sim_time, step, kinetic_energy, n, completed=None, inserted=None):
        used = time.process_time() - self.t0
        if used > self.limit:
            raise CpuBudgetExceeded(
                f"CPU budget {self.limit:g} s exceeded in stage {stage} at t = {sim_time:.4g} s ({n} grains)"
            )

    def message(self, text):
        if "max_time" in text and "before the settle criterion" in text:
            self.unsettled.append(text.split(":", 1)[0].rsplit("]", 1)[-1].strip())

    def finish(self):
        pass


RESULT = "result.json"
PROFILE = "profile.parquet"
FINAL = ("ok", "failed", "timeout", "out_of_budget")


def read_result(folder: str | Path) -> dict | None:
    p = Path(folder) / RESULT
    if not p.is_file():
        return None
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None


def _copy(src: Path, dst: Path) -> None:
    data = src.read_bytes()
    atomic_write(dst, lambda tmp: Path(tmp).write_bytes(data))


def result_from_store(task: PackingTask) -> dict | None:
    """The stored result of this fingerprint (copied into the packing's folder with its profile), if the
    store holds a final one."""
    if not task.store:
        return None
    src = Path(task.store) / task.fingerprint
    old = read_result(src)
    if old is None or old.get("fingerprint") != task.fingerprint or old.get("status") not in FINAL:
        return None
    folder = Path(task.folder)
    folder.mkdir(parents=True, exist_ok=True)
    if (src / PROFILE).is_file() and not (folder / PROFILE).is_file():
        _copy(src / PROFILE, folder / PROFILE)
    _write(folder, old)
    return old


def store_result(task: PackingTask) -> None:
    """Copy a finished packing's ``result.json`` and ``profile.parquet`` into ``task.store/FINGERPRINT/``:
    a content-addressed store of small results (no snapshots) that can be committed with the design, so
    that a campaign continued elsewhere (another session, another machine) skips what is done."""
    if not task.store:
        return
    folder = Path(task.folder)
    dst = Path(task.store) / task.fingerprint
    dst.mkdir(parents=True, exist_ok=True)
    if (folder / PROFILE).is_file():
        _copy(folder / PROFILE, dst / PROFILE)
    _copy(folder / RESULT, dst / RESULT)


def run_packing(task: PackingTask, retry_failed: bool = False) -> dict:
    """Run (or skip, or resume) one packing and return its result row (also written to its folder as
    ``result.json``; the depth profile to ``profile.parquet``). Never raises for a failed packing: the
    reason is in the row. Safe to kill at any time: a rerun resumes from the checkpoint."""
    from ...engines import native
    from ...scenario import Scenario
    from ...snapshot import Snapshot
    from .design import Design

    folder = Path(task.folder)
    old = read_result(folder)
    if old is None or old.get("fingerprint") != task.fingerprint:
        old = result_from_store(task) or old
    # out_of_budget is decided again on every invocation (the budget may have been raised)
    if old is not None and old.get("fingerprint") == task.fingerprint and old.get("status") in FINAL:
        if old["status"] != "out_of_budget" and not (retry_failed and old["status"] in ("failed", "timeout")):
            return {**old, "skipped": True}
    design = Design.model_validate(task.design)
    scn = Scenario.from_dict(task.scenario).model_copy()
    scn = scn.model_copy(update={"simulation": scn.simulation.model_copy(update={"threads": task.threads})})
    gsd = scn.stages[0].gsd
    dmax, dmin = gsd_d_max(gsd), gsd_d_min(gsd)
    from ..._version import __version__

    row = {
        "packing_id": task.packing_id,
        "fingerprint": task.fingerprint,
        "seed": task.seed,
        "replicate": task.replicate,
        "n_estimated": task.n_estimated,
        "threads": task.threads,
        "engine": "native",
        "engine_version": _engine_version(),
        "gravelbed_version": __version__,
        "host": os.uname().nodename,
    }
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_text(folder / "scenario.json", json.dumps(task.scenario, indent=1))
    if task.n_estimated > design.budget.max_grains:
        row.update(
            status="out_of_budget",
            reason=f"estimated {task.n_estimated} grains > budget {design.budget.max_grains}",
            wall_time_s=0.0,
            cpu_time_s=0.0,
            n_grains=0,
        )
        row.update(_design_descriptors(gsd, design, task.point))
        _write(folder, row)
        return row
    snap_path = folder / scn.output.snapshot
    ckpt = folder / scn.output.checkpoint
    t_wall, t_cpu = time.monotonic(), time.process_time()
    budget = _Budget(design.budget.max_cpu_seconds)  # CPU of this attempt (a resumed run starts afresh)
    try:
        snap = None
        if snap_path.is_file():
            try:
                s = Snapshot.load(snap_path)
                if Scenario.from_dict(s.provenance["scenario"]).fingerprint() == task.fingerprint:
                    snap = s
            except Exception:  # noqa: BLE001 - an unreadable snapshot is rerun
                snap = None
        resumed = ran = False
        if snap is None:
            ran = True
            resume = False
            if ckpt.is_file():
                try:
                    _, fp_old, _ = native.read_checkpoint(ckpt)
                    resume = fp_old == task.fingerprint
                except Exception:  # noqa: BLE001 - a damaged checkpoint: restart cleanly
                    resume = False
            resumed = resume
            snap = native.run(scn, folder, resume=resume, progress=budget)
        res, prof = measure(snap, design, task.point, dmax, dmin)
        row.update(
            status="ok",
            reason="",
            resumed=resumed,
            n_grains=len(snap.radii),
            sim_time_s=float(snap.time),
            # False: a settle stage reached its max_time first; None: not known (measured from an earlier
            # snapshot, or resumed: the stages before the checkpoint are not seen)
            settled=False if budget.unsettled else (True if ran and not resumed else None),
            unsettled_stages=",".join(budget.unsettled),
        )
        row.update(res)
        _write_profile(folder, prof, task)
    except CpuBudgetExceeded as e:
        row.update(status="timeout", reason=str(e))
        row.update(_design_descriptors(gsd, design, task.point))
    except Exception as e:  # noqa: BLE001 - a failed packing is recorded, never raised
        row.update(status="failed", reason=f"{type(e).__name__}: {e}".strip())
        row.update(_design_descriptors(gsd, design, task.point))
    row["wall_time_s"] = time.monotonic() - t_wall
    row["cpu_time_s"] = time.process_time() - t_cpu
    row.setdefault("n_grains", 0)
    _write(folder, row)
    store_result(task)
    return row


def _design_descriptors(gsd, design: Design, point: dict) -> dict:
    """Descriptors of the nominal GSD, for rows with no packed grains (status column says which)."""
    sample = design_sample(gsd)
    out = gsd_descriptors(
        sample, design.reference.d50, point["nominal_d50_mm"], gsd_d_min(gsd), gsd_d_max(gsd)
    )
    out["descriptors_from"] = "design"
    return out


def _engine_version() -> str:
    try:
        from ... import _dem

        return str(getattr(_dem, "ENGINE_VERSION", "unknown"))
    except ImportError:
        return "unavailable"


def _write(folder: Path, row: dict) -> None:
    row.setdefault("descriptors_from", "packed")
    atomic_write_text(folder / RESULT, json.dumps(row, indent=1, default=_json_default))


def _json_default(o):
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.bool_):
        return bool(o)
    raise TypeError(type(o).__name__)


def _write_profile(folder: Path, prof: pd.DataFrame, task: PackingTask) -> None:
    from ...io.tables import write_parquet

    prof = prof.copy()
    prof.insert(0, "packing_id", task.packing_id)
    prof.insert(1, "fingerprint", task.fingerprint)
    write_parquet(prof, folder / PROFILE, meta={})
