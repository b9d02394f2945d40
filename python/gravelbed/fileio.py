"""Deprecated import path, kept for one release: the atomic writers moved to :mod:`gravelbed.io.atomic`
(their one home). Importing this module warns and re-exports that module's public names."""

import warnings

from .io.atomic import *  # noqa: F403
from .io.atomic import __all__  # noqa: F401

warnings.warn(
    "gravelbed.fileio is deprecated and will be removed: import gravelbed.io.atomic",
    DeprecationWarning,
    stacklevel=2,
)
