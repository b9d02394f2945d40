"""Deprecated import path, kept for one release: the code generation of sample-level models moved to
:mod:`gravelbed.coupling.codegen`. Importing this module warns and re-exports that module's public names."""

import warnings

from .coupling.codegen import *  # noqa: F403
from .coupling.codegen import __all__  # noqa: F401

warnings.warn(
    "gravelbed.codegen_sample is deprecated and will be removed: import gravelbed.coupling.codegen",
    DeprecationWarning,
    stacklevel=2,
)
