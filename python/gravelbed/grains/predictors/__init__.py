"""Porosity predictors the surrogate is compared against: empirical formulas and packing models.

Everything is vectorised over rows (one row = one grain-size composition). Porosity n is the void
fraction (0–1); diameters are in mm where a formula was fitted in mm. Which published version of
each formula is implemented, how it was checked and where two public versions disagree is
written in ``docs/predictors.md``; the docstrings say it in short.

What each empirical predictor takes is declared in ``PREDICTOR_INPUTS`` (argument -> statistic id
of ``INPUT_STATISTICS``, with the units: D50 in **mm** for Komura, Carling & Reader, Wu & Wang);
``predict_empirical`` evaluates one from such statistics, ``empirical_statistics`` computes them
from class fractions and ``sample_statistics`` from a ``gravelbed.grains.sample.GrainSizeSample``.

One module per job, every name re-exported here (``gravelbed.grains.predictors.X`` is the path to use):
:mod:`.grading` the grain-size statistics of class fractions the formulas take, :mod:`.empirical` the
empirical formulas and what each takes (``PREDICTOR_INPUTS``), :mod:`.packing` the linear (Yu & Standish)
and compressible (de Larrard) packing models.
"""

from __future__ import annotations

from .empirical import (
    EMPIRICAL_PREDICTORS,
    FRINGS_P_READINGS_MM,
    INPUT_STATISTICS,
    PREDICTOR_INPUTS,
    PredictorValidityWarning,
    carling_reader,
    empirical_statistics,
    frings,
    inside_validity,
    komura,
    predict_empirical,
    sample_statistics,
    wooster,
    wu_wang,
)
from .grading import (
    class_bounds,
    class_fraction_percentile,
    fraction_finer,
    grading_statistics,
    percentile_diameter,  # noqa: F401  (the deprecated old name, not in __all__: it warns when called)
    representative_diameters,
    sorting_phi,
)
from .packing import (
    CPM_K_POURED,
    CPM_K_VIBRATED,
    cpm_loosening,
    cpm_porosity,
    cpm_virtual_packing_density,
    cpm_wall,
    furnas_minimum_porosity,
    lpm_binary,
    lpm_porosity,
    yzs_filling,
    yzs_occupation,
)

__all__ = [
    "PredictorValidityWarning",
    "class_bounds",
    "representative_diameters",
    "class_fraction_percentile",
    "fraction_finer",
    "sorting_phi",
    "grading_statistics",
    "komura",
    "carling_reader",
    "wu_wang",
    "wooster",
    "frings",
    "FRINGS_P_READINGS_MM",
    "EMPIRICAL_PREDICTORS",
    "INPUT_STATISTICS",
    "PREDICTOR_INPUTS",
    "empirical_statistics",
    "sample_statistics",
    "predict_empirical",
    "inside_validity",
    "yzs_filling",
    "yzs_occupation",
    "furnas_minimum_porosity",
    "lpm_binary",
    "lpm_porosity",
    "cpm_loosening",
    "cpm_wall",
    "cpm_virtual_packing_density",
    "cpm_porosity",
    "CPM_K_POURED",
    "CPM_K_VIBRATED",
]
