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

from ._base import MAX_DENSITY as MAX_DENSITY
from ._base import MAX_GRAINS as MAX_GRAINS
from .errors import ScenarioError, format_validation_error
from .geometry import (
    BoxContainer,
    BoxRegion,
    Container,
    CylinderContainer,
    CylinderRegion,
    Region,
    SlabRegion,
    region_engine_json,
)
from .model import Scenario, load_scenario
from .settings import Fluid, Material, Output, SimulationSettings, rayleigh_time
from .stages import InsertStage, RunStage, SettleStage, Stage, VibrateStage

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

# not in __all__ (as before the split), still names of this module: the union types and these helpers
_MODULE_NAMES = (Container, Region, Stage, region_engine_json)
