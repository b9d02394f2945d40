"""Deprecated import path, kept for one release: the surrogate moved to :mod:`gravelbed.learn`, one module
per job (``portable``: the numpy-only model and ``predict_porosity``; ``evaluator``; ``inputs``;
``estimator``: ``PorosityFNN``; ``model_selection``; ``datasets``; ``training``; ``toy``; ``onnx``).
Importing this module warns and re-exports their public names. ``gravelbed.surrogate.DEFAULT_EVALUATOR``
(named in docs/surrogate.md) reads and sets :data:`gravelbed.learn.evaluator.DEFAULT_EVALUATOR`."""

import sys
import types
import warnings

from .io.hashing import file_sha256  # noqa: F401
from .learn import evaluator as _evaluator
from .learn.datasets import dataset_features, read_dataset  # noqa: F401
from .learn.estimator import PorosityFNN  # noqa: F401
from .learn.model_selection import cv_hidden_sizes, split_indices  # noqa: F401
from .learn.onnx import export_onnx  # noqa: F401
from .learn.portable import *  # noqa: F403
from .learn.portable import FRACTION_SUM_TOL  # noqa: F401
from .learn.portable import __all__ as _portable_all
from .learn.toy import toy_dataset, toy_porosity, write_toy_dataset  # noqa: F401
from .learn.training import evaluate_model, train_dataset  # noqa: F401

__all__ = [
    *_portable_all,
    "DEFAULT_EVALUATOR",  # noqa: F405 (served by _Shim.__getattr__)
    "PorosityFNN",
    "file_sha256",
    "read_dataset",
    "dataset_features",
    "split_indices",
    "cv_hidden_sizes",
    "train_dataset",
    "evaluate_model",
    "toy_dataset",
    "export_onnx",
]


class _Shim(types.ModuleType):
    """Reads and writes of the evaluator switch go to its one home, gravelbed.learn.evaluator."""

    def __getattr__(self, name: str):
        if name == "DEFAULT_EVALUATOR":
            return _evaluator.DEFAULT_EVALUATOR
        raise AttributeError(f"module {self.__name__!r} has no attribute {name!r}")

    def __setattr__(self, name: str, value) -> None:
        if name == "DEFAULT_EVALUATOR":
            setattr(_evaluator, name, value)
        else:
            super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Shim

warnings.warn(
    "gravelbed.surrogate is deprecated and will be removed: import gravelbed.learn.portable (the model and "
    "predict_porosity), gravelbed.learn.estimator (PorosityFNN) or gravelbed.learn.training",
    DeprecationWarning,
    stacklevel=2,
)
