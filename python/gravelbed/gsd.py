"""Deprecated import path, kept for one release: grain size distributions
moved to :mod:`gravelbed.grains.distributions`.
Importing this module warns and re-exports that module's public names."""

import warnings

from .grains.distributions import *  # noqa: F403
from .grains.distributions import __all__  # noqa: F401

warnings.warn(
    "gravelbed.gsd is deprecated and will be removed: import gravelbed.grains.distributions",
    DeprecationWarning,
    stacklevel=2,
)
