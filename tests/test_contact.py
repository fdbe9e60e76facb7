"""Quasi-static contact: agreement with a fine-step dynamic reference across 1e4–1e9 N/m, Coulomb bounds,
energy, surfaces."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from visuomotor.contact import ContactParams, HeightmapSurface, PlanarSurface, QuasiStaticContact, random_heightmap
from visuomotor.contact.reference import simulate_reference

Z0 = 0.30
TS = 0.02


def _press_and_slide() -> np.ndarray:
    """5 mm above → 3 mm below the surface in 0.8 s, hold 0.3 s, slide 20 mm at 20 mm/s."""
    traj = [np.array([0.4, 0.0, Z0 + 0.005])]
    traj += [np.array([0.4, 0.0, Z0 + 0.005 - 0.008 * s]) for s in np.linspace(0, 1, 40)[1:]]
    traj += [traj[-1].copy() for _ in range(15)]
    traj += [np.array([0.4 + 0.02 * s, 0.0, Z0 - 0.003]) for s in np.linspace(0, 1, 50)[1:]]
    return np.array(traj)


@pytest.mark.parametrize("stiffness", [1e4, 1e6, 1e9])
@pytest.mark.parametrize("friction", [0.1, 1.5])
def test_quasi_static_matches_the_fine_step_reference(stiffness: float, friction: float) -> None:
    P = _press_and_slide()
    qs = QuasiStaticContact(PlanarSurface(Z0), ContactParams(stiffness, friction))
    F = np.array([qs.step(p).force for p in P])
    ref = simulate_reference(P, TS, Z0, stiffness, friction)
    Fr = ref["force"]
    assert ref["substeps"] >= 10
    for i in (53, 75, 100):  # end of the hold; steady sliding
        np.testing.assert_allclose(F[i], Fr[i], rtol=1e-2, atol=1e-3 * abs(Fr[i][2]) + 1e-6)
    # the normal force is the series-spring equilibrium, independent of the step size: 50 Hz is exact here
    k_eff = 1e4 * stiffness / (1e4 + stiffness)
    assert F[53][2] == pytest.approx(k_eff * 0.003, rel=1e-9)


@settings(max_examples=60, deadline=None)
@given(st.floats(4.0, 9.0), st.floats(0.1, 1.5), st.integers(0, 10_000))
def test_coulomb_bound_positivity_and_dissipation(log_k: float, mu: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    surf = random_heightmap(rng, amplitude=0.01, bumps=3)
    qs = QuasiStaticContact(surf, ContactParams(10**log_k, mu))
    p = np.array([0.41, 0.0, float(surf.height(np.array([0.41, 0.0]))) + 0.002])
    for _ in range(150):
        p = p + np.array([rng.uniform(-1, 1) * 1e-3, rng.uniform(-1, 1) * 1e-3, rng.uniform(-1.2, 1) * 4e-4])
        r = qs.step(p)
        assert np.all(np.isfinite(r.force)) and np.all(np.isfinite(r.p_tcp))
        assert r.normal_force >= 0.0 and r.dissipated >= 0.0
        assert np.linalg.norm(r.tangential_force) <= mu * r.normal_force * (1 + 1e-9) + 1e-12
        if r.in_contact:
            assert r.penetration == pytest.approx(r.normal_force / 10**log_k)


def test_normal_response_is_conservative_and_friction_dissipates_mu_fn_per_metre() -> None:
    qs = QuasiStaticContact(PlanarSurface(Z0), ContactParams(1e6, 0.8))
    zs = np.concatenate([np.linspace(Z0 + 0.001, Z0 - 0.004, 50), np.linspace(Z0 - 0.004, Z0 + 0.001, 50)])
    res = [qs.step(np.array([0.4, 0.0, z])) for z in zs]
    Fn = np.array([r.normal_force for r in res])
    np.testing.assert_allclose(Fn[:50], Fn[50:][::-1], atol=1e-9)  # same force in and out: no hysteresis
    assert Fn[-1] == 0.0 and not res[-1].in_contact
    qs.reset()
    xs = 0.4 + np.linspace(0, 0.05, 101)
    out = [qs.step(np.array([x, 0.0, Z0 - 0.002])) for x in xs]
    slid = sum(r.dissipated for r in out)
    Fn = out[-1].normal_force
    stick = 0.8 * Fn / ContactParams(1e6, 0.8).k_tangential_effective  # travel before the first slip
    assert slid == pytest.approx(0.8 * Fn * (0.05 - stick), rel=1e-6)


def test_surfaces_normals_and_signed_distance() -> None:
    plane = PlanarSurface(0.3, slope=(0.1, -0.2))
    n = plane.normal(np.array([0.0, 0.0]))
    assert np.linalg.norm(n) == pytest.approx(1.0) and n[2] > 0
    assert plane.signed_distance(np.array([0.0, 0.0, 0.31])) > 0 > plane.signed_distance(np.array([0.0, 0.0, 0.29]))
    hm = random_heightmap(np.random.default_rng(0))
    xy = np.array([0.43, 0.02])
    h = 1e-5
    fd = np.array([(hm.height(xy + e) - hm.height(xy - e)) / (2 * h) for e in np.eye(2) * h])
    np.testing.assert_allclose(hm.gradient(xy), fd, atol=2e-3)
    with pytest.raises(ValueError, match="heights"):
        HeightmapSurface(np.zeros((1, 5)), 0.01, (0.0, 0.0))


def test_bad_contact_parameters_raise() -> None:
    with pytest.raises(ValueError, match="stiffness"):
        ContactParams(1e12, 0.5)
    with pytest.raises(ValueError, match="friction"):
        ContactParams(1e6, float("nan"))
    with pytest.raises(ValueError, match="p_cmd"):
        QuasiStaticContact(PlanarSurface(), ContactParams(1e6, 0.5)).step(np.array([0.0, np.nan, 0.0]))
