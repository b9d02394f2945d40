"""Deprecated import path, kept for one release: the surrogate moved to :mod:`gravelbed.learn`, one module
per job (``portable``: the numpy-only model and ``predict_porosity``; ``evaluator``; ``inputs``;
``estimator``: ``PorosityFNN``; ``model_selection``; ``datasets``; ``training``; ``toy``; ``onnx``).
Importing this module warns and re-exports their public names. As before, importing it and predicting
loads numpy only: the training names are looked up in their modules on first use.
``gravelbed.surrogate.DEFAULT_EVALUATOR`` (named in docs/surrogate.md) reads and sets
:data:`gravelbed.learn.evaluator.DEFAULT_EVALUATOR`."""

import importlib
import sys
import types
import warnings

from .io.hashing import file_sha256  # noqa: F401
from .learn.portable import *  # noqa: F403
from .learn.portable import FRACTION_SUM_TOL  # noqa: F401
from .learn.portable import __all__ as _portable_all

#: name -> the module of gravelbed.learn that holds it (imported on first use: pandas, scikit-learn)
_LAZY = {
    "DEFAULT_EVALUATOR": "evaluator",
    "PorosityFNN": "estimator",
    "read_dataset": "datasets",
    "dataset_features": "datasets",
    "split_indices": "model_selection",
    "cv_hidden_sizes": "model_selection",
    "train_dataset": "training",
    "evaluate_model": "training",
    "toy_porosity": "toy",
    "toy_dataset": "toy",
    "write_toy_dataset": "toy",
    "export_onnx": "onnx",
}

__all__ = [
    *_portable_all,
    "file_sha256",
    *(n for n in _LAZY if n not in {"toy_porosity", "write_toy_dataset"}),
]


class _Shim(types.ModuleType):
    """Names of the training modules resolved on first use; the evaluator switch read and set at its one
    home, gravelbed.learn.evaluator."""

    def __getattr__(self, name: str):
        if name in _LAZY:
            return getattr(importlib.import_module(f"gravelbed.learn.{_LAZY[name]}"), name)
        raise AttributeError(f"module {self.__name__!r} has no attribute {name!r}")

    def __setattr__(self, name: str, value) -> None:
        if name == "DEFAULT_EVALUATOR":
            setattr(importlib.import_module("gravelbed.learn.evaluator"), name, value)
        else:
            super().__setattr__(name, value)

    def __dir__(self) -> list[str]:
        return sorted(set(super().__dir__()) | set(_LAZY))


sys.modules[__name__].__class__ = _Shim

warnings.warn(
    "gravelbed.surrogate is deprecated and will be removed: import gravelbed.learn.portable (the model and "
    "predict_porosity), gravelbed.learn.estimator (PorosityFNN) or gravelbed.learn.training",
    DeprecationWarning,
    stacklevel=2,
)
