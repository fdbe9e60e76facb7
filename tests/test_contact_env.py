"""ContactPath-v0 / ContactPathHeightmap-v0: API checkers, physics invariants, safety layer, DR curriculum,
rewards and configuration errors."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import visuomotor  # noqa: F401  (registration)
from visuomotor.contact.domain import CASE_STUDIES, FRICTION, STIFFNESS, LinearCurriculum, ParameterRange
from visuomotor.contact.rewards import REWARD_PRESETS, reward_weights
from visuomotor.envs.contact_path import TCP_BOX, ContactPathConfig, ContactPathEnv, ContactPathHeightmapEnv


def _press_forward(env: ContactPathEnv, target_force: float = 5.0) -> np.ndarray:
    """A simple force-band policy: press until ``target_force``, move along the path."""
    fz = -env._wrench_tool()[2]
    return np.array([0.0, 0.8, -0.3 if fz < target_force else 0.3], dtype=np.float32)


def test_env_checkers_pass() -> None:
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check

    for cls in (ContactPathEnv, ContactPathHeightmapEnv):
        check_env(cls(), skip_render_check=True)
        sb3_check(cls(), warn=True)


def test_registered_ids_and_observation_layouts() -> None:
    assert gym.make("visuomotor/ContactPath-v0").observation_space.shape == (13,)
    assert gym.make("visuomotor/ContactPathHeightmap-v0").observation_space.shape == (19,)
    assert gym.make("visuomotor/ContactPath-v0", config={"obs": "thesis"}).observation_space.shape == (11,)
    assert gym.make("visuomotor/ContactPathHeightmap-v0", config={"obs": "thesis"}).observation_space.shape == (17,)
    assert gym.make("visuomotor/ContactPath-v0").spec.max_episode_steps == 500


def test_same_seed_same_episode_and_options_fix_the_workpiece() -> None:
    runs = []
    for _ in range(2):
        env = ContactPathHeightmapEnv()
        obs, info = env.reset(seed=7)
        traj = [obs]
        for _ in range(60):
            obs, *_ = env.step(_press_forward(env))
            traj.append(obs)
        runs.append((np.array(traj), info["stiffness"], info["friction"]))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    env = ContactPathEnv()
    _, info = env.reset(seed=1, options={"stiffness": 2.5e5, "friction": 1.3})
    assert info["stiffness"] == 2.5e5 and info["friction"] == 1.3


def test_start_pose_is_above_the_path_start_with_the_tool_down() -> None:
    env = ContactPathEnv()
    env.reset(seed=0)
    np.testing.assert_allclose(env.p, env.p_start + [0, 0, env.cfg.start_height], atol=2e-5)
    np.testing.assert_allclose(env.R[:, 2], [0, 0, -1], atol=1e-4)
    assert env.tracking_error == pytest.approx(env.cfg.start_height, abs=5e-5)


def test_free_space_motion_follows_the_action_and_respects_the_robot_limits() -> None:
    env = ContactPathEnv(start_height=0.03)
    env.reset(seed=0)
    p0 = env.p.copy()
    _, _, _, _, info = env.step(np.array([0.5, 0.0, 0.0], dtype=np.float32))
    np.testing.assert_allclose(env.p - p0, [0.5 * 0.05 * 0.02, 0, 0], atol=2e-6)  # v·Ts, orientation held
    assert not info["in_contact"] and info["force"] == 0.0
    rng = np.random.default_rng(0)
    env.reset(seed=1)
    for _ in range(300):
        q_prev = env.q.copy()
        _, _, term, trunc, _ = env.step(rng.uniform(-3, 3, 3).astype(np.float32))  # beyond the box: clipped
        assert np.all(np.abs(env.q_cmd - q_prev) <= env.robot.qd_max * env.cfg.ts * (1 + 1e-9))
        assert np.all(env.q_cmd >= env.robot.q_min) and np.all(env.q_cmd <= env.robot.q_max)
        if term or trunc:
            env.reset()


@pytest.mark.parametrize("case", sorted(CASE_STUDIES))
def test_pressing_and_sliding_keeps_coulomb_and_the_force_limit(case: str) -> None:
    c = CASE_STUDIES[case]
    env = ContactPathEnv(force_limit=30.0, command_base="commanded")  # pushes accumulate
    env.reset(seed=0, options={"stiffness": c["stiffness"], "friction": c["friction"]})
    forces, safety = [], 0
    for k in range(200):
        a = np.array([0.0, 1.0, -1.0], dtype=np.float32)  # keep pushing down hard while sliding
        _, _, term, _, info = env.step(a)
        forces.append(info["force"])
        safety += info["safety"]
        if info["in_contact"]:
            Ft = env.F - (env.F @ np.array([0, 0, 1.0])) * np.array([0, 0, 1.0])
            assert np.linalg.norm(Ft) <= env.params.friction * env.Fn * (1 + 1e-9) + 1e-9
        if term:
            break
    assert max(forces) <= 30.0 + 1e-9 and safety > 0  # the limit was reached and held
    assert max(forces) > 25.0


def test_a_force_band_policy_completes_the_planar_path_with_submillimetre_error() -> None:
    env = ContactPathEnv()
    env.reset(seed=0, options={"stiffness": 1e6, "friction": 0.5})
    errs = []
    while True:
        _, r, term, trunc, info = env.step(_press_forward(env))
        errs.append(info["tracking_error"])
        assert np.isfinite(r)
        if term or trunc:
            break
    assert info["success"] and not info["failure"]
    assert np.sqrt(np.mean(np.square(errs))) < 1.5e-3


def test_measured_command_base_needs_the_press_recommanded() -> None:
    """With increments on the measured joints the arm yields to the contact: one push gives a force, doing
    nothing afterwards lets it relax; with 'commanded' the push persists."""
    out = {}
    for base in ("measured", "commanded"):
        env = ContactPathEnv(command_base=base, start_height=0.0005)
        env.reset(seed=0, options={"stiffness": 1e9, "friction": 0.5})
        for _ in range(3):
            env.step(np.array([0, 0, -1.0], dtype=np.float32))
        f_push = env.Fn
        for _ in range(3):
            env.step(np.zeros(3, dtype=np.float32))
        out[base] = (f_push, env.Fn)
    assert out["measured"][0] > 1.0 and out["measured"][1] < 1e-6
    assert out["commanded"][1] == pytest.approx(out["commanded"][0], rel=1e-6)


def test_terminations_and_penalties() -> None:
    env = ContactPathEnv(reward="table4_4")
    env.reset(seed=0)
    for _ in range(500):
        _, r, term, _, info = env.step(np.array([0.0, 0.0, 1.0], dtype=np.float32))  # lift away
        if term:
            break
    assert info["failure"] == "deviation" and not info["success"]
    assert r <= -400.0 + 1e-9 + sum(v for v in info["reward_terms"].values() if v > 0)
    env = ContactPathEnv(reward="eq4_9", start_height=0.03)
    env.reset(seed=0)
    while True:
        _, r, term, _, info = env.step(np.array([1.0, 0.0, 0.0], dtype=np.float32))
        if term:
            break
    per_step = sum(info["reward_terms"].values())
    assert info["failure"] in ("deviation", "workspace")
    assert r == pytest.approx(per_step * (1 + 500 - env._t))  # "hold": the step's reward for every remaining step
    assert TCP_BOX[0][0] < env.p[0] < TCP_BOX[0][1] or info["failure"] == "workspace"


def test_step_joints_applies_the_same_physics() -> None:
    a, b = ContactPathEnv(), ContactPathEnv()
    a.reset(seed=3)
    b.reset(seed=3)
    for _ in range(20):
        a.step(np.array([0.2, 0.5, -0.5], dtype=np.float32))
        b.step_joints(a.q_cmd)
    np.testing.assert_allclose(b.p, a.p, atol=2e-6)
    with pytest.raises(ValueError, match="q_target"):
        b.step_joints(np.zeros(6))


def test_reward_terms_follow_the_presets() -> None:
    env = ContactPathEnv(reward="table4_4")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.0, 1.0, 0.0], dtype=np.float32))
    t = info["reward_terms"]
    w = REWARD_PRESETS["table4_4"]
    assert t["deviation"] == pytest.approx(-w.w_d * env.d**2)
    assert t["slicing"] == pytest.approx(-w.w_s * env.s / env.path_length)
    assert t["effort"] == pytest.approx(-w.w_u * 1.0)
    assert t["contact"] == 0.0 and t["force"] == 0.0
    assert reward_weights("eq4_9", w_d=5.0).w_d == 5.0
    with pytest.raises(ValueError, match="reward preset"):
        reward_weights("nope")


def test_curriculum_window_is_centred_in_log_space_and_clamped() -> None:
    cur = LinearCurriculum()
    assert cur.fraction(0) == pytest.approx(0.05) and cur.fraction(2500) == 1.0 and cur.fraction(10_000) == 1.0
    lo, hi = STIFFNESS.window(cur.fraction(0))
    assert np.sqrt(lo * hi) == pytest.approx(10**6.5, rel=1e-9) and hi / lo == pytest.approx(10 ** (0.05 * 5), rel=1e-9)
    assert STIFFNESS.window(1.0) == pytest.approx((1e4, 1e9))
    assert FRICTION.window(0.5) == pytest.approx((0.375, 0.925))
    env = ContactPathEnv(dr="curriculum")
    ks = []
    for ep in range(40):
        _, info = env.reset(seed=ep)
        ks.append(info["stiffness"])
    lo40, hi40 = STIFFNESS.window(cur.fraction(40))
    assert all(lo40 <= k <= hi40 for k in ks) and hi40 / lo40 < 10  # the first episodes stay in a narrow window
    _, info = env.reset(seed=0, options={"episode": 5000})
    assert info["dr_fraction"] == 1.0
    with pytest.raises(ValueError, match="low > 0"):
        ParameterRange(low=0.0, high=1.0, space="log10")


@settings(max_examples=25, deadline=None)
@given(st.floats(4.0, 9.0), st.floats(0.1, 1.5), st.integers(0, 1000))
def test_random_actions_stay_finite_bounded_and_within_the_force_limit(log_k: float, mu: float, seed: int) -> None:
    env = ContactPathHeightmapEnv(force_limit=50.0)
    obs, _ = env.reset(seed=seed, options={"stiffness": 10**log_k, "friction": mu})
    rng = np.random.default_rng(seed)
    for _ in range(80):
        a = rng.uniform(-1, 1, 3).astype(np.float32)
        a[2] = -abs(a[2])  # bias into the surface
        obs, r, term, trunc, info = env.step(a)
        assert np.all(np.isfinite(obs)) and np.isfinite(r) and env.observation_space.contains(obs)
        assert info["force"] <= 50.0 + 1e-9
        if term or trunc:
            break


def test_bad_configuration_gives_clear_errors() -> None:
    with pytest.raises(ValueError, match="stiffness_range"):
        ContactPathConfig(stiffness_range=(1e9, 1e4))
    with pytest.raises(ValueError, match="v_limit"):
        ContactPathConfig(v_limit=-1.0)
    with pytest.raises(ValueError, match="reward preset"):
        ContactPathConfig(reward="bogus")
    with pytest.raises(ValueError, match="horizontal length"):
        ContactPathConfig(path_end=(0.41, -0.12, 0.35))
    env = ContactPathEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.array([np.nan, 0, 0], dtype=np.float32))
