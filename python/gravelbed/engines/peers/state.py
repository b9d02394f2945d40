"""The starting state of a peer run as data: the grains placed before the engine starts.

Its own module so that :mod:`.box` (which pads the simulation box around these grains) and :mod:`.start`
(which places them) both import it without importing each other; ``peers.start.InitialState`` and
``peers.InitialState`` re-export it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["InitialState"]


@dataclass
class InitialState:
    """The grains a peer run starts from (SI units: m, m/s), in the order they are written to the data file,
    and how they were placed."""

    positions: np.ndarray  # (n, 3)
    radii: np.ndarray  # (n,)
    materials: np.ndarray  # (n,) uint32, 0-based
    velocities: np.ndarray  # (n, 3)
    n_leading_inserts: int  # stages consumed (the leading insert stages)
    method: str = "gravelbed random sequential insertion (Python), each stage's grains largest first"

    @property
    def n(self) -> int:
        return int(self.radii.shape[0])
