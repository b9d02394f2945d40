"""Atomic file writes, the one home: a file appears under its final name complete or not at all.

Every writer in gravelbed goes through this module. The content goes to a temporary file in the
destination folder, named ``.NAME.XXXXXXXX.tmp`` (hidden, so a listing or a glob of outputs never shows
a half-written one), which is then moved over ``NAME`` with ``os.replace``, atomic on POSIX file
systems: an interrupted run never leaves a half-written output behind.

Two calling conventions over one implementation:

* :func:`atomic_write` ``(path, write)``: ``write(tmp_path)`` fills the temporary file;
  :func:`atomic_write_text` for a string.
* :class:`atomic_path` ``(path)``: a context manager that yields the temporary path, for writers that
  open the file themselves (``h5py.File(tmp, "w")``).

:func:`atomic_write_many` writes a set of files all-or-nothing; :func:`stale_temporaries` finds the
temporary files a killed writer left behind; :func:`write_error` turns a failed write into one clean
``[Errno N] reason: 'FILE'`` naming the file the user asked for. Inside :func:`protect_inputs` (every CLI
command holds its input files there) a write onto one of those files is refused before anything is
written: ``-o`` naming the command's own input never replaces it.
"""

from __future__ import annotations

import contextlib
import contextvars
import glob
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

__all__ = [
    "atomic_path",
    "atomic_write",
    "atomic_write_many",
    "atomic_write_text",
    "protect_inputs",
    "refuse_inputs",
    "stale_temporaries",
    "write_error",
]


def write_error(exc: BaseException, path: str | os.PathLike) -> OSError | None:
    """A failed write (full disk, quota, permissions) as one clean ``[Errno N] reason: 'FILE'`` naming the
    file the user asked for, not the temporary one nor a library's multi-line report; None if ``exc`` is
    not an OS error."""
    if not isinstance(exc, OSError):
        return None
    err = exc.errno
    if err is None:  # h5py and others put "[Errno 28]" into the text only
        m = re.search(r"errno = (\d+)|\[Errno (\d+)\]", str(exc))
        err = int(m.group(1) or m.group(2)) if m else None
    if err is None:
        return OSError(f"cannot write {os.fspath(path)}: {str(exc).splitlines()[0] if str(exc) else exc!r}")
    return OSError(err, os.strerror(err), os.fspath(path))


#: The files the running command reads (see :func:`protect_inputs`).
_PROTECTED: contextvars.ContextVar[tuple[Path, ...]] = contextvars.ContextVar("gravelbed_inputs", default=())


@contextlib.contextmanager
def protect_inputs(paths: Iterable[str | os.PathLike | None]) -> Iterator[None]:
    """While the block runs, a write (any function of this module) onto one of ``paths`` — the same file by
    name, symbolic link or hard link — raises ValueError naming both before a byte is written. Paths that
    name no existing file are ignored; a glob pattern protects the files it matches (commands that take
    globs expand them later)."""
    files: list[Path] = []
    for p in paths:
        if p is None:
            continue
        text = os.fspath(p)
        for q in glob.glob(text) if glob.has_magic(text) else [text]:
            if os.path.isfile(q):
                files.append(Path(q))
    token = _PROTECTED.set(_PROTECTED.get() + tuple(files))
    try:
        yield
    finally:
        _PROTECTED.reset(token)


def refuse_inputs(outputs: Iterable[str | os.PathLike | None]) -> None:
    """The check of :func:`protect_inputs` for every output of a command at once, before any is written (a
    command with several outputs wrote the first one and then refused the second)."""
    for o in outputs:
        if o is not None:
            _refuse_input(Path(o))


def _refuse_input(target: Path) -> None:
    """ValueError when ``target`` is one of the files :func:`protect_inputs` holds."""
    for p in _PROTECTED.get():
        try:
            same = os.path.samefile(target, p) if target.exists() else target.resolve() == p.resolve()
        except OSError:
            same = False
        if same:
            where = "" if os.path.abspath(target) == os.path.abspath(p) else f" (the same file as {p})"
            raise ValueError(
                f"{target}: is an input of this command{where}; give the output another name "
                "(the input is left as it was)"
            )


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _temporary(target: Path, suffix: str = ".tmp") -> str:
    """An empty temporary file beside ``target`` (its folder created), named ``.NAME.XXXXXXXX{suffix}``;
    refused (ValueError) when ``target`` is an input of the running command (:func:`protect_inputs`)."""
    _refuse_input(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=target.parent)
    os.close(fd)
    return tmp


def _publish(tmp: str, target: Path) -> None:
    """Give ``tmp`` the usual permissions (mkstemp makes 0600) and move it onto ``target``."""
    os.chmod(tmp, 0o666 & ~_umask())
    os.replace(tmp, target)


def _fail(exc: BaseException, tmp: str, path: Path) -> None:
    """Remove ``tmp`` and raise ``exc`` as :func:`write_error` has it (an OS error) or unchanged."""
    if os.path.exists(tmp):
        os.unlink(tmp)
    clean = write_error(exc, path)
    if clean is not None:
        raise clean from None
    raise exc


class atomic_path:  # noqa: N801 - used like open()
    """Context manager yielding a temporary path beside ``path``; on success it replaces ``path``.

    On any error (or interrupt) inside the block the temporary file is removed, the old ``path`` (if
    any) is left untouched and an OS error is re-raised as :func:`write_error` has it.

    >>> with atomic_path("out.h5") as tmp:
    ...     write_something(tmp)
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)

    def __enter__(self) -> Path:
        self.tmp = Path(_temporary(self.path))
        return self.tmp

    def __exit__(self, exc_type, exc, tb) -> bool:
        tmp = str(self.tmp)
        if exc_type is None:
            try:
                _publish(tmp, self.path)
                return False
            except BaseException as e:
                exc = e
        _fail(exc, tmp, self.path)
        return False  # not reached: _fail raises


def atomic_write(path: str | os.PathLike, write: Callable[[str], object]) -> None:
    """Call ``write(tmp_path)`` to fill a temporary file beside ``path``, then move it onto ``path``.

    Parent folders are created. On any error (or interrupt) the temporary file is removed and the old
    ``path``, if any, is left untouched."""
    with atomic_path(path) as tmp:
        write(str(tmp))


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def atomic_write_many(items: list[tuple[str | os.PathLike, Callable[[str], object]]]) -> None:
    """Write several files all-or-nothing: every ``write(tmp_path)`` fills a temporary file first, and only
    when all of them succeeded are they moved onto their final names. If a move fails, the files already
    moved are put back as they were (an old file restored, a new one removed), so a reader never finds a
    new file beside an old one of the same set (e.g. a generated ``.h`` beside the ``.c`` of another
    model)."""
    targets = [Path(p) for p, _ in items]
    if len({t.resolve() for t in targets}) != len(targets):
        raise ValueError(f"output: the same file named twice in {[str(t) for t in targets]}")
    temps: list[str] = []
    backups: dict[Path, str | None] = {}
    moved: list[Path] = []
    current = targets[0] if targets else Path(".")
    try:
        for target, (_, write) in zip(targets, items, strict=True):
            current = target
            tmp = _temporary(target)
            temps.append(tmp)
            write(tmp)
            os.chmod(tmp, 0o666 & ~_umask())
        for target in targets:  # keep the old files (hard links) until every new one is in place
            current = target
            if target.exists():
                bak = _temporary(target, suffix=".old")
                os.unlink(bak)
                try:
                    os.link(target, bak)
                except OSError:  # a file system without hard links: a copy
                    shutil.copy2(target, bak)
                backups[target] = bak
            else:
                backups[target] = None
        for target, tmp in zip(targets, temps, strict=True):
            current = target
            os.replace(tmp, target)
            moved.append(target)
    except BaseException as e:
        for target in moved:  # roll back: the old content (or no file) under every name already replaced
            bak = backups.get(target)
            try:
                if bak is not None:
                    os.replace(bak, target)
                    backups[target] = None
                else:
                    os.unlink(target)
            except OSError:
                pass
        clean = write_error(e, current)
        if clean is not None:
            raise clean from None
        raise
    finally:
        for tmp in temps:
            if os.path.exists(tmp):
                os.unlink(tmp)
        for bak in backups.values():
            if bak is not None and os.path.exists(bak):
                os.unlink(bak)


def stale_temporaries(folder: str | os.PathLike, name: str, *, pattern: bool = False) -> Iterator[Path]:
    """The temporary files in ``folder`` that a writer of ``name`` killed mid-write (SIGKILL, power loss)
    left behind: ``.NAME.*.tmp``, and ``NAME.*.tmp`` as gravelbed 0.1.0 named the temporaries of all its
    writers but the snapshot/checkpoint ones (so a folder from a run killed under 0.1.0 is cleaned too).
    ``name`` is a literal file name, or a glob pattern (``frame_*.vtu``) with ``pattern=True``. Only the
    caller knows the files are its own (it holds the folder's lock)."""
    folder = Path(folder)
    stem = name if pattern else glob.escape(name)
    seen: set[Path] = set()
    for form in (f".{stem}.*.tmp", f"{stem}.*.tmp"):
        for p in folder.glob(form):
            if p not in seen:
                seen.add(p)
                yield p
