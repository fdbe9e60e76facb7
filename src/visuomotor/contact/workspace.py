r"""TCP workspace bounding from human demonstrations (thesis §4.5, case 3; deviation A11).

The RL agent's tool-centre-point (TCP) target is confined to a 3-D region around the demonstrated TCP paths.
Two regions are provided, both behind the small :class:`Workspace` interface (all lengths in metres, volumes in m³):

* :class:`ConvexHullWorkspace` — MATLAB ``convhull``: ``scipy.spatial.ConvexHull`` of the points, containment by
  the facet inequalities ``n_f·x + b_f ≤ tol``, exact Euclidean projection;
* :class:`AlphaShapeWorkspace` — MATLAB ``alphaShape`` / ``boundary(x, y, z, s)``: a *regularised* subset of the
  Delaunay tetrahedralisation (whole tetrahedra only, hence no dangling faces, edges or points).

MATLAB ``boundary`` semantics (emulated with scipy only)
-------------------------------------------------------
``s ∈ [0, 1]`` is a *shrink factor*: ``s = 0`` is the convex hull, ``s = 1`` the tightest single-region
boundary, default 0.5. The alpha radius is chosen by rank, not by interpolation:

1. Delaunay tetrahedralisation; zero-volume slivers (``|6V| ≤ 1e-12·L³``, ``L`` the bounding-box diagonal) are
   never kept.
2. Circumradius ``R_t`` of every tetrahedron (solve ``2(p_k − p_0)·c = ‖p_k − p_0‖²``, ``k = 1..3``;
   ``R = ‖c‖``). A tetrahedron belongs to the shape of radius ``α`` iff ``R_t ≤ α``; ``α = ∞`` (or
   ``α ≥ max R``) gives the convex hull.
3. The spectrum is the ascending list of distinct ``R_t``.
4. The critical alpha ``α_crit`` is the smallest spectrum value at which (a) every point used by the
   triangulation is a vertex of a kept tetrahedron and (b) the kept tetrahedra form **one region** under
   shared-face adjacency (the adjacency rule is an assumption, MATLAB's is undocumented). Both predicates are
   evaluated *exactly* for every spectrum value (region counts from one minimum spanning forest of the face
   adjacency graph), so no monotonicity is assumed. If no value qualifies — only possible for degenerate,
   sliver-ridden inputs — the largest one is used.
5. With the sub-spectrum ``α_crit = a_1 < … < a_n = max R``, MATLAB picks ``α = a_k``,
   ``k = max(⌈(1 − s)·n⌉, 1)``. Hence ``s = 0`` → ``a_n`` (convex hull: the volume equals ``ConvexHull.volume``
   up to rounding) and ``s = 1`` → ``α_crit``. The kept set grows with ``α``, so the volume is non-increasing
   in ``s``.
6. Volume = ``Σ |det(p1 − p0, p2 − p0, p3 − p0)|/6`` over kept tetrahedra (never from the surface mesh, which may
   be non-manifold for tight shapes). Boundary = faces of exactly one kept tetrahedron, oriented outward.

Thesis deviation (deviation A11)
-----------------------------
The thesis reports hull 0.0016 m³, "boundary, shrink 0.4" 0.0011 m³ and "shrink 0.1" 0.00062 m³, i.e. a *smaller*
shrink factor gave a *smaller* volume — the reverse of MATLAB semantics (``V(0.1) ≥ V(0.4)``). Use
``shrink_convention="thesis"`` (``s → 1 − s``) to reproduce the thesis' ordering, or pass ``alpha_radius=``
(m) directly.

Projection
----------
Outside a closed region the nearest point lies on its boundary, so ``project`` takes the nearest point over the
boundary triangles (Ericson, *Real-Time Collision Detection* §5.1.5, vectorised over points × triangles). For the
convex hull this is the exact Euclidean projection onto the polytope; for the alpha shape it is the exact
projection onto the (possibly non-convex) union of kept tetrahedra (ties between equidistant boundary points are
broken by triangle order). Points inside are returned unchanged.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from contextlib import AbstractContextManager, nullcontext
from functools import cached_property
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import minimum_spanning_tree
from scipy.spatial import ConvexHull, Delaunay

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
BoolArray = NDArray[np.bool_]
ShrinkConvention = Literal["matlab", "thesis"]

__all__ = [
    "AlphaShapeWorkspace",
    "ConvexHullWorkspace",
    "ShrinkConvention",
    "Workspace",
    "boundary",
    "closest_points_on_triangles",
    "matlab_shrink",
]

try:  # scikit-learn's dependency; optional here
    from threadpoolctl import threadpool_limits as _threadpool_limits
except ImportError:  # pragma: no cover
    _threadpool_limits = None


def _single_threaded_blas() -> AbstractContextManager[object]:
    # scipy's Delaunay barycentric transforms call LAPACK once per tetrahedron; with a multi-threaded OpenBLAS on a
    # busy machine this thrashes (measured 1 ms → 5 s for 900 tetrahedra on 2 busy cores). One thread is optimal.
    return _threadpool_limits(1, user_api="blas") if _threadpool_limits is not None else nullcontext()


_SLIVER_REL = 1e-12
_TOL_REL = 1e-10
_CHUNK_ELEMS = 1 << 18  # points × triangles per vectorised block


# ----------------------------------------------------------------------------------------------------------------
# validation helpers
# ----------------------------------------------------------------------------------------------------------------
def _validate_points(points: ArrayLike, name: str = "points") -> FloatArray:
    try:
        P = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array of shape (N, 3) with N ≥ 4, got {points!r:.80}") from exc
    if P.ndim != 2 or P.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3) with N ≥ 4, got shape {P.shape}")
    if not np.all(np.isfinite(P)):
        raise ValueError(f"{name} must be finite (no NaN/inf); {int((~np.isfinite(P)).any(axis=1).sum())} bad rows")
    if P.shape[0] < 4:
        raise ValueError(f"{name} needs at least 4 non-coplanar points (N ≥ 4), got N = {P.shape[0]}")
    sv = np.linalg.svd(P - P.mean(axis=0), compute_uv=False)
    if sv[0] == 0.0 or sv[2] <= 1e-9 * sv[0]:
        raise ValueError(
            f"{name} needs at least 4 non-coplanar points (a 3-D point cloud), but they are coplanar/collinear "
            f"(singular values {sv.tolist()})"
        )
    return P


def _validate_query(P: ArrayLike, name: str = "P") -> tuple[FloatArray, bool]:
    """Return ``(Q (M, 3), was_single)`` for a query of shape (3,) or (M, 3)."""
    Q = np.asarray(P, dtype=float)
    single = Q.ndim == 1
    if single:
        Q = Q[None, :]
    if Q.ndim != 2 or Q.shape[1] != 3:
        raise ValueError(f"{name} must have shape (3,) or (M, 3), got shape {np.shape(P)}")
    if not np.all(np.isfinite(Q)):
        raise ValueError(f"{name} must be finite (no NaN/inf)")
    return Q, single


def matlab_shrink(shrink: float, shrink_convention: ShrinkConvention = "matlab") -> float:
    """Convert a shrink factor to MATLAB's ``s`` (``"matlab"``: unchanged; ``"thesis"``: ``1 − s``, deviation A11)."""
    try:
        s = float(shrink)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"shrink must be a number in [0, 1], got {shrink!r}") from exc
    if not (0.0 <= s <= 1.0):  # also rejects NaN
        raise ValueError(f"shrink must be in [0, 1], got {shrink!r}")
    if shrink_convention == "matlab":
        return s
    if shrink_convention == "thesis":
        return 1.0 - s
    raise ValueError(f"shrink_convention must be 'matlab' or 'thesis', got {shrink_convention!r}")


# ----------------------------------------------------------------------------------------------------------------
# point–triangle closest points (Ericson §5.1.5), vectorised
# ----------------------------------------------------------------------------------------------------------------
def _closest_block(p: FloatArray, a: FloatArray, b: FloatArray, c: FloatArray) -> FloatArray:
    """Closest points for broadcastable ``p`` (M, 1, 3) and triangles ``a, b, c`` (1, F, 3) → (M, F, 3)."""

    def dot(u: FloatArray, v: FloatArray) -> FloatArray:
        return np.einsum("...k,...k->...", u, v)

    def safe_div(n: FloatArray, d: FloatArray) -> FloatArray:
        return n / np.where(d == 0.0, 1.0, d)

    ab, ac = b - a, c - a
    ap, bp, cp = p - a, p - b, p - c
    d1, d2 = dot(ab, ap), dot(ac, ap)
    d3, d4 = dot(ab, bp), dot(ac, bp)
    d5, d6 = dot(ab, cp), dot(ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2

    # interior (face region), then overwrite by Voronoi regions in reverse priority order
    denom = va + vb + vc
    v = safe_div(vb, denom)[..., None]
    w = safe_div(vc, denom)[..., None]
    out = a + ab * v + ac * w
    out = np.broadcast_to(out, np.broadcast_shapes(p.shape, a.shape)).copy()

    def put(mask: BoolArray, val: FloatArray) -> None:
        val = np.broadcast_to(val, out.shape)
        out[mask] = val[mask]

    e43, e56 = d4 - d3, d5 - d6
    put((va <= 0) & (e43 >= 0) & (e56 >= 0), b + (c - b) * safe_div(e43, e43 + e56)[..., None])  # edge BC
    put((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + ac * safe_div(d2, d2 - d6)[..., None])  # edge AC
    put((d6 >= 0) & (d5 <= d6), c)  # vertex C
    put((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + ab * safe_div(d1, d1 - d3)[..., None])  # edge AB
    put((d3 >= 0) & (d4 <= d3), b)  # vertex B
    put((d1 <= 0) & (d2 <= 0), a)  # vertex A
    return out


def closest_points_on_triangles(P: ArrayLike, triangles: ArrayLike) -> tuple[FloatArray, FloatArray, IntArray]:
    """Nearest point on a set of triangles for each query point.

    Args:
        P: query points, shape (M, 3) (m).
        triangles: triangle corners, shape (F, 3, 3) (m); degenerate triangles are allowed.

    Returns:
        ``(closest (M, 3), distance (M,), triangle_index (M,))``.
    """
    Q = np.asarray(P, dtype=float).reshape(-1, 3)
    T = np.asarray(triangles, dtype=float)
    if T.ndim != 3 or T.shape[1:] != (3, 3) or T.shape[0] == 0:
        raise ValueError(f"triangles must have shape (F, 3, 3) with F ≥ 1, got {T.shape}")
    M, F = Q.shape[0], T.shape[0]
    best = np.empty((M, 3))
    best_d2 = np.empty(M)
    best_i = np.empty(M, dtype=np.intp)
    a, b, c = (T[None, :, k, :] for k in range(3))
    step = max(1, _CHUNK_ELEMS // F)
    for i0 in range(0, M, step):
        q = Q[i0 : i0 + step, None, :]
        cp = _closest_block(q, a, b, c)
        d2 = np.sum((cp - q) ** 2, axis=-1)
        j = np.argmin(d2, axis=1)
        r = np.arange(q.shape[0])
        best[i0 : i0 + step] = cp[r, j]
        best_d2[i0 : i0 + step] = d2[r, j]
        best_i[i0 : i0 + step] = j
    return best, np.sqrt(best_d2), best_i


# ----------------------------------------------------------------------------------------------------------------
# interface
# ----------------------------------------------------------------------------------------------------------------
class Workspace(ABC):
    """A closed 3-D TCP region (m). Subclasses provide ``volume`` and ``contains`` and set the boundary surface
    ``_vertices``/``_faces``; ``project`` and ``distance`` follow from it."""

    tol: float
    """Absolute containment tolerance (m); default ``1e-10 ×`` the bounding-box diagonal of the points."""
    _vertices: FloatArray
    _faces: IntArray

    @property
    @abstractmethod
    def volume(self) -> float:
        """Enclosed volume (m³)."""

    @property
    def vertices(self) -> FloatArray:
        """Boundary-surface vertices, shape (V, 3) (m)."""
        return self._vertices

    @property
    def faces(self) -> IntArray:
        """Boundary triangles as indices into :attr:`vertices`, shape (F, 3), counter-clockwise seen from outside
        (right-hand normal points outward)."""
        return self._faces

    @abstractmethod
    def contains(self, P: ArrayLike) -> BoolArray:
        """``True`` for points inside or on the boundary (within :attr:`tol`); ``P`` (M, 3) → (M,), (3,) → bool."""

    @cached_property
    def triangles(self) -> FloatArray:
        """Boundary triangles as corner coordinates, shape (F, 3, 3) (m)."""
        return self.vertices[self.faces]

    @property
    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """Axis-aligned bounding box ``(lo, hi)`` of the region (m)."""
        V = self.vertices
        return V.min(axis=0), V.max(axis=0)

    def _project_with_distance(self, P: ArrayLike) -> tuple[FloatArray, FloatArray, bool]:
        Q, single = _validate_query(P)
        out = Q.copy()
        dist = np.zeros(Q.shape[0])
        outside = ~np.atleast_1d(self.contains(Q))
        if outside.any():
            cp, d, _ = closest_points_on_triangles(Q[outside], self.triangles)
            out[outside] = cp
            dist[outside] = d
        return out, dist, single

    def project(self, P: ArrayLike) -> FloatArray:
        """Nearest point of the region (m): unchanged inside, the closest boundary point outside.
        ``P`` (3,) → (3,), (M, 3) → (M, 3)."""
        out, _, single = self._project_with_distance(P)
        return out[0] if single else out

    def distance(self, P: ArrayLike) -> FloatArray | float:
        """Euclidean distance to the region (m), 0 inside. ``P`` (M, 3) → (M,), (3,) → float."""
        _, dist, single = self._project_with_distance(P)
        return float(dist[0]) if single else dist


def _default_tol(P: FloatArray) -> float:
    return _TOL_REL * float(np.linalg.norm(P.max(axis=0) - P.min(axis=0)))


def _compact(points: FloatArray, faces: IntArray) -> tuple[FloatArray, IntArray]:
    used, inv = np.unique(faces.ravel(), return_inverse=True)
    return points[used].copy(), inv.reshape(faces.shape).astype(np.intp)


# ----------------------------------------------------------------------------------------------------------------
# convex hull
# ----------------------------------------------------------------------------------------------------------------
class ConvexHullWorkspace(Workspace):
    """Convex hull of the points (MATLAB ``convhull``).

    Args:
        points: (N, 3) TCP positions (m), at least 4 non-coplanar, finite.
        tol: containment tolerance (m) on the facet inequalities ``n_f·x + b_f ≤ tol`` (unit normals);
            default ``1e-10 ×`` bounding-box diagonal.
    """

    def __init__(self, points: ArrayLike, *, tol: float | None = None) -> None:
        P = _validate_points(points)
        self.points: FloatArray = P
        self.hull = ConvexHull(P)
        self.tol = _default_tol(P) if tol is None else float(tol)
        eq = self.hull.equations
        self.equations: FloatArray = eq
        # outward orientation of the (unordered) Qhull simplices
        S = self.hull.simplices.copy()
        A, B, C = P[S[:, 0]], P[S[:, 1]], P[S[:, 2]]
        flip = np.einsum("ij,ij->i", np.cross(B - A, C - A), eq[:, :3]) < 0
        S[flip] = S[flip][:, [0, 2, 1]]
        self._vertices, self._faces = _compact(P, S)

    @property
    def volume(self) -> float:
        return float(self.hull.volume)

    @property
    def halfspaces(self) -> tuple[FloatArray, FloatArray]:
        """Linear constraint form ``C x ≤ d`` of the hull: ``C`` (F, 3) unit normals, ``d`` (F,) (m)."""
        return self.equations[:, :3].copy(), -self.equations[:, 3].copy()

    def contains(self, P: ArrayLike) -> BoolArray:
        Q, single = _validate_query(P)
        inside = np.all(Q @ self.equations[:, :3].T + self.equations[:, 3] <= self.tol, axis=1)
        return inside[0] if single else inside

    def __repr__(self) -> str:
        return f"ConvexHullWorkspace(n_points={len(self.points)}, volume={self.volume:.6g} m³)"


# ----------------------------------------------------------------------------------------------------------------
# alpha shapes / MATLAB boundary
# ----------------------------------------------------------------------------------------------------------------
class _AlphaComplex:
    """Delaunay tetrahedralisation with circumradii and the exact region/cover analysis over the spectrum."""

    def __init__(self, P: FloatArray) -> None:
        self.points = P
        self.offset = P.mean(axis=0)
        X = P - self.offset
        self.tri = Delaunay(X)
        simp = self.tri.simplices
        p0 = X[simp[:, 0]]
        E = X[simp[:, 1:]] - p0[:, None, :]  # (T, 3, 3) edge vectors
        det = np.linalg.det(E)
        L = float(np.linalg.norm(X.max(axis=0) - X.min(axis=0)))
        self.sliver: BoolArray = np.abs(det) <= _SLIVER_REL * L**3
        self.tet_volume: FloatArray = np.where(self.sliver, 0.0, np.abs(det) / 6.0)
        R = np.full(len(simp), np.inf)
        ok = ~self.sliver
        if ok.any():
            c = np.linalg.solve(2.0 * E[ok], np.sum(E[ok] ** 2, axis=2)[..., None])[..., 0]
            R[ok] = np.linalg.norm(c, axis=1)
        self.radius: FloatArray = R
        self.spectrum: FloatArray = np.unique(R[ok])  # ascending distinct circumradii (m)
        if self.spectrum.size == 0:
            raise ValueError("points: the Delaunay tetrahedralisation has no non-degenerate tetrahedron")
        # distance of a point to face j's plane, per unit barycentric coordinate: h_j = 3V / area_j
        faces = simp[:, _FACE_IDX]  # (T, 4, 3)
        fa = X[faces]
        area = 0.5 * np.linalg.norm(np.cross(fa[:, :, 1] - fa[:, :, 0], fa[:, :, 2] - fa[:, :, 0]), axis=-1)
        self.heights: FloatArray = 3.0 * self.tet_volume[:, None] / np.where(area > 0, area, 1.0)
        with _single_threaded_blas():
            self.tri.transform  # noqa: B018 - computed (and cached by scipy) once here, used by find_simplex
        hull = ConvexHull(X)
        self.hull_equations = hull.equations
        self.hull_volume = float(hull.volume)

    # --- the exact sweep ------------------------------------------------------------------------------------------
    @cached_property
    def _sweep(self) -> tuple[FloatArray, IntArray, float]:
        """(spectrum, number of face-connected regions at each spectrum value, alpha needed to cover all points)."""
        R, nb, ok = self.radius, self.tri.neighbors, ~self.sliver
        T = len(R)
        t_idx = np.repeat(np.arange(T), 4)
        n_idx = nb.ravel()
        m = (n_idx > t_idx) & ok[t_idx] & ok[np.maximum(n_idx, 0)] & (n_idx >= 0)
        ea, eb = [t_idx[m]], [n_idx[m]]
        # zero-volume slivers are transparent for adjacency: connect their non-sliver face neighbours pairwise
        for s in np.flatnonzero(self.sliver):
            ns = [int(n) for n in nb[s] if n >= 0 and ok[n]]
            for i in range(len(ns)):
                for j in range(i + 1, len(ns)):
                    ea.append(np.array([ns[i]]))
                    eb.append(np.array([ns[j]]))
        a = np.concatenate(ea)
        b = np.concatenate(eb)
        # Kruskal's successful unions = edges of a minimum spanning forest with weights max(R_a, R_b) (the radius
        # at which both tetrahedra are kept); its weight multiset is unique, so regions(u) = kept(u) − |MSF ≤ u|.
        pairs = np.unique(np.sort(np.c_[a, b], axis=1), axis=0)  # csgraph sums duplicate entries
        w = np.maximum(R[pairs[:, 0]], R[pairs[:, 1]])
        msf = minimum_spanning_tree(coo_matrix((w, (pairs[:, 0], pairs[:, 1])), shape=(T, T)))
        w_msf = np.sort(msf.data)
        spec = self.spectrum
        n_kept = np.searchsorted(np.sort(R[ok]), spec, side="right")
        n_unions = np.searchsorted(w_msf, spec, side="right")
        regions = (n_kept - n_unions).astype(np.intp)
        # cover: every vertex of a non-sliver tetrahedron must belong to a kept one
        vmin = np.full(len(self.points), np.inf)
        simp_ok = self.tri.simplices[ok]
        np.minimum.at(vmin, simp_ok.ravel(), np.repeat(R[ok], 4))
        cover_alpha = float(np.max(vmin[np.isfinite(vmin)]))
        return spec, regions, cover_alpha

    @cached_property
    def critical_alpha(self) -> float:
        spec, regions, cover = self._sweep
        good = (spec >= cover) & (regions == 1)
        return float(spec[np.argmax(good)]) if good.any() else float(spec[-1])

    def regions_at(self, alpha: float) -> int:
        spec, regions, _ = self._sweep
        k = int(np.searchsorted(spec, alpha, side="right")) - 1
        return int(regions[k]) if k >= 0 else 0

    def alpha_for_shrink(self, s: float) -> float:
        sub = self.spectrum[self.spectrum >= self.critical_alpha]
        k = max(math.ceil((1.0 - s) * sub.size), 1)
        return float(sub[k - 1])


_FACE_IDX = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])  # face j is opposite vertex j


class AlphaShapeWorkspace(Workspace):
    """Regularised 3-D alpha shape of the points (MATLAB ``alphaShape``; see the module docstring).

    Construct either with an explicit radius, ``AlphaShapeWorkspace(points, alpha_radius=0.05)`` (m; a
    tetrahedron is kept iff its circumradius ≤ ``alpha_radius``; ``math.inf`` gives the convex hull), or with
    MATLAB ``boundary`` semantics via :meth:`from_boundary` / :func:`boundary`.

    Attributes:
        alpha_radius: the alpha radius in use (m).
        shrink: MATLAB shrink factor ``s`` that selected the radius (``None`` for an explicit radius).
        kept: boolean mask over ``delaunay.simplices``.
        delaunay: the ``scipy.spatial.Delaunay`` object (built on points minus :attr:`offset`).
    """

    def __init__(self, points: ArrayLike, alpha_radius: float, *, tol: float | None = None) -> None:
        P = _validate_points(points)
        try:
            a = float(alpha_radius)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"alpha_radius must be a number > 0 (m), got {alpha_radius!r}") from exc
        if not a > 0.0:  # also rejects NaN
            raise ValueError(f"alpha_radius must be > 0 (m; math.inf gives the convex hull), got {alpha_radius!r}")
        self._setup(_AlphaComplex(P), a, None, tol)

    @classmethod
    def from_boundary(
        cls,
        points: ArrayLike,
        shrink: float = 0.5,
        shrink_convention: ShrinkConvention = "matlab",
        *,
        tol: float | None = None,
    ) -> AlphaShapeWorkspace:
        """MATLAB ``boundary(x, y, z, s)``: ``s = 0`` convex hull, ``s = 1`` tightest single region.

        Args:
            points: (N, 3) points (m).
            shrink: shrink factor in [0, 1].
            shrink_convention: ``"matlab"`` (default) or ``"thesis"``, which uses ``s_matlab = 1 − shrink`` to
                reproduce the volume ordering printed in thesis §4.5 (deviation A11).
            tol: containment tolerance (m).
        """
        s = matlab_shrink(shrink, shrink_convention)
        P = _validate_points(points)
        cx = _AlphaComplex(P)
        self = cls.__new__(cls)
        self._setup(cx, cx.alpha_for_shrink(s), s, tol)
        return self

    def _setup(self, cx: _AlphaComplex, alpha: float, shrink: float | None, tol: float | None) -> None:
        self._cx = cx
        self.points: FloatArray = cx.points
        self.offset: FloatArray = cx.offset
        self.delaunay = cx.tri
        self.alpha_radius = float(alpha)
        self.shrink = shrink
        self.tol = _default_tol(cx.points) if tol is None else float(tol)
        kept = (~cx.sliver) & (cx.radius <= alpha)
        if not kept.any():
            raise ValueError(
                f"alpha_radius={alpha!r} m keeps no tetrahedron; it must be ≥ the smallest circumradius "
                f"{cx.spectrum[0]:.6g} m (and > 0)"
            )
        self.kept: BoolArray = kept
        simp, nb = cx.tri.simplices, cx.tri.neighbors
        t, j = np.nonzero(kept[:, None] & ((nb < 0) | ~kept[np.maximum(nb, 0)]))
        F = simp[t[:, None], _FACE_IDX[j]]
        X = cx.points
        A, B, C = X[F[:, 0]], X[F[:, 1]], X[F[:, 2]]
        opp = X[simp[t, j]]
        flip = np.einsum("ij,ij->i", np.cross(B - A, C - A), opp - A) > 0
        F[flip] = F[flip][:, [0, 2, 1]]
        self._vertices, self._faces = _compact(X, F)

    # --- properties ---------------------------------------------------------------------------------------------
    @property
    def volume(self) -> float:
        return float(np.sum(self._cx.tet_volume[self.kept]))

    @property
    def hull_volume(self) -> float:
        """Volume of the convex hull of the points (m³)."""
        return self._cx.hull_volume

    @property
    def critical_alpha(self) -> float:
        """Smallest radius (m) covering all points in one face-connected region (MATLAB ``criticalAlpha``)."""
        return self._cx.critical_alpha

    @property
    def spectrum(self) -> FloatArray:
        """Ascending distinct circumradii of the non-degenerate Delaunay tetrahedra (m)."""
        return self._cx.spectrum

    @property
    def n_regions(self) -> int:
        """Number of face-connected regions of the kept tetrahedra."""
        return self._cx.regions_at(self.alpha_radius)

    # --- queries ------------------------------------------------------------------------------------------------
    def contains(self, P: ArrayLike) -> BoolArray:
        """``find_simplex(P) ∈ kept``; points within :attr:`tol` of a face of their (unkept) tetrahedron or of the
        hull are re-checked exactly against the boundary surface, so boundary points count as inside."""
        Q, single = _validate_query(P)
        cx = self._cx
        X = Q - self.offset
        s = cx.tri.find_simplex(X)
        inside_hull = s >= 0
        sc = np.maximum(s, 0)
        inside = inside_hull & self.kept[sc]
        # ambiguous: inside an unkept tetrahedron but near one of its faces, in a sliver, or just outside the hull
        Tr = cx.tri.transform[sc]
        lam3 = np.einsum("mij,mj->mi", Tr[:, :3, :], X - Tr[:, 3, :])
        lam = np.concatenate([lam3, 1.0 - lam3.sum(axis=1, keepdims=True)], axis=1)
        near_face = np.any(lam * cx.heights[sc] <= 2.0 * self.tol, axis=1) | cx.sliver[sc]
        near_hull = np.max(X @ cx.hull_equations[:, :3].T + cx.hull_equations[:, 3], axis=1) <= 2.0 * self.tol
        amb = ~inside & ((inside_hull & near_face) | (~inside_hull & near_hull))
        if amb.any():
            _, d, _ = closest_points_on_triangles(Q[amb], self.triangles)
            inside[amb] = d <= self.tol
        return inside[0] if single else inside

    def __repr__(self) -> str:
        s = "" if self.shrink is None else f", shrink={self.shrink:g}"
        return (
            f"AlphaShapeWorkspace(n_points={len(self.points)}, alpha_radius={self.alpha_radius:.6g} m{s}, "
            f"volume={self.volume:.6g} m³, hull_volume={self.hull_volume:.6g} m³)"
        )


def boundary(
    points: ArrayLike, s: float = 0.5, shrink_convention: ShrinkConvention = "matlab", *, tol: float | None = None
) -> AlphaShapeWorkspace:
    """MATLAB-like ``[k, v] = boundary(x, y, z, s)``: returns the workspace; ``.faces``/``.vertices`` are ``k`` and
    ``.volume`` is ``v`` (m³). ``s = 0`` gives exactly the convex hull volume, ``s = 1`` the tightest single
    region; ``shrink_convention="thesis"`` maps ``s → 1 − s`` (deviation A11)."""
    return AlphaShapeWorkspace.from_boundary(points, s, shrink_convention, tol=tol)
