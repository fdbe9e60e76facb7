r"""Geometry of expert-action bounds for AORLD (thesis §3.2.2, deviation A7–A9).

The experts propose ``K`` actions ``p_1 … p_K ∈ ℝⁿ`` per state (rows of ``P``, shape ``(…, K, n)``). Two regions:

* the **box** (hypercube, eqs. 3.13–3.14) ``lo = minₖ p_k``, ``hi = maxₖ p_k`` per dimension. Eq. 3.12 (min/max over
  the hull's vertices) gives exactly the same box (deviation A7), so HL and CL clip to the same bounds;
* the **convex hull** ``conv{p_k}`` in V-form. Three 7-D points span at most a triangle, for which Qhull
  raises (deviation A8); the weight form below needs no facets and works for any ``K`` and any degeneracy.

Exact Euclidean projection (a strictly convex QP):

.. math::
    \operatorname{proj}(a) = P^\top λ^*,\quad λ^* = \arg\min_{λ ≥ 0,\ 1^\top λ = 1} \tfrac12 \lVert P^\top λ − a\rVert^2 .

It is solved exactly by enumeration of faces: the projection lies in the relative interior of some face
``conv{p_k : k ∈ S}``, where it equals the projection onto the affine hull of ``S`` with non-negative affine
weights. All ``2^K − 1`` subsets are tried (7 for three experts) in one vectorized pass over the batch; among
the candidates with non-negative weights the nearest to ``a`` is the projection (for affinely dependent
subsets the regularized, minimum-norm affine weights are used; Carathéodory guarantees a smaller independent subset
reaches the same point with non-negative weights). ``K ≤ 8`` is supported.

By Danskin's theorem ``∇_a ½‖a − proj(a)‖² = a − proj(a)``, so ``‖a − proj(a).detach()‖²`` is a correct actor
penalty. :func:`legacy_alg7` reproduces the thesis' Algorithm 7, which is *not* a projection (deviation A9).
"""

from __future__ import annotations

from functools import lru_cache
from itertools import combinations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

MAX_EXPERTS = 8


def _as_points(P: ArrayLike, max_k: int = MAX_EXPERTS) -> FloatArray:
    P = np.asarray(P, dtype=float)
    if P.ndim < 2:
        raise ValueError(f"expert actions must have shape (..., K, n), got {P.shape}")
    if not 1 <= P.shape[-2] <= max_k:
        raise ValueError(f"number of expert actions K must be within [1, {max_k}], got {P.shape[-2]}")
    if not np.all(np.isfinite(P)):
        raise ValueError("expert actions must be finite")
    return P


def box_bounds(P: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Per-dimension ``(lo, hi)`` of the expert actions, shapes ``(…, n)`` (eqs. 3.12–3.14); any ``K``."""
    P = _as_points(P, max_k=10**9)
    return P.min(axis=-2), P.max(axis=-2)


def box_violation(a: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> FloatArray:
    """``Σ relu(a − hi)² + relu(lo − a)²`` over the last axis (the AORLD-CL penalty)."""
    a, lo, hi = (np.asarray(x, dtype=float) for x in (a, lo, hi))
    return np.sum(np.maximum(a - hi, 0.0) ** 2 + np.maximum(lo - a, 0.0) ** 2, axis=-1)


@lru_cache(maxsize=None)
def _subsets(K: int) -> tuple[tuple[int, ...], ...]:
    return tuple(s for m in range(1, K + 1) for s in combinations(range(K), m))


def project_with_weights(a: ArrayLike, P: ArrayLike, tol: float = 1e-10) -> tuple[FloatArray, FloatArray]:
    """Exact projection of ``a`` (…, n) onto ``conv(P)`` (…, K, n) and its convex weights ``λ`` (…, K).

    Leading dimensions broadcast (``a`` of shape (B, n) with ``P`` of shape (B, K, n) or (K, n)).
    """
    P = _as_points(P)
    a = np.asarray(a, dtype=float)
    if a.shape[-1] != P.shape[-1]:
        raise ValueError(f"action dimension {a.shape[-1]} does not match the expert actions' {P.shape[-1]}")
    if not np.all(np.isfinite(a)):
        raise ValueError("the action to project must be finite")
    batch = np.broadcast_shapes(a.shape[:-1], P.shape[:-2])
    a = np.broadcast_to(a, (*batch, a.shape[-1]))
    P = np.broadcast_to(P, (*batch, *P.shape[-2:]))
    K = P.shape[-2]
    best_d = np.full(batch, np.inf)
    best_y = np.zeros(a.shape)
    best_w = np.zeros((*batch, K))
    scale = max(1.0, float(np.abs(P).max(initial=0.0)), float(np.abs(a).max(initial=0.0)))
    for S in _subsets(K):
        p0 = P[..., S[0], :]
        if len(S) == 1:
            y = p0
            w_s = np.ones((*batch, 1))
        else:
            D = np.stack([P[..., k, :] - p0 for k in S[1:]], axis=-1)  # (…, n, m−1)
            G = np.einsum("...ki,...kj->...ij", D, D)
            rhs = np.einsum("...ki,...k->...i", D, a - p0)
            # Tikhonov-regularized normal equations ≈ the minimum-norm affine weights when S is dependent
            eps = 1e-12 * (np.trace(G, axis1=-2, axis2=-1) + 1e-300)[..., None, None]
            c = np.linalg.solve(G + eps * np.eye(len(S) - 1), rhs[..., None])[..., 0]
            y = p0 + np.einsum("...ij,...j->...i", D, c)
            w_s = np.concatenate([1.0 - c.sum(axis=-1, keepdims=True), c], axis=-1)
        ok = np.all(w_s >= -tol * scale, axis=-1)
        d = np.sum((y - a) ** 2, axis=-1)
        better = ok & (d < best_d - 1e-15 * scale**2)
        best_d = np.where(better, d, best_d)
        best_y = np.where(better[..., None], y, best_y)
        w_full = np.zeros((*batch, K))
        w_full[..., list(S)] = np.clip(w_s, 0.0, None)
        best_w = np.where(better[..., None], w_full, best_w)
    best_w /= best_w.sum(axis=-1, keepdims=True)
    return best_y, best_w


def project_onto_hull(a: ArrayLike, P: ArrayLike) -> FloatArray:
    """Nearest point of ``conv(P)`` to ``a`` (exact; the identity for points inside)."""
    return project_with_weights(a, P)[0]


def hull_distance(a: ArrayLike, P: ArrayLike) -> FloatArray:
    """Euclidean distance from ``a`` to ``conv(P)`` (0 inside)."""
    a = np.asarray(a, dtype=float)
    return np.linalg.norm(a - project_onto_hull(a, P), axis=-1)


def in_hull(a: ArrayLike, P: ArrayLike, tol: float = 1e-7) -> NDArray[np.bool_]:
    """Membership ``dist(a, conv P) ≤ tol·max(1, scale)``."""
    P = _as_points(P)
    scale = max(1.0, float(np.abs(P).max(initial=0.0)))
    return hull_distance(a, P) <= tol * scale


def sample_in_hull(P: ArrayLike, rng: np.random.Generator) -> FloatArray:
    """Random point of ``conv(P)``: Dirichlet(1) convex weights over the expert actions (…, K, n) → (…, n)."""
    P = _as_points(P)
    w = rng.dirichlet(np.ones(P.shape[-2]), size=P.shape[:-2])
    return np.einsum("...k,...kn->...n", w, P)


def sample_in_box(lo: ArrayLike, hi: ArrayLike, rng: np.random.Generator) -> FloatArray:
    """Uniform sample of the box ``[lo, hi]``."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    return lo + (hi - lo) * rng.random(lo.shape)


def legacy_alg7(a: ArrayLike, P: ArrayLike) -> FloatArray:
    """Thesis Algorithm 7, bug for bug (deviation A9) — for reproduction only, it is not a projection.

    If ``a`` is inside the hull it is returned. Otherwise ``a_t`` is reset to zero inside the facet loop, so the
    result is the projection of ``a`` onto the infinite line through the first two vertices of the *last* facet
    (eq. 3.15). Facets are those of the hull in the experts' affine subspace (Qhull cannot build the 7-D hull of
    3 points, deviation A8): for ``K = 3`` the triangle's edges, the last being ``(p_3, p_1)``; for two points the
    segment itself.
    """
    a = np.asarray(a, dtype=float)
    P = _as_points(P)
    if P.ndim != 2 or a.ndim != 1:
        raise ValueError("legacy_alg7 takes one action (n,) and one expert set (K, n)")
    if bool(in_hull(a, P)):
        return a.copy()
    K = P.shape[0]
    if K == 1:
        return P[0].copy()
    if K <= 3:
        u, x2 = (P[0], P[1]) if K == 2 else (P[2], P[0])
    else:
        from scipy.spatial import ConvexHull

        centred = P - P.mean(axis=0)
        _, sv, Vt = np.linalg.svd(centred, full_matrices=False)
        r = int(np.sum(sv > 1e-10 * max(1.0, sv[0])))
        hull = ConvexHull(centred @ Vt[:r].T) if r >= 2 else None
        last = hull.simplices[-1] if hull is not None else np.array([0, K - 1])
        u, x2 = P[last[0]], P[last[1]]
    v = x2 - u
    vv = float(v @ v)
    if vv == 0.0:
        return u.copy()
    return u + v * float((a - u) @ v) / vv
