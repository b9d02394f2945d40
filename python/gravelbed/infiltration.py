"""Deprecated import path, kept for one release: the infiltration analysis
moved to :mod:`gravelbed.analysis.infiltration`.
Importing this module warns and re-exports that module's public names."""

import warnings

from .analysis.infiltration import *  # noqa: F403

# percentile_diameter: the old name of gsd_mass_percentile, not in __all__; it warns when called
from .analysis.infiltration import __all__, percentile_diameter  # noqa: F401

warnings.warn(
    "gravelbed.infiltration is deprecated and will be removed: import gravelbed.analysis.infiltration",
    DeprecationWarning,
    stacklevel=2,
)
