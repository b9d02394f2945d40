"""Packing models of a mixture's porosity from its classes: the linear packing model (Yu & Standish 1991,
interaction functions of Yu, Zou & Standish 1996) and the compressible packing model (de Larrard 1999),
with the CPM compaction indices ``CPM_K_POURED`` / ``CPM_K_VIBRATED``.
"""

from __future__ import annotations

import math

import numpy as np

from .grading import _fractions

# Compaction index K of de Larrard's CPM (Concrete Mixture Proportioning, 1999). Not checked against
# the book: 4.1 for simple pouring is unverified (one public code gives 4.5, which other restatements
# attribute to rodding); 4.75 for vibration is within the "4.5–4.75" a thesis quotes de Larrard as
# recommending for standard compaction; 9 for vibration + compression. See docs/predictors.md.
CPM_K_POURED = 4.1
CPM_K_VIBRATED = 4.75


# --------------------------------------------------------------------------------------------
# linear packing model (Yu & Standish 1991; interaction functions of Yu, Zou & Standish 1996)
# --------------------------------------------------------------------------------------------


def yzs_filling(r) -> np.ndarray:
    """Filling interaction a(r) = (1−r)^3.3 + 2.8·r·(1−r)^2.7 (Yu, Zou & Standish 1996), r = d/D ≤ 1.

    a(0) = 1 (fines fill the voids without moving the coarse grains), a(1) = 0."""
    r = np.clip(np.asarray(r, dtype=np.float64), 0.0, 1.0)
    return (1 - r) ** 3.3 + 2.8 * r * (1 - r) ** 2.7


def yzs_occupation(r) -> np.ndarray:
    """Occupation interaction b(r) = (1−r)^2 + 0.4·r·(1−r)^3.7 (Yu, Zou & Standish 1996), r = d/D ≤ 1.

    b(0) = 1 (a coarse grain replaces only its own volume of fine packing), b(1) = 0."""
    r = np.clip(np.asarray(r, dtype=np.float64), 0.0, 1.0)
    return (1 - r) ** 2 + 0.4 * r * (1 - r) ** 3.7


def furnas_minimum_porosity(n_coarse: float, n_fine: float) -> tuple[float, float]:
    """Furnas (1931) limit of a binary mixture at infinite size ratio: minimum porosity n1·n2,
    reached at the coarse volume fraction X1 = V2 / (V1 + V2 − 1) (= 1/(1 + n) when n1 = n2 = n).
    Returns (n_min, X1_at_min)."""
    V1, V2 = 1.0 / (1.0 - n_coarse), 1.0 / (1.0 - n_fine)
    return n_coarse * n_fine, V2 / (V1 + V2 - 1.0)


def lpm_binary(x_coarse, size_ratio, n_coarse: float, n_fine: float) -> np.ndarray:
    """Binary linear packing model: porosity of a mixture of coarse (volume fraction x_coarse) and
    fine grains with d/D = ``size_ratio`` and monosized porosities n_coarse, n_fine.

    V = max( V1·[X1 + (1 − a(r))·X2],  V2·X2 + [V2 − (V2 − 1)·b(r)]·X1 ),  V = 1/(1 − n).
    Yu, A.B. & Standish, N. (1991) Ind. Eng. Chem. Res. 30, 1372–1385; a, b of Yu, Zou & Standish
    (1996) Ind. Eng. Chem. Res. 35, 3730–3741."""
    X1 = np.asarray(x_coarse, dtype=np.float64)
    X2 = 1.0 - X1
    r = np.asarray(size_ratio, dtype=np.float64)
    V1, V2 = 1.0 / (1.0 - n_coarse), 1.0 / (1.0 - n_fine)
    a, b = yzs_filling(r), yzs_occupation(r)
    V = np.maximum(V1 * (X1 + (1 - a) * X2), V2 * X2 + (V2 - (V2 - 1) * b) * X1)
    return 1.0 - 1.0 / V


def _per_class(v, m: int, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64)
    if a.ndim == 0:
        a = np.full(m, float(a))
    if a.shape != (m,):
        raise ValueError(f"{name} must be a scalar or one value per class ({m}), got shape {a.shape}")
    return a


def lpm_porosity(F, diameters, n0=0.36) -> np.ndarray:
    """Multicomponent linear packing model (Yu & Standish 1991) with the Yu–Zou–Standish (1996)
    interaction functions; porosity per row of volume fractions F (n, m) of classes with
    diameters (m,) and monosized porosities n0 (scalar or (m,)).

    For each class i taken as dominant, with r = d_small/d_large and V_i = 1/(1 − n0_i):
        V^(i) = Σ_{j coarser} [V_i − (V_i − 1)·b(r_ij)]·X_j + V_i·X_i + Σ_{j finer} V_i·[1 − a(r_ij)]·X_j
    and V = max_i V^(i), n = 1 − 1/V. A monosized input returns n0; a binary input at r → 0
    reaches the Furnas minimum. (The "mixing" refinement of Yu & Standish (1991) for classes of
    similar size and the entrance-ratio grouping of Frings et al. (2008) are not included.)"""
    d = np.asarray(diameters, dtype=np.float64).ravel()
    m = d.size
    F = _fractions(F, m)
    V = 1.0 / (1.0 - _per_class(n0, m, "n0"))
    C = np.empty((m, m))
    for i in range(m):
        for j in range(m):
            if j == i:
                C[i, j] = V[i]
            elif d[j] > d[i]:  # j coarser than the dominant class: occupation
                C[i, j] = V[i] - (V[i] - 1.0) * yzs_occupation(d[i] / d[j])
            else:  # j finer (or equal): filling
                C[i, j] = V[i] * (1.0 - yzs_filling(d[j] / d[i]))
    Vt = (F @ C.T).max(axis=1)
    return 1.0 - 1.0 / Vt


# --------------------------------------------------------------------------------------------
# compressible packing model (de Larrard 1999)
# --------------------------------------------------------------------------------------------


def cpm_loosening(d_fine, d_coarse) -> np.ndarray:
    """Loosening coefficient a_ij = sqrt(1 − (1 − d_j/d_i)^1.02) exerted by fine j on coarse i."""
    r = np.clip(np.asarray(d_fine, dtype=np.float64) / np.asarray(d_coarse, dtype=np.float64), 0.0, 1.0)
    return np.sqrt(1.0 - (1.0 - r) ** 1.02)


def cpm_wall(d_fine, d_coarse) -> np.ndarray:
    """Wall-effect coefficient b_ij = 1 − (1 − d_i/d_j)^1.50 exerted by coarse j on fine i."""
    r = np.clip(np.asarray(d_fine, dtype=np.float64) / np.asarray(d_coarse, dtype=np.float64), 0.0, 1.0)
    return 1.0 - (1.0 - r) ** 1.5


def _cpm_gamma_i(F: np.ndarray, d: np.ndarray, beta: np.ndarray) -> np.ndarray:
    m = d.size
    T = np.zeros((m, m))  # T[i, j]: coefficient of y_j in the denominator of γ_i
    for i in range(m):
        for j in range(m):
            if j == i:
                continue
            if d[j] > d[i]:  # coarser j: wall effect on the dominant fine class i
                T[i, j] = 1.0 - beta[i] + cpm_wall(d[i], d[j]) * beta[i] * (1.0 - 1.0 / beta[j])
            else:  # finer (or equal) j: loosening of the dominant coarse class i
                T[i, j] = 1.0 - cpm_loosening(d[j], d[i]) * beta[i] / beta[j]
    den = 1.0 - F @ T.T
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.where(den > 0, beta[None, :] / den, np.inf)
    return g


def cpm_virtual_packing_density(F, diameters, beta) -> np.ndarray:
    """Virtual packing density γ = min_i γ_i of de Larrard's model (the packing at K → ∞):

        γ_i = β_i / (1 − Σ_{j coarser} [1 − β_i + b_ij·β_i·(1 − 1/β_j)]·y_j
                       − Σ_{j finer} [1 − a_ij·β_i/β_j]·y_j)

    over the classes present (y_i > 0). de Larrard, F. (1999) Concrete Mixture Proportioning:
    a Scientific Approach. E & FN Spon, London."""
    d = np.asarray(diameters, dtype=np.float64).ravel()
    F = _fractions(F, d.size)
    beta = _per_class(beta, d.size, "beta")
    g = _cpm_gamma_i(F, d, beta)
    g = np.where(F > 0, g, np.inf)
    return g.min(axis=1)


def cpm_porosity(
    F, diameters, K: float = CPM_K_POURED, beta=None, n0=0.36, iterations: int = 80
) -> np.ndarray:
    """Compressible packing model (de Larrard 1999): porosity 1 − Φ with Φ solving

        K = Σ_i (y_i / β_i) / (1/Φ − 1/γ_i)

    (the compaction index K: 4.1 poured (unverified), 4.75 vibrated, 9 vibrated + compressed; K → ∞
    gives Φ → γ, the virtual packing density). The residual packing densities β_i are given directly or,
    by default, from the monosized porosity n0 at this K: β = (1 − n0)·(1 + 1/K), so that a
    monosized input returns n0. Solved by bisection (monotone in Φ) for all rows at once."""
    d = np.asarray(diameters, dtype=np.float64).ravel()
    m = d.size
    F = _fractions(F, m)
    if beta is None:
        beta = (1.0 - _per_class(n0, m, "n0")) * (1.0 + 1.0 / K)
    beta = _per_class(beta, m, "beta")
    if np.any((beta <= 0) | (beta >= 1)):
        raise ValueError(f"residual packing densities must be in (0, 1), got {beta.tolist()}")
    g = np.where(F > 0, _cpm_gamma_i(F, d, beta), np.inf)
    gmin = g.min(axis=1)
    if not math.isfinite(K):
        return 1.0 - gmin
    w = F / beta[None, :]
    lo = np.zeros(F.shape[0])
    hi = gmin.copy()
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            terms = np.where(F > 0, w / (1.0 / mid[:, None] - 1.0 / g), 0.0)
        k = terms.sum(axis=1)
        big = k > K
        hi = np.where(big, mid, hi)
        lo = np.where(big, lo, mid)
    return 1.0 - 0.5 * (lo + hi)
