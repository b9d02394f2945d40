"""gravelbed: porosity of gravel river beds from their grain size distribution.

The package imports nothing heavy at start-up; these are loaded on first use:

* ``gravelbed.predict_porosity(model, X)``: the surrogate's numpy-only prediction
  (:func:`gravelbed.learn.portable.predict_porosity`);
* ``gravelbed.porosity_from_sieve(sizes_mm, retained, pan=...)``, ``gravelbed.porosity_from_percentiles(
  {16: ..., 50: ..., 84: ...})``, ``gravelbed.porosity_from_files("lab/*.xlsx")`` and
  ``gravelbed.predict_samples(samples)`` (or ``porosity_table``): every porosity formula (and the
  surrogate with ``model=``) as a pandas DataFrame, one row per sample × method, with flags and the
  recommended value
  (:mod:`gravelbed.workflows.sample_porosity`);
* ``gravelbed.read_samples(path)`` / ``gravelbed.GrainSizeSample``: users' sample files and samples.
"""

from typing import Any

from ._version import __version__

_LAZY = {
    "predict_porosity": "gravelbed.learn.portable",
    "porosity_from_sieve": "gravelbed.workflows.sample_porosity",
    "porosity_from_percentiles": "gravelbed.workflows.sample_porosity",
    "porosity_from_files": "gravelbed.workflows.sample_porosity",
    "porosity_table": "gravelbed.workflows.sample_porosity",
    "predict_samples": "gravelbed.workflows.sample_porosity",
    "read_samples": "gravelbed.io.samples",
    "GrainSizeSample": "gravelbed.grains.sample",
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'gravelbed' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
