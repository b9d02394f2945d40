"""One input writer per river model, behind one registry: :data:`WRITERS` maps the model name of
``gravelbed model-input --model`` to its :class:`Writer` (``gaia``, ``delft3d``, ``schism``, ``mustang``,
``hecras``; the order of :data:`MODELS` is the order of the CLI help). Every writer returns the text of its
files by role (:data:`ModelFiles`); :func:`gravelbed.coupling.model_input_files` checks the input, calls
it and keeps the text ASCII."""

from . import delft3d, gaia, hecras, mustang, schism
from ._common import ModelFiles, Writer
from .schism import schism_wooster_porosity

__all__ = ["MODELS", "WRITERS", "ModelFiles", "Writer", "schism_wooster_porosity"]

WRITERS: dict[str, Writer] = {w.model: w for w in (gaia.WRITER, delft3d.WRITER, schism.WRITER,
                                                   mustang.WRITER, hecras.WRITER)}  # fmt: skip
MODELS = tuple(WRITERS)
