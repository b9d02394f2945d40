"""Deprecated import path, kept for one release: users' sample porosity moved to
:mod:`gravelbed.workflows.sample_porosity`. Importing this module warns and re-exports that module's
public names."""

import warnings

from .workflows.sample_porosity import *  # noqa: F403
from .workflows.sample_porosity import __all__  # noqa: F401

warnings.warn(
    "gravelbed.porosity is deprecated and will be removed: import gravelbed.workflows.sample_porosity",
    DeprecationWarning,
    stacklevel=2,
)
