"""The starting state of a peer run: the grains of the scenario's leading insert stages, placed by
gravelbed (the native engine's insertion, else a pure-Python random sequential insertion) and written as
a LAMMPS/LIGGGHTS data file for ``read_data``. :class:`InitialState` itself lives in :mod:`.state`
(imported by :mod:`.box` too) and is re-exported here."""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ...io.atomic import atomic_write_text
from .box import wrap_periodic
from .errors import NoRoomRefused
from .state import InitialState

__all__ = [
    "InitialState",
    "initial_state",
    "native_insertion",
    "random_sequential_insertion",
    "peer_skin",
    "write_starting_data",
    "write_data_file",
]


def _region_for(st, container, bed_top: float):
    """(kind, params) of the insertion region intersected with the container (see scenario.InsertStage)."""
    from ... import scenario as sc

    r = st.region
    if r is None:
        r = sc.SlabRegion(z_lo=max(bed_top, container.z_lo), z_hi=container.z_hi)
    return sc.region_engine_json(r, container)


def random_sequential_insertion(
    radii: np.ndarray,
    region: dict,
    container,
    rng: np.random.Generator,
    existing: tuple[np.ndarray, np.ndarray] | None = None,
    max_attempts: int = 2000,
) -> tuple[np.ndarray, int]:
    """Place spheres one by one (in the given order) at uniformly random points of ``region`` (a native
    Region dict) inside ``container`` without overlapping each other, ``existing`` grains or the walls.
    Returns (positions of the inserted prefix, count inserted)."""
    radii = np.asarray(radii, dtype=float)
    n = len(radii)
    ex_pos = np.zeros((0, 3)) if existing is None else np.asarray(existing[0], float)
    ex_rad = np.zeros(0) if existing is None else np.asarray(existing[1], float)
    rmax = float(max(radii.max() if n else 0.0, ex_rad.max() if len(ex_rad) else 0.0))
    cell = 2.0 * rmax if rmax > 0 else 1.0
    grid: dict[tuple[int, int, int], list[int]] = {}
    all_pos = list(map(tuple, ex_pos))
    all_rad = list(ex_rad)

    def key(p):
        return (int(math.floor(p[0] / cell)), int(math.floor(p[1] / cell)), int(math.floor(p[2] / cell)))

    for k, p in enumerate(all_pos):
        grid.setdefault(key(p), []).append(k)

    if region["kind"] == "box":
        lo, hi = np.array(region["lo"], float), np.array(region["hi"], float)
    else:
        c, rr = region["center"], region["radius"]
        lo = np.array([c[0] - rr, c[1] - rr, region["z_lo"]])
        hi = np.array([c[0] + rr, c[1] + rr, region["z_hi"]])

    def inside(p, r):
        if region["kind"] == "box":
            if np.any(p - r < lo - 1e-15) or np.any(p + r > hi + 1e-15):
                return False
        else:
            c = region["center"]
            if math.hypot(p[0] - c[0], p[1] - c[1]) > region["radius"] - r:
                return False
            if p[2] - r < region["z_lo"] or p[2] + r > region["z_hi"]:
                return False
        if container.kind == "box":
            clo, chi = container.lo, container.hi
            for a in range(2):
                if p[a] - r < clo[a] or p[a] + r > chi[a]:
                    return False
        else:
            cx, cy = container.center
            if math.hypot(p[0] - cx, p[1] - cy) > container.radius - r:
                return False
        if p[2] - r < container.z_lo:
            return False
        if not container.open_top and p[2] + r > container.z_hi:
            return False
        return True

    placed = np.zeros((n, 3))
    count = 0
    for i in range(n):
        r = radii[i]
        ok = False
        for _ in range(max_attempts):
            p = lo + r + rng.random(3) * np.maximum(hi - lo - 2 * r, 0.0)
            if not inside(p, r):
                continue
            kx, ky, kz = key(p)
            clash = False
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    for dz in (-1, 0, 1):
                        for j in grid.get((kx + dx, ky + dy, kz + dz), ()):
                            q = all_pos[j]
                            rs = r + all_rad[j]
                            if (p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 + (p[2] - q[2]) ** 2 < rs * rs:
                                clash = True
                                break
                        if clash:
                            break
                    if clash:
                        break
                if clash:
                    break
            if not clash:
                ok = True
                break
        if not ok:
            break
        placed[i] = p
        grid.setdefault((kx, ky, kz), []).append(len(all_pos))
        all_pos.append(tuple(p))
        all_rad.append(r)
        count += 1
    return placed[:count], count


def native_insertion(scenario, engine: str):
    """Place the leading insert stages with the native engine's own insertion code (same grain lists,
    same region rule, same random stream, the same ``native.place_at_once``: the starting state a native
    run begins from). None if the extension lacks ``Simulation.insert_random``; :class:`NoRoomRefused` if
    a stage does not fit at once in either order."""
    import json

    try:
        from ... import _dem
    except ImportError:
        return None
    if not hasattr(_dem, "Simulation") or not hasattr(_dem.Simulation, "insert_random"):
        return None
    from ... import scenario as sc
    from .. import native

    sim = _dem.Simulation(json.dumps(scenario.engine_config()), 1)
    k = 0
    for i, st in enumerate(scenario.stages):
        if not isinstance(st, sc.InsertStage):
            break
        k = i + 1
        radii, mats = native.grain_list(scenario, i)
        if st.region is not None:
            region = sc.region_engine_json(st.region, scenario.container)
        else:
            region = native._default_region(sim, scenario, i, float(radii.max()) if len(radii) else 0.0)
        if len(radii) and not native.place_at_once(sim, radii, mats, region, st):
            raise NoRoomRefused(engine, [_no_room(i, None, len(radii), engine)])
    a = sim.arrays()
    order = np.argsort(a["id"], kind="stable")
    return InitialState(
        positions=np.asarray(a["position"])[order],
        radii=np.asarray(a["radius"])[order],
        materials=np.asarray(a["material"], dtype=np.uint32)[order],
        velocities=np.asarray(a["velocity"])[order],
        n_leading_inserts=k,
        method="native engine random sequential insertion (native.place_at_once: the drawn order, else "
        "largest first, as a native run)",
    )


def _no_room(i: int, got: int | None, n: int, engine: str) -> str:
    fit = (
        f"only {got} of {n} grains fit"
        if got is not None
        else f"the {n} grains do not all fit (in the drawn order or largest first)"
    )
    return (
        f"stages[{i}] (insert): {fit} the insertion region at once; the {engine} "
        "backend places all grains before the run starts and cannot wait for room to free up as the "
        "native engine does — make the container (or the region) taller"
    )


def initial_state(scenario, engine: str, prefer_native: bool = True) -> InitialState:
    """Grains of the scenario's leading insert stages, placed by gravelbed before the engine starts.

    The grain lists are the native engine's (``native.grain_list``: a function of seed and stage index).
    Positions come from the native engine's insertion when the extension provides it
    (``native.place_at_once``, as a native run places an at-once stage: the drawn order, or largest
    first when that leaves grains out), so a peer starts from exactly the state a native run starts
    from — else from the pure-Python random sequential insertion below (largest first,
    region rule as in the native driver). Raises :class:`.errors.NoRoomRefused` (a ``ScenarioRefused``)
    if a stage's grains do not all fit at once even so."""
    from ... import scenario as sc
    from .. import native

    if prefer_native:
        st0 = native_insertion(scenario, engine)
        if st0 is not None:
            return st0
    c = scenario.container
    pos_l, rad_l, mat_l, vel_l = [], [], [], []
    k = 0
    for i, st in enumerate(scenario.stages):
        if not isinstance(st, sc.InsertStage):
            break
        k = i + 1
        r, mats = native.grain_list(scenario, i)
        o = np.argsort(-r, kind="stable")
        r, mats = r[o], mats[o]
        if pos_l:
            allp, allr = np.concatenate(pos_l), np.concatenate(rad_l)
            bed_top = float((allp[:, 2] + allr).max())
            existing = (allp, allr)
        else:
            bed_top, existing = c.z_lo, None
        region = _region_for(st, c, bed_top)
        rng = np.random.default_rng(np.random.SeedSequence([int(scenario.simulation.seed), i, 0x9E3]))
        placed, m = random_sequential_insertion(r, region, c, rng, existing, st.max_attempts)
        if m < len(r):
            raise NoRoomRefused(engine, [_no_room(i, m, len(r), engine)])
        pos_l.append(placed)
        rad_l.append(r)
        mat_l.append(mats)
        vel_l.append(np.tile(np.asarray(st.velocity, float), (len(r), 1)))
    return InitialState(
        positions=np.concatenate(pos_l) if pos_l else np.zeros((0, 3)),
        radii=np.concatenate(rad_l) if rad_l else np.zeros(0),
        materials=np.concatenate(mat_l).astype(np.uint32) if mat_l else np.zeros(0, np.uint32),
        velocities=np.concatenate(vel_l) if vel_l else np.zeros((0, 3)),
        n_leading_inserts=k,
    )


def peer_skin(scenario, d_min: float) -> float:
    """Neighbour skin for the peers, m: the scenario's ``simulation.skin``, else half the smallest
    diameter ``d_min`` (peers.md: a skin of one smallest radius is their best setting here)."""
    s = scenario.simulation
    return s.skin if s.skin is not None else 0.5 * d_min


def write_starting_data(outdir: Path, scenario, state, lo, hi, atom_style: str) -> tuple[str, float]:
    """Write ``state`` as ``outdir/initial.data`` for ``read_data`` (``atom_style`` names the engine's
    style in the title) and return (file name, neighbour skin from the smallest grain present)."""
    mats = scenario.materials
    d_min = 2.0 * float(state.radii.min()) if state.n else 0.01
    data_name = "initial.data"
    write_data_file(
        Path(outdir) / data_name,
        wrap_periodic(scenario.container, state.positions),
        state.radii,
        state.materials.astype(int) + 1,
        np.array([mats[int(m)].density for m in state.materials]),
        lo,
        hi,
        n_types=len(mats),
        velocities=state.velocities,
        title=f"gravelbed starting state ({atom_style}: id type diameter density x y z)",
    )
    return data_name, peer_skin(scenario, d_min)


def write_data_file(
    path: str | os.PathLike,
    positions: np.ndarray,
    radii: np.ndarray,
    types: np.ndarray,
    densities: np.ndarray,
    box_lo: Iterable[float],
    box_hi: Iterable[float],
    n_types: int,
    velocities: np.ndarray | None = None,
    title: str = "gravelbed starting state",
) -> None:
    """A LAMMPS/LIGGGHTS data file for ``atom_style sphere`` / ``granular``: ``id type diameter density x
    y z`` (types 1-based), and a ``Velocities`` section if any velocity is non-zero."""
    lo, hi = list(box_lo), list(box_hi)
    n = len(radii)
    lines = [
        f"{title}",
        "",
        f"{n} atoms",
        f"{n_types} atom types",
        "",
        f"{lo[0]:.17g} {hi[0]:.17g} xlo xhi",
        f"{lo[1]:.17g} {hi[1]:.17g} ylo yhi",
        f"{lo[2]:.17g} {hi[2]:.17g} zlo zhi",
        "",
        "Atoms",
        "",
    ]
    for i in range(n):
        x, y, z = positions[i]
        lines.append(
            f"{i + 1} {int(types[i])} {2 * radii[i]:.17g} {densities[i]:.17g} {x:.17g} {y:.17g} {z:.17g}"
        )
    if velocities is not None and np.any(velocities != 0):
        lines += ["", "Velocities", ""]
        for i in range(n):
            vx, vy, vz = velocities[i]
            lines.append(f"{i + 1} {vx:.17g} {vy:.17g} {vz:.17g} 0 0 0")
    atomic_write_text(path, "\n".join(lines) + "\n")
