"""What a native run leaves on disk besides its snapshot: the checkpoint file (driver state, scenario
fingerprint and the engine's exact state, checksummed) and the recognition of the run's own outputs, so
that a fresh run never overwrites a user's file that merely has their name. Split from
:mod:`gravelbed.engines.native`, which re-exports these names."""

from __future__ import annotations

import hashlib
import json
import struct
from dataclasses import asdict, dataclass
from pathlib import Path

from .._version import __version__
from ..io.atomic import atomic_path
from ..snapshot import FORMAT as SNAPSHOT_FORMAT

__all__ = ["NativeRunError", "DriverState", "write_checkpoint", "read_checkpoint"]

_MAGIC_V1 = b"GRAVELBED-CKPT\x01\n"  # no checksum (still read)
_MAGIC = b"GRAVELBED-CKPT\x02\n"  # + SHA-256 of the rest of the file


class NativeRunError(RuntimeError):
    """A scenario that cannot be carried out (e.g. grains that never fit), or a bad checkpoint."""


@dataclass
class DriverState:
    stage: int = 0
    stage_step0: int = 0
    stage_time0: float = 0.0
    inserted: int = 0
    batch: int = 0
    retries: int = 0
    region: dict | None = None
    started: bool = False
    settled: bool | None = None
    settle_log: list | None = None  # one entry per finished settle stage: label, reached, time (s)


# ---------------------------------------------------------------------------------------------------------
# checkpoints


def write_checkpoint(path: Path, state: DriverState, fingerprint: str, engine_bytes: bytes) -> None:
    """Magic, SHA-256 of the rest, header length (u64 LE), the JSON header (driver state, scenario
    fingerprint, version) and the engine's own checkpoint (which carries its own length and CRC-32)."""
    header = json.dumps(
        {"state": asdict(state), "fingerprint": fingerprint, "gravelbed_version": __version__}
    ).encode()
    body = struct.pack("<Q", len(header)) + header + engine_bytes
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(_MAGIC)
            f.write(hashlib.sha256(body).digest())
            f.write(body)


def read_checkpoint(path: Path) -> tuple[DriverState, str, bytes]:
    """(driver state, scenario fingerprint, engine bytes); a damaged file is a :class:`NativeRunError`
    naming it (the checksum is verified before anything is parsed)."""
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise NativeRunError(f"{path}: no checkpoint to resume from") from None
    except OSError as e:
        raise NativeRunError(f"{path}: cannot read the checkpoint ({e.strerror})") from None
    if data.startswith(_MAGIC):
        k = len(_MAGIC)
        digest, body = data[k : k + 32], data[k + 32 :]
        if len(digest) < 32 or hashlib.sha256(body).digest() != digest:
            raise NativeRunError(
                f"{path}: corrupt checkpoint (checksum mismatch: the file was damaged or truncated); "
                "start again without --resume"
            )
    elif data.startswith(_MAGIC_V1):
        body = data[len(_MAGIC_V1) :]
    else:
        raise NativeRunError(f"{path}: not a gravelbed checkpoint")
    try:
        (n,) = struct.unpack("<Q", body[:8])
        if n > len(body) - 8:
            raise ValueError
        head = json.loads(body[8 : 8 + n])
        state = DriverState(**head["state"])
        fp = head["fingerprint"]
        if not isinstance(fp, str):
            raise TypeError
    except (struct.error, ValueError, TypeError, KeyError, UnicodeDecodeError):
        raise NativeRunError(f"{path}: corrupt checkpoint header") from None
    return state, fp, body[8 + n :]


def _is_checkpoint(path: Path) -> bool:
    with open(path, "rb") as f:
        return f.read(len(_MAGIC) - 2) == _MAGIC[:-2]  # any format version


def _is_snapshot(path: Path) -> bool:
    import h5py

    try:
        with h5py.File(path, "r") as h:
            return h.attrs.get("format") == SNAPSHOT_FORMAT
    except OSError:
        return False


def _refuse_foreign(path: Path, what: str, is_ours) -> None:
    """A fresh run replaces its own earlier outputs, never a file of the user's that merely has their name
    (an empty file holds nothing to lose)."""
    if not path.exists():
        return
    if path.is_dir():
        raise NativeRunError(f"{path}: output.{what} names a folder; give the name of a file to write")
    try:
        ok = path.stat().st_size == 0 or is_ours(path)
    except OSError as e:
        raise NativeRunError(f"{path}: cannot read the existing output.{what} ({e.strerror})") from None
    if not ok:
        raise NativeRunError(
            f"{path}: exists and is not a gravelbed {what}; refusing to overwrite it (choose another "
            f"output.{what} name or output folder)"
        )
