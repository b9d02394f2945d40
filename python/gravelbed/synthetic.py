"""Deprecated import path, kept for one release: the synthetic packings
moved to :mod:`gravelbed.analysis.synthetic`.
Importing this module warns and re-exports that module's public names."""

import warnings

from .analysis.synthetic import *  # noqa: F403
from .analysis.synthetic import __all__  # noqa: F401

warnings.warn(
    "gravelbed.synthetic is deprecated and will be removed: import gravelbed.analysis.synthetic",
    DeprecationWarning,
    stacklevel=2,
)
