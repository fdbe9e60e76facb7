"""Behaviour of each control law on known cases (free-flying camera, ViSP conventions)."""

import numpy as np
import pytest

from visuomotor.camera.pinhole import project_points
from visuomotor.servo import (
    HDVS,
    HVS,
    IBVS,
    PBVS,
    AdaptiveGain,
    ConstantGain,
    FeaturesUnavailable,
    Measurement,
    PartitionedIBVS,
    Servo,
    make_law,
)
from visuomotor.servo.base import saturate_twist
from visuomotor.servo.gain import gain_argument
from visuomotor.servo.guard import choose_goal, half_turn_permutation
from visuomotor.servo.ibvs import interaction_matrix
from visuomotor.sim.loop import simulate
from visuomotor.sim.scenario import scenario_from_dict
from visuomotor.spatial import pose_from_vector

SQ = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])


def measurement(cMo_vec, cdMo_vec=(0, 0, 1.0, 0, 0, 0)):
    cMo, cdMo = pose_from_vector(cMo_vec), pose_from_vector(cdMo_vec)
    s, Z = project_points(cMo, SQ)
    sd, Zd = project_points(cdMo, SQ)
    return Measurement(s, sd, Z, Zd, cMo, cdMo, SQ)


def roll_run(method, roll_deg, interaction="current", **extra):
    sc = scenario_from_dict({
        "preset": "visp_parity", "target": {"points": SQ.tolist()}, "method": method, "interaction": interaction,
        "initial": {"cMo": [0, 0, 1.0, 0, 0, float(np.deg2rad(roll_deg))]}, "desired": {"cdMo": [0, 0, 1.0, 0, 0, 0]},
        "max_iterations": 600, "max_distance": 6.0, **extra,
    })
    return simulate(sc)


def test_ibvs_current_retreat_grows_with_roll_and_fails_at_180():
    retreats = [roll_run("ibvs", r).summary["max_retreat_m"] for r in (45, 90, 150)]
    assert retreats[0] > 0.01 and retreats[0] < retreats[1] < retreats[2]
    res = roll_run("ibvs", 180)
    assert not res.summary["converged"]
    assert res.summary["max_retreat_m"] > 3.0


def test_ibvs_current_at_180_is_pure_backward_translation():
    m = measurement([0, 0, 1.0, 0, 0, np.pi])
    d = IBVS("current").direction(m, m.image_error())
    v = -d
    assert v[2] < -0.1  # backward along the optical axis
    assert np.allclose(v[[0, 1, 3, 4, 5]], 0.0, atol=1e-9)


def test_ibvs_desired_advances_and_crosses_the_plane_for_large_rolls():
    res = roll_run("ibvs", 150, interaction="desired")
    assert not res.summary["converged"]
    assert res.summary["min_depth_m"] < 0.6  # advanced until the target filled the 640×480 image
    assert res.summary["status"] == "features_lost"
    # with a very wide field of view it keeps advancing to (at 180°: through) the target plane
    wide = roll_run("ibvs", 150, interaction="desired", camera={"px": 60, "py": 60}, max_lost_steps=1000)
    assert not wide.summary["converged"] and wide.summary["min_depth_m"] < 0.05
    wide180 = roll_run("ibvs", 180, interaction="desired", camera={"px": 60, "py": 60}, max_lost_steps=1000)
    assert wide180.summary["status"] == "crashed"
    assert roll_run("ibvs", 45, interaction="desired").summary["converged"]


def test_ibvs_mean_has_rank_4_at_exactly_180():
    m = measurement([0, 0, 1.0, 0, 0, 0])
    R = np.diag([-1.0, -1.0, 1.0])
    m.s = m.s_star @ R[:2, :2].T  # exactly s = −s*
    L = interaction_matrix(m, "mean")
    assert np.linalg.matrix_rank(L, tol=1e-9) == 4
    assert np.linalg.matrix_rank(interaction_matrix(m, "current"), tol=1e-9) == 6


@pytest.mark.parametrize("roll", [90, 150, 180])
def test_hdvs_converges_without_retreat(roll):
    res = roll_run("hdvs", roll)
    assert res.summary["converged"]
    assert res.summary["max_retreat_m"] < 1e-3
    depth = res.cMo[:, 2, 3]
    assert np.ptp(depth) < 1e-3  # z stays constant: pure rotation about the optical axis


def test_hdvs_joint_and_alternate_solves_agree_and_satisfy_both_equations():
    m = measurement([0.05, -0.04, 0.9, 0.2, -0.3, 1.0], (0.0, 0.02, 0.6, 0.05, 0.0, 0.1))
    e = m.image_error()
    law = HDVS()
    d = law.direction(m, e)
    d_alt = HDVS(solve="alternate", alternate_iterations=500).direction(m, e)
    assert np.allclose(d, d_alt, atol=1e-9)
    L_xy, L_r, L_Pxy, L_Pr, e_p = law.blocks(m)
    assert np.allclose(d[:2], np.linalg.pinv(L_xy) @ (e - L_r @ d[2:]), atol=1e-12)  # eq. 2.17 (k factored out)
    assert np.allclose(d[2:], np.linalg.pinv(L_Pr) @ (e_p - L_Pxy @ d[:2]), atol=1e-12)  # eq. 2.20


def test_hdvs_as_coded_picks_components():
    m = measurement([0.05, -0.04, 0.9, 0.2, -0.3, 1.0], (0.0, 0.02, 0.6, 0.05, 0.0, 0.1))
    e = m.image_error()
    d_ibvs = IBVS().direction(m, e)
    d_pbvs = PBVS().direction(m, PBVS().error(m))
    d = HDVS(variant="as_coded").direction(m, e)
    assert np.allclose(d[[0, 1, 3, 4]], d_ibvs[[0, 1, 3, 4]]) and np.allclose(d[[2, 5]], d_pbvs[[2, 5]])
    d2 = HDVS(variant="as_coded_dhvs").direction(m, e)
    assert np.allclose(d2[:2], d_ibvs[:2]) and np.allclose(d2[2:], d_pbvs[2:])


def test_pbvs_straight_line_and_exponential_pose_decrease():
    m = measurement([0.1, 0.2, 2.0, *np.deg2rad([20, 10, 50])], (0, 0, 1.0, 0, 0, 0))
    law = PBVS()
    e = law.error(m)
    d = law.direction(m, e)
    assert np.allclose(d[3:], e[3:])  # ω = −λ θu
    res = simulate(scenario_from_dict({
        "preset": "visp_parity", "method": "pbvs", "target": {"points": (SQ * 0.5).tolist()},
        "camera": {"px": 400, "py": 400}, "gain": 0.5,
        "initial": {"cMo": [0.1, 0.2, 2.0, *np.deg2rad([20, 10, 50]).tolist()]},
        "desired": {"cdMo": [0, 0, 1.0, 0, 0, 0]}, "pose_estimation": "true", "max_iterations": 400,
    }))
    assert res.summary["converged"]
    # the camera centre moves on a (nearly, with the discrete screw integration) straight line
    def deviation(r):
        p = r.wMc[:, :3, 3]
        d0 = (p[-1] - p[0]) / np.linalg.norm(p[-1] - p[0])
        return np.linalg.norm((p - p[0]) - np.outer((p - p[0]) @ d0, d0), axis=1).max() / np.linalg.norm(p[-1] - p[0])

    assert deviation(res) < 2e-3
    ibvs = simulate(res.scenario.model_copy(update={"method": "ibvs"}))
    assert ibvs.summary["converged"] and deviation(ibvs) > 10 * deviation(res)


def test_hvs_and_partitioned_converge_on_a_general_case():
    for method in ("hvs", "partitioned"):
        res = simulate(scenario_from_dict({
            "preset": "visp_parity", "method": method, "target": {"points": SQ.tolist()},
            "initial": {"cMo": [0.15, -0.1, 1.0, *np.deg2rad([10, -10, 50]).tolist()]},
            "desired": {"cdMo": [0, 0, 0.75, 0, 0, 0]}, "max_iterations": 1000,
        }))
        assert res.summary["converged"], method
    assert roll_run("partitioned", 180).summary["converged"]


def test_visp_s1_adaptive_gain_converges_much_faster():
    """S1 (ViSP tutorial): counts pinned from this simulator (ViSP parity conventions, ‖L⁺e‖∞ gain argument)."""
    base = {
        "preset": "visp_parity", "target": {"points": SQ.tolist()}, "method": "ibvs", "pose_estimation": "true",
        "initial": {"cMo": [0.15, -0.1, 1.0, *np.deg2rad([10, -10, 50]).tolist()]},
        "desired": {"cdMo": [0, 0, 0.75, 0, 0, 0]}, "max_iterations": 1000,
    }
    const = simulate(scenario_from_dict({**base, "gain": 0.5})).summary
    adaptive = simulate(scenario_from_dict({**base, "gain": {"at_zero": 4, "at_infinity": 0.4, "slope_at_zero": 30}})).summary
    assert const["converged"] and adaptive["converged"]
    assert const["iterations"] == 191
    assert adaptive["iterations"] == 91


def test_adaptive_gain_values_from_errata():
    g = AdaptiveGain(4, 0.4, 30)
    assert np.allclose([g(x) for x in (0, 0.005, 0.02, 0.1)], [4.0, 3.85, 3.45, 1.97], atol=0.006)
    g2 = AdaptiveGain(1.5, 0.4, 30)
    assert np.allclose([g2(x) for x in (0, 0.005, 0.02, 0.1)], [1.5, 1.36, 1.04, 0.47], atol=0.006)
    assert AdaptiveGain(1, 1, 30)(5.0) == 1.0
    with pytest.raises(ValueError, match="at_infinity"):
        AdaptiveGain(0.4, 4, 30)
    with pytest.raises(ValueError, match="gain"):
        ConstantGain(-1)


def test_gain_norms():
    e, d = np.array([0.3, -0.4]), np.array([0.1, -2.0, 0.5])
    assert gain_argument("inf_of_Lpinv_e", e, d) == 2.0
    assert np.isclose(gain_argument("l2_e", e, d), 0.5)
    assert gain_argument("inf_e", e, d) == 0.4
    with pytest.raises(ValueError, match="gain_norm"):
        gain_argument("bad", e, d)  # type: ignore[arg-type]


def test_continuous_start_and_saturation():
    m = measurement([0.1, 0.05, 1.2, 0.1, -0.2, 0.5])
    servo = Servo(IBVS(), ConstantGain(1.0), continuous_start_mu=4.0)
    assert np.allclose(servo.compute(m, t=0.0).twist, 0.0)
    later = servo.compute(m, t=2.0).twist
    plain = Servo(IBVS(), ConstantGain(1.0)).compute(m).twist
    assert np.allclose(later, plain + np.exp(-8.0) * (-plain))
    v, scale = saturate_twist(np.array([2.0, 0.5, 0.0, 0.0, 3.0, 0.0]), 1.0, 1.5)
    assert np.isclose(scale, 2.0) and np.allclose(v, [1.0, 0.25, 0, 0, 1.5, 0])
    sat = Servo(IBVS(), ConstantGain(100.0), max_linear=0.1, max_angular=0.2).compute(m)
    assert np.max(np.abs(sat.twist[:3])) <= 0.1 + 1e-12 and np.max(np.abs(sat.twist[3:])) <= 0.2 + 1e-12
    assert sat.saturation_scale > 1


def test_symmetric_goal_guard():
    assert half_turn_permutation(SQ).tolist() == [2, 3, 0, 1]
    assert half_turn_permutation(np.array([[0.1, 0, 0], [0.3, 0, 0], [0, 0.2, 0]])) is None
    cMo, cdMo = pose_from_vector([0, 0, 1, 0, 0, np.deg2rad(170)]), pose_from_vector([0, 0, 1, 0, 0, 0])
    chosen, perm, flipped = choose_goal(cMo, cdMo, SQ)
    assert flipped and perm.tolist() == [2, 3, 0, 1]
    assert np.degrees(np.arccos((np.trace((chosen @ np.linalg.inv(cMo))[:3, :3]) - 1) / 2)) < 11
    _, _, flipped = choose_goal(pose_from_vector([0, 0, 1, 0, 0, 0.3]), cdMo, SQ)
    assert not flipped
    # with the guard on, IBVS-current solves the 180° roll by a ~0° motion; off, it fails (classic case visible)
    assert roll_run("ibvs", 180, symmetric_goal_guard=True).summary["converged"]
    assert not roll_run("ibvs", 180).summary["converged"]


def test_bad_measurements_raise_clear_errors():
    m = measurement([0, 0, 1.0, 0, 0, 0.3])
    servo = Servo(IBVS(), ConstantGain(0.5))
    bad = Measurement(m.s.copy(), m.s_star, m.Z, m.Z_star)
    bad.s[0, 0] = np.nan
    with pytest.raises(FeaturesUnavailable, match="finite"):
        servo.compute(bad)
    with pytest.raises(FeaturesUnavailable, match="> 0"):
        servo.compute(Measurement(m.s, m.s_star, -m.Z, m.Z_star))
    with pytest.raises(FeaturesUnavailable, match="shape"):
        servo.compute(Measurement(m.s[:3], m.s_star, m.Z, m.Z_star))
    line = np.array([[0.0, 0.0], [0.1, 0.1], [0.2, 0.2]])
    with pytest.raises(FeaturesUnavailable, match="non-collinear"):
        servo.compute(Measurement(line, line + 0.01, np.ones(3), np.ones(3)))
    with pytest.raises(FeaturesUnavailable, match="cMo"):
        Servo(PBVS()).compute(Measurement(m.s, m.s_star, m.Z, m.Z_star))
    with pytest.raises(FeaturesUnavailable):
        Servo(HVS()).compute(Measurement(m.s, m.s_star, m.Z, m.Z_star, m.cMo, m.cdMo, None))
    with pytest.raises(ValueError, match="method"):
        make_law("nope")
    with pytest.raises(ValueError, match="interaction"):
        IBVS("sideways")  # type: ignore[arg-type]
    assert isinstance(make_law("partitioned"), PartitionedIBVS)
