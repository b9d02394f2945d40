"""An exclusive lock on an output folder, so that two runs never write into one folder at once.

``with output_lock(outdir): ...`` takes an advisory ``flock`` on ``OUTDIR/.gravelbed.lock`` and writes the
holder's pid, host and start time into it. A second run (another process) that wants the same folder is
refused at once with :class:`OutputLockedError`, naming the holder. The kernel releases a ``flock`` when
its process dies, so a lock file left behind by a killed run (SIGKILL, power loss) is recognised as stale
and simply taken over. Within one process the lock is re-entrant (the CLI and the engine may both ask). On a
file system without ``flock`` the lock file is created exclusively instead, and one whose holder (a pid on
this host) is no longer running is stale.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import fcntl
import json
import os
import socket
import threading
from collections.abc import Iterator
from pathlib import Path

__all__ = ["LOCK_NAME", "OutputLockedError", "output_lock"]

LOCK_NAME = ".gravelbed.lock"

_held: dict[str, list] = {}  # resolved folder -> [fd, depth, whether the lock made the folder]
_mutex = threading.Lock()


class OutputLockedError(RuntimeError):
    """Another live process is writing into the output folder."""


def _holder(path: Path) -> str:
    try:
        info = json.loads(path.read_text(encoding="utf-8") or "{}")
    except (OSError, ValueError):
        return "another process"
    return f"pid {info.get('pid', '?')} on {info.get('host', '?')}, started {info.get('started', '?')}"


@contextlib.contextmanager
def output_lock(outdir: str | os.PathLike) -> Iterator[Path]:
    """Hold the exclusive lock of ``outdir`` (created if missing) for the ``with`` block. A folder the lock
    created is removed again when the block leaves nothing in it (a run refused under the lock, after the
    engine or the checkpoint check: it left an empty output folder)."""
    out = Path(outdir)
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    key = str(out.resolve())
    path = out / LOCK_NAME
    with _mutex:
        if key in _held:
            _held[key][1] += 1
            fd = None
        else:
            fd = _acquire(path, out)
            _held[key] = [fd, 1, created]
    try:
        yield path
    finally:
        with _mutex:
            entry = _held[key]
            entry[1] -= 1
            if entry[1] == 0:
                del _held[key]
                with contextlib.suppress(OSError):
                    os.unlink(path)
                if entry[2]:
                    with contextlib.suppress(OSError):  # not empty (the run wrote something): kept
                        out.rmdir()
                os.close(entry[0])


def _acquire(path: Path, out: Path) -> int:
    for _ in range(20):  # the file may be unlinked by its releasing holder between our open and flock
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except FileNotFoundError:  # the folder removed by a refused run that had made it: make it again
            out.mkdir(parents=True, exist_ok=True)
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise OutputLockedError(
                f"{out}: another gravelbed run ({_holder(path)}) is writing into this folder; wait for it to "
                "finish or choose another output folder"
            ) from None
        except OSError as e:
            os.close(fd)
            if e.errno in (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS, errno.EINVAL):
                return _acquire_exclusive(path, out)  # a file system without flock (some FUSE mounts)
            raise OutputLockedError(f"{path}: cannot lock the output folder ({e.strerror})") from None
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if not same:
            os.close(fd)
            continue
        os.ftruncate(fd, 0)
        os.pwrite(fd, _info(), 0)
        return fd
    raise OutputLockedError(f"{path}: cannot lock the output folder (it keeps changing)")


def _info() -> bytes:
    return json.dumps(
        {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "started": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        }
    ).encode()


def _alive(path: Path) -> bool:
    """Whether the holder named in a lock file may still run (unknown holders and other hosts: yes)."""
    try:
        info = json.loads(path.read_text(encoding="utf-8") or "{}")
        pid, host = int(info["pid"]), info["host"]
    except (OSError, ValueError, KeyError, TypeError):
        return True
    if host != socket.gethostname():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _acquire_exclusive(path: Path, out: Path) -> int:
    """The lock without flock: create the file exclusively; a file whose holder died on this host is stale."""
    with contextlib.suppress(FileNotFoundError):
        if not _alive(path):
            path.unlink()
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
    except FileExistsError:
        raise OutputLockedError(
            f"{out}: another gravelbed run ({_holder(path)}) is writing into this folder; wait for it to "
            f"finish or choose another output folder (if no run is active, delete {path})"
        ) from None
    os.write(fd, _info())
    return fd
