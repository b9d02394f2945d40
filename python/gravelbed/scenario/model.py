"""``Scenario``: the whole file, its cross-checks, its engine configuration and its fingerprint (the one home
of a scenario's identity); ``load_scenario``."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Annotated

from pydantic import (
    Field,
    ValidationError,
)

from ..grains import distributions as _gsd
from ._base import MAX_GRAINS, _Model
from .errors import ScenarioError, _fmt_num, format_validation_error
from .geometry import (
    BoxContainer,
    Container,
    _container_min_width,
    _region_inside,
    _region_min_extent,
)
from .settings import Fluid, Material, Output, SimulationSettings, rayleigh_time
from .stages import InsertStage, SettleStage, Stage, VibrateStage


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
        from ..io.hashing import json_sha256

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


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file (raises :class:`ScenarioError`)."""
    return Scenario.from_toml(path)
