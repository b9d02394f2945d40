"""Deprecated import path, kept for one release: the scores R, RMSE, MAE
moved to :mod:`gravelbed.analysis.metrics`.
Importing this module warns and re-exports that module's public names."""

import warnings

from .analysis.metrics import *  # noqa: F403
from .analysis.metrics import __all__  # noqa: F401

warnings.warn(
    "gravelbed.metrics is deprecated and will be removed: import gravelbed.analysis.metrics",
    DeprecationWarning,
    stacklevel=2,
)
