"""Deprecated import path, kept for one release: the paper's pipeline moved to
:mod:`gravelbed.workflows.reproduce`. Importing this module warns and re-exports that module's public
names."""

import warnings

from .workflows.reproduce import *  # noqa: F403
from .workflows.reproduce import __all__  # noqa: F401

warnings.warn(
    "gravelbed.reproduce is deprecated and will be removed: import gravelbed.workflows.reproduce",
    DeprecationWarning,
    stacklevel=2,
)
