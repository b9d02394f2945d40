"""Deprecated import path, kept for one release: grain-size samples and scales
moved to :mod:`gravelbed.grains.sample`.
Importing this module warns and re-exports that module's public names."""

import warnings

from .grains.sample import *  # noqa: F403
from .grains.sample import __all__  # noqa: F401

warnings.warn(
    "gravelbed.grainsize is deprecated and will be removed: import gravelbed.grains.sample",
    DeprecationWarning,
    stacklevel=2,
)
