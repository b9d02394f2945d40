"""Figures (matplotlib, Agg backend)."""

from .profiles import *  # noqa: F403
from .profiles import __all__  # noqa: F401
