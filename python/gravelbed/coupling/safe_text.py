"""Text from the user's files that gravelbed prints into the files it generates, in one place: what it may
hold and how it is made harmless.

A string read from an input (a model file's metadata, a layer name, a file name) is never pasted into
generated code as it is: a line break ends a Fortran comment (``!``), a GAIA steering-file comment
(``/``), a Delft3D INI comment (``#``) or a namelist line, a quote ends a string, ``*/`` a C comment.

* :func:`comment_text`: free text in a comment of the exported C/Fortran source (``gravelbed export``);
* :data:`LAYER_NAME` / :data:`LAYER_NAME_RULE`: the form of a layer name that :func:`read_layers
  <gravelbed.coupling.layers.read_layers>` and :class:`~gravelbed.coupling.layers.LayeredBed` accept;
  :func:`layer_text`: a layer name as every model-input writer prints it (comments, keys, table columns),
  the same characters, so that a name that got past the check still cannot break out;
* :data:`FILE_NAME`: the form of an output file name that the generated files name each other by (GAIA's
  ``FORTRAN FILE = '...'``, Delft3D's ``IniComp = ...``);
* :func:`one_line`: a line of a generated header (a path, a method's provenance) kept on its line;
* :func:`quoted`: a rejected value shown in an error message, on one line and cut short.

Each replaces what it does not keep by ``_`` and returns valid text unchanged."""

from __future__ import annotations

import re

__all__ = [
    "comment_text",
    "FILE_NAME",
    "LAYER_NAME",
    "LAYER_NAME_MAX",
    "LAYER_NAME_RULE",
    "layer_text",
    "one_line",
    "quoted",
]


def _replace(value: object, unsafe: re.Pattern[str], max_len: int) -> str:
    """``value`` as text with every character ``unsafe`` matches replaced by '_', cut at ``max_len``."""
    text = unsafe.sub("_", str(value))
    return text if len(text) <= max_len else text[: max_len - 3] + "..."


# what a string from the model file (or a file name) may keep when it is printed into a comment of the
# generated source: letters and digits of any script and a few ASCII signs; no '*' (C's "*/" ends a
# comment), no backslash (line splicing), no quote, no '?' (trigraphs), no line break or other control
# character (a newline ends a Fortran comment)
_COMMENT_UNSAFE = re.compile(r"[^\w .,:;+=()\[\]<>@#%~^&|{}$-]")
_MAX_COMMENT = 120


def comment_text(value: object) -> str:
    """``value`` as text that cannot leave a C or Fortran comment: every character outside the safe set
    becomes '_', and the text is cut at 120 characters."""
    return _replace(value, _COMMENT_UNSAFE, _MAX_COMMENT)


# A layer name goes into Fortran comments (GAIA's USER_BED_INIT, SCHISM's namelist), the GAIA steering file
# ('/' comments), Delft3D INI files ('#' comments, '#...#' strings), MUSTANG namelists ('&group' is found
# anywhere in the text) and HEC-RAS's CSV columns: ASCII letters and digits, '_', '.', '-' and inner spaces
# are ordinary text in all of them; no quote, no line break or other control character, no '!', '/', '*',
# '#', '=', '&', '$', ',' or ';'.
_NAME_CHARS = "A-Za-z0-9_.-"  # inside a character class ('-' last: a literal)
LAYER_NAME_MAX = 32
#: the form of a layer name (``fullmatch``)
LAYER_NAME = re.compile(rf"[{_NAME_CHARS}](?:[ {_NAME_CHARS}]{{0,{LAYER_NAME_MAX - 2}}}[{_NAME_CHARS}])?")
#: :data:`LAYER_NAME` in words, for the error message
LAYER_NAME_RULE = (
    f"1-{LAYER_NAME_MAX} characters: ASCII letters, digits, '_', '-', '.' and spaces between them "
    "(no quotes, control characters or signs such as ! / * # = &)"
)
_LAYER_UNSAFE = re.compile(rf"[^ {_NAME_CHARS}]")


def layer_text(name: object) -> str:
    """A layer name as the model-input writers print it: every character a :data:`LAYER_NAME` may not
    hold becomes '_', cut at 32 characters; a valid name is returned unchanged."""
    return _replace(name, _LAYER_UNSAFE, LAYER_NAME_MAX)


#: what an output file name (without folder) may be where the generated files quote it (``fullmatch``)
FILE_NAME = re.compile(rf"[A-Za-z0-9_][{_NAME_CHARS}]{{0,120}}")


def one_line(text: object) -> str:
    """``text`` with every character that is not printable (line breaks, tabs, other control or separator
    characters) replaced by '_': a header line stays one line of its comment."""
    s = str(text)
    if s.isprintable():
        return s
    return "".join(ch if ch.isprintable() else "_" for ch in s)


def quoted(value: object, max_len: int = 40) -> str:
    """``value`` for an error message: its ``repr`` (line breaks and control characters escaped, so one
    line), cut to the first ``max_len`` characters of the value."""
    s = str(value)
    return repr(s) if len(s) <= max_len else repr(s[:max_len]) + "..."
