"""Deprecated import path, kept for one release: the cross-section analysis moved to
:mod:`gravelbed.analysis.sections` (planes, eqs 5-10) and :mod:`gravelbed.analysis.slabs` (slab volumes,
bulk porosity), its tables to :mod:`gravelbed.io.tables` and :func:`load_snapshot` to
:mod:`gravelbed.io.load`. Importing this module warns and re-exports their public names; ``load_snapshot``
keeps its old ``container_from`` (a scenario TOML) argument here."""

import warnings

from .analysis.sections import *  # noqa: F403
from .analysis.sections import __all__ as _sections_all
from .analysis.slabs import *  # noqa: F403
from .analysis.slabs import __all__ as _slabs_all
from .grains.classes import class_labels
from .io.tables import *  # noqa: F403
from .io.tables import __all__ as _tables_all

__all__ = [*_sections_all, *_slabs_all, *_tables_all, "class_labels", "load_snapshot"]

warnings.warn(
    "gravelbed.sections is deprecated and will be removed: import gravelbed.analysis.sections "
    "(and .analysis.slabs, .io.tables, .io.load)",
    DeprecationWarning,
    stacklevel=2,
)


def load_snapshot(path, container_from=None):
    """The old signature of :func:`gravelbed.io.load.load_snapshot`: ``container_from`` is a scenario TOML
    whose container replaces the snapshot's."""
    from .io.load import load_snapshot as load

    if container_from is None:
        return load(path)
    from .scenario import load_scenario
    from .snapshot import Container

    return load(path, Container.from_scenario(load_scenario(container_from).container), str(container_from))
