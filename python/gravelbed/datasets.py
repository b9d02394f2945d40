"""Deprecated import path, kept for one release: the datasets moved to :mod:`gravelbed.learn.datasets`.
Importing this module warns and re-exports that module's public names."""

import warnings

from .learn.datasets import *  # noqa: F403
from .learn.datasets import __all__  # noqa: F401

warnings.warn(
    "gravelbed.datasets is deprecated and will be removed: import gravelbed.learn.datasets",
    DeprecationWarning,
    stacklevel=2,
)
