"""The package's layers: only gravelbed.cli imports typer and rich; the portable model needs numpy alone.

Each check imports in a fresh interpreter (a subprocess), so that nothing another test loaded hides an
import. The CLI keeps a few names that its options show in their help (``--layout`` choices, the
``--cpm-k`` default, the ``--porosity-from`` methods) without importing the numpy modules that own them, so
that ``gravelbed --help`` starts fast; the last test keeps those copies equal to their owners.
"""

from __future__ import annotations

import json
import os
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import gravelbed

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT / "python")}


def _fresh(code: str) -> dict:
    """Run ``code`` in a new interpreter; it prints one JSON line, returned here."""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def _domain_modules() -> list[str]:
    """Every module of the package outside gravelbed.cli (the compiled _dem included)."""
    names = ["gravelbed"]
    for m in pkgutil.walk_packages(gravelbed.__path__, prefix="gravelbed."):
        if m.name == "gravelbed.cli" or m.name.startswith("gravelbed.cli."):
            continue
        names.append(m.name)
    return sorted(names)


def test_the_domain_modules_are_found():
    mods = _domain_modules()
    names = ["gravelbed.analysis.sections", "gravelbed.surrogate", "gravelbed.workflows.reproduce"]
    names.append("gravelbed.progress")
    for name in names:
        assert name in mods
    assert not any(m.startswith("gravelbed.cli") for m in mods)


def test_no_domain_module_loads_typer_or_rich():
    mods = _domain_modules()
    code = (
        "import importlib, json, sys\n"
        f"mods = {mods!r}\n"
        "failed = {}\n"
        "for m in mods:\n"
        "    try:\n"
        "        importlib.import_module(m)\n"
        "    except ImportError as e:  # an optional dependency (e.g. a peer engine's) is not installed\n"
        "        failed[m] = str(e)\n"
        "ui = sorted(k for k in sys.modules if k.split('.')[0] in ('typer', 'rich', 'click'))\n"
        "cli = sorted(k for k in sys.modules if k.startswith('gravelbed.cli'))\n"
        "print(json.dumps({'ui': ui, 'cli': cli, 'failed': failed, 'n': len(mods)}))\n"
    )
    res = _fresh(code)
    assert res["failed"] == {}, res["failed"]
    assert res["n"] == len(mods) > 30
    assert res["cli"] == [], res["cli"]
    assert res["ui"] == [], res["ui"]


def test_the_cli_does_load_typer_and_rich():
    """The guard above can fail: importing the CLI is what loads them."""
    res = _fresh(
        "import json, sys\nimport gravelbed.cli\n"
        "print(json.dumps({'typer': 'typer' in sys.modules, 'rich': 'rich' in sys.modules}))\n"
    )
    assert res == {"typer": True, "rich": True}


@pytest.mark.parametrize("entry", ["gravelbed.predict_porosity", "gravelbed.surrogate.load_model"])
def test_portable_model_loads_neither_sklearn_nor_pandas(entry, tmp_path):
    """Loading a saved model and predicting with it (the numpy-only path, through the package's public
    face or the loader) never imports scikit-learn or pandas: a model JSON works where only numpy is."""
    from gravelbed.surrogate import PorosityFNN, toy_dataset

    df, _ = toy_dataset(2, n_runs=3, planes=30, seed=3)
    feats = ["location", "fine", "coarse"]
    est = PorosityFNN(n_ensemble=1, hidden=3, max_iter=30, random_state=0).fit(df[feats], df["porosity"])
    model = tmp_path / "m.json"
    est.save(model)
    x = df[feats].to_numpy()[:4].tolist()
    mod, fn = entry.rsplit(".", 1)
    if fn == "predict_porosity":
        call = f"predict_porosity({str(model)!r}, np.array({x!r}))"
    else:
        call = f"load_model({str(model)!r}).predict(np.array({x!r}))"
    code = (
        "import json, sys\nimport numpy as np\n"
        f"from {mod} import {fn}\n"
        f"p = np.asarray({call})\n"
        "heavy = sorted(m for m in ('sklearn', 'pandas') if m in sys.modules)\n"
        "print(json.dumps({'n': int(p.size), 'finite': bool(np.isfinite(p).all()), 'heavy': heavy}))\n"
    )
    res = _fresh(code)
    assert res["n"] == 4 and res["finite"]
    assert res["heavy"] == [], res["heavy"]


def test_help_facts_kept_in_the_cli_match_their_owners():
    from gravelbed import surrogate
    from gravelbed.cli import coupling, learn
    from gravelbed.cli import porosity as cli_porosity
    from gravelbed.cli.porosity import Layout, PercentileFit
    from gravelbed.coupling import PREDICTOR_METHODS, SURROGATE_METHOD
    from gravelbed.grains import predictors
    from gravelbed.io.samples import LAYOUTS
    from gravelbed.learn import features
    from gravelbed.workflows import sample_porosity as porosity

    assert tuple(v.value for v in Layout) == LAYOUTS
    assert learn.CPM_K_POURED == predictors.CPM_K_POURED
    assert learn.IN_PACKING == surrogate.IN_PACKING
    assert coupling.PREDICTOR_METHODS == tuple(PREDICTOR_METHODS)
    assert coupling.SURROGATE_METHOD == SURROGATE_METHOD
    assert cli_porosity.DEFAULT_FRICTION == features.DEFAULT_FRICTION
    assert cli_porosity.PROTOCOLS == features.PROTOCOLS
    assert cli_porosity.model_argument(None, False) == porosity.SHIPPED
    # the two methods of GrainSizeSample.from_percentiles
    assert [v.value for v in PercentileFit] == ["lognormal", "interpolate"]


def _imported_modules(path: Path, package: str) -> set[str]:
    """Absolute names of every module ``path`` imports, at the top or inside a function."""
    import ast

    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")
            base = base[: len(base) - node.level] if node.level else []
            mod = ".".join([*base, node.module] if node.module else base)
            out.add(mod)
            out |= {f"{mod}.{a.name}" for a in node.names}  # `from . import lammps`
    return out


def test_the_shared_peer_code_imports_no_backend():
    """engines/peers/ is what the LIGGGHTS and LAMMPS backends share: no module of it imports a backend
    (the circle lammps.py <-> peer_common.py of the architecture review, 2.4); a backend passes itself
    in, and both backend modules have every member of that contract, PeerBackend."""
    from gravelbed.engines import lammps, liggghts
    from gravelbed.engines.peers.backend import PeerBackend

    files = sorted((ROOT / "python" / "gravelbed" / "engines" / "peers").glob("*.py"))
    assert len(files) >= 10
    backends = {"gravelbed.engines.liggghts", "gravelbed.engines.lammps"}
    seen: set[str] = set()
    for f in files:
        # the module's own name (a package's __init__ one level deeper, so `.` is the package)
        imported = _imported_modules(f, f"gravelbed.engines.peers.{f.stem}")
        assert not (imported & backends), f.name
        seen |= imported
    # the resolution of relative imports is checked on imports the package does make, lazy ones included
    assert {"gravelbed.engines.native", "gravelbed.engines.peers.errors", "gravelbed.scenario"} <= seen
    members = [m for m in vars(PeerBackend) if not m.startswith("_")] + list(PeerBackend.__annotations__)
    assert {"ENGINE", "BINARY", "impact_preamble", "impact_contact"} <= set(members)
    for backend in (liggghts, lammps):
        missing = [m for m in members if not hasattr(backend, m)]
        assert not missing, (backend.__name__, missing)


def test_old_peer_common_path_warns_and_reexports():
    """Issue 14: an import path named in earlier docs stays one release as a re-export shim."""
    import importlib
    import sys
    import warnings

    from gravelbed.engines import peers

    sys.modules.pop("gravelbed.engines.peer_common", None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        old = importlib.import_module("gravelbed.engines.peer_common")
    assert any(issubclass(w.category, DeprecationWarning) for w in caught)
    assert old.initial_state is peers.initial_state and old.PeerRunError is peers.PeerRunError


@pytest.mark.parametrize(
    "old, new, name",
    [
        ("gravelbed.model_inputs", "gravelbed.coupling", "write_model_input"),
        ("gravelbed.codegen", "gravelbed.coupling.codegen", "write_fortran"),
        ("gravelbed.codegen_sample", "gravelbed.coupling.codegen", "sample_export_spec"),
        ("gravelbed.datasets", "gravelbed.learn.datasets", "build_datasets"),
        ("gravelbed.baselines", "gravelbed.workflows.baselines", "run_baselines"),
        ("gravelbed.porosity", "gravelbed.workflows.sample_porosity", "predict_samples"),
        ("gravelbed.reproduce", "gravelbed.workflows.reproduce", "reproduce"),
        ("gravelbed.validation", "gravelbed.workflows.validation", "load_reference"),
        ("gravelbed.validation_cases", "gravelbed.workflows.validation.mcgeary", "mcgeary_scenario"),
        ("gravelbed.demo", "gravelbed.workflows.demo", "run_demo"),
    ],
)
def test_old_module_paths_warn_and_reexport(old, new, name):
    """Issue 14: the paths docs named before the move stay one release as warning re-export shims."""
    import importlib
    import sys
    import warnings

    sys.modules.pop(old, None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mod = importlib.import_module(old)
    assert any(issubclass(w.category, DeprecationWarning) for w in caught), old
    assert getattr(mod, name) is getattr(importlib.import_module(new), name)
