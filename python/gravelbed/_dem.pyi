"""Type stub of the native DEM engine `gravelbed._dem` (Rust, crates/dem-py)."""

from typing import Any

import numpy as np
import numpy.typing as npt

ENGINE_VERSION: str

class EngineError(RuntimeError):
    """Base class of engine failures (checkpoint errors, blow-ups)."""

class BlowUpError(EngineError):
    """The simulation became unphysical; the message names particle id, step and likely cause."""

class ConfigError(ValueError):
    """Invalid configuration or input (field and allowed range in the message), or dt above the limit."""

class Simulation:
    """A DEM simulation. `config_json` is a SimConfig as JSON (see crates/dem/src/config.rs)."""

    def __init__(self, config_json: str, threads: int | None = None) -> None: ...
    def add_particles(
        self,
        positions: npt.ArrayLike,
        radii: npt.ArrayLike,
        materials: npt.ArrayLike,
        velocities: npt.ArrayLike | None = None,
    ) -> None: ...
    def insert_random(
        self,
        radii: npt.ArrayLike,
        materials: npt.ArrayLike,
        region_json: str,
        max_attempts: int = 2000,
        velocity: tuple[float, float, float] = (0.0, 0.0, 0.0),
        all_or_nothing: bool = False,
    ) -> int: ...
    def run(self, steps: int) -> None: ...
    def set_vibration(self, axis: tuple[float, float, float], amplitude: float, period: float) -> None: ...
    def clear_vibration(self) -> None: ...
    @property
    def time(self) -> float: ...
    @property
    def step(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @property
    def n_particles(self) -> int: ...
    @property
    def threads(self) -> int: ...
    @property
    def config_json(self) -> str: ...
    def __len__(self) -> int: ...
    def kinetic_energy(self) -> float: ...
    def arrays(self) -> dict[str, np.ndarray]: ...
    def wall_offset(self) -> tuple[float, float, float]: ...
    def stats(self) -> dict[str, Any]: ...
    def checkpoint(self) -> bytes: ...
    @staticmethod
    def restore(data: bytes, threads: int | None = None) -> Simulation: ...

def rayleigh_time(radius: float, density: float, youngs_modulus: float, poisson_ratio: float) -> float: ...
def max_time_step(radius: float, density: float, youngs_modulus: float, poisson_ratio: float) -> float: ...
def folded_forward(
    X: npt.ArrayLike,
    A: npt.ArrayLike,
    c: npt.ArrayLike,
    B: npt.ArrayLike,
    d: npt.ArrayLike,
    threads: int | None = None,
) -> np.ndarray:
    """y = tanh(X·A + c)·B + d of the folded surrogate, an (n, m) float64 array (crates/surrogate).

    X (n, p), A (p, H), c (H,), B (H, m), d (m,), any float-convertible arrays. tanh is the crate's
    vectorised one (max error 2.2e-16 absolute against libm); the result is bit-identical for any
    ``threads`` (None: all cores). A wrong shape raises ValueError naming the argument."""

def folded_forward_kernel() -> str:
    """Instruction set folded_forward uses on this CPU: "avx512", "avx2" or "portable" (SSE2)."""
