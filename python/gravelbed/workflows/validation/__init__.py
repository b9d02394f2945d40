"""The engine against the paper's experiments."""

from . import mcgeary, report
from .mcgeary import *  # noqa: F403
from .report import *  # noqa: F403

__all__ = [*report.__all__, *mcgeary.__all__]
