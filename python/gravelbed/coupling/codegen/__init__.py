"""Dependency-free Fortran 2008 and C99 source generated from a trained surrogate model."""

from . import fortran, fortran_sample
from .fortran import *  # noqa: F403
from .fortran_sample import *  # noqa: F403

__all__ = [*fortran.__all__, *fortran_sample.__all__]
