"""What every model-input writer shares: the :class:`Writer` record of the registry, the header every
generated file starts with, ASCII-only text (the models read their input with Fortran) and number and
list formatting. A layer name is printed only through :func:`~gravelbed.coupling.safe_text.layer_text`
(the writers import it from here), each header line through :func:`~gravelbed.coupling.safe_text.one_line`."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ..._version import __version__
from ..layers import LayeredBed, LayerPorosity
from ..safe_text import layer_text, one_line

#: the text of each file a writer produces, by role: ``main`` is the file asked for, the others go beside it
ModelFiles = dict[str, str]


@dataclass(frozen=True)
class Writer:
    """One river model's input writer.

    ``files(bed, por, names, **options)`` returns the text of every file (:data:`ModelFiles`); ``names``
    maps each role other than ``main`` to the name of its file beside the main file (``<stem><suffix>``
    of :attr:`siblings`), so that the main file can refer to it. ``options`` names the keyword options
    the writer takes (GAIA: ``active_layer_m``)."""

    model: str
    files: Callable[..., ModelFiles]
    siblings: Mapping[str, str] = field(default_factory=dict)
    options: tuple[str, ...] = ()

    def sibling_name(self, main_name: str, role: str) -> str:
        """File name of ``role`` beside a main file named ``main_name``."""
        return Path(main_name).stem + self.siblings[role]


def header_lines(bed: LayeredBed, por: LayerPorosity, model_text: str) -> list[str]:
    """The header every generated file starts with (the writer adds its comment sign): where the input
    and the porosity come from and the layers; every line one line (:func:`one_line`), every layer name
    through :func:`layer_text`."""
    out = [
        f"written by gravelbed {__version__} (gravelbed model-input)",
        f"input: {bed.source}",
        f"porosity: {por.method} — {por.detail}",
        f"model: {model_text}",
        "layers (top first): name, thickness m, porosity",
    ]
    out += [
        f"  {layer_text(lay.name)}: {lay.thickness_m:.6g} m, n = {n:.4f}" + (f" ({flag})" if flag else "")
        for lay, n, flag in zip(bed.layers, por.values, por.flags, strict=True)
    ]
    if por.domain:
        lv = f"{100 * por.level:.0f}% " if por.level is not None else ""
        out.append(f"surrogate per layer: {lv}interval; training domain (standardised distance)")
        ivs_all = por.intervals or (None,) * len(por.domain)
        for lay, iv, dom in zip(bed.layers, ivs_all, por.domain, strict=True):
            ivs = f"{iv[0]:.4f}-{iv[1]:.4f}" if iv is not None else "no interval"
            out.append(f"  {layer_text(lay.name)}: {ivs}; {dom}")
    return [one_line(h) for h in out]


_ASCII = {
    "σφ": "sigma_phi",
    "σg": "sigma_g",
    "φ": "phi",
    "ψ": "psi",
    "—": "-",
    "–": "-",
    "±": "+/-",
    "³": "3",
    "≥": ">=",
    "≤": "<=",
    "²": "2",
    "·": "*",
}


def ascii_text(text: str) -> str:
    """Model input files are read by Fortran: keep them ASCII."""
    for k, v in _ASCII.items():
        text = text.replace(k, v)
    return text.encode("ascii", "replace").decode("ascii")


def fmt(x: float) -> str:
    return f"{x:.6g}"


def real(x: float) -> str:
    """A REAL value with a decimal point or exponent (``2650.``, ``0.1``, ``1e-05``)."""
    t = fmt(x)
    return t if any(c in t for c in ".e") else t + "."


def wrap_list(key: str, values: Sequence[str], sep: str = ";", width: int = 71) -> list[str]:
    """``KEY = v1;v2;…`` broken after a separator so that no line exceeds ``width`` columns."""
    lines: list[str] = []
    cur = f"{key} = "
    for i, v in enumerate(values):
        piece = v + (sep if i < len(values) - 1 else "")
        if len(cur) + len(piece) > width and cur.strip():
            lines.append(cur.rstrip())
            cur = ""
        cur += piece
    lines.append(cur)
    return lines


def need_uniform(bed: LayeredBed, model: str, why: str) -> None:
    if not bed.uniform_composition():
        raise ValueError(f"model {model}: every layer must have the same fractions — {why}")
