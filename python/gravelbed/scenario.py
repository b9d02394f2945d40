"""Scenarios: what to pack, in what, and how — pydantic models loaded from TOML.

A scenario file has the tables ``[simulation]``, ``[[materials]]``, ``[container]``, optional ``[fluid]``,
``[output]`` and an ordered list ``[[stages]]``. Unknown keys are refused (``extra="forbid"``). Every invalid
value is reported with its field path, its value and the allowed range, e.g.::

    stages[2].gsd.sigma_g = 0.5: must be ≥ 1

``[container]`` of ``kind = "box"`` may be laterally periodic: ``periodic = ["x", "y"]`` (any of x, y) removes
the side walls on those axes (see :class:`BoxContainer`; docs/engines.md, "Laterally periodic boxes").

Defaults follow the paper's Table 1 (Bui et al. 2019): ρ = 2350 kg/m³, E = 5·10⁶ Pa, ν = 0.45,
μ = 0.35, e = 0.40, water ρ_f = 1000 kg/m³.

Minimal example::

    [simulation]
    seed = 1

    [[materials]]
    name = "gravel"

    [container]
    kind = "box"
    size = [0.1, 0.1, 0.2]

    [[stages]]
    type = "insert"
    gsd = { kind = "uniform", d = 0.008 }
    count = 500

    [[stages]]
    type = "settle"
    max_time = 2.0
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_serializer,
    model_validator,
)

from .grains import distributions as _gsd
from .grains.distributions import GSD

__all__ = [
    "Scenario",
    "ScenarioError",
    "Material",
    "SimulationSettings",
    "BoxContainer",
    "CylinderContainer",
    "Fluid",
    "Output",
    "InsertStage",
    "SettleStage",
    "VibrateStage",
    "RunStage",
    "BoxRegion",
    "CylinderRegion",
    "SlabRegion",
    "load_scenario",
    "rayleigh_time",
    "format_validation_error",
]


def _as_tuple(v: Any) -> Any:
    """TOML arrays arrive as lists; the strict models take fixed-length vectors as tuples."""
    return tuple(v) if isinstance(v, list) else v


Pos = Annotated[float, Field(gt=0)]
NonNeg = Annotated[float, Field(ge=0)]
Vec3 = Annotated[tuple[float, float, float], BeforeValidator(_as_tuple)]
Vec2 = Annotated[tuple[float, float], BeforeValidator(_as_tuple)]
PosVec3 = Annotated[tuple[Pos, Pos, Pos], BeforeValidator(_as_tuple)]

#: the most grains one insert stage may ask for (by count, or estimated from mass or bed_height)
MAX_GRAINS = 100_000_000


class ScenarioError(ValueError):
    """An invalid scenario. ``problems`` holds one line per invalid field."""

    def __init__(self, problems: list[str], source: str | None = None):
        self.problems = list(problems)
        self.source = source
        head = f"invalid scenario {source}" if source else "invalid scenario"
        if len(self.problems) == 1:
            msg = f"{head}: {self.problems[0]}"
        else:
            msg = head + ":\n" + "\n".join(f"  {p}" for p in self.problems)
        super().__init__(msg)


class _Model(BaseModel):
    # strict: no coercion (count = true or "100" is refused, not read as 1 or 100); finite: NaN and inf are
    # refused at validation, where the field can be named, instead of failing later in the engine
    model_config = ConfigDict(extra="forbid", validate_default=True, strict=True, allow_inf_nan=False)


# ---------------------------------------------------------------------------------------------------------
# physics settings


class SimulationSettings(_Model):
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 0
    dt: Annotated[float | None, Field(gt=0)] = None
    rayleigh_fraction: Annotated[float, Field(gt=0, le=0.2)] = 0.15
    threads: Annotated[int | None, Field(ge=1, le=1024)] = None
    skin: Annotated[float | None, Field(gt=0)] = None
    limit_force: bool = False
    # opt-in: blow-up when an overlap exceeds this fraction of the smaller radius (2 = one sphere inside
    # the other). Off by default: soft (E 5 MPa) fines under 10 mm gravel reach ~1 physically (same in
    # LIGGGHTS). The default safety test stops a run when a contact closes faster than half the smaller
    # radius per step, a grain's state is not finite or a grain leaves the container.
    max_overlap_fraction: Annotated[float | None, Field(gt=0, le=2.0)] = None
    rolling_model: Literal["none", "cdt", "epsd"] = "none"
    gravity: Vec3 = (0.0, 0.0, -9.81)
    chunk_time: Annotated[float, Field(gt=0, le=10.0)] = 0.005
    """simulated time between kinetic-energy checks, progress updates and possible checkpoints (s)"""


class Material(_Model):
    name: Annotated[str, Field(min_length=1)]
    density: Annotated[float, Field(gt=0, le=1e5)] = 2350.0
    youngs_modulus: Annotated[float, Field(gt=0, le=1e13)] = 5.0e6
    poisson_ratio: Annotated[float, Field(ge=0, lt=0.5)] = 0.45
    restitution: Annotated[float, Field(gt=0, le=1.0)] = 0.4
    friction: Annotated[float, Field(ge=0, le=10.0)] = 0.35
    rolling_friction: Annotated[float, Field(ge=0, le=10.0)] = 0.0
    rolling_damping: Annotated[float, Field(ge=0, le=100.0)] = 0.0
    """viscous damping ratio of the epsd rolling model (LIGGGHTS coefficientRollingViscousDamping)"""


def rayleigh_time(radius: float, density: float, youngs_modulus: float, poisson_ratio: float) -> float:
    """T_R = π R √(ρ/G) / (0.1631 ν + 0.8766), G = E / (2(1+ν))."""
    g = youngs_modulus / (2.0 * (1.0 + poisson_ratio))
    return math.pi * radius * math.sqrt(density / g) / (0.1631 * poisson_ratio + 0.8766)


# ---------------------------------------------------------------------------------------------------------
# geometry


class _ContainerModel(_Model):
    @model_serializer(mode="wrap")
    def _omit_empty_periodic(self, handler):
        # an empty ``periodic`` is left out, so that the JSON (and the fingerprint) of a scenario without
        # periodic axes is what it was before the key existed: its runs and checkpoints stay valid
        d = handler(self)
        if isinstance(d, dict) and not d.get("periodic"):
            d.pop("periodic", None)
        return d


class BoxContainer(_ContainerModel):
    kind: Literal["box"] = "box"
    lo: Vec3 | None = None
    hi: Vec3 | None = None
    size: PosVec3 | None = None
    """shorthand for lo = (0, 0, 0), hi = size"""
    open_top: bool = True
    wall_material: str | None = None
    """name of the wall material (default: the first material)"""
    periodic: list[str] = []
    """laterally periodic axes, any of ``["x", "y"]`` (default none): no walls on those axes, the box
    ``[lo, hi)`` is one period (grains wrap, contacts act across the seam). Each period must exceed
    2 (d_max + skin). Engines: native; LIGGGHTS and LAMMPS as ``boundary p p f`` (``p f f``, ...)."""

    @field_validator("periodic")
    @classmethod
    def _axes(cls, v: list[str]) -> list[str]:
        for k, ax in enumerate(v):
            if ax not in ("x", "y"):
                raise ValueError(
                    f"entry {k} is {ax!r}: allowed axes are 'x' and 'y' (z has the floor and the open top)"
                )
            if ax in v[:k]:
                raise ValueError(f"axis {ax!r} given twice; list each of 'x', 'y' at most once")
        return v

    @model_validator(mode="after")
    def _geom(self) -> BoxContainer:
        if self.size is not None:
            if self.lo is not None or self.hi is not None:
                raise ValueError("give either size or lo/hi, not both")
            self.lo, self.hi = (0.0, 0.0, 0.0), tuple(float(s) for s in self.size)
            self.size = None
        if self.lo is None or self.hi is None:
            raise ValueError("a box needs lo and hi (or size)")
        for ax, a, b in zip("xyz", self.lo, self.hi, strict=True):
            if not b > a:
                raise ValueError(f"hi.{ax} = {b} must be larger than lo.{ax} = {a}")
        return self

    @property
    def z_lo(self) -> float:
        return self.lo[2]

    @property
    def z_hi(self) -> float:
        return self.hi[2]

    def cross_section_area(self) -> float:
        return (self.hi[0] - self.lo[0]) * (self.hi[1] - self.lo[1])

    def periodic_axes(self) -> tuple[bool, bool, bool]:
        """(x, y, z) periodic flags."""
        return ("x" in self.periodic, "y" in self.periodic, False)

    def engine_json(self) -> dict:
        d = {"kind": "box", "lo": list(self.lo), "hi": list(self.hi), "open_top": self.open_top}
        if self.periodic:
            d["periodic"] = sorted(self.periodic)
        return d


class CylinderContainer(_ContainerModel):
    kind: Literal["cylinder"] = "cylinder"
    radius: Pos
    height: Pos
    center: Vec2 = (0.0, 0.0)
    z_lo: float = 0.0
    open_top: bool = True
    wall_material: str | None = None
    periodic: list[str] = []
    """not available for a cylinder (refused unless empty)"""

    @field_validator("periodic")
    @classmethod
    def _no_periodic(cls, v: list[str]) -> list[str]:
        if v:
            raise ValueError("periodic boundaries need kind = 'box' (a cylinder has a wall all round)")
        return v

    def periodic_axes(self) -> tuple[bool, bool, bool]:
        """(x, y, z) periodic flags: none for a cylinder."""
        return (False, False, False)

    @property
    def z_hi(self) -> float:
        return self.z_lo + self.height

    def cross_section_area(self) -> float:
        return math.pi * self.radius**2

    def engine_json(self) -> dict:
        return {
            "kind": "cylinder",
            "center": list(self.center),
            "radius": self.radius,
            "z_lo": self.z_lo,
            "z_hi": self.z_hi,
            "open_top": self.open_top,
        }


Container = Annotated[BoxContainer | CylinderContainer, Field(discriminator="kind")]


class BoxRegion(_Model):
    kind: Literal["box"] = "box"
    lo: Vec3
    hi: Vec3

    @model_validator(mode="after")
    def _geom(self) -> BoxRegion:
        for ax, a, b in zip("xyz", self.lo, self.hi, strict=True):
            if not b > a:
                raise ValueError(f"hi.{ax} = {b} must be larger than lo.{ax} = {a}")
        return self


class CylinderRegion(_Model):
    kind: Literal["cylinder"] = "cylinder"
    center: Vec2
    radius: Pos
    z_lo: float
    z_hi: float

    @model_validator(mode="after")
    def _geom(self) -> CylinderRegion:
        if not self.z_hi > self.z_lo:
            raise ValueError(f"z_hi = {self.z_hi} must be larger than z_lo = {self.z_lo}")
        return self


class SlabRegion(_Model):
    """The container's whole cross-section between two heights."""

    kind: Literal["slab"] = "slab"
    z_lo: float
    z_hi: float

    @model_validator(mode="after")
    def _geom(self) -> SlabRegion:
        if not self.z_hi > self.z_lo:
            raise ValueError(f"z_hi = {self.z_hi} must be larger than z_lo = {self.z_lo}")
        return self


Region = Annotated[BoxRegion | CylinderRegion | SlabRegion, Field(discriminator="kind")]


def region_engine_json(region, container) -> dict:
    """The engine's Region (box | cylinder) for a scenario region; a slab becomes the container's section."""
    if isinstance(region, BoxRegion):
        return {"kind": "box", "lo": list(region.lo), "hi": list(region.hi)}
    if isinstance(region, CylinderRegion):
        return {
            "kind": "cylinder",
            "center": list(region.center),
            "radius": region.radius,
            "z_lo": region.z_lo,
            "z_hi": region.z_hi,
        }
    if isinstance(container, BoxContainer):
        return {
            "kind": "box",
            "lo": [container.lo[0], container.lo[1], region.z_lo],
            "hi": [container.hi[0], container.hi[1], region.z_hi],
        }
    return {
        "kind": "cylinder",
        "center": list(container.center),
        "radius": container.radius,
        "z_lo": region.z_lo,
        "z_hi": region.z_hi,
    }


class Fluid(_Model):
    """Quiescent fluid filling the container: buoyancy, and Schiller–Naumann drag if ``drag``."""

    density: Annotated[float, Field(gt=0, le=1e5)] = 1000.0
    dynamic_viscosity: Annotated[float, Field(gt=0, le=1e3)] = 1.0e-3
    drag: bool = False


# ---------------------------------------------------------------------------------------------------------
# stages


class _Stage(_Model):
    name: str | None = None


class InsertStage(_Stage):
    """Random sequential insertion of a sampled grain list into a region.

    Amount: exactly one of ``count`` (grains), ``mass`` (kg of solid) or ``bed_height`` (m): the grain
    count for a bed height is estimated from ``assumed_porosity`` (solid volume = height · container
    cross-section · (1 − porosity)); the settled bed's height differs by as much as its real porosity differs.

    ``region`` defaults to the container above the current bed (top of the highest grain at the stage
    start) up to the container's top. ``mode = "at_once"`` inserts the whole list, retrying the grains that
    did not fit after short settling chunks; ``mode = "rate"`` spreads the list evenly over ``duration`` (s)
    in ``batches`` batches (default: one every 0.02 s).
    """

    type: Literal["insert"]
    material: str | None = None
    gsd: GSD
    count: Annotated[int | None, Field(ge=1, le=MAX_GRAINS)] = None
    mass: Annotated[float | None, Field(gt=0)] = None
    bed_height: Annotated[float | None, Field(gt=0)] = None
    assumed_porosity: Annotated[float, Field(ge=0.2, le=0.7)] = 0.40
    region: Region | None = None
    mode: Literal["at_once", "rate"] = "at_once"
    duration: Annotated[float | None, Field(gt=0)] = None
    batches: Annotated[int | None, Field(ge=1)] = None
    velocity: Vec3 = (0.0, 0.0, 0.0)
    max_attempts: Annotated[int, Field(ge=1, le=1_000_000)] = 2000
    max_retries: Annotated[int, Field(ge=0, le=100_000)] = 200
    """at_once: settling chunks to wait for room before giving up on the grains that do not fit"""

    @model_validator(mode="after")
    def _amount(self) -> InsertStage:
        given = [k for k in ("count", "mass", "bed_height") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                "give exactly one amount: count (grains), mass (kg) or bed_height (m)"
                + (f"; got {', '.join(given)}" if given else "")
            )
        if self.mode == "rate" and self.duration is None:
            raise ValueError('mode = "rate" needs duration (s) over which to feed the grains')
        if self.mode == "at_once" and (self.duration is not None or self.batches is not None):
            raise ValueError('duration and batches apply to mode = "rate" only')
        return self

    def n_batches(self) -> int:
        if self.batches is not None:
            return self.batches
        return max(1, round((self.duration or 0.0) / 0.02))


class SettleStage(_Stage):
    """Run until the bed is at rest, checked after each chunk once ``min_time`` has passed, or until
    ``max_time`` (s).

    At rest means, by default, both of

    * the mean kinetic energy per grain (translational + rotational) is below that of the stage's
      mean-mass grain moving at 1 mm/s (a mass-weighted condition: in a mixture it is dominated by the
      heaviest grains), and
    * the root-mean-square translational speed over the grains, unweighted by mass,
      ``sqrt(mean |v|²)``, is below 1 mm/s (a number-weighted condition: it sees the fines, which are
      the majority by count in gravel + fines; a fraction ``q`` of the grains still moving at ``u``
      gives ``u·sqrt(q)``, so 2 cm/s fines keep it open while more than 0.25 % of the grains move,
      but a single rattler among thousands does not, unlike a maximum).

    Giving ``ke_per_particle`` (J) and/or ``rms_speed`` (m/s) replaces the default criterion by the
    given condition(s) only: ``ke_per_particle`` alone is the kinetic-energy test as before (no speed
    condition), ``rms_speed`` alone the speed test only, both give both. The same test runs on every
    engine (native driver; LIGGGHTS and LAMMPS input scripts)."""

    type: Literal["settle"]
    ke_per_particle: Annotated[float | None, Field(gt=0)] = None
    rms_speed: Annotated[float | None, Field(gt=0, le=10.0)] = None
    max_time: Pos = 5.0
    min_time: NonNeg = 0.0
    fail_if_unsettled: bool = False

    #: reference speed of the default criterion (m/s)
    REFERENCE_SPEED: ClassVar[float] = 1e-3

    def thresholds(self, mean_mass: float) -> tuple[float | None, float | None]:
        """``(ke_per_particle J, rms_speed m/s)`` the stage must get below; ``None``: no such condition.
        ``mean_mass`` (kg) is the mean grain mass, used by the default kinetic-energy threshold."""
        if self.ke_per_particle is None and self.rms_speed is None:
            return 0.5 * mean_mass * self.REFERENCE_SPEED**2, self.REFERENCE_SPEED
        return self.ke_per_particle, self.rms_speed

    def at_rest(self, mean_mass: float, ke_per_grain: float, rms_speed: float) -> bool:
        """The criterion on one state: mean kinetic energy per grain ``ke_per_grain`` (J) and rms speed
        over the grains ``rms_speed`` (m/s) below their :meth:`thresholds` (a condition that does not
        apply is met)."""
        ke_thr, v_thr = self.thresholds(mean_mass)
        return (ke_thr is None or ke_per_grain < ke_thr) and (v_thr is None or rms_speed < v_thr)


class VibrateStage(_Stage):
    """Sinusoidal motion of all walls: offset = amplitude · sin(2π t / period) · axis, for ``duration``."""

    type: Literal["vibrate"]
    amplitude: Annotated[float, Field(gt=0, le=1.0)] = 0.001
    period: Annotated[float, Field(gt=0, le=100.0)] = 0.06
    axis: Literal["x", "y", "z"] | Vec3 = "z"
    duration: Pos

    def axis_vector(self) -> Vec3:
        if isinstance(self.axis, str):
            return {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}[self.axis]
        n = math.sqrt(sum(a * a for a in self.axis))
        return tuple(a / n for a in self.axis)


class RunStage(_Stage):
    """Run for ``duration`` (s) of simulated time."""

    type: Literal["run"]
    duration: Pos


Stage = Annotated[InsertStage | SettleStage | VibrateStage | RunStage, Field(discriminator="type")]


def _plain_file_name(v: Any) -> Any:
    """An output name must be a plain file name inside the output folder: no folder part, no '..', not
    absolute, no control character (checked before the type, so the message says what is wrong)."""
    if isinstance(v, str):
        if v in ("", ".", "..") or "/" in v or "\\" in v or not v.isprintable() or Path(v).is_absolute():
            raise ValueError(
                "must be a plain file name inside the output folder (no '/', '\\', '..', absolute path)"
            )
        if len(v.encode("utf-8")) > 200:
            raise ValueError("must be at most 200 bytes long")
    return v


FileName = Annotated[str, BeforeValidator(_plain_file_name)]


class Output(_Model):
    snapshot: FileName = "snapshot.h5"
    checkpoint: FileName = "checkpoint.gbck"
    checkpoint_interval: Annotated[float, Field(gt=0)] = 60.0
    checkpoint_clock: Literal["wall", "simulated"] = "wall"
    """interval in seconds of wall-clock time, or of simulated time; checkpoints also at every stage end"""


# ---------------------------------------------------------------------------------------------------------
# the scenario


class Scenario(_Model):
    simulation: SimulationSettings = SimulationSettings()
    materials: Annotated[list[Material], Field(min_length=1)] = [Material(name="gravel")]
    container: Container
    fluid: Fluid | None = None
    output: Output = Output()
    stages: Annotated[list[Stage], Field(min_length=1)]

    # -------------------------------------------------------------- construction
    @classmethod
    def from_dict(cls, data: dict, source: str | None = None) -> Scenario:
        """Validate a dict (as read from TOML); raises :class:`ScenarioError` listing every problem."""
        try:
            scn = cls.model_validate(data)
        except ValidationError as e:
            raise ScenarioError(format_validation_error(e, data), source) from None
        problems = scn.cross_check()
        if problems:
            raise ScenarioError(problems, source)
        return scn

    @classmethod
    def from_toml(cls, path: str | Path) -> Scenario:
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8-sig")  # a UTF-8 BOM (Windows editors) is not part of the TOML
        except FileNotFoundError:
            raise ScenarioError([f"file not found: {p}"]) from None
        except IsADirectoryError:
            raise ScenarioError([f"{p} is a folder, not a scenario file"]) from None
        except UnicodeDecodeError as e:
            raise ScenarioError(
                [f"not UTF-8 text (byte {e.start}): a scenario is a UTF-8 TOML file"], str(p)
            ) from None
        except OSError as e:
            raise ScenarioError([f"cannot read {p}: {e.strerror}"]) from None
        return cls.from_toml_string(text, source=str(p))

    @classmethod
    def from_toml_string(cls, text: str, source: str | None = None) -> Scenario:
        if text.startswith("\ufeff"):
            text = text[1:]
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise ScenarioError([f"not valid TOML: {e}"], source) from None
        return cls.from_dict(data, source)

    def to_json_dict(self) -> dict:
        return json.loads(self.model_dump_json())

    # -------------------------------------------------------------- identity
    def fingerprint_content(self) -> dict:
        """The JSON of everything that affects the result: :meth:`to_json_dict` without
        ``simulation.threads`` (runs are bit-identical at any thread count) and ``output`` (file names and
        checkpoint cadence). What :meth:`fingerprint` hashes; reproduce manifests hold it as their input."""
        d = self.to_json_dict()
        d["simulation"].pop("threads", None)
        d.pop("output", None)
        return d

    def fingerprint(self) -> str:
        """Hex SHA-256 of :meth:`fingerprint_content` as sorted-key JSON: the scenario's identity, the one
        home of it. It is persisted (checkpoints, snapshot provenance of the peer engines, reproduce
        manifests, validation reuse, the campaign's results store names its folders by it), so its
        definition never changes."""
        from .io.hashing import json_sha256

        return json_sha256(self.fingerprint_content())

    # -------------------------------------------------------------- lookups
    def material_index(self, name: str | None) -> int:
        if name is None:
            return 0
        for i, m in enumerate(self.materials):
            if m.name == name:
                return i
        raise KeyError(name)

    def wall_material_index(self) -> int:
        return self.material_index(self.container.wall_material)

    def smallest_grain(self) -> tuple[float, int, int] | None:
        """(d_min, stage index, material index) of the grain with the smallest Rayleigh time."""
        best = None
        for i, st in enumerate(self.stages):
            if isinstance(st, InsertStage):
                mi = self.material_index(st.material)
                m = self.materials[mi]
                d = _gsd.d_min(st.gsd)
                tr = rayleigh_time(d / 2, m.density, m.youngs_modulus, m.poisson_ratio)
                if best is None or tr < best[0]:
                    best = (tr, d, i, mi)
        return None if best is None else best[1:]

    def rayleigh_limit(self) -> tuple[float, float]:
        """(T_R of the smallest grain, the safe step rayleigh_fraction · T_R)."""
        sg = self.smallest_grain()
        if sg is None:
            raise ScenarioError(["stages: no insert stage, so there is no grain to size the time step"])
        d, _, mi = sg
        m = self.materials[mi]
        tr = rayleigh_time(d / 2, m.density, m.youngs_modulus, m.poisson_ratio)
        return tr, self.simulation.rayleigh_fraction * tr

    def time_step(self) -> float:
        """The user's dt if given (checked), else rayleigh_fraction · T_R(smallest grain)."""
        _, limit = self.rayleigh_limit()
        return self.simulation.dt if self.simulation.dt is not None else limit

    # -------------------------------------------------------------- cross-field checks
    def cross_check(self) -> list[str]:
        problems: list[str] = []
        names = [m.name for m in self.materials]
        for i, n in enumerate(names):
            if names.index(n) != i:
                problems.append(f"materials[{i}].name = {n!r}: duplicate material name")
        c = self.container
        if c.wall_material is not None and c.wall_material not in names:
            problems.append(f"container.wall_material = {c.wall_material!r}: must be one of {names}")
        o = self.output
        if o.snapshot.casefold() == o.checkpoint.casefold():
            problems.append(
                f"output.checkpoint = {o.checkpoint!r}: the same file as output.snapshot (the snapshot would "
                "replace the checkpoint); give them different names"
            )
        has_insert = False
        for i, st in enumerate(self.stages):
            if isinstance(st, SettleStage) and st.min_time > st.max_time:
                problems.append(
                    f"stages[{i}].min_time = {st.min_time:g} s: must not exceed max_time = {st.max_time:g} s"
                )
            if isinstance(st, VibrateStage) and not isinstance(st.axis, str):
                n = math.sqrt(sum(a * a for a in st.axis))
                if not (math.isfinite(n) and n > 1e-12):
                    axis = ", ".join(_fmt_num(a) for a in st.axis)
                    problems.append(
                        f"stages[{i}].axis = [{axis}]: must be a direction (a vector of non-zero length)"
                    )
            if not isinstance(st, InsertStage):
                continue
            has_insert = True
            if st.material is not None and st.material not in names:
                problems.append(f"stages[{i}].material = {st.material!r}: must be one of {names}")
            dmax = _gsd.d_max(st.gsd)
            width = _container_min_width(c)
            if dmax >= width:
                problems.append(
                    f"stages[{i}].gsd: largest grain {dmax:g} m does not fit the container (narrowest "
                    f"width {width:g} m)"
                )
            problems += self._amount_problems(i, st)
            if st.region is not None:
                msg = _region_inside(st.region, c)
                if msg:
                    problems.append(f"stages[{i}].region: {msg}")
                else:
                    size = _region_min_extent(st.region, c)
                    if dmax >= size:
                        problems.append(
                            f"stages[{i}].region: largest grain {dmax:g} m does not fit the region "
                            f"(smallest extent {size:g} m)"
                        )
        if not has_insert:
            problems.append("stages: needs at least one insert stage")
        if problems:
            return problems
        problems.extend(self._periodic_problems())
        if problems:
            return problems
        tr, limit = self.rayleigh_limit()
        dt = self.simulation.dt
        if dt is not None and dt > limit * (1 + 1e-12):
            d, si, mi = self.smallest_grain()
            problems.append(
                f"simulation.dt = {dt:g} s: must be ≤ {limit:.4g} s = rayleigh_fraction "
                f"{self.simulation.rayleigh_fraction:g} × Rayleigh time {tr:.4g} s of the smallest grain "
                f"(d = {d:g} m, material {self.materials[mi].name!r}, stages[{si}])"
            )
        return problems

    def _periodic_problems(self) -> list[str]:
        """Each period must exceed 2 (d_max + skin) (the engines' minimum image needs it)."""
        c = self.container
        if not isinstance(c, BoxContainer) or not c.periodic:
            return []
        inserts = [st for st in self.stages if isinstance(st, InsertStage)]
        d_max = max(_gsd.d_max(st.gsd) for st in inserts)
        d_min = min(_gsd.d_min(st.gsd) for st in inserts)
        skin = self.simulation.skin if self.simulation.skin is not None else 0.25 * d_min
        out = []
        for ax in c.periodic:
            k = "xy".index(ax)
            length = c.hi[k] - c.lo[k]
            need = 2.0 * (d_max + skin)
            if length <= need:
                out.append(
                    f"container.periodic: period along {ax} is {length:g} m; it must exceed "
                    f"2 (d_max + skin) = {need:.4g} m (d_max {d_max:g} m, skin {skin:.4g} m): widen the box "
                    f"or drop {ax!r}"
                )
        return out

    def expected_grains(self, i: int) -> float:
        """Expected number of grains insert stage ``i`` asks for: its count, or the solid volume of its mass
        or bed height over the mean grain volume of its distribution (computed without sampling)."""
        st = self.stages[i]
        if st.count is not None:
            return float(st.count)
        if st.mass is not None:
            volume = st.mass / self.materials[self.material_index(st.material)].density
        else:
            volume = st.bed_height * self.container.cross_section_area() * (1.0 - st.assumed_porosity)
        return volume / _gsd.mean_grain_volume(st.gsd)

    def _amount_problems(self, i: int, st: InsertStage) -> list[str]:
        """A request too large to sample (checked before numpy allocates anything), and components of a mix
        that the grain count is too small to represent."""
        try:
            n = self.expected_grains(i)
        except (ValueError, ZeroDivisionError) as e:
            return [f"stages[{i}].gsd: {e}"]
        amount = next(k for k in ("count", "mass", "bed_height") if getattr(st, k) is not None)
        unit = {"count": "", "mass": " kg", "bed_height": " m"}[amount]
        if not n <= MAX_GRAINS:
            return [
                f"stages[{i}].{amount} = {getattr(st, amount):g}{unit}: about {n:.3g} grains of this "
                f"distribution, more than the {MAX_GRAINS:,} one stage may insert"
            ]
        if isinstance(st.gsd, _gsd.SizesGSD | _gsd.DiscreteGSD):
            w, ranges = _gsd._number_weights(st.gsd)
            for k, (wk, fk) in enumerate(zip(w, st.gsd.fractions, strict=True)):
                if fk > 0 and n * wk < 1.0:
                    lo, hi = ranges[k]
                    what = f"d = {lo:g} m" if lo == hi else f"class [{lo:g}, {hi:g}] m"
                    return [
                        f"stages[{i}].gsd.fractions[{k}] = {fk:g}: {what} would get {n * wk:.3g} of the "
                        f"{n:.4g} grains on average (number share {wk:.3g}), so the sample would lose it; "
                        f"ask for at least {math.ceil(1.0 / wk):,} grains or drop the component"
                    ]
        return []

    # -------------------------------------------------------------- engine config
    def engine_config(self) -> dict:
        """The Rust SimConfig as a JSON-able dict."""
        mats = [
            {
                "youngs_modulus": m.youngs_modulus,
                "poisson_ratio": m.poisson_ratio,
                "restitution": m.restitution,
                "friction": m.friction,
                "rolling_friction": m.rolling_friction,
                "rolling_damping": m.rolling_damping,
                "density": m.density,
            }
            for m in self.materials
        ]
        s = self.simulation
        return {
            "materials": mats,
            "wall_material": self.wall_material_index(),
            "rolling_model": s.rolling_model,
            "container": self.container.engine_json(),
            "gravity": list(s.gravity),
            "fluid": None
            if self.fluid is None
            else {
                "density": self.fluid.density,
                "dynamic_viscosity": self.fluid.dynamic_viscosity,
                "drag": self.fluid.drag,
            },
            "dt": self.time_step(),
            "seed": s.seed,
            "limit_force": s.limit_force,
            "max_overlap_fraction": s.max_overlap_fraction,
            "skin": s.skin,
        }

    def stage_label(self, i: int) -> str:
        st = self.stages[i]
        return st.name or f"{i}:{st.type}"


def _container_min_width(c) -> float:
    if isinstance(c, BoxContainer):
        return min(c.hi[0] - c.lo[0], c.hi[1] - c.lo[1], c.hi[2] - c.lo[2])
    return min(2 * c.radius, c.height)


def _region_min_extent(r, c) -> float:
    if isinstance(r, BoxRegion):
        return min(h - lo for lo, h in zip(r.lo, r.hi, strict=True))
    if isinstance(r, CylinderRegion):
        return min(2 * r.radius, r.z_hi - r.z_lo)
    return min(_container_min_width(c), r.z_hi - r.z_lo)


def _region_inside(r, c, tol: float = 1e-9) -> str | None:
    """None if region r lies inside container c, else a message."""
    zlo, zhi = c.z_lo, c.z_hi
    if isinstance(r, BoxRegion):
        rz = (r.lo[2], r.hi[2])
    else:
        rz = (r.z_lo, r.z_hi)
    if rz[0] < zlo - tol or rz[1] > zhi + tol:
        return f"z range [{rz[0]:g}, {rz[1]:g}] m is outside the container's [{zlo:g}, {zhi:g}] m"
    if isinstance(r, SlabRegion):
        return None
    if isinstance(c, BoxContainer):
        if isinstance(r, BoxRegion):
            lo, hi = r.lo[:2], r.hi[:2]
        else:
            lo = (r.center[0] - r.radius, r.center[1] - r.radius)
            hi = (r.center[0] + r.radius, r.center[1] + r.radius)
        for k, ax in enumerate("xy"):
            if lo[k] < c.lo[k] - tol or hi[k] > c.hi[k] + tol:
                return (
                    f"{ax} range [{lo[k]:g}, {hi[k]:g}] m is outside the container's "
                    f"[{c.lo[k]:g}, {c.hi[k]:g}] m"
                )
        return None
    cx, cy = c.center
    if isinstance(r, BoxRegion):
        far = max(math.hypot(x - cx, y - cy) for x in (r.lo[0], r.hi[0]) for y in (r.lo[1], r.hi[1]))
    else:
        far = math.hypot(r.center[0] - cx, r.center[1] - cy) + r.radius
    if far > c.radius + tol:
        return f"reaches {far:g} m from the cylinder axis, beyond its radius {c.radius:g} m"
    return None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file (raises :class:`ScenarioError`)."""
    return Scenario.from_toml(path)


# ---------------------------------------------------------------------------------------------------------
# error formatting

_TAGS = {
    "insert",
    "settle",
    "vibrate",
    "run",
    "box",
    "cylinder",
    "slab",
    "uniform",
    "sizes",
    "discrete",
    "lognormal",
    # campaign design families (gravelbed.workflows.campaign.design) use the same formatter
    "bimodal",
    "fuller",
    "natural",
}


_TAG_OPTIONS = {
    "type": ("insert", "settle", "vibrate", "run"),
    "gsd": ("uniform", "sizes", "discrete", "lognormal"),
    "container": ("box", "cylinder"),
    "region": ("box", "cylinder", "slab"),
}


def _loc_path(loc: tuple, data: Any) -> str:
    """('stages', 2, 'insert', 'gsd', 'lognormal', 'sigma_g') -> 'stages[2].gsd.sigma_g'.

    Discriminated-union tags that pydantic inserts into the location are dropped (only when the key is not
    actually present in the input at that place); tuple-branch names like 'tuple[...]' too."""
    out = ""
    cur = data
    for item in loc:
        if isinstance(item, int):
            out += f"[{item}]"
            cur = cur[item] if isinstance(cur, list | tuple) and -len(cur) <= item < len(cur) else None
            continue
        s = str(item)
        if isinstance(cur, dict) and s in cur:
            out += ("." if out else "") + s
            cur = cur[s]
            continue
        if s in _TAGS or s.startswith(("tuple[", "list[", "function-", "literal[", "float", "int", "str")):
            continue
        out += ("." if out else "") + s
        cur = None
    return out or "(top level)"


def _fmt_num(x: Any) -> str:
    if isinstance(x, float):
        return f"{x:g}"
    return str(x)


def _describe(err: dict) -> str:
    t = err["type"]
    ctx = err.get("ctx") or {}
    if t == "greater_than_equal":
        return f"must be ≥ {_fmt_num(ctx['ge'])}"
    if t == "greater_than":
        return f"must be > {_fmt_num(ctx['gt'])}"
    if t == "less_than_equal":
        return f"must be ≤ {_fmt_num(ctx['le'])}"
    if t == "less_than":
        return f"must be < {_fmt_num(ctx['lt'])}"
    if t == "missing":
        return "required field is missing"
    if t == "extra_forbidden":
        return "unknown field (check the spelling; see the scenario documentation)"
    if t == "literal_error":
        return f"must be one of {ctx.get('expected')}"
    if t == "union_tag_invalid":
        return f"{ctx.get('discriminator')} must be one of {ctx.get('expected_tags')}"
    if t == "union_tag_not_found":
        disc = str(ctx.get("discriminator", "")).strip("'")
        field = next((str(x) for x in reversed(err["loc"]) if isinstance(x, str)), "")
        options = _TAG_OPTIONS.get(disc if disc == "type" else field)
        return f"needs {disc}" + (f" = one of {', '.join(options)}" if options else "")
    if t in ("too_short", "too_long"):
        return err["msg"].lower()
    if t == "value_error":
        return str(ctx.get("error", err["msg"]))
    return err["msg"][0].lower() + err["msg"][1:]


def format_validation_error(e: ValidationError, data: Any = None) -> list[str]:
    """One line per problem: ``<path> = <value>: <what is allowed>``."""
    grouped: dict[str, list[str]] = {}
    for err in e.errors(include_url=False):
        path = _loc_path(err["loc"], data)
        what = _describe(err)
        if err["type"] in ("missing", "union_tag_not_found") or (
            err["type"] == "value_error" and isinstance(err.get("input"), dict)
        ):
            head = path
        else:
            head = f"{path} = {_fmt_value(err.get('input'))}"
        whats = grouped.setdefault(head, [])
        if what not in whats:
            whats.append(what)
    # alternatives of one union field are reported on one line
    return [f"{head}: {'; or '.join(whats)}" for head, whats in grouped.items()]


def _fmt_value(v: Any) -> str:
    if isinstance(v, str):
        return repr(v)
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_fmt_value(x)}" for k, x in v.items()) + "}"
    return str(v)
