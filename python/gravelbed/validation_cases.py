"""Deprecated import path, kept for one release: the Case-1 scenarios moved to
:mod:`gravelbed.workflows.validation.mcgeary`. Importing this module warns and re-exports that module's
public names."""

import warnings

from .workflows.validation.mcgeary import *  # noqa: F403
from .workflows.validation.mcgeary import __all__  # noqa: F401

warnings.warn(
    "gravelbed.validation_cases is deprecated and will be removed: "
    "import gravelbed.workflows.validation.mcgeary",
    DeprecationWarning,
    stacklevel=2,
)
