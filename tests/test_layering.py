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
    names.append("gravelbed.learn.portable")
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


def test_importing_the_portable_model_loads_neither_sklearn_nor_pandas_nor_the_estimator():
    """``import gravelbed.learn.portable`` (the model, the loader, predict_porosity) loads numpy only, not
    scikit-learn or pandas, and none of the training modules: the circle portable <-> estimator of the
    architecture review (section 4) is not there even as a lazy import, since a fitted estimator is
    accepted through its ``portable()`` method."""
    res = _fresh(
        "import json, sys\nimport gravelbed.learn.portable\n"
        "big = ('sklearn', 'pandas', 'scipy')\n"
        "mine = ('gravelbed.learn.estimator', 'gravelbed.learn.training', 'gravelbed.surrogate')\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in big or m.startswith(mine))))\n"
    )
    assert res == [], res
    training = {f"gravelbed.learn.{m}" for m in ("estimator", "model_selection", "training", "toy", "onnx")}
    learn = ROOT / "python" / "gravelbed" / "learn"
    for name in ("portable", "evaluator", "inputs"):
        imported = _imported_modules(learn / f"{name}.py", f"gravelbed.learn.{name}")
        assert "gravelbed.learn.schema" in imported or name != "portable"  # the resolution does work
        assert not (imported & training), (name, imported & training)
        assert "gravelbed.surrogate" not in imported, name


def test_old_surrogate_path_warns_reexports_and_forwards_the_evaluator_switch():
    """gravelbed.surrogate stays one release: it warns, gives every name it had from its new home, and
    ``gravelbed.surrogate.DEFAULT_EVALUATOR = ...`` (docs/surrogate.md) still switches the evaluator."""
    import importlib
    import warnings

    from gravelbed.learn import estimator, evaluator, portable, toy, training

    sys.modules.pop("gravelbed.surrogate", None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        old = importlib.import_module("gravelbed.surrogate")
    assert any(issubclass(w.category, DeprecationWarning) for w in caught)
    assert old.PortableModel is portable.PortableModel and old.PorosityFNN is estimator.PorosityFNN
    assert old.train_dataset is training.train_dataset and old.toy_dataset is toy.toy_dataset
    assert old.folded_forward is evaluator.folded_forward and old.InputError is portable.InputError
    missing = [n for n in old.__all__ if not hasattr(old, n)]
    assert not missing, missing
    before = evaluator.DEFAULT_EVALUATOR
    try:
        old.DEFAULT_EVALUATOR = "numpy"
        assert evaluator.DEFAULT_EVALUATOR == "numpy" == old.DEFAULT_EVALUATOR
    finally:
        evaluator.DEFAULT_EVALUATOR = before
    assert old.DEFAULT_EVALUATOR == before


@pytest.mark.parametrize(
    "entry",
    ["gravelbed.predict_porosity", "gravelbed.learn.portable.load_model", "gravelbed.surrogate.load_model"],
)
def test_portable_model_loads_neither_sklearn_nor_pandas(entry, tmp_path):
    """Loading a saved model and predicting with it (the numpy-only path, through the package's public
    face or the loader) never imports scikit-learn or pandas: a model JSON works where only numpy is."""
    from gravelbed.learn.estimator import PorosityFNN
    from gravelbed.learn.toy import toy_dataset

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
    from gravelbed.cli import _options as cli_options
    from gravelbed.cli import coupling, learn
    from gravelbed.cli._options import Layout, PercentileFit
    from gravelbed.coupling import PREDICTOR_METHODS, SURROGATE_METHOD
    from gravelbed.grains import predictors
    from gravelbed.io.samples import LAYOUTS
    from gravelbed.learn import features
    from gravelbed.learn.portable import IN_PACKING
    from gravelbed.workflows import sample_porosity as porosity

    assert tuple(v.value for v in Layout) == LAYOUTS
    assert learn.CPM_K_POURED == predictors.CPM_K_POURED
    assert learn.IN_PACKING == IN_PACKING
    assert coupling.PREDICTOR_METHODS == tuple(PREDICTOR_METHODS)
    assert coupling.SURROGATE_METHOD == SURROGATE_METHOD
    assert cli_options.DEFAULT_FRICTION == features.DEFAULT_FRICTION
    assert cli_options.PROTOCOLS == features.PROTOCOLS
    assert cli_options.model_argument(None, False) == porosity.SHIPPED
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


def test_the_learning_code_imports_no_workflow():
    """learn/ sits below workflows/: the workflows train and score the models, never the other way round
    (the skill tables' formulas, made from a campaign's design, are passed in by
    gravelbed.workflows.campaign.formulas). No module of learn/ imports gravelbed.workflows, not even
    inside a function."""
    files = sorted((ROOT / "python" / "gravelbed" / "learn").rglob("*.py"))
    assert len(files) >= 15
    seen: set[str] = set()
    for f in files:
        parts = f.relative_to(ROOT / "python").with_suffix("").parts
        # a package's __init__ is named one level deeper, so that `.` resolves to the package
        imported = _imported_modules(f, ".".join(parts))
        upward = sorted(
            m for m in imported if m == "gravelbed.workflows" or m.startswith("gravelbed.workflows.")
        )
        assert not upward, (f.name, upward)
        seen |= imported
    # the resolution of relative imports is checked on imports learn/ does make, lazy ones included
    assert {"gravelbed.learn.portable", "gravelbed.learn.campaign_data", "gravelbed.io.tables"} <= seen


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


# ---------------------------------------------------------------------------------------------------------
# issue 14: the subpackages grains/, io/, analysis/ and the import paths they replaced

#: old module path -> (new module path, a public name both must give as the same object)
MOVED_MODULES = {
    "gravelbed.gsd": ("gravelbed.grains.distributions", "LogNormalGSD"),
    "gravelbed.grainsize": ("gravelbed.grains.sample", "GrainSizeSample"),
    "gravelbed.predictors": ("gravelbed.grains.predictors", "PREDICTOR_INPUTS"),
    "gravelbed.samples": ("gravelbed.io.samples", "read_samples"),
    "gravelbed.infiltration": ("gravelbed.analysis.infiltration", "assess_regime"),
    "gravelbed.metrics": ("gravelbed.analysis.metrics", "scores"),
    "gravelbed.synthetic": ("gravelbed.analysis.synthetic", "lattice_packing"),
    "gravelbed.sections": ("gravelbed.analysis.sections", "profile"),
}
#: names that left gravelbed.sections and gravelbed.snapshot for a module of their own
MOVED_NAMES = {
    ("gravelbed.sections", "slab_profile"): "gravelbed.analysis.slabs",
    ("gravelbed.sections", "bulk_porosity"): "gravelbed.analysis.slabs",
    ("gravelbed.sections", "sphere_slab_volume"): "gravelbed.analysis.slabs",
    ("gravelbed.sections", "fine_fraction_profile"): "gravelbed.analysis.slabs",
    ("gravelbed.sections", "write_parquet"): "gravelbed.io.tables",
    ("gravelbed.sections", "read_parquet"): "gravelbed.io.tables",
    ("gravelbed.sections", "write_profile"): "gravelbed.io.tables",
    ("gravelbed.sections", "read_profile"): "gravelbed.io.tables",
    ("gravelbed.sections", "class_labels"): "gravelbed.grains.classes",
    ("gravelbed.snapshot", "read_lammps_dump"): "gravelbed.io.dump",
    ("gravelbed.snapshot", "write_lammps_dump"): "gravelbed.io.dump",
    ("gravelbed.snapshot", "write_vtk"): "gravelbed.io.vtk",
    ("gravelbed.snapshot", "bed_top"): "gravelbed.analysis.bed",
    ("gravelbed.snapshot", "interior_porosity"): "gravelbed.analysis.bed",
    ("gravelbed.snapshot", "equivalent_bed_height"): "gravelbed.analysis.bed",
}


def _import_warned(name: str):
    """Import ``name`` afresh (a shim is dropped from sys.modules first, so that its warning is raised again;
    ``gravelbed.snapshot`` is a real module and is not: a second copy would give every class in it a twin);
    returns (module, warnings caught)."""
    import importlib
    import warnings

    if name != "gravelbed.snapshot":
        sys.modules.pop(name, None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mod = importlib.import_module(name)
    return mod, caught


@pytest.mark.parametrize("old", sorted(MOVED_MODULES))
def test_old_grains_io_analysis_paths_warn_and_reexport(old):
    """A module path named in earlier docs stays one release as a shim: importing it warns (naming the new
    path) and it gives the very objects of the new module."""
    import importlib

    new, name = MOVED_MODULES[old]
    mod, caught = _import_warned(old)
    dep = [w for w in caught if issubclass(w.category, DeprecationWarning)]
    assert dep and new in str(dep[0].message), [str(w.message) for w in caught]
    target = importlib.import_module(new)
    assert getattr(mod, name) is getattr(target, name)
    # every public name of the new module is still there under the old path
    assert set(target.__all__) <= set(dir(mod))


@pytest.mark.parametrize(("old", "name"), sorted(MOVED_NAMES))
def test_names_that_left_sections_and_snapshot_still_resolve(old, name):
    import importlib
    import warnings

    new = importlib.import_module(MOVED_NAMES[(old, name)])
    mod, _ = _import_warned(old)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        obj = getattr(mod, name)
    assert obj is getattr(new, name)
    if old == "gravelbed.snapshot":  # the module itself stays; only the moved names warn, on access
        assert any(issubclass(w.category, DeprecationWarning) for w in caught)


def test_the_slim_snapshot_module_does_not_warn():
    """``gravelbed.snapshot`` keeps Snapshot, Container and SnapshotError: importing it (in a fresh
    interpreter) and using them warns nothing."""
    res = _fresh(
        "import json, warnings\n"
        "with warnings.catch_warnings(record=True) as caught:\n"
        "    warnings.simplefilter('always')\n"
        "    from gravelbed.snapshot import Container, Snapshot, SnapshotError, __all__\n"
        "print(json.dumps({'warned': [str(w.message) for w in caught if w.category is DeprecationWarning],\n"
        "                  'all': sorted(__all__)}))\n"
    )
    assert res == {"warned": [], "all": ["Container", "Snapshot", "SnapshotError"]}


def test_the_old_load_snapshot_keeps_its_scenario_argument(tmp_path):
    """``gravelbed.sections.load_snapshot(path, container_from=TOML)`` works for one release; the new
    :func:`gravelbed.io.load.load_snapshot` takes a Container and raises SnapshotError."""
    from gravelbed.analysis.synthetic import lattice_packing
    from gravelbed.io.load import load_snapshot
    from gravelbed.scenario import load_scenario
    from gravelbed.snapshot import Container, SnapshotError

    scenario = ROOT / "examples" / "pour_uniform_small.toml"
    box = Container.from_scenario(load_scenario(scenario).container)
    snap = lattice_packing("sc", cells=(8, 8, 4), diameter=0.01)  # 0.08 x 0.08 x 0.04 m: inside the box
    assert snap.container != box
    path = tmp_path / "s.h5"
    snap.save(path)
    old, _ = _import_warned("gravelbed.sections")
    assert old.load_snapshot(path, container_from=scenario).container == box
    assert load_snapshot(path, box).container == box
    with pytest.raises(SnapshotError, match="does not exist"):
        load_snapshot(tmp_path / "missing.h5")


def _module_level_imports(every: bool = False) -> dict[str, set[str]]:
    """The package's import graph at import time: module -> the gravelbed modules its body imports (imports
    inside functions and under ``if TYPE_CHECKING`` are not run at import, so they are left out). With
    ``every``, all the imports a module's text names, those inside functions and under ``TYPE_CHECKING``
    included: the graph of which module depends on which, whenever it is loaded."""
    import ast

    src = ROOT / "python"
    files = {}
    for f in (src / "gravelbed").rglob("*.py"):
        if "data" in f.relative_to(src / "gravelbed").parts[:1]:
            continue
        parts = list(f.relative_to(src).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        files[".".join(parts[:-1] if is_pkg else parts)] = (f, is_pkg)
    graph: dict[str, set[str]] = {}
    for mod, (f, is_pkg) in files.items():
        out: set[str] = set()
        tree = ast.parse(f.read_text(encoding="utf-8"))
        body = list(ast.walk(tree)) if every else []
        for node in [] if every else tree.body:  # top level, `try:`/`if` bodies but not TYPE_CHECKING ones
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                continue
            body.extend(ast.walk(node) if isinstance(node, ast.If | ast.Try) else [node])
        for node in body:
            if isinstance(node, ast.Import):
                out |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = mod.split(".") if is_pkg else mod.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)] if node.level else []
                m = ".".join([*base, node.module] if node.module else base) if node.level else node.module
                out.add(m)
                out |= {f"{m}.{a.name}" for a in node.names}
        graph[mod] = {m for m in out if m in files and m != mod}
    return graph


def _first_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` (its members, the first repeated at the end), or None."""
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> list[str] | None:
        state[m] = 1
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                return [*path[path.index(n) :], n]
            if n not in state and (found := visit(n, [*path, n])):
                return found
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (found := visit(m, [m])):
            return found
    return None


def test_the_cycle_check_sees_a_cycle():
    assert _first_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert _first_cycle({"a": {"b"}, "b": set()}) is None


@pytest.mark.parametrize("every", [False, True], ids=["at-import", "every-import"])
def test_the_import_graph_has_no_cycle(every):
    """No circle among the package's modules (the architecture review, section 4: the layout was checked
    for them), neither at import time nor counting every import a module names (inside functions and under
    ``TYPE_CHECKING`` too: a type-only circle still ties two modules into one); a cycle is reported with
    its members."""
    graph = _module_level_imports(every)
    assert {"gravelbed.analysis.sections", "gravelbed.io.tables", "gravelbed.snapshot"} <= set(graph)
    assert "gravelbed.io.tables" in graph["gravelbed.analysis.sections"]  # the graph does see imports
    if every:  # ... and, here, the imports inside functions and under TYPE_CHECKING
        assert "gravelbed.analysis.slabs" in graph["gravelbed.workflows.reproduce"]
        assert "gravelbed.workflows.stages" in graph["gravelbed.workflows.reproduce_tables"]
    cycle = _first_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_domain_modules_import_in_any_order_without_the_cli():
    """Every non-CLI module imports first in a fresh interpreter (one per module, so no earlier import hides
    an ordering problem) and none of them loads typer, rich or gravelbed.cli."""
    from concurrent.futures import ThreadPoolExecutor

    mods = [m for m in _domain_modules() if m != "gravelbed._dem"]
    check = (
        "import importlib, json, sys, warnings\n"
        "warnings.simplefilter('ignore')\n"
        "importlib.import_module(sys.argv[1])\n"
        "ui = [k for k in sys.modules if k.split('.')[0] in ('typer', 'rich', 'click')]\n"
        "print(json.dumps(sorted(ui + [k for k in sys.modules if k.startswith('gravelbed.cli')])))"
    )

    def one(m: str) -> tuple[str, str | None]:
        r = subprocess.run(
            [sys.executable, "-c", check, m], capture_output=True, text=True, env=ENV, timeout=300
        )
        if r.returncode:
            return m, (r.stderr.strip().splitlines() or [f"exit status {r.returncode}"])[-1]
        loaded = json.loads(r.stdout.strip().splitlines()[-1])
        return m, f"loads {loaded}" if loaded else None

    with ThreadPoolExecutor(4) as pool:
        bad = {m: why for m, why in pool.map(one, mods) if why}
    assert len(mods) > 30
    assert bad == {}, bad


def test_version_leaf_matches_the_project():
    import tomllib

    from gravelbed import _version

    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    assert gravelbed.__version__ == _version.__version__ == project["version"]
