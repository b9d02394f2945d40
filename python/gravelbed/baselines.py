"""Deprecated import path, kept for one release: the baselines moved to :mod:`gravelbed.learn.baselines` (the
table-and-figures run to :mod:`gravelbed.workflows.baselines`). Importing this module warns and re-exports
that module's public names."""

import warnings

from .learn.baselines import *  # noqa: F403
from .learn.baselines import __all__ as _moved
from .plots.parity import parity_plot  # noqa: F401
from .workflows.baselines import run_baselines  # noqa: F401

__all__ = [*_moved, "parity_plot", "run_baselines"]

warnings.warn(
    "gravelbed.baselines is deprecated and will be removed: import gravelbed.learn.baselines",
    DeprecationWarning,
    stacklevel=2,
)
