"""visuomotor/VisualServo-v0: API conformance, determinism, rewards, terminations, limits, bad input."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from pydantic import ValidationError

import visuomotor  # noqa: F401  (registers the environments)
from visuomotor.envs.visual_servo import EXPERTS, VisualServoConfig, VisualServoEnv


def test_registered_and_passes_both_env_checkers() -> None:
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = gym.make("visuomotor/VisualServo-v0")
    assert env.spec is not None and env.spec.max_episode_steps == 400
    gym_check(env.unwrapped)
    sb3_check(VisualServoEnv(), warn=True)


def test_reset_is_deterministic_per_seed_and_randomizes_across_seeds() -> None:
    env = VisualServoEnv()
    o1, _ = env.reset(seed=7)
    q1, fx1 = env.q.copy(), env.believed.px
    o2, _ = env.reset(seed=7)
    np.testing.assert_array_equal(o1["observation"], o2["observation"])
    np.testing.assert_array_equal(o1["expert_actions"], o2["expert_actions"])
    env.reset(seed=8)
    assert not np.allclose(env.q, q1) and env.believed.px != fx1


def test_experts_servo_to_the_goal_and_stay_within_the_action_box() -> None:
    env = gym.make("visuomotor/VisualServo-v0", config={"pixel_noise": 0.0, "miscalibration": 0.0})
    for name in EXPERTS:
        obs, info = env.reset(seed=3)
        e0 = info["pixel_error_rms"]
        while True:
            assert np.all(np.abs(obs["expert_actions"]) <= 1.0 + 1e-6)
            obs, r, term, trunc, info = env.step(env.unwrapped.expert_action(name))
            if term or trunc:
                break
        assert not term, f"{name} failed: {info['termination']}"
        assert info["pixel_error_rms"] < 0.05 * e0 and info["pixel_error_rms"] < 1.0, name


def test_reward_is_the_sign_corrected_eq_3_8() -> None:
    env = VisualServoEnv(pixel_noise=0.0, miscalibration=0.0)
    env.reset(seed=1)
    _, r, *_rest, info = env.step(np.zeros(7, dtype=np.float32))
    assert info["r1"] < 0 and info["r2"] <= 0 and info["r3"] > 0
    assert r == pytest.approx(10 * info["r1"] + 2 * info["r2"] + 4 * info["r3"])
    lit = VisualServoEnv(pixel_noise=0.0, miscalibration=0.0, reward_sign="thesis_literal")
    lit.reset(seed=1)
    _, r_lit, *_ = lit.step(np.zeros(7, dtype=np.float32))
    assert r_lit == pytest.approx(-r)
    # the goal pose earns more than the start: reward increases as the image error falls
    env.reset(seed=1)
    r_start = env._reward()[0]
    env.uv_true = env.desired_pixels.copy()
    assert env._reward()[0] > r_start


def test_failure_terminates_with_reason_and_hold_penalty() -> None:
    env = VisualServoEnv(pixel_noise=0.0)
    env.reset(seed=0)
    a = np.zeros(7, dtype=np.float32)
    a[0] = 1.0  # spin the base: the tag leaves the image
    steps, r = 0, 0.0
    while True:
        _, r, term, trunc, info = env.step(a)
        steps += 1
        if term or trunc:
            break
    assert term and info["termination"] in ("features_near_border", "behind_camera")
    per_step = 10 * info["r1"] + 2 * info["r2"] + 4 * info["r3"]
    assert r == pytest.approx(per_step * (1 + 400 - steps))
    with pytest.raises(RuntimeError, match="reset"):
        env.step(a)


def test_random_actions_never_leave_joint_or_velocity_limits() -> None:
    env = VisualServoEnv()
    rng = np.random.default_rng(0)
    for ep in range(5):
        env.reset(seed=ep)
        q_prev = env.q.copy()
        for _ in range(60):
            _, _, term, _, _ = env.step(rng.uniform(-1.5, 1.5, 7).astype(np.float32))  # also out-of-box actions
            assert np.all(env.q >= env.robot.q_min) and np.all(env.q <= env.robot.q_max)
            assert np.all(np.abs(env.q - q_prev) <= env.robot.qd_max * env.cfg.dt + 1e-12)
            q_prev = env.q.copy()
            if term:
                break


def test_bad_config_and_actions_raise_clear_errors() -> None:
    with pytest.raises(ValidationError, match="max_joint_velocity"):
        VisualServoConfig(max_joint_velocity=5.0)
    with pytest.raises(ValidationError, match="border"):
        VisualServoConfig(border=0.7)
    with pytest.raises(ValidationError, match="unknown_key|extra"):
        VisualServoConfig(unknown_key=1)
    env = VisualServoEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(6))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.full(7, np.nan))


def test_env_experts_equal_the_servo_core_laws() -> None:
    from visuomotor.servo import AdaptiveGain, Measurement, Servo, make_law

    env = VisualServoEnv()
    servos = [Servo(make_law(m), AdaptiveGain(*env.cfg.expert_gain)) for m in EXPERTS]
    for seed in range(5):
        env.reset(seed=seed)
        for _ in range(10):
            env.step(env.expert_action("hdvs"))
        Z = env.points @ env.cMo_est[2, :3] + env.cMo_est[2, 3]
        m = Measurement(env.s, env.s_star, Z, env.Z_star, env.cMo_est, env.cdMo_est, env.points)
        for i, sv in enumerate(servos):
            qd = env._ctrl.command(env.q, sv.compute(m).twist, env.cfg.dt, kinematics=env.ks).qd / env.qd_scale
            qd = qd / max(1.0, float(np.abs(qd).max()))
            np.testing.assert_allclose(env.expert_actions[i], qd, atol=1e-12)


def test_goal_env_for_her_passes_checkers_and_recomputes_its_reward() -> None:
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = gym.make("visuomotor/VisualServoGoal-v0")
    gym_check(env.unwrapped)
    sb3_check(env.unwrapped)  # includes the vectorized compute_reward check
    u = env.unwrapped
    obs, _ = env.reset(seed=4)
    g0 = obs["desired_goal"].copy()
    obs, _ = env.reset(seed=5)
    assert not np.allclose(obs["desired_goal"], g0)  # goals vary per episode
    rewards, infos, ags = [], [], []
    for _ in range(5):
        obs, r, term, trunc, info = env.step(u.expert_action("hdvs"))
        rewards.append(r), infos.append(info), ags.append(obs["achieved_goal"])
    batch = u.compute_reward(np.array(ags), np.repeat(obs["desired_goal"][None], 5, axis=0), np.array(infos))
    np.testing.assert_allclose(batch, rewards, rtol=1e-12)
    # a relabelled goal = the achieved one: r1 vanishes
    same = u.compute_reward(np.array(ags), np.array(ags), np.array(infos))
    np.testing.assert_allclose(same, [2 * i["r2"] + 4 * i["r3"] for i in infos])


def _reference_step(env: VisualServoEnv, q: np.ndarray, action: np.ndarray, prev: np.ndarray,
                    noise: np.ndarray) -> dict:
    """One non-terminal step recomposed from the library's public functions (slow, for comparison)."""
    from visuomotor.robots import manipulability_from_jacobian
    from visuomotor.servo import AdaptiveGain, Measurement, Servo, make_law
    from visuomotor.spatial import inverse, thetau_from_rotation
    from visuomotor.vision import estimate_pose

    c = env.cfg
    q = np.clip(q + np.clip(action, -1, 1) * env.qd_scale * c.dt, env.robot.q_min, env.robot.q_max)
    ks = env.robot.kinematics(q)
    cMo = inverse(ks.wMf @ env.eMc) @ env.wMo
    uv, _ = env.camera.project_from_pose(cMo, env.points)
    uv_m = uv + env.noise_std * noise
    s = env.believed.pixel_to_normalized(uv_m)
    cMo_est = estimate_pose(s, env.points, previous=prev)
    Z = env.points @ cMo_est[2, :3] + cMo_est[2, 3]
    m = Measurement(s, env.s_star, Z, env.Z_star, cMo_est, env.cdMo_est, env.points)
    experts = []
    for name in EXPERTS:
        twist = Servo(make_law(name), AdaptiveGain(*c.expert_gain)).compute(m).twist
        qd = env._ctrl.command(q, twist, c.dt, kinematics=ks).qd / env.qd_scale
        experts.append(qd / max(1.0, float(np.abs(qd).max())))
    half = np.array([c.width / 2, c.height / 2])
    uvn = ((uv_m - half) / half).ravel()
    obs = np.concatenate([uvn, uvn - ((env.desired_pixels - half) / half).ravel(), cMo_est[:3, 3] / 0.5,
                          thetau_from_rotation(cMo_est[:3, :3]) / np.pi, ks.J_flange.ravel(),
                          (q - env._q_mid) / env._q_half])
    w = manipulability_from_jacobian(ks.J_world)
    r1 = -np.linalg.norm(env.camera.pixel_to_normalized(uv) - env.x_star_true, axis=1).sum()
    r2 = -np.sum(((q - env._q_mid) / (env.robot.q_max - env.robot.q_min)) ** 2) / (2 * env.n)
    R = env.cdMo[:3, :3].T @ cMo[:3, :3]
    return {"q": q, "uv_true": uv, "uv_meas": uv_m, "s": s, "cMo": cMo, "cMo_est": cMo_est,
            "experts": np.array(experts), "obs": np.clip(obs, -10, 10), "w": w,
            "reward": c.w_f * r1 + c.w_q * r2 + c.w_m * w, "r1": r1, "r2": r2,
            "pixel_error_rms": np.sqrt(np.mean((uv - env.desired_pixels) ** 2)),
            "camera_position_error": np.linalg.norm(cMo[:3, 3] - env.cdMo[:3, 3]),
            "camera_rotation_error": np.arccos(np.clip(0.5 * (np.trace(R) - 1), -1, 1))}


def test_compiled_step_equals_the_library_functions_composed() -> None:
    """The fused step kernel against the public kinematics / camera / pose / servo / DLS functions."""
    env = VisualServoEnv()
    rng = np.random.default_rng(3)
    checked = 0
    for seed in range(4):
        env.reset(seed=seed)
        for t in range(25):
            a = env.expert_action("hdvs") if t % 2 else rng.uniform(-0.3, 0.3, 7).astype(np.float32)
            q, prev = env.q.copy(), env._cMo_prev.copy()
            obs, r, term, _, info = env.step(a)
            if term:
                break
            ref = _reference_step(env, q, a.astype(float), prev, env._noise[env._noise_i - 1])
            for key in ("q", "uv_true", "uv_meas", "s", "cMo", "cMo_est"):
                np.testing.assert_allclose(getattr(env, key), ref[key], rtol=1e-9, atol=1e-12, err_msg=key)
            np.testing.assert_allclose(env.expert_actions, ref["experts"], rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose(obs["expert_actions"], ref["experts"].astype(np.float32), rtol=1e-6, atol=1e-7)
            np.testing.assert_allclose(obs["observation"], ref["obs"].astype(np.float32), rtol=1e-6, atol=1e-7)
            assert r == pytest.approx(ref["reward"], rel=1e-9) and info["r1"] == pytest.approx(ref["r1"], rel=1e-9)
            assert info["r2"] == pytest.approx(ref["r2"], rel=1e-9, abs=1e-15)
            for key in ("pixel_error_rms", "camera_position_error", "camera_rotation_error"):
                assert info[key] == pytest.approx(ref[key], rel=1e-9, abs=1e-12), key
            assert info["manipulability"] == pytest.approx(ref["w"], rel=1e-12)
            checked += 1
    assert checked >= 40
