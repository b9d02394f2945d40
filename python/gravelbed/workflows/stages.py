"""Stages with manifests, and a DEM run or its reuse by scenario fingerprint: the one home of both.

Two jobs share this module because both answer "has this been done already?":

* :class:`Stages` runs a stage unless its ``manifest.json`` says it is up to date. A manifest holds the
  hash of the stage's inputs (:func:`gravelbed.io.hashing.json_sha256` of the inputs plus the gravelbed
  version), the SHA-256 of each output file, the wall time, the finish time and the stage's own ``info``::

      {"stage", "input_hash", "inputs", "outputs": {relative path: sha256}, "wall_s", "finished", "info"}

  A stage is up to date when the input hash is equal and every output is present with its recorded hash.
  The format is persisted (``gravelbed reproduce`` run folders): a manifest written by an earlier run is
  read as it is, so a finished folder is reused, not rerun.
* :func:`run_or_reuse` gives the snapshot of a scenario: a finished native-engine ``snapshot.h5`` whose
  provenance has the same :meth:`gravelbed.scenario.Scenario.fingerprint` (found in the run folder or the
  folders searched), else a native run into the run folder, resumed from its checkpoint when the
  checkpoint was written by the same scenario (bit-identical continuation). ``gravelbed validate`` and
  the DEM stages of ``gravelbed reproduce`` both use it.

Nothing here prints: progress lines go to ``log`` (a callable taking one plain line), the DEM's progress to
``progress`` (:class:`gravelbed.progress.Progress`).
"""

from __future__ import annotations

import datetime as _dt
import json
import shutil
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._version import __version__
from ..io.atomic import atomic_write, atomic_write_text
from ..io.hashing import file_sha256, json_sha256

if TYPE_CHECKING:  # pragma: no cover
    from ..progress import Progress
    from ..scenario import Scenario
    from ..snapshot import Snapshot

__all__ = [
    "MANIFEST",
    "StageResult",
    "Stages",
    "StageTimer",
    "read_manifest",
    "up_to_date",
    "format_seconds",
    "snapshot_fingerprint",
    "find_snapshot",
    "RunOutcome",
    "run_or_reuse",
]

#: file name of a stage's manifest, beside its outputs
MANIFEST = "manifest.json"


# ------------------------------------------------------------------------------------------------------
# manifests


@dataclass
class StageResult:
    """What one stage did in this invocation: ``ran`` (False: skipped, up to date), its wall time (s), its
    folder and its manifest (the one written now, or the one found)."""

    name: str
    ran: bool
    wall_s: float
    folder: Path
    manifest: dict[str, Any] = field(default_factory=dict)


def read_manifest(path: Path) -> dict[str, Any] | None:
    """The manifest at ``path``, or None when it is absent or not valid JSON (a stage then runs)."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def up_to_date(folder: Path, manifest: dict[str, Any] | None, input_hash: str) -> bool:
    """Whether ``manifest`` records ``input_hash`` and every output it lists is in ``folder`` with its
    recorded SHA-256 (a manifest without outputs never is)."""
    if not manifest or manifest.get("input_hash") != input_hash:
        return False
    outs = manifest.get("outputs") or {}
    return bool(outs) and all(
        (folder / rel).is_file() and file_sha256(folder / rel) == sha for rel, sha in outs.items()
    )


def format_seconds(s: float) -> str:
    """A wall time for a log line: seconds below two minutes, else minutes."""
    return f"{s:.1f} s" if s < 120 else f"{s / 60:.1f} min"


class Stages:
    """Runs stages under ``outdir`` with manifests; reports one line per stage through ``log``:
    ``· NAME: up to date, skipped``, ``▶ NAME`` when it starts, ``✓ NAME 1.2 s`` when it ends (the CLI
    styles the lines by their first character). ``results`` lists every stage of this invocation."""

    def __init__(
        self,
        outdir: Path,
        log: Callable[[str], None],
        progress_factory: Callable[[], Progress],
    ):
        self.outdir = outdir
        self.log = log
        self.progress_factory = progress_factory
        self.results: list[StageResult] = []

    def stage(
        self,
        name: str,
        folder: Path,
        inputs: dict[str, Any],
        outputs: list[str],
        run: Callable[[Path], dict[str, Any] | None],
    ) -> StageResult:
        """Run ``run(folder)`` unless the stage is up to date; ``run`` writes ``outputs`` (paths relative to
        ``folder``) and returns extra information for the manifest's ``info``. The gravelbed version joins
        ``inputs`` before hashing."""
        inputs = {**inputs, "gravelbed_version": __version__}
        ihash = json_sha256(inputs)
        mpath = folder / MANIFEST
        old = read_manifest(mpath)
        if up_to_date(folder, old, ihash):
            self.log(f"· {name}: up to date, skipped")
            res = StageResult(name, False, 0.0, folder, old or {})
            self.results.append(res)
            return res
        folder.mkdir(parents=True, exist_ok=True)
        mpath.unlink(missing_ok=True)  # an interrupted run must not leave a manifest that looks complete
        self.log(f"▶ {name}")
        t0 = time.perf_counter()
        info = run(folder) or {}
        wall = time.perf_counter() - t0
        missing = [o for o in outputs if not (folder / o).is_file()]
        if missing:
            raise RuntimeError(f"stage {name}: did not write {missing}")  # a bug in the stage, not user input
        manifest = {
            "stage": name,
            "input_hash": ihash,
            "inputs": inputs,
            "outputs": {o: file_sha256(folder / o) for o in outputs},
            "wall_s": wall,
            "finished": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "info": info,
        }
        atomic_write_text(mpath, json.dumps(manifest, indent=1, default=str) + "\n")
        self.log(f"✓ {name} {format_seconds(wall)}")
        res = StageResult(name, True, wall, folder, manifest)
        self.results.append(res)
        return res


class StageTimer:
    """Progress sink that forwards to another one and adds up the wall time (s) spent in each scenario
    stage (``labels``/``seconds``, in scenario order).

    The driver reports the label of the stage a chunk belonged to and runs the stages in order, so a label
    that differs from the current stage's moves the pointer to its next occurrence (labels may repeat)."""

    def __init__(self, inner: Progress):
        self.inner = inner
        self.labels: list[str] = []
        self.seconds: list[float] = []
        self._i = 0
        self._t = time.perf_counter()

    def start(self, total_time, stages):
        self.labels, self.seconds, self._i = list(stages), [0.0] * len(stages), 0
        self._t = time.perf_counter()
        self.inner.start(total_time, stages)

    def update(self, *, stage, sim_time, step, kinetic_energy, n, completed=None, inserted=None):
        now = time.perf_counter()
        if self.labels[self._i] != stage:
            self._i = self.labels.index(stage, self._i + 1)
        self.seconds[self._i] += now - self._t
        self._t = now
        self.inner.update(
            stage=stage,
            sim_time=sim_time,
            step=step,
            kinetic_energy=kinetic_energy,
            n=n,
            completed=completed,
            inserted=inserted,
        )

    def message(self, text):
        self.inner.message(text)

    def finish(self):
        self.inner.finish()


# ------------------------------------------------------------------------------------------------------
# a DEM run or its reuse


def snapshot_fingerprint(path: Path) -> str | None:
    """Scenario fingerprint of a native-engine snapshot, from its provenance attribute alone (the grain
    arrays are not read); None when the file is no readable snapshot, not from the native engine, or its
    scenario does not validate."""
    import h5py

    from ..scenario import Scenario

    try:
        with h5py.File(path, "r") as f:
            prov = json.loads(f.attrs.get("provenance", "{}"))
    except (OSError, json.JSONDecodeError, TypeError, UnicodeDecodeError):
        return None
    if not isinstance(prov, dict) or prov.get("engine") != "native" or "scenario" not in prov:
        return None
    try:
        return Scenario.from_dict(prov["scenario"]).fingerprint()
    except ValueError:  # ScenarioError included
        return None


def _candidates(roots: Iterable[str | Path], recursive: bool) -> Iterator[Path]:
    """``snapshot.h5`` files under each root: at any depth, or only ``root/`` and ``root/*/``."""
    for root in roots:
        root = Path(root)
        if not root.is_dir():
            continue
        if recursive:
            yield from sorted(root.rglob("snapshot.h5"))
        else:
            yield from (p for p in [root / "snapshot.h5", *sorted(root.glob("*/snapshot.h5"))] if p.is_file())


def _match(fingerprint: str, roots: Iterable[str | Path], recursive: bool) -> tuple[Path, Snapshot] | None:
    """The first candidate with ``fingerprint`` that also loads as a valid snapshot, loaded."""
    from ..snapshot import Snapshot, SnapshotError

    for cand in _candidates(roots, recursive):
        if snapshot_fingerprint(cand) != fingerprint:
            continue
        try:
            return cand, Snapshot.load(cand)
        except SnapshotError:  # the provenance reads but the grains do not: not a finished run
            continue
    return None


def find_snapshot(scenario: Scenario, search: Iterable[str | Path], *, recursive: bool = True) -> Path | None:
    """The first ``snapshot.h5`` under the folders ``search`` (at any depth; with ``recursive=False`` only
    ``folder/snapshot.h5`` and ``folder/*/snapshot.h5``) written by the native engine for ``scenario``
    (same fingerprint) and loading as a valid snapshot, or None."""
    got = _match(scenario.fingerprint(), search, recursive)
    return got[0] if got is not None else None


@dataclass(frozen=True)
class RunOutcome:
    """The snapshot of a scenario and how it was obtained. Unpacks as ``(snapshot, path, reused)``.

    ``path``: the snapshot file (in the run folder, or where it was found); ``reused``: found by
    fingerprint, no DEM run; ``resumed``: run on from the run folder's checkpoint; ``source``: where a
    reused snapshot was found (None when run)."""

    snapshot: Snapshot
    path: Path
    reused: bool
    resumed: bool = False
    source: Path | None = None

    def __iter__(self) -> Iterator[Any]:
        return iter((self.snapshot, self.path, self.reused))


def _resumable(scenario: Scenario, ckpt: Path, log: Callable[[str], None]) -> bool:
    """Whether the checkpoint ``ckpt`` was written by ``scenario``; a damaged one is logged and means a
    run from the start (the native driver then replaces it)."""
    from ..engines import native

    if not ckpt.is_file():
        return False
    try:
        _, fp_old, _ = native.read_checkpoint(ckpt)
    except native.NativeRunError as e:
        log(f"not resuming: {e}")
        return False
    return fp_old == scenario.fingerprint()


def run_or_reuse(
    scenario: Scenario,
    outdir: str | Path,
    search: Sequence[str | Path] = (),
    progress: Progress | None = None,
    log: Callable[[str], None] = print,
    *,
    search_outdir: bool = True,
    recursive: bool = True,
    copy_into_outdir: bool = False,
) -> RunOutcome:
    """The snapshot of ``scenario``: a finished native snapshot of the same fingerprint found in ``outdir``
    (unless ``search_outdir`` is False) or under ``search`` (see :func:`find_snapshot` for ``recursive``),
    else a native run into ``outdir``, resumed when ``outdir`` holds a checkpoint of the same scenario.

    With ``copy_into_outdir`` a snapshot found elsewhere is copied (atomically) to ``outdir`` under the
    scenario's snapshot name, and ``path`` is the copy. Logs ``reusing PATH`` or ``running OUTDIR``
    (``(resumed)`` appended when resumed)."""
    from ..engines import native

    outdir = Path(outdir)
    roots = [outdir, *search] if search_outdir else list(search)
    found = _match(scenario.fingerprint(), roots, recursive)
    if found is not None:
        src, snap = found
        log(f"reusing {src}")
        path = src
        if copy_into_outdir and src.parent.resolve() != outdir.resolve():
            outdir.mkdir(parents=True, exist_ok=True)
            path = outdir / scenario.output.snapshot
            atomic_write(path, lambda tmp: shutil.copyfile(src, tmp))
        return RunOutcome(snap, path, True, False, src)
    resume = _resumable(scenario, outdir / scenario.output.checkpoint, log)
    log(f"running {outdir}" + (" (resumed)" if resume else ""))
    snap = native.run(scenario, outdir, resume=resume, progress=progress)
    return RunOutcome(snap, outdir / scenario.output.snapshot, False, resume, None)
