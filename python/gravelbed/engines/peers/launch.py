"""Finding the engine binaries, the MPI command line and domain split, and running an engine with its
output streamed into a log."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
from collections import deque
from collections.abc import Callable
from pathlib import Path

from ...io.atomic import write_error
from .errors import INSTALL_HINT, EngineNotFoundError, PeerRunError

__all__ = ["find_binary", "mpi_command", "processors_grid", "run_streaming"]


def find_binary(name: str, env_var: str | None = None) -> str:
    """Absolute path of ``name`` (``$env_var`` overrides), or :class:`EngineNotFoundError`."""
    cand = os.environ.get(env_var) if env_var else None
    path = shutil.which(cand or name)
    if path is None:
        raise EngineNotFoundError(
            f"{cand or name!r} not found on PATH"
            + (f" (set ${env_var} to the binary)" if env_var else "")
            + f"; {INSTALL_HINT}"
        )
    return path


def mpi_command(binary: str, input_file: str | os.PathLike, np_: int) -> list[str]:
    """``mpirun -np N BINARY -in FILE`` (plain ``BINARY -in FILE`` for one rank).

    ``--allow-run-as-root`` is added only when running as root; ``--oversubscribe`` only when more ranks
    than cores are asked for (Open MPI refuses otherwise)."""
    base = [binary, "-in", str(input_file)]
    if np_ <= 1:
        return base
    mpirun = shutil.which("mpirun")
    if mpirun is None:
        raise EngineNotFoundError(
            f"mpirun not found (needed for mpi = {np_}); {INSTALL_HINT} (brings Open MPI)"
        )
    cmd = [mpirun]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        cmd.append("--allow-run-as-root")
    if np_ > (os.cpu_count() or 1):
        cmd.append("--oversubscribe")
    return cmd + ["-np", str(np_)] + base


def processors_grid(extent_x: float, extent_y: float, np_: int) -> tuple[int, int, int]:
    """Split ``np_`` ranks across the bed (x, y), never along its height: a bed fills the bottom of a
    tall domain, and a split in z put almost every grain on one rank (see shared/reference/peers.md)."""
    best = (np_, 1, 1)
    best_cost = math.inf
    for px in range(1, np_ + 1):
        if np_ % px:
            continue
        py = np_ // px
        # sub-domain aspect as close to square as possible
        a, b = extent_x / px, extent_y / py
        cost = max(a, b) / min(a, b)
        if cost < best_cost - 1e-12:
            best, best_cost = (px, py, 1), cost
    return best


def run_streaming(
    cmd: list[str],
    cwd: str | os.PathLike,
    log_path: str | os.PathLike,
    engine: str,
    on_line: Callable[[str], None] | None = None,
    tail_lines: int = 40,
    env: dict | None = None,
) -> str:
    """Run ``cmd`` in ``cwd``, writing its merged output to ``log_path`` and feeding each line to
    ``on_line``; returns the whole output. Non-zero exit or an ``ERROR`` line → :class:`PeerRunError`
    with the last lines."""
    full_env = dict(os.environ)
    full_env.setdefault("OMP_NUM_THREADS", "1")
    if env:
        full_env.update(env)
    tail: deque[str] = deque(maxlen=tail_lines)
    chunks: list[str] = []
    error_seen = False
    try:
        log = open(log_path, "w", encoding="utf-8")  # noqa: SIM115 - closed below
    except OSError as e:
        raise write_error(e, log_path) from None
    with log:
        _log_write(log, "$ " + " ".join(cmd) + "\n", log_path)
        try:
            proc = subprocess.Popen(
                cmd,
                cwd=cwd,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
                errors="replace",
                bufsize=1,
                env=full_env,
            )
        except FileNotFoundError as e:
            raise EngineNotFoundError(f"cannot start {cmd[0]!r}: {e}; {INSTALL_HINT}") from None
        try:
            assert proc.stdout is not None
            for line in proc.stdout:
                _log_write(log, line, log_path)
                chunks.append(line)
                tail.append(line.rstrip("\n"))
                if line.startswith("ERROR") or " ERROR:" in line[:20]:
                    error_seen = True
                if on_line is not None:
                    try:
                        on_line(line.rstrip("\n"))
                    except Exception:  # noqa: BLE001 - a progress callback must never kill the run
                        pass
            rc = proc.wait()
        except BaseException:
            proc.kill()
            proc.wait()
            raise
    if rc != 0 or error_seen:
        raise PeerRunError(engine, rc if rc != 0 else 1, "\n".join(tail), Path(log_path))
    return "".join(chunks)


def _log_write(log, text: str, path) -> None:
    """A line into the engine's log; a full disk is one error naming the log."""
    try:
        log.write(text)
    except OSError as e:
        raise write_error(e, path) from None
