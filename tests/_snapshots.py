"""A tiny snapshot for the CLI tests: five 8 mm grains on a diagonal in a box (the shared fixture of the
error-path, no-overwrite and limits tests)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gravelbed.snapshot import Container, Snapshot


def five_grain_snapshot(path: Path, hi: tuple[float, float, float] = (0.1, 0.1, 0.1)) -> Path:
    """Save five grains (radius 4 mm, centres 0.05–0.09 m on the diagonal) in the box (0, 0, 0)–``hi``."""
    n = 5
    Snapshot(
        ids=np.arange(1, n + 1),
        types=np.zeros(n),
        positions=np.full((n, 3), 0.05) + np.arange(n)[:, None] * 0.01,
        velocities=np.zeros((n, 3)),
        angular_velocities=np.zeros((n, 3)),
        radii=np.full(n, 0.004),
        masses=np.full(n, 1e-4),
        container=Container(kind="box", lo=(0, 0, 0), hi=hi),
    ).save(path)
    return path
