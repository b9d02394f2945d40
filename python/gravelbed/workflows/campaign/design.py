"""The campaign design file: GSD families, factors, budget, box rule, and the space-filling draw.

A design is a TOML file validated strictly (``extra="forbid"``, finite numbers, ranges checked). Every
problem is reported as ``FILE: field = value: allowed range``, e.g.::

    design.toml: families[1].size_ratio[1] = 0.7: must be ≤ 0.5

Families (each with ``points`` design points, drawn by a seeded Sobol or Latin-hypercube sample over its
own parameters plus friction and protocol):

* ``lognormal`` — log-normal by mass, geometric standard deviation ``sigma_g`` (≥ 1; 1 is uniform spheres),
  truncated at ``truncate_sigma`` standard deviations;
* ``bimodal`` — gravel + sand: two modes ``mode_width`` φ wide, fine/coarse size ratio ``size_ratio``
  (d/D), fines mass fraction ``fines_fraction``;
* ``fuller`` — Fuller/Talbot curves, mass fraction finer P(d) = (d/D_max)^n with ``exponent`` n, between
  D_max and D_min = D_max / ``size_range``;
* ``natural`` — a sieve curve from a table (``tables``; paths relative to the design file, read by
  :func:`gravelbed.io.samples.read_samples`), stretched in log size about its D50 by ``stretch`` and cut
  below ``d_min_ratio`` · D50 and above ``d_max_ratio`` · D50.

Every family also draws its nominal field D50 in mm (``nominal_d50_mm``, log-uniform): it does not change
the packing (all points run at the reference D50, see :mod:`.packing`), only the descriptors given in the
user's mm (fines finer than 2 mm).
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, model_validator

from .shapes import natural_shape

__all__ = [
    "Design",
    "DesignError",
    "Point",
    "load_design",
    "draw_points",
]


class DesignError(ValueError):
    """An invalid design file; ``problems`` holds one line per invalid field."""

    def __init__(self, problems: list[str], source: str | None = None):
        self.problems = list(problems)
        self.source = source
        head = source or "design"
        if len(self.problems) == 1:
            msg = f"{head}: {self.problems[0]}"
        else:
            msg = f"{head}:\n" + "\n".join(f"  {p}" for p in self.problems)
        super().__init__(msg)


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, validate_default=True)


def _ordered(v: list[float]) -> list[float]:
    if v[0] > v[1]:
        raise ValueError(f"[{v[0]:g}, {v[1]:g}] is not a range: the lower bound must not exceed the upper")
    return v


def _range(lo: float, hi: float, strict_lo: bool = False):
    """A [low, high] pair of floats, each within [lo, hi] (> lo if strict_lo)."""
    item = Annotated[float, Field(gt=lo, le=hi)] if strict_lo else Annotated[float, Field(ge=lo, le=hi)]
    return Annotated[list[item], Field(min_length=2, max_length=2), AfterValidator(_ordered)]


class Reference(_Model):
    """The one size every point is packed at and the material there. The dimensionless groups held are
    ρ g D50 / E, μ, e, ν and dt / T_R (see :mod:`.packing`)."""

    d50: Annotated[float, Field(gt=1e-4, le=1.0)] = 0.008
    """reference median diameter (m) — 8 mm, the Table-1 gravel of the paper's cases (Case-2: uniform 8 mm)"""
    density: Annotated[float, Field(gt=0, le=1e5)] = 2350.0
    youngs_modulus: Annotated[float, Field(gt=0, le=1e13)] = 5.0e6
    poisson_ratio: Annotated[float, Field(ge=0, lt=0.5)] = 0.45
    restitution: Annotated[float, Field(gt=0, le=1.0)] = 0.4
    rayleigh_fraction: Annotated[float, Field(gt=0, le=0.2)] = 0.15
    max_overlap_fraction: Annotated[float | None, Field(gt=0, le=2.0)] = None
    """opt-in blow-up threshold on the overlap (fraction of the smaller radius); ``None`` (the default): the
    engine's own safety test, which judges how fast a contact closes per step, not how deep it is. design-v1
    and design-v2 opt in at 1.0 (and keep it: it is part of every packing's fingerprint). That limit aborted
    three of their packings at d/D ≈ 0.12 where a coarse grain falling at ~1.5 m/s lands on a fine resting
    on another grain: the Hertz impact overlap (15 m v² / (16 E* √R*))^(2/5) is 1.9 r_fine there on a rigid
    support, 1.4 r_fine with the fine's lower contact as stiff as its upper one (docs/campaign.md), so the
    fine is briefly swallowed and pushed out again; resumed without the limit, bimodal-0078-s0 passes the
    event (peak 1.03 r_fine, the fine free again 600 steps later) — the contact law at this soft E, not a
    numerical failure (docs/campaign.md)."""


class Budget(_Model):
    max_grains: Annotated[int, Field(ge=10, le=100_000_000)] = 100_000
    """a point whose estimated grain count exceeds this is recorded as out_of_budget and not run"""
    max_cpu_seconds: Annotated[float, Field(gt=0, le=1e7)] = 900.0
    """CPU seconds (all threads of the packing) after which a packing stops with status timeout"""


class Box(_Model):
    """Box rule, in multiples of the point's largest diameter D_max."""

    boundary: Literal["walls", "periodic"] = "walls"
    """'walls': a closed-floor box with side walls, the wall zone excluded from the measurement;
    'periodic': laterally periodic (needs the engine's periodic containers)"""
    lateral: Annotated[float, Field(ge=6.0, le=100.0)] = 6.0
    depth: Annotated[float, Field(ge=8.0, le=200.0)] = 8.0
    """settled bed depth aimed at (the grain count is set from it at an assumed porosity 0.4)"""
    fill_height: Annotated[float, Field(ge=1.5, le=10.0)] = 3.0
    """container height / bed depth: room for the loose random insertion above the floor"""
    wall_zone: Annotated[float, Field(ge=0.0, le=2.0)] = 1.0
    floor_zone: Annotated[float, Field(ge=0.0, le=3.0)] = 1.0
    surface_zone: Annotated[float, Field(ge=0.0, le=3.0)] = 1.0
    slab: Annotated[float, Field(gt=0.0, le=4.0)] = 1.0
    """thickness of the interior slabs whose spread is reported"""

    @model_validator(mode="after")
    def _interior(self) -> Box:
        if self.depth - self.floor_zone - self.surface_zone < 2 * self.slab:
            raise ValueError(
                f"depth {self.depth:g} minus floor_zone and surface_zone leaves less than two slabs of "
                f"{self.slab:g} D_max to measure"
            )
        wz = 0.0 if self.boundary == "periodic" else self.wall_zone
        if self.lateral - 2 * wz < 2.0:
            raise ValueError(f"lateral {self.lateral:g} minus two wall zones leaves less than 2 D_max")
        return self


class Protocol(_Model):
    """Times in units of t0 = sqrt(D50 / g), lengths in D50, speeds in sqrt(g D50)."""

    settle_max_time: Annotated[float, Field(gt=0, le=1e4)] = 100.0
    settle_min_time: Annotated[float, Field(ge=0, le=1e4)] = 10.0
    settle_speed: Annotated[float, Field(gt=0, le=1.0)] = 3.57e-3
    """rms speed and mean-mass kinetic energy threshold (3.57e-3 · sqrt(g · 8 mm) = 1 mm/s at 8 mm)"""
    vibration_amplitude: Annotated[float, Field(gt=0, le=2.0)] = 0.05
    vibration_acceleration: Annotated[float, Field(gt=0, le=20.0)] = 2.0
    """peak wall acceleration / g"""
    vibration_cycles: Annotated[int, Field(ge=1, le=10_000)] = 10
    chunk_time: Annotated[float, Field(gt=0, le=10.0)] = 0.175
    """simulated time between settle checks (0.175 t0 = 5 ms at 8 mm)"""

    @model_validator(mode="after")
    def _times(self) -> Protocol:
        if self.settle_min_time > self.settle_max_time:
            raise ValueError(
                f"settle_min_time {self.settle_min_time:g} exceeds settle_max_time {self.settle_max_time:g}"
            )
        return self


class Factors(_Model):
    friction: _range(0.0, 2.0) = [0.2, 0.6]
    protocols: Annotated[list[Literal["poured", "vibrated"]], Field(min_length=1, max_length=2)] = [
        "poured",
        "vibrated",
    ]

    @model_validator(mode="after")
    def _unique(self) -> Factors:
        if len(set(self.protocols)) != len(self.protocols):
            raise ValueError(f"protocols {self.protocols} lists a protocol twice")
        return self


class _Family(_Model):
    name: Annotated[str | None, Field(min_length=1, max_length=40, pattern=r"^[A-Za-z0-9_]+$")] = None
    points: Annotated[int, Field(ge=1, le=100_000)]
    nominal_d50_mm: _range(0.0, 1000.0, strict_lo=True) = [4.0, 64.0]

    def label(self) -> str:
        return self.name or self.kind  # type: ignore[attr-defined]


class LogNormalFamily(_Family):
    kind: Literal["lognormal"]
    sigma_g: _range(1.0, 8.0) = [1.0, 2.0]
    truncate_sigma: Annotated[float, Field(gt=0, le=4.0)] = 2.0

    def dims(self) -> list[tuple[str, list[float], str]]:
        return [("sigma_g", self.sigma_g, "lin")]


class BimodalFamily(_Family):
    kind: Literal["bimodal"]
    size_ratio: _range(0.1, 0.5) = [0.1, 0.5]
    fines_fraction: _range(0.0, 0.45) = [0.0, 0.45]
    mode_width: Annotated[float, Field(gt=0, le=0.9)] = 0.25
    """width of each mode in φ (log2 units); a mode is one sieve class drawn log-uniformly"""

    def dims(self):
        return [("size_ratio", self.size_ratio, "log"), ("fines_fraction", self.fines_fraction, "lin")]


class FullerFamily(_Family):
    kind: Literal["fuller"]
    exponent: _range(0.3, 0.8) = [0.3, 0.8]
    size_range: _range(1.5, 1000.0) = [4.0, 16.0]
    """D_max / D_min"""

    def dims(self):
        return [("exponent", self.exponent, "lin"), ("size_range", self.size_range, "log")]


class NaturalFamily(_Family):
    kind: Literal["natural"]
    tables: Annotated[list[Annotated[str, Field(min_length=1)]], Field(min_length=1)]
    stretch: _range(0.1, 2.0) = [0.5, 1.0]
    d_min_ratio: _range(0.001, 0.9) = [0.1, 0.3]
    d_max_ratio: Annotated[float, Field(ge=1.1, le=100.0)] = 8.0

    def dims(self):
        return [("stretch", self.stretch, "lin"), ("d_min_ratio", self.d_min_ratio, "log")]


Family = Annotated[
    LogNormalFamily | BimodalFamily | FullerFamily | NaturalFamily, Field(discriminator="kind")
]


class Design(_Model):
    name: Annotated[str, Field(min_length=1, max_length=80, pattern=r"^[A-Za-z0-9_.-]+$")]
    seed: Annotated[int, Field(ge=0, lt=2**32)] = 0
    sampler: Literal["sobol", "lhs"] = "sobol"
    seeds: Annotated[int, Field(ge=1, le=100)] = 2
    """packings (DEM seeds) per design point"""
    reference: Reference = Reference()
    budget: Budget = Budget()
    box: Box = Box()
    protocol: Protocol = Protocol()
    factors: Factors = Factors()
    families: Annotated[list[Family], Field(min_length=1)]

    @model_validator(mode="after")
    def _names(self) -> Design:
        labels = [f.label() for f in self.families]
        for i, n in enumerate(labels):
            if labels.index(n) != i:
                raise ValueError(f"families[{i}]: name {n!r} is used twice (give each family a name)")
        return self


# ---------------------------------------------------------------------------------------------------------
# loading


@dataclass(frozen=True)
class LoadedDesign:
    """A validated design with its source: file path, text, hash and the natural curves it reads."""

    design: Design
    path: Path | None
    text: str
    curves: dict[str, list]  # family label -> GrainSizeSample list (natural families)

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.text.encode()).hexdigest()


def load_design(path: str | Path) -> LoadedDesign:
    """Read, validate and resolve a design TOML (raises :class:`DesignError` naming the file and field)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DesignError(["file not found"], str(p)) from None
    except OSError as e:
        raise DesignError([f"cannot read: {e.strerror}"], str(p)) from None
    return design_from_text(text, source=str(p), base=p.parent)


def design_from_text(text: str, source: str | None = None, base: Path | None = None) -> LoadedDesign:
    from ...scenario import format_validation_error

    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise DesignError([f"not valid TOML: {e}"], source) from None
    try:
        d = Design.model_validate(data)
    except ValidationError as e:
        raise DesignError(format_validation_error(e, data), source) from None
    curves = {}
    problems = []
    for i, f in enumerate(d.families):
        if isinstance(f, NaturalFamily):
            try:
                curves[f.label()] = _read_curves(f, base or Path("."))
            except (OSError, ValueError) as e:
                problems.append(f"families[{i}].tables: {e}")
    if problems:
        raise DesignError(problems, source)
    return LoadedDesign(d, Path(source) if source else None, text, curves)


def _read_curves(f: NaturalFamily, base: Path) -> list:
    import warnings

    from ...io.samples import read_samples

    out = []
    for t in f.tables:
        p = Path(t) if Path(t).is_absolute() else base / t
        if not p.is_file():
            raise ValueError(f"{t!r}: no such file (paths are relative to the design file)")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # end-class notes of the sieve reader
            out.extend(read_samples(p))
    if not out:
        raise ValueError("the tables hold no sample")
    return out


# ---------------------------------------------------------------------------------------------------------
# the draw


@dataclass(frozen=True)
class Point:
    """One design point: a GSD (family + its parameters) with friction, protocol and nominal D50."""

    point_id: str
    family: str
    kind: str
    index: int
    params: dict  # family parameters (floats; 'curve' for natural families is the sample name)
    friction: float
    protocol: str
    nominal_d50_mm: float

    def to_dict(self) -> dict:
        return {
            "point_id": self.point_id,
            "family": self.family,
            "kind": self.kind,
            "index": self.index,
            "params": dict(self.params),
            "friction": self.friction,
            "protocol": self.protocol,
            "nominal_d50_mm": self.nominal_d50_mm,
        }


def _family_seed(seed: int, i: int) -> int:
    return int(np.random.SeedSequence([int(seed), int(i), 0xCA4]).generate_state(1)[0])


def unit_sample(sampler: str, d: int, n: int, seed: int) -> np.ndarray:
    """``n`` points in [0, 1)^d: scrambled Sobol (first n of the sequence) or a Latin hypercube."""
    import warnings

    from scipy.stats import qmc

    if sampler == "sobol":
        eng = qmc.Sobol(d, scramble=True, seed=seed)
        m = max(0, math.ceil(math.log2(n)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # balance: we take a prefix of 2^m points
            u = eng.random_base2(m)[:n]
        return u
    return qmc.LatinHypercube(d, seed=seed).random(n)


def _scale(u: float, bounds: list[float], how: str) -> float:
    lo, hi = bounds
    if how == "log" and lo > 0:
        return float(math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo))))
    return float(lo + u * (hi - lo))


def draw_points(loaded: LoadedDesign) -> list[Point]:
    """Every design point of every family, reproducible from the design's seed."""
    d = loaded.design
    out: list[Point] = []
    for fi, fam in enumerate(d.families):
        dims = list(fam.dims())
        n_cat = 0
        if isinstance(fam, NaturalFamily):
            n_cat = len(loaded.curves[fam.label()])
        k = len(dims) + 3 + (1 if n_cat > 1 else 0)  # + friction, protocol, nominal D50 (+ curve)
        u = unit_sample(d.sampler, k, fam.points, _family_seed(d.seed, fi))
        prot = d.factors.protocols
        for j in range(fam.points):
            row = u[j]
            params = {name: _scale(row[c], b, how) for c, (name, b, how) in enumerate(dims)}
            c = len(dims)
            friction = _scale(row[c], d.factors.friction, "lin")
            protocol = prot[min(int(row[c + 1] * len(prot)), len(prot) - 1)]
            nominal = _scale(row[c + 2], fam.nominal_d50_mm, "log")
            if isinstance(fam, NaturalFamily):
                curves = loaded.curves[fam.label()]
                ci = min(int(row[c + 3] * n_cat), n_cat - 1) if n_cat > 1 else 0
                params["curve"] = curves[ci].name
                params["curve_index"] = float(ci)
                params["d_max_ratio"] = fam.d_max_ratio
                # the natural curve's own D50 (mm), stretched and cut, is its nominal size
                nominal = natural_shape(curves[ci], params)[1]
            if isinstance(fam, BimodalFamily):
                params["mode_width"] = fam.mode_width
            if isinstance(fam, LogNormalFamily):
                params["truncate_sigma"] = fam.truncate_sigma
            out.append(
                Point(
                    point_id=f"{fam.label()}-{j:04d}",
                    family=fam.label(),
                    kind=fam.kind,
                    index=j,
                    params=params,
                    friction=round(friction, 12),
                    protocol=protocol,
                    nominal_d50_mm=nominal,
                )
            )
    return out


def packing_seed(design_seed: int, point: Point, replicate: int) -> int:
    """The DEM seed of replicate ``replicate`` of ``point`` (independent streams per point)."""
    key = [int(design_seed), *point.point_id.encode(), int(replicate), 0x5EED]
    return int(np.random.SeedSequence(key).generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def design_json(loaded: LoadedDesign) -> dict:
    return json.loads(loaded.design.model_dump_json())
