"""Deprecated import path, kept for one release: the infiltration analysis
moved to :mod:`gravelbed.analysis.infiltration`.
Importing this module warns and re-exports that module's public names."""

import warnings

from .analysis.infiltration import *  # noqa: F403
from .analysis.infiltration import __all__  # noqa: F401

warnings.warn(
    "gravelbed.infiltration is deprecated and will be removed: import gravelbed.analysis.infiltration",
    DeprecationWarning,
    stacklevel=2,
)
