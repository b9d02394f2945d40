"""Handing porosity to other models.

* :mod:`.layers`: a layered bed (:func:`read_layers`) and its porosity per layer (:func:`layer_porosity`);
* :mod:`.writers`: one input writer per river model (TELEMAC-GAIA, Delft3D-4, SCHISM, CROCO/MUSTANG,
  HEC-RAS) behind the registry :data:`WRITERS`;
* :mod:`.model_input`: the files of a model for a bed (:func:`model_input_files`, :func:`write_model_input`);
* :mod:`.codegen`: Fortran 2008 / C99 source of a surrogate model (``gravelbed export --format fortran|c``),
  imported on its own (it loads the surrogate).

What could be verified against each model's source and what could not is listed per keyword in
``docs/model-inputs.md``; every generated file repeats it in its header.
"""

from .layers import (
    DEFAULT_POROSITY_METHOD,
    PREDICTOR_METHODS,
    SURROGATE_METHOD,
    BedLayer,
    LayeredBed,
    LayerPorosity,
    layer_porosity,
    layered_bed,
    read_layers,
)
from .model_input import model_input_files, write_model_input
from .writers import MODELS, WRITERS, Writer, schism_wooster_porosity

__all__ = [
    "MODELS",
    "WRITERS",
    "Writer",
    "PREDICTOR_METHODS",
    "SURROGATE_METHOD",
    "DEFAULT_POROSITY_METHOD",
    "BedLayer",
    "LayeredBed",
    "LayerPorosity",
    "read_layers",
    "layered_bed",
    "layer_porosity",
    "schism_wooster_porosity",
    "write_model_input",
    "model_input_files",
]
