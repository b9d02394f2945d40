"""Deprecated import path, kept for one release: the empirical porosity predictors
moved to :mod:`gravelbed.grains.predictors`.
Importing this module warns and re-exports that module's public names."""

import warnings

from .grains.predictors import *  # noqa: F403

# percentile_diameter: the old name of class_fraction_percentile, not in __all__; it warns when called
from .grains.predictors import __all__, percentile_diameter  # noqa: F401

warnings.warn(
    "gravelbed.predictors is deprecated and will be removed: import gravelbed.grains.predictors",
    DeprecationWarning,
    stacklevel=2,
)
