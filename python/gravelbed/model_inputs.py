"""Deprecated import path, kept for one release: the bed-layer input writers moved to
:mod:`gravelbed.coupling` (layers, one writer per model, the registry). Importing this module warns and
re-exports that module's public names."""

import warnings

from .coupling import *  # noqa: F403
from .coupling import __all__  # noqa: F401

warnings.warn(
    "gravelbed.model_inputs is deprecated and will be removed: import gravelbed.coupling",
    DeprecationWarning,
    stacklevel=2,
)
