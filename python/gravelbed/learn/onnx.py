"""ONNX export of a fitted :class:`~gravelbed.learn.estimator.PorosityFNN` (optional: needs ``skl2onnx``)."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .estimator import PorosityFNN

__all__ = ["export_onnx"]


def export_onnx(est: PorosityFNN, path: str | os.PathLike, member: int | None = None) -> None:
    """Write an ONNX graph of one member (default: all members averaged, as a VotingRegressor)
    with the scaler and target scaling folded into the weights. Needs ``skl2onnx``."""
    try:
        from skl2onnx import convert_sklearn
        from skl2onnx.common.data_types import DoubleTensorType
    except ImportError as exc:
        raise RuntimeError("ONNX export needs the optional package skl2onnx (pip install skl2onnx)") from exc
    import copy

    from sklearn.ensemble import VotingRegressor

    est._check_fitted()
    mu, sd = est.scaler_.mean_, est.scaler_.scale_
    folded = []
    for m in est.members_:
        f = copy.deepcopy(m)
        W1 = m.coefs_[0] / sd[:, None]
        b1 = m.intercepts_[0] - (mu / sd) @ m.coefs_[0]
        f.coefs_ = [W1, m.coefs_[1] * est.y_scale_]
        f.intercepts_ = [b1, m.intercepts_[1] * est.y_scale_ + est.y_mean_]
        folded.append(f)
    if member is not None or len(folded) == 1:
        model = folded[member or 0]
    else:
        model = VotingRegressor([(f"m{k}", f) for k, f in enumerate(folded)])
        model.estimators_ = folded
    onx = convert_sklearn(model, initial_types=[("X", DoubleTensorType([None, est.n_features_in_]))])
    with open(path, "wb") as fh:
        fh.write(onx.SerializeToString())
