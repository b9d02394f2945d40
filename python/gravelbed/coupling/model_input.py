"""The input files of a river model for a layered bed: :func:`model_input_files` (their text) and
:func:`write_model_input` (read the layers, compute the porosity per layer, write the files), through the
writer registry :data:`gravelbed.coupling.writers.WRITERS`."""

from __future__ import annotations

import os
from pathlib import Path

from ..io.atomic import atomic_write_text
from .layers import DEFAULT_POROSITY_METHOD, LayeredBed, LayerPorosity, layer_porosity, read_layers
from .safe_text import FILE_NAME
from .writers import MODELS, WRITERS, ModelFiles
from .writers._common import ascii_text

__all__ = ["model_input_files", "write_model_input"]


def model_input_files(
    bed: LayeredBed,
    por: LayerPorosity,
    model: str,
    main_name: str = "model-input",
    active_layer_m: float | None = None,
) -> ModelFiles:
    """The text of every file of ``model`` ({role: text}; role ``main`` plus, for ``gaia`` with layers
    of different composition ``user_bed_init``, for ``delft3d`` ``inicomp`` and ``sed``).
    ``active_layer_m``: GAIA's ACTIVE LAYER THICKNESS (default: the top layer's thickness)."""
    _check_options(model, active_layer_m=active_layer_m)
    # the sibling files' names go into the main file as values (GAIA's FORTRAN FILE = '...', Delft3D's
    # IniComp = ...): a quote, a newline or a comment sign in the output name would break out of them
    if not FILE_NAME.fullmatch(main_name):
        raise ValueError(
            f"output: file name {main_name!r} is not allowed here: the model's files name each other, so "
            "use letters, digits, '_', '-' and '.' only"
        )
    if model not in MODELS:
        raise ValueError(f"model = {model!r}: must be one of {', '.join(MODELS)}")
    if len(por.values) != len(bed.layers):
        raise ValueError(f"porosity: {len(por.values)} values for {len(bed.layers)} layers")
    for lay, n in zip(bed.layers, por.values, strict=True):
        if not (0.0 < n < 1.0):
            raise ValueError(f"layers[{lay.name}] porosity = {n:g}: must lie in (0, 1)")
    writer = WRITERS[model]
    names = {role: writer.sibling_name(main_name, role) for role in writer.siblings}
    options = {"active_layer_m": active_layer_m} if "active_layer_m" in writer.options else {}
    files = writer.files(bed, por, names, **options)
    return {role: ascii_text(text) for role, text in files.items()}


def _check_options(model: str, flag: str = "", **options: object) -> None:
    """A given option ``model``'s writer does not take is a ValueError (``flag``: the CLI's ``--`` prefix)."""
    writer = WRITERS.get(model)
    for name, value in options.items():
        if value is not None and (writer is None or name not in writer.options):
            raise ValueError(f"{flag}{name.replace('_', '-') if flag else name} is a GAIA keyword "
                             f"(ACTIVE LAYER THICKNESS), not one of {model}")  # fmt: skip


def write_model_input(
    layers_path: str | os.PathLike,
    model: str,
    output: str | os.PathLike,
    porosity_from: str = DEFAULT_POROSITY_METHOD,
    *,
    location: float | None = None,
    density: float | None = None,
    active_layer_m: float | None = None,
    friction: float | None = None,
    protocol: str | None = None,
) -> tuple[LayeredBed, LayerPorosity, list[Path]]:
    """Read ``layers_path``, compute the porosity per layer and write the files of ``model``: ``output``
    and, where the model needs more files, those beside it (``<stem>_inicomp.ini`` and ``<stem>.sed``
    for Delft3D, ``<stem>_user_bed_init.f`` for GAIA with layers of different composition). The porosity
    method ``porosity_from`` is :func:`layer_porosity`'s (default the shipped surrogate, with ``friction``
    and ``protocol``). Returns the bed, the porosities and the paths written."""
    if model not in MODELS:
        raise ValueError(f"model = {model!r}: must be one of {', '.join(MODELS)}")
    _check_options(model, "--", active_layer_m=active_layer_m)
    bed = read_layers(layers_path, density)
    por = layer_porosity(bed, porosity_from, location, friction, protocol)
    out = Path(output)
    files = model_input_files(bed, por, model, out.name, active_layer_m)
    written = []
    for role, text in files.items():
        path = out if role == "main" else out.with_name(WRITERS[model].sibling_name(out.name, role))
        atomic_write_text(path, text)
        written.append(path)
    return bed, por, written
