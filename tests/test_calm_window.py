"""benchmarks/calm.sh stops every other matching process for the length of one command and resumes
them all afterwards, also when the command is interrupted; the command's own children keep running.

Probes are copies of ``sleep`` under a name no other process has, selected with ``CALM_PATTERN``, so
the test stops nothing else on the machine.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

CALM = Path(__file__).resolve().parents[1] / "benchmarks" / "calm.sh"
PROBE = "gbcalmprobe"

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux") or shutil.which("bash") is None or shutil.which("ps") is None,
    reason="calm.sh needs Linux /proc, bash and ps",
)


def _state(pid: int) -> str:
    """The one-letter process state from /proc (R, S, T, ...)."""
    return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]


@pytest.fixture
def probe(tmp_path: Path):
    exe = tmp_path / PROBE
    shutil.copy(shutil.which("sleep"), exe)
    proc = subprocess.Popen([str(exe), "60"])
    yield exe, proc
    proc.kill()
    proc.wait()


def _env(tmp_path: Path) -> dict[str, str]:
    return {**os.environ, "CALM_PATTERN": f"^{PROBE}$", "CALM_FROZEN": str(tmp_path / "frozen")}


def test_stops_others_spares_its_own_and_resumes(probe, tmp_path: Path) -> None:
    exe, proc = probe
    # inside the window: the outside probe is stopped, a probe the command starts is not
    inner = (
        f"{exe} 30 & child=$!; sleep 2; "
        f"echo outside=$(awk '{{print $3}}' /proc/{proc.pid}/stat) "
        "inside=$(awk '{print $3}' /proc/$child/stat); "
        "kill $child"
    )
    cmd = ["bash", str(CALM), "bash", "-c", inner]
    out = subprocess.run(cmd, capture_output=True, text=True, env=_env(tmp_path), timeout=60)
    assert out.returncode == 0, out.stderr
    assert "outside=T" in out.stdout and "inside=S" in out.stdout, out.stdout
    time.sleep(0.2)
    assert _state(proc.pid) != "T"
    assert not (tmp_path / "frozen").exists()


def test_a_probe_started_later_is_stopped_too(probe, tmp_path: Path) -> None:
    exe, _ = probe
    late_holder: list[subprocess.Popen] = []
    calm = subprocess.Popen(
        ["bash", str(CALM), "sleep", "3"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_env(tmp_path)
    )
    time.sleep(1.0)
    late = subprocess.Popen([str(exe), "60"])
    late_holder.append(late)
    try:
        deadline = time.monotonic() + 3.0
        while _state(late.pid) != "T" and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _state(late.pid) == "T"
        assert calm.wait(timeout=30) == 0
        time.sleep(0.2)
        assert _state(late.pid) != "T"
    finally:
        late.kill()
        late.wait()


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupted_window_resumes(probe, tmp_path: Path, sig: signal.Signals, status: int) -> None:
    _, proc = probe
    # a shell cannot trap a signal that was ignored when it started (bash), and a test run started in the
    # background (nohup, `&`, some CI runners) ignores SIGINT: give calm.sh the default disposition, as an
    # interactive user's Ctrl-C would find it
    calm = subprocess.Popen(
        ["bash", str(CALM), "sleep", "30"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=_env(tmp_path),
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 5.0
    while _state(proc.pid) != "T" and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _state(proc.pid) == "T"
    calm.send_signal(sig)
    assert calm.wait(timeout=30) == status
    time.sleep(0.2)
    assert _state(proc.pid) != "T"


def test_no_command_is_a_usage_error(tmp_path: Path) -> None:
    out = subprocess.run(["bash", str(CALM)], capture_output=True, text=True, env=_env(tmp_path), timeout=30)
    assert out.returncode == 2
    assert "calm window" in out.stdout
