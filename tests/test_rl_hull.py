"""AORLD hull geometry against brute force (SLSQP, linprog, Qhull) including degenerate expert sets."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog, minimize
from scipy.spatial import ConvexHull

from visuomotor.rl import hull


def _reference_projection(a: np.ndarray, P: np.ndarray) -> np.ndarray:
    K = P.shape[0]
    res = minimize(lambda w: 0.5 * np.sum((P.T @ w - a) ** 2), np.full(K, 1.0 / K), jac=lambda w: P @ (P.T @ w - a),
                   bounds=[(0.0, None)] * K, constraints=[{"type": "eq", "fun": lambda w: w.sum() - 1.0}],
                   method="SLSQP", options={"ftol": 1e-15, "maxiter": 1000})
    return P.T @ res.x


def _point_sets(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray]:
    K = draw(st.integers(1, 5))
    n = draw(st.integers(1, 7))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    P = rng.normal(size=(K, n))
    kind = draw(st.sampled_from(["generic", "duplicate", "collinear"]))
    if kind == "duplicate" and K >= 2:
        P[1] = P[0]
    elif kind == "collinear" and K >= 3:
        P[2] = P[0] + 0.7 * (P[1] - P[0])
    a = rng.normal(size=n) * draw(st.sampled_from([0.1, 1.0, 5.0]))
    return a, P


point_sets = st.composite(_point_sets)


@settings(max_examples=60, deadline=None)
@given(point_sets())
def test_projection_matches_slsqp_and_is_optimal(data: tuple[np.ndarray, np.ndarray]) -> None:
    a, P = data
    y, w = hull.project_with_weights(a, P)
    assert np.all(w >= 0) and np.isclose(w.sum(), 1.0)
    np.testing.assert_allclose(P.T @ w, y, atol=1e-8)
    ref = _reference_projection(a, P)
    assert np.linalg.norm(y - a) <= np.linalg.norm(ref - a) + 1e-6
    np.testing.assert_allclose(y, ref, atol=1e-5)
    # variational inequality of the projection onto a convex set: (a − y)·(p − y) ≤ 0 for every vertex p
    assert np.all((P - y) @ (a - y) <= 1e-8 * max(1.0, np.abs(P).max()))


@settings(max_examples=40, deadline=None)
@given(point_sets(), st.integers(0, 1000))
def test_points_inside_are_fixed_and_members(data: tuple[np.ndarray, np.ndarray], seed: int) -> None:
    _, P = data
    x = hull.sample_in_hull(P, np.random.default_rng(seed))
    np.testing.assert_allclose(hull.project_onto_hull(x, P), x, atol=1e-9)
    assert hull.in_hull(x, P)


@settings(max_examples=40, deadline=None)
@given(point_sets())
def test_membership_agrees_with_lp_feasibility(data: tuple[np.ndarray, np.ndarray]) -> None:
    a, P = data
    K = P.shape[0]
    lp = linprog(np.zeros(K), A_eq=np.vstack([P.T, np.ones(K)]), b_eq=np.append(a, 1.0), bounds=[(0, None)] * K,
                 method="highs")
    inside_lp = lp.status == 0
    d = float(hull.hull_distance(a, P))
    if inside_lp:
        assert d < 1e-6
    else:
        assert d > 1e-9


def test_batched_projection_equals_loop() -> None:
    rng = np.random.default_rng(3)
    P = rng.normal(size=(64, 3, 7))
    a = rng.normal(size=(64, 7)) * 2
    y = hull.project_onto_hull(a, P)
    for i in range(0, 64, 7):
        np.testing.assert_allclose(y[i], hull.project_onto_hull(a[i], P[i]), atol=1e-12)


def test_box_equals_minmax_over_hull_vertices_errata_a7() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        P = rng.normal(size=(12, 3))
        vertices = P[ConvexHull(P).vertices]
        lo, hi = hull.box_bounds(P)
        np.testing.assert_array_equal(lo, vertices.min(axis=0))
        np.testing.assert_array_equal(hi, vertices.max(axis=0))


def test_qhull_cannot_build_three_experts_in_7d_but_the_v_form_can_errata_a8() -> None:
    from scipy.spatial import QhullError

    P = np.random.default_rng(1).normal(size=(3, 7))
    with pytest.raises(QhullError):
        ConvexHull(P)
    y = hull.project_onto_hull(np.ones(7) * 3, P)
    assert hull.in_hull(y, P)


def test_danskin_gradient_of_squared_distance() -> None:
    rng = np.random.default_rng(5)
    P = rng.normal(size=(3, 7))
    a = rng.normal(size=7) * 3
    f = lambda x: 0.5 * float(hull.hull_distance(x, P)) ** 2  # noqa: E731
    h = 1e-6
    fd = np.array([(f(a + h * e) - f(a - h * e)) / (2 * h) for e in np.eye(7)])
    np.testing.assert_allclose(fd, a - hull.project_onto_hull(a, P), atol=1e-5)


def test_legacy_alg7_is_not_a_projection_errata_a9() -> None:
    rng = np.random.default_rng(2)
    worse = outside = 0
    for _ in range(200):
        P = rng.normal(size=(3, 7))
        a = rng.normal(size=7) * 2
        y_alg7 = hull.legacy_alg7(a, P)
        y = hull.project_onto_hull(a, P)
        worse += np.linalg.norm(y_alg7 - a) > np.linalg.norm(y - a) + 1e-9
        outside += not bool(hull.in_hull(y_alg7, P))
    assert worse > 100 and outside > 50  # most outputs are neither nearest nor inside
    inside = hull.sample_in_hull(P, rng)
    np.testing.assert_array_equal(hull.legacy_alg7(inside, P), inside)


def test_box_violation_and_bad_input() -> None:
    assert hull.box_violation(np.array([0.5, 2.0]), np.zeros(2), np.ones(2)) == pytest.approx(1.0)
    assert hull.box_violation(np.array([0.5, 0.5]), np.zeros(2), np.ones(2)) == 0.0
    with pytest.raises(ValueError, match="K"):
        hull.project_onto_hull(np.zeros(2), np.zeros((9, 2)))
    with pytest.raises(ValueError, match="finite"):
        hull.project_onto_hull(np.zeros(2), np.full((2, 2), np.nan))
    with pytest.raises(ValueError, match="dimension"):
        hull.project_onto_hull(np.zeros(3), np.zeros((2, 2)))
