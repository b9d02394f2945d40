"""Deprecated import path, kept for one release: the validation cases moved to
:mod:`gravelbed.workflows.validation` (one module per case). Importing this module warns and re-exports
that module's public names."""

import warnings

from .workflows.validation import *  # noqa: F403
from .workflows.validation import __all__  # noqa: F401

warnings.warn(
    "gravelbed.validation is deprecated and will be removed: import gravelbed.workflows.validation",
    DeprecationWarning,
    stacklevel=2,
)
