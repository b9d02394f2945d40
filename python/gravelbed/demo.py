"""Deprecated import path, kept for one release: the demo moved to :mod:`gravelbed.workflows.demo`. Importing
this module warns and re-exports that module's public names."""

import warnings

from .workflows.demo import *  # noqa: F403
from .workflows.demo import __all__  # noqa: F401

warnings.warn(
    "gravelbed.demo is deprecated and will be removed: import gravelbed.workflows.demo",
    DeprecationWarning,
    stacklevel=2,
)
