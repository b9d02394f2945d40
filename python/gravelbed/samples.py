"""Deprecated import path, kept for one release: the readers of users' sample files
moved to :mod:`gravelbed.io.samples`.
Importing this module warns and re-exports that module's public names."""

import warnings

from .io.samples import *  # noqa: F403
from .io.samples import __all__  # noqa: F401

warnings.warn(
    "gravelbed.samples is deprecated and will be removed: import gravelbed.io.samples",
    DeprecationWarning,
    stacklevel=2,
)
