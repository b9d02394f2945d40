"""Applicability domain of a sample-level surrogate: is a new grain size distribution like the ones the
model was trained on? (It runs on every prediction: the distance search runs in the Rust core,
``gravelbed._dem.DomainIndex`` of crates/surrogate, when the compiled extension has it; the numpy code here
is the reference it is tested against and the fallback.)

Two tests, both on the model inputs standardised by the training mean and standard deviation:

* **range** — every input inside [min, max] of the training rows (the paper: the network "is strictly
  applied for the same variable range"), mass fractions allowed 0.01 past it (``slack``);
* **distance** — the Euclidean distance to the nearest training row is at most ``threshold``, the
  ``quantile`` (default 0.95) of the same distance measured for each training row to the rows of *other*
  grain size distributions (its own replicate seeds excluded). A point inside the range box can still sit
  in a hole of the design — the corner the grain budget cut, or between two families — and this catches it.

Outside (either test), a prediction is flagged and its interval widened by the factor
``max(1, distance / threshold)``: the calibration of the interval (split-conformal on held-out GSDs) holds
only inside the domain, and the widening is a stated heuristic, not a coverage guarantee.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["ApplicabilityDomain"]

_CHUNK = 4096


def _nearest(Z: np.ndarray, T: np.ndarray, tt: np.ndarray) -> np.ndarray:
    """Distance from each row of Z to its nearest row of T, the numpy reference of the Rust search:
    the nearest row by ‖z‖² + ‖t‖² − 2 z·t (in row chunks), then its distance recomputed as
    ‖z − t‖ (the expansion alone loses ~1e-8 absolute to cancellation near 0). A row with a NaN gives
    NaN, one with an infinite value (and no NaN) +inf."""
    out = np.empty(Z.shape[0])
    for s in range(0, Z.shape[0], _CHUNK):
        z = Z[s : s + _CHUNK]
        with np.errstate(invalid="ignore"):  # inf rows give inf - inf here; they are set below
            d2 = (z * z).sum(axis=1)[:, None] + tt[None, :] - 2.0 * (z @ T.T)
        j = np.argmin(np.where(np.isnan(d2), np.inf, d2), axis=1)
        out[s : s + _CHUNK] = np.sqrt(((z - T[j]) ** 2).sum(axis=1))
    bad = ~np.isfinite(Z).all(axis=1)
    if bad.any():
        out[bad] = np.where(np.isnan(Z[bad]).any(axis=1), np.nan, np.inf)
    return out


def _rust_domain_index():
    """``gravelbed._dem.DomainIndex``, or None when the compiled extension lacks it."""
    try:
        from gravelbed import _dem
    except ImportError:
        return None
    return getattr(_dem, "DomainIndex", None)


def _use_rust(evaluator: str | None) -> bool:
    """Whether ``evaluator`` (None: ``gravelbed.learn.evaluator.DEFAULT_EVALUATOR``; "auto", "rust" or
    "numpy", as for the network) picks the Rust search; "rust" without the extension is a RuntimeError."""
    from .evaluator import DEFAULT_EVALUATOR, EVALUATORS  # read at call time (tests switch the default)

    name = DEFAULT_EVALUATOR if evaluator is None else evaluator
    if name not in EVALUATORS:
        raise ValueError(f"evaluator must be one of {EVALUATORS}, got {name!r}")
    if name == "numpy":
        return False
    if _rust_domain_index() is None:
        if name == "rust":
            raise RuntimeError("evaluator='rust' needs gravelbed._dem with DomainIndex (build the extension)")
        return False
    return True


@dataclass(frozen=True)
class ApplicabilityDomain:
    """Training domain: per-input range (raw units), standardisation, the standardised training rows and
    the distance threshold (standardised units)."""

    lo: np.ndarray
    hi: np.ndarray
    mean: np.ndarray
    scale: np.ndarray
    points: np.ndarray
    threshold: float
    quantile: float

    @classmethod
    def fit(
        cls,
        X: np.ndarray,
        groups: np.ndarray,
        quantile: float = 0.95,
        slack: np.ndarray | None = None,
        min_scale: np.ndarray | None = None,
    ) -> ApplicabilityDomain:
        """Domain of training rows X (n, p); ``groups`` names the GSD of each row (replicates share it).
        ``slack`` (p,): how far (input units) an input may pass its training range before the range test
        fails — the sample-level model gives mass fractions 0.01 (a 1 % tail of mass in a class no
        training GSD filled is not an extrapolation; the distance test still sees it), other inputs 0.
        ``min_scale`` (p,): the smallest standardisation unit of each input (the sample-level model gives mass
        fractions 0.01): a class that only a few training GSDs fill, with a trace of mass, has a standard
        deviation of ~1e-5, and a sample with 0.5 % of its mass there would otherwise lie hundreds of units
        from every training GSD."""
        X = np.asarray(X, dtype=np.float64)
        groups = np.asarray(groups)
        mean = X.mean(axis=0)
        scale = X.std(axis=0)
        if min_scale is not None:
            scale = np.maximum(scale, np.asarray(min_scale, dtype=np.float64))
        scale = np.where(scale > 0, scale, 1.0)
        Z = (X - mean) / scale
        d = np.empty(len(Z))
        for i in range(len(Z)):
            other = groups != groups[i]
            d[i] = np.sqrt(((Z[other] - Z[i]) ** 2).sum(axis=1).min()) if other.any() else 0.0
        sl = np.zeros(X.shape[1]) if slack is None else np.asarray(slack, dtype=np.float64)
        lo, hi = X.min(axis=0) - sl, X.max(axis=0) + sl
        return cls(lo, hi, mean, scale, Z, float(np.quantile(d, quantile)), quantile)

    @functools.cached_property
    def _index(self):
        """The Rust index of this domain (built once, on first use): principal-axis bounds and leaves
        of ≤ 8 training rows, so that a row's exact nearest distance needs a fraction of the rows."""
        cls = _rust_domain_index()
        return cls(self.points, self.mean, self.scale, self.lo, self.hi, self.threshold)

    def check(
        self, M: np.ndarray, evaluator: str | None = None, threads: int | None = None
    ) -> dict[str, np.ndarray]:
        """Per row of raw inputs M (n, p): ``in_range``, ``distance`` (to the nearest training row,
        standardised), ``inside`` (both tests pass) and ``widen`` (≥ 1, the interval factor).

        ``evaluator`` ("auto", "rust", "numpy"; None: ``gravelbed.learn.evaluator.DEFAULT_EVALUATOR``) picks
        the Rust search (exact, pruned; ``threads`` workers, None = all cores, the same bits for any
        count) or the numpy reference (brute force); they agree to ~1e-15 (tested)."""
        M = np.asarray(M, dtype=np.float64)
        if M.ndim == 2 and M.shape[1] == self.points.shape[1] and _use_rust(evaluator):
            in_range, dist, inside, widen = self._index.check(M, threads=threads)
            return {"in_range": in_range, "distance": dist, "inside": inside, "widen": widen}
        tol = 1e-9 + 1e-9 * np.abs(self.hi - self.lo)
        in_range = np.all((M >= self.lo - tol) & (M <= self.hi + tol), axis=1)
        Z = (M - self.mean) / self.scale
        dist = _nearest(Z, self.points, (self.points * self.points).sum(axis=1))
        near = dist <= self.threshold
        widen = np.maximum(1.0, dist / self.threshold) if self.threshold > 0 else np.ones_like(dist)
        return {"in_range": in_range, "distance": dist, "inside": in_range & near, "widen": widen}

    def flags(
        self, M: np.ndarray, evaluator: str | None = None, threads: int | None = None
    ) -> dict[str, np.ndarray]:
        """Only ``in_range`` and ``inside`` of :meth:`check` (the same values), for callers that need no
        distance (the warning of :meth:`gravelbed.learn.portable.PortableModel.predict`). The Rust search
        then stops at the first training row within the threshold instead of finding the nearest one
        (several times faster); the numpy reference computes :meth:`check`."""
        M = np.asarray(M, dtype=np.float64)
        if M.ndim == 2 and M.shape[1] == self.points.shape[1] and _use_rust(evaluator):
            in_range, inside = self._index.inside(M, threads=threads)
            return {"in_range": in_range, "inside": inside}
        dom = self.check(M, evaluator=evaluator, threads=threads)
        return {"in_range": dom["in_range"], "inside": dom["inside"]}

    # -- model file ------------------------------------------------------------------------------
    def to_doc(self) -> dict[str, Any]:
        return {
            "method": "range + nearest training row (standardised inputs)",
            "quantile": self.quantile,
            "threshold": self.threshold,
            "mean": self.mean.tolist(),
            "scale": self.scale.tolist(),
            "min": self.lo.tolist(),
            "max": self.hi.tolist(),
            "points": self.points.tolist(),
        }

    @classmethod
    def from_doc(cls, doc: dict[str, Any]) -> ApplicabilityDomain:
        return cls(
            np.asarray(doc["min"], dtype=np.float64),
            np.asarray(doc["max"], dtype=np.float64),
            np.asarray(doc["mean"], dtype=np.float64),
            np.asarray(doc["scale"], dtype=np.float64),
            np.asarray(doc["points"], dtype=np.float64),
            float(doc["threshold"]),
            float(doc["quantile"]),
        )
