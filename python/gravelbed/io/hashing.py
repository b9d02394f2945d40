"""SHA-256 digests, the one home: of a file's bytes and of a JSON-able value.

The digests are persisted (model cards name their dataset's ``file_sha256``, reproduce manifests hold
``json_sha256`` of their inputs, the scenario fingerprint names checkpoints and the campaign's results
store), so their definitions never change.
"""

from __future__ import annotations

import hashlib
import json
import os
from typing import Any

__all__ = ["file_sha256", "json_sha256"]

_BLOCK = 1 << 20  # bytes read at a time: a large Parquet or HDF5 file is never held in memory whole


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of the bytes of the file at ``path``."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(_BLOCK), b""):
            h.update(block)
    return h.hexdigest()


def json_sha256(value: Any) -> str:
    """Hex SHA-256 of ``value`` as JSON with sorted keys (``json.dumps`` defaults otherwise; values JSON
    cannot hold, such as paths, as their ``str``): equal for equal content whatever the key order."""
    return hashlib.sha256(json.dumps(value, sort_keys=True, default=str).encode()).hexdigest()
