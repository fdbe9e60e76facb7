"""TCP workspace bounding (thesis §4.5, deviation A11) and the HDF5 demonstration format."""

from __future__ import annotations

import itertools
import math
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize
from scipy.spatial import ConvexHull

from visuomotor.contact.workspace import (
    AlphaShapeWorkspace,
    ConvexHullWorkspace,
    Workspace,
    boundary,
    closest_points_on_triangles,
    matlab_shrink,
)

seeds = st.integers(min_value=0, max_value=2**31 - 1)


# ----------------------------------------------------------------------------------------------------------------
# fixtures
# ----------------------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def cube() -> np.ndarray:
    rng = np.random.default_rng(1)
    C = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], float)
    return np.vstack([C, rng.uniform(0.02, 0.98, (150, 3))])


@pytest.fixture(scope="module")
def shell() -> np.ndarray:
    """Points in a thin spherical shell r ∈ [0.099, 0.1] m (exactly cospherical points make Qhull slow)."""
    rng = np.random.default_rng(2)
    X = rng.normal(size=(1500, 3))
    return 0.1 * X / np.linalg.norm(X, axis=1)[:, None] * rng.uniform(0.99, 1.0, (1500, 1))


@pytest.fixture(scope="module")
def lshape() -> tuple[np.ndarray, AlphaShapeWorkspace]:
    """Jittered grid filling the L = [0,2]×[0,1]×[0,1] ∪ [0,1]×[1,2]×[0,1] (m), and its alpha shape."""
    rng = np.random.default_rng(3)
    g = np.arange(0.0, 2.0 + 1e-9, 0.25)
    X = np.array(np.meshgrid(g, g, np.arange(0.0, 1.0 + 1e-9, 0.25), indexing="ij")).reshape(3, -1).T
    X = X[(X[:, 1] <= 1.0) | (X[:, 0] <= 1.0)]
    X = X + rng.uniform(-0.02, 0.02, X.shape)
    return X, AlphaShapeWorkspace(X, alpha_radius=0.3)


def _signed_surface_volume(ws: Workspace) -> float:
    """Σ over oriented boundary triangles of det(a, b, c)/6 — equals the volume iff all faces point outward."""
    T = ws.triangles - ws.vertices.mean(axis=0)
    return float(np.sum(np.linalg.det(T)) / 6.0)


def _random_cloud(seed: int, n: int = 25) -> np.ndarray:
    rng = np.random.default_rng(seed)
    scale = rng.uniform(0.05, 2.0, 3)
    return rng.normal(size=(n, 3)) * scale + rng.uniform(-1, 1, 3)


# ----------------------------------------------------------------------------------------------------------------
# volumes
# ----------------------------------------------------------------------------------------------------------------
def test_cube_volumes_and_orientation(cube: np.ndarray) -> None:
    hull = ConvexHullWorkspace(cube)
    assert hull.volume == pytest.approx(1.0, rel=1e-12)
    assert _signed_surface_volume(hull) == pytest.approx(1.0, rel=1e-9)
    b0 = boundary(cube, 0.0)
    assert b0.volume == pytest.approx(ConvexHull(cube).volume, rel=1e-12)
    assert b0.alpha_radius == b0.spectrum[-1]
    prev = math.inf
    for s in (0.0, 0.1, 0.25, 0.5, 0.75, 0.9, 1.0):
        b = boundary(cube, s)
        assert b.volume <= prev + 1e-12 and b.volume <= hull.volume * (1 + 1e-12)
        assert _signed_surface_volume(b) == pytest.approx(b.volume, rel=1e-9)
        prev = b.volume
    tight = boundary(cube, 1.0)
    assert tight.alpha_radius == pytest.approx(tight.critical_alpha)
    assert tight.n_regions == 1
    used = np.unique(tight.delaunay.simplices[tight.kept])
    assert used.size == len(cube)  # every point is a vertex of the tight shape
    assert tight.volume < 0.95


def test_sphere_volumes(shell: np.ndarray) -> None:
    r = 0.1
    ball = 4.0 / 3.0 * math.pi * r**3
    hull = ConvexHullWorkspace(shell)
    assert hull.volume == pytest.approx(ball, rel=0.03)
    vols = [boundary(shell, s).volume for s in (0.0, 0.1, 0.4, 0.7, 1.0)]
    assert vols[0] == pytest.approx(hull.volume, rel=1e-12)
    assert all(v1 <= v0 + 1e-15 for v0, v1 in itertools.pairwise(vols))
    assert all(v <= hull.volume * (1 + 1e-12) for v in vols)
    # points on the sphere plus uniformly sampled interior points: hull volume → 4/3 π r³ (faceting error ~1/N)
    rng = np.random.default_rng(4)
    Y = rng.normal(size=(5000, 3))
    Y = r * Y / np.linalg.norm(Y, axis=1)[:, None]
    Y[2500:] *= rng.random((2500, 1)) ** (1 / 3)
    assert ConvexHullWorkspace(Y).volume == pytest.approx(ball, rel=0.01)
    assert ConvexHullWorkspace(Y).volume < ball


@settings(max_examples=15)
@given(seeds)
def test_s0_equals_convex_hull_volume(seed: int) -> None:
    P = _random_cloud(seed, 40)
    ws = boundary(P, 0.0)
    assert ws.volume == pytest.approx(ConvexHull(P).volume, rel=1e-10)
    assert AlphaShapeWorkspace(P, alpha_radius=math.inf).volume == pytest.approx(ws.volume, rel=1e-12)
    assert ws.n_regions == 1


def test_rank_formula(cube: np.ndarray) -> None:
    ws = boundary(cube, 0.3)
    sub = ws.spectrum[ws.spectrum >= ws.critical_alpha]
    assert ws.alpha_radius == sub[max(math.ceil(0.7 * sub.size), 1) - 1]
    explicit = AlphaShapeWorkspace(cube, alpha_radius=ws.alpha_radius)
    assert explicit.volume == ws.volume and np.array_equal(explicit.kept, ws.kept)


@settings(max_examples=10)
@given(seeds)
def test_regions_and_critical_alpha_match_graph_components(seed: int) -> None:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    rng = np.random.default_rng(seed)
    P = np.vstack([rng.normal(size=(30, 3)) * 0.05, rng.normal(size=(30, 3)) * 0.05 + [0.3, 0.0, 0.0]])
    ws = boundary(P, 1.0)
    tri, R = ws.delaunay, ws._cx.radius

    def check(alpha: float) -> tuple[int, bool]:
        kept = (~ws._cx.sliver) & (R <= alpha)
        t = np.repeat(np.arange(len(R)), 4)
        n = tri.neighbors.ravel()
        m = (n >= 0) & kept[t] & kept[np.maximum(n, 0)]
        G = coo_matrix((np.ones(m.sum()), (t[m], n[m])), shape=(len(R), len(R)))
        _, lab = connected_components(G, directed=False)
        regions = len(np.unique(lab[kept]))
        covered = np.unique(tri.simplices[kept]).size == np.unique(tri.simplices[~ws._cx.sliver]).size
        return regions, covered

    crit = ws.critical_alpha
    assert ws.alpha_radius == crit and check(crit) == (1, True) and ws.n_regions == 1
    below = ws.spectrum[ws.spectrum < crit]
    assert all(check(a) != (1, True) for a in below[-5:])  # nothing smaller qualifies
    for a in ws.spectrum[:: max(1, ws.spectrum.size // 7)]:
        assert AlphaShapeWorkspace(P, alpha_radius=a).n_regions == check(a)[0]


def test_thesis_convention_is_one_minus_s(cube: np.ndarray) -> None:
    for s in (0.1, 0.4):
        t = AlphaShapeWorkspace.from_boundary(cube, s, shrink_convention="thesis")
        m = AlphaShapeWorkspace.from_boundary(cube, 1.0 - s, shrink_convention="matlab")
        assert t.alpha_radius == m.alpha_radius and t.volume == m.volume and t.shrink == pytest.approx(1.0 - s)
    assert matlab_shrink(0.1, "thesis") == pytest.approx(0.9)
    # MATLAB semantics: a smaller s is looser (deviation A11), the thesis convention reverses the ordering
    assert boundary(cube, 0.1).volume >= boundary(cube, 0.4).volume
    assert boundary(cube, 0.1, "thesis").volume <= boundary(cube, 0.4, "thesis").volume


# ----------------------------------------------------------------------------------------------------------------
# containment
# ----------------------------------------------------------------------------------------------------------------
def test_cube_containment_matches_analytic(cube: np.ndarray) -> None:
    rng = np.random.default_rng(5)
    Q = rng.uniform(-0.5, 1.5, (5000, 3))
    Q = Q[np.min(np.abs(np.concatenate([Q, Q - 1.0], axis=1)), axis=1) > 1e-6]
    truth = np.all((Q >= 0) & (Q <= 1), axis=1)
    for ws in (ConvexHullWorkspace(cube), boundary(cube, 0.0)):
        assert np.array_equal(ws.contains(Q), truth)
        assert ws.contains(np.array([0.5, 0.5, 0.5])) is np.True_
        # boundary points (cube faces, corners) count as inside
        assert ws.contains(np.array([[0.0, 0.3, 0.7], [1.0, 1.0, 1.0], [0.5, 0.0, 0.5]])).all()
        assert not ws.contains(np.array([[1.0 + 1e-6, 0.5, 0.5]])).any()


def test_lshape_containment(lshape: tuple[np.ndarray, AlphaShapeWorkspace]) -> None:
    X, ws = lshape
    assert ws.n_regions == 1
    assert 2.8 < ws.volume < 3.2  # L volume 3 (+ jitter)
    assert ConvexHull(X).volume > 3.5  # its hull: 3.5
    assert ws.contains(X).all()  # every input point is a vertex of a kept tetrahedron
    assert ws.contains(np.array([[0.5, 0.5, 0.5], [1.5, 0.5, 0.5], [0.5, 1.5, 0.5]])).all()
    assert not ws.contains(np.array([[1.6, 1.6, 0.5], [1.5, 1.5, 0.2], [0.5, 0.5, 1.2]])).any()
    assert _signed_surface_volume(ws) == pytest.approx(ws.volume, rel=1e-9)


# ----------------------------------------------------------------------------------------------------------------
# projection
# ----------------------------------------------------------------------------------------------------------------
@settings(max_examples=40)
@given(seeds)
def test_point_triangle_closest_point_optimality(seed: int) -> None:
    rng = np.random.default_rng(seed)
    tri = rng.normal(size=(1, 3, 3))
    if rng.random() < 0.2:  # degenerate (collinear) triangles too
        tri[0, 2] = tri[0, 0] + rng.random() * (tri[0, 1] - tri[0, 0])
    p = rng.normal(size=(5, 3)) * 2.0
    q, d, _ = closest_points_on_triangles(p, tri)
    assert np.allclose(np.linalg.norm(p - q, axis=1), d)
    # variational inequality (p − q)·(v − q) ≤ 0 for all v of the (convex) triangle: check at its corners
    for v in tri[0]:
        assert np.all(np.einsum("ij,ij->i", p - q, v - q) <= 1e-9)
    # q lies in the triangle: dense sampling cannot beat it, and it is within rounding of the triangle's plane span
    w = rng.dirichlet(np.ones(3), 4000)
    S = w @ tri[0]
    dmin = np.min(np.linalg.norm(p[:, None, :] - S[None], axis=-1), axis=1)
    assert np.all(d <= dmin + 1e-12)


@settings(max_examples=25)
@given(seeds)
def test_hull_projection_is_exact(seed: int) -> None:
    P = _random_cloud(seed, 20)
    ws = ConvexHullWorkspace(P)
    rng = np.random.default_rng(seed + 1)
    c = P.mean(axis=0)
    Q = c + (rng.normal(size=(30, 3)) * 2.0 * (P.max(axis=0) - P.min(axis=0)))
    proj = ws.project(Q)
    d = ws.distance(Q)
    inside = ws.contains(Q)
    assert np.array_equal(proj[inside], Q[inside]) and np.all(d[inside] == 0)
    assert np.all(ws.contains(proj))
    assert np.allclose(np.linalg.norm(Q - proj, axis=1), d)
    # optimality certificate for a convex set: (q − y)·(v − y) ≤ 0 for all vertices v
    g = np.einsum("mk,vk->mv", Q - proj, P) - np.einsum("mk,mk->m", Q - proj, proj)[:, None]
    assert np.all(g <= 1e-9 * (1 + np.abs(Q).max() ** 2))
    np.testing.assert_allclose(ws.project(proj), proj, atol=1e-12)


def test_hull_projection_matches_slsqp() -> None:
    rng = np.random.default_rng(6)
    P = rng.normal(size=(30, 3)) * [0.05, 0.2, 0.03] + [0.41, 0.0, 0.30]
    ws = ConvexHullWorkspace(P)
    C, dvec = ws.halfspaces
    for q in rng.normal(size=(8, 3)) * 0.3 + [0.41, 0.0, 0.30]:
        res = minimize(
            lambda y, q=q: 0.5 * np.sum((y - q) ** 2), P.mean(axis=0), jac=lambda y, q=q: y - q, method="SLSQP",
            constraints=[{"type": "ineq", "fun": lambda y: dvec - C @ y, "jac": lambda y: -C}],
            options={"ftol": 1e-14, "maxiter": 500},
        )
        assert res.success
        np.testing.assert_allclose(ws.project(q), res.x, atol=1e-6)
        assert ws.distance(q) == pytest.approx(np.linalg.norm(res.x - q), abs=1e-7)
    single = ws.project(np.array([2.0, 0.0, 0.3]))
    assert single.shape == (3,) and isinstance(ws.distance(np.array([2.0, 0.0, 0.3])), float)


def test_lshape_projection_vs_dense_sampling(lshape: tuple[np.ndarray, AlphaShapeWorkspace]) -> None:
    X, ws = lshape
    rng = np.random.default_rng(7)
    # dense samples of the region: points in every kept tetrahedron and on every boundary triangle
    tets = X[ws.delaunay.simplices[ws.kept]]
    S_in = np.einsum("tk,tkd->td", rng.dirichlet(np.ones(4), len(tets)), tets)
    w = rng.dirichlet(np.ones(3), (60, len(ws.faces)))
    S_bd = np.einsum("stk,tkd->std", w, ws.triangles).reshape(-1, 3)
    S = np.vstack([S_in, S_bd, X])
    Q = np.array([[1.3, 1.3, 0.5], [1.6, 1.6, 0.5], [1.3, 1.8, 0.5], [2.5, 0.5, 0.5], [0.5, 0.5, 1.5], [1.2, 1.2, 0.9],
                  [-0.4, 2.4, -0.3], [0.5, 0.5, 0.5]])
    proj, d = ws.project(Q), ws.distance(Q)
    assert np.all(ws.contains(proj))
    assert np.allclose(proj[-1], Q[-1]) and d[-1] == 0.0
    dmin = np.min(np.linalg.norm(Q[:, None, :] - S[None], axis=-1), axis=1)
    assert np.all(d <= dmin + 1e-12)  # no region point is closer than the projection
    assert np.all(dmin - d <= 0.03)  # and the sampling resolution bounds the other side
    # in the notch of the L: 0.3 m from both inner walls, but tetrahedra of circumradius ≤ 0.3 m fill the concave
    # corner up to the diagonal through the grid points (1.25, 1, z) and (1, 1.25, z): (2.6 − 2.25)/√2 ≈ 0.247 m
    assert d[0] == pytest.approx(0.247, abs=0.03)
    assert d[1] == pytest.approx(0.6, abs=0.03)
    hull = ConvexHullWorkspace(X)
    assert hull.contains(Q[0]) and hull.distance(Q[0]) == 0.0 and ws.distance(Q[0]) > 0.2


# ----------------------------------------------------------------------------------------------------------------
# errors
# ----------------------------------------------------------------------------------------------------------------
def test_errors(cube: np.ndarray) -> None:
    bad_nan = cube.copy()
    bad_nan[3, 1] = np.nan
    planar = np.c_[np.random.default_rng(0).random((20, 2)), np.zeros(20)]
    for ctor in (ConvexHullWorkspace, lambda P: boundary(P, 0.5), lambda P: AlphaShapeWorkspace(P, alpha_radius=1)):
        with pytest.raises(ValueError, match=r"points must have shape \(N, 3\)"):
            ctor(cube[:, :2])
        with pytest.raises(ValueError, match="points must be finite"):
            ctor(bad_nan)
        with pytest.raises(ValueError, match="at least 4 non-coplanar"):
            ctor(cube[:3])
        with pytest.raises(ValueError, match="at least 4 non-coplanar"):
            ctor(planar)
    for s in (-0.1, 1.1, float("nan")):
        with pytest.raises(ValueError, match=r"shrink must be in \[0, 1\]"):
            boundary(cube, s)
    with pytest.raises(ValueError, match="shrink_convention must be 'matlab' or 'thesis'"):
        boundary(cube, 0.5, shrink_convention="inverse")  # type: ignore[arg-type]
    for a in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="alpha_radius must be > 0"):
            AlphaShapeWorkspace(cube, alpha_radius=a)
    with pytest.raises(ValueError, match="alpha_radius=1e-06 m keeps no tetrahedron"):
        AlphaShapeWorkspace(cube, alpha_radius=1e-6)
    ws = ConvexHullWorkspace(cube)
    with pytest.raises(ValueError, match=r"P must have shape \(3,\) or \(M, 3\)"):
        ws.contains(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="P must be finite"):
        ws.project(np.array([np.nan, 0.0, 0.0]))


# ----------------------------------------------------------------------------------------------------------------
# HDF5 demonstrations
# ----------------------------------------------------------------------------------------------------------------
h5py = pytest.importorskip("h5py")

from visuomotor.contact.demonstrations import (
    DemonstrationFormatError,
    Episode,
    all_tcp_points,
    load_episodes,
    save_episodes,
)


def _episodes(n: int = 3) -> list[dict]:
    rng = np.random.default_rng(8)
    out = []
    for i in range(n):
        T = 10 + 5 * i
        out.append({
            "tcp": rng.normal(size=(T, 3)), "action": rng.normal(size=(T, 3)).astype(np.float32),
            "observation": rng.normal(size=(T, 7)), "reward": rng.normal(size=T), "force": rng.normal(size=(T, 3)),
            "done": np.arange(T) == T - 1, "step": np.arange(T, dtype=np.int64),
            "attrs": {"stiffness": 9.22116e7, "friction": 0.95413, "demonstrator": f"human-{i}", "seed": i,
                      "success": bool(i % 2)},
        })
    return out


def test_hdf5_round_trip(tmp_path) -> None:
    eps = _episodes()
    path = save_episodes(tmp_path / "demos.h5", eps, {"env": "contact-path-v0", "dt": 0.02},
                         units={"action": "m/s"})
    assert sorted(os.listdir(tmp_path)) == ["demos.h5"]  # no temporary file left behind
    loaded, attrs = load_episodes(path)
    assert attrs["format"] == "visuomotor-demonstrations" and attrs["version"] == 1 and attrs["n_episodes"] == 3
    assert attrs["env"] == "contact-path-v0" and attrs["dt"] == 0.02
    assert attrs["units"] == {"tcp": "m", "force": "N", "action": "m/s"}
    assert len(loaded) == len(eps)
    for src, ep in zip(eps, loaded):
        assert isinstance(ep, Episode) and len(ep) == len(src["tcp"])
        assert set(ep.arrays) == set(src) - {"attrs"}
        for k, v in ep.arrays.items():
            assert v.dtype == src[k].dtype and np.array_equal(v, src[k])
        assert ep.attrs == src["attrs"] and all(type(ep.attrs[k]) is type(v) for k, v in src["attrs"].items())
    with h5py.File(path) as f:
        assert f["episodes/000001/tcp"].compression == "gzip"
    P = all_tcp_points(loaded)
    assert P.shape == (sum(len(e["tcp"]) for e in eps), 3) and np.array_equal(P[:10], eps[0]["tcp"])
    # overwrite atomically with fewer episodes
    save_episodes(path, loaded[:1])
    assert len(load_episodes(path)[0]) == 1


def test_hdf5_save_validation(tmp_path) -> None:
    eps = _episodes(1)
    bad = dict(eps[0])
    del bad["force"]
    with pytest.raises(DemonstrationFormatError, match=r"missing required array\(s\) \['force'\]"):
        save_episodes(tmp_path / "x.h5", [bad])
    bad = dict(eps[0], reward=np.zeros(3))
    with pytest.raises(DemonstrationFormatError, match="equal length"):
        save_episodes(tmp_path / "x.h5", [bad])
    bad = dict(eps[0], tcp=np.zeros((10, 2)))
    with pytest.raises(DemonstrationFormatError, match=r"'tcp' must have shape \(T, 3\)"):
        save_episodes(tmp_path / "x.h5", [bad])
    with pytest.raises(DemonstrationFormatError, match="reserved"):
        save_episodes(tmp_path / "x.h5", eps, {"version": 2})
    with pytest.raises(DemonstrationFormatError, match="scalar"):
        save_episodes(tmp_path / "x.h5", [dict(eps[0], attrs={"gains": [1, 2]})])
    assert not list(tmp_path.iterdir())


def test_hdf5_load_errors(tmp_path) -> None:
    good = save_episodes(tmp_path / "good.h5", _episodes(2))

    def corrupt(name: str, fn) -> str:
        p = tmp_path / name
        p.write_bytes(good.read_bytes())
        with h5py.File(p, "r+") as f:
            fn(f)
        return str(p)

    cases = {
        "missing.h5": (lambda f: f["episodes/000001"].__delitem__("force"), r"000001.*missing required.*'force'"),
        "unequal.h5": (lambda f: (f["episodes/000000"].__delitem__("reward"),
                                  f["episodes/000000"].create_dataset("reward", data=np.zeros(3))), "equal length"),
        "version.h5": (lambda f: f.attrs.__setitem__("version", 2), "unsupported format version 2"),
        "format.h5": (lambda f: f.attrs.__setitem__("format", "other"), "format"),
        "noeps.h5": (lambda f: f.__delitem__("episodes"), "missing group '/episodes'"),
        "count.h5": (lambda f: f.attrs.__setitem__("n_episodes", 5), "n_episodes = 5"),
    }
    for name, (fn, msg) in cases.items():
        with pytest.raises(DemonstrationFormatError, match=msg):
            load_episodes(corrupt(name, fn))
    (tmp_path / "junk.h5").write_bytes(b"not hdf5 at all")
    with pytest.raises(DemonstrationFormatError, match="not an HDF5 file"):
        load_episodes(tmp_path / "junk.h5")
    with pytest.raises(FileNotFoundError):
        load_episodes(tmp_path / "absent.h5")
