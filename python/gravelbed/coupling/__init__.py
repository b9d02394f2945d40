"""Handing porosity to other models: layered beds and their input files for river models (``layers``)
and Fortran/C source of a surrogate (``codegen``)."""

from .layers import *  # noqa: F403
from .layers import __all__  # noqa: F401
