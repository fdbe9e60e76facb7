"""AORLD TD3/DDPG variants: bounds per transition, executed actions, learning signal, save/load, residual."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch as th

from visuomotor.rl import hull
from visuomotor.rl.aorld import AORLDTD3
from visuomotor.rl.policies import DecayingOrnsteinUhlenbeckNoise
from visuomotor.rl.train import TrainConfig, build_model, make_env

SMALL = {"total_timesteps": 260, "learning_starts": 100, "batch_size": 32, "net_arch": [16, 16], "checkpoint_every": 1000}


def _trained(variant: str, algo: str = "td3", steps: int = 260):
    cfg = TrainConfig(variant=variant, algo=algo, **{**SMALL, "total_timesteps": steps})
    env = make_env(cfg)
    model = build_model(cfg, env)
    model.learn(steps)
    return model


def _buffer(model):  # type: ignore[no-untyped-def]
    rb = model.replay_buffer
    n = rb.pos if not rb.full else rb.buffer_size
    a = rb.actions[:n, 0]
    P = rb.observations["expert_actions"][:n, 0].astype(float)
    done = rb.dones[:n, 0].astype(bool)
    return a, P, done


@pytest.mark.parametrize("variant", ["none", "cl", "hl", "hf", "hp", "filter"])
def test_each_variant_trains_with_finite_losses(variant: str) -> None:
    model = _trained(variant)
    vals = model.logger.name_to_value
    assert np.isfinite(vals["train/critic_loss"])
    assert np.isfinite(vals["train/actor_loss"])
    if variant in ("cl", "hl"):
        assert np.isfinite(vals["train/bound_penalty"]) and vals["train/bound_penalty"] >= 0
    a, P, _ = _buffer(model)
    assert np.all(np.abs(a) <= 1.0 + 1e-6)
    if variant in ("hp", "hf"):  # executed (stored) actions lie in the expert hull of their state
        valid = np.abs(P).sum(axis=(1, 2)) > 0
        assert hull.in_hull(a[valid].astype(float), P[valid], tol=1e-5).all()
    if variant in ("filter", "cl", "hl"):  # executed actions clipped to the expert box (CL/HL: execute_in_bounds)
        lo, hi = P.min(axis=1), P.max(axis=1)
        assert np.all(a >= lo - 1e-6) and np.all(a <= hi + 1e-6)
    if variant == "cl":  # warm-up samples inside the expert box
        lo, hi = P[:100].min(axis=1), P[:100].max(axis=1)
        assert np.all(a[:100] >= lo - 1e-6) and np.all(a[:100] <= hi + 1e-6)


@pytest.mark.parametrize("variant", ["cl", "hl", "filter", "hp", "hf"])
def test_target_actions_use_the_bounds_of_the_next_state(variant: str) -> None:
    model = _trained(variant, steps=120)
    data = model.replay_buffer.sample(64)
    nxt = {k: v.clone() for k, v in data.next_observations.items()}
    rng = np.random.default_rng(0)
    P_next = th.as_tensor(rng.uniform(-0.2, 0.2, (64, 3, 7)), dtype=th.float32)
    nxt["expert_actions"] = P_next
    cur = data.observations["expert_actions"]
    with th.no_grad():
        a = model._target_actions(nxt, data.actions)
    Pn = P_next.numpy().astype(float)
    if variant in ("cl", "hl", "filter"):
        assert np.all(a.numpy() >= Pn.min(axis=1) - 1e-6) and np.all(a.numpy() <= Pn.max(axis=1) + 1e-6)
    else:
        assert hull.in_hull(a.numpy().astype(float), Pn, tol=1e-5).all()
    assert not th.allclose(P_next, cur)  # i.e. the test would catch bounds taken from s instead of s′


def test_penalties_vanish_inside_and_grow_outside() -> None:
    model = _trained("hl", steps=110)
    rng = np.random.default_rng(1)
    P = rng.uniform(-0.5, 0.5, (16, 3, 7))
    inside = th.as_tensor(hull.sample_in_hull(P, rng), dtype=th.float32)
    obs = {"expert_actions": th.as_tensor(P, dtype=th.float32)}
    assert model._penalty(inside, obs).item() < 1e-10
    outside = inside + 0.3
    assert model._penalty(outside, obs).item() > 1e-3
    model.variant = "cl"
    lo, hi = P.min(axis=1), P.max(axis=1)
    assert model._penalty(th.as_tensor((lo + hi) / 2, dtype=th.float32), obs).item() == 0.0


@pytest.mark.parametrize("variant", ["none", "cl", "hl", "hf", "hp", "filter", "residual"])
def test_save_load_round_trip(variant: str, tmp_path: Path) -> None:
    model = _trained(variant, steps=120)
    model.save(tmp_path / "m.zip")
    model.save_replay_buffer(tmp_path / "rb.pkl")
    loaded = AORLDTD3.load(tmp_path / "m.zip", device="cpu")
    assert loaded.variant == model.variant and loaded.penalty_coef == model.penalty_coef
    loaded.load_replay_buffer(tmp_path / "rb.pkl")
    assert loaded.replay_buffer.size() == model.replay_buffer.size()
    env = make_env(TrainConfig(variant=variant))
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(model.bounded_predict(obs), loaded.bounded_predict(obs), atol=1e-6)
    if variant == "hp":
        a = model.policy.scale_action(model.bounded_predict(obs))
        assert hull.in_hull(a.astype(float), obs["expert_actions"].astype(float), tol=1e-5)


def test_ddpg_has_one_critic_and_no_policy_delay() -> None:
    model = _trained("filter", algo="ddpg", steps=120)
    assert model.policy_delay == 1 and model.target_noise_clip == 0.0
    assert len(model.critic.q_networks) == 1


def test_residual_starts_at_the_expert() -> None:
    cfg = TrainConfig(variant="residual", **SMALL)
    env = make_env(cfg)
    model = build_model(cfg, env)
    obs, _ = env.reset(seed=2)
    a = model.predict(obs, deterministic=True)[0]
    np.testing.assert_allclose(a, 0.0, atol=1e-7)
    np.testing.assert_allclose(env.env.action(a), obs["expert_actions"][2], atol=1e-6)  # HDVS is expert index 2


def test_bad_algorithm_settings_raise() -> None:
    env = make_env(TrainConfig())
    with pytest.raises(ValueError, match="variant"):
        AORLDTD3("MultiInputPolicy", env, variant="qp")
    with pytest.raises(ValueError, match="penalty_coef"):
        AORLDTD3("MultiInputPolicy", env, variant="cl", penalty_coef=-1.0)
    with pytest.raises(ValueError, match="variant"):
        TrainConfig(variant="bogus")
    with pytest.raises(ValueError, match="max_joint_velocity"):
        TrainConfig(env={"max_joint_velocity": 9.0})


def test_ou_noise_decays_its_variance() -> None:
    n = DecayingOrnsteinUhlenbeckNoise(7, theta=5.0, sigma=0.5, dt=0.025, decay=1e-2, seed=0)
    for _ in range(100):
        x = n()
    assert x.shape == (7,) and n.sigma == pytest.approx(0.5 * 0.99**100)
    with pytest.raises(ValueError, match="decay"):
        DecayingOrnsteinUhlenbeckNoise(7, decay=1.5)


def test_her_marks_relabelled_bounds_unknown_and_they_are_not_applied() -> None:
    cfg = TrainConfig(variant="hl", her=True, total_timesteps=460, learning_starts=420, batch_size=64,
                      net_arch=[16, 16], checkpoint_every=1000)
    env = make_env(cfg)
    model = build_model(cfg, env)
    model.learn(460)
    data = model.replay_buffer.sample(256, env=None)
    P = data.next_observations["expert_actions"]
    virtual = th.isnan(P).any(dim=2).any(dim=1)
    assert 0 < int(virtual.sum()) < 256  # HER relabelled some, not all (her_ratio 0.8)
    with th.no_grad():
        a = model._target_actions(data.next_observations, data.actions)
    assert th.isfinite(a).all()
    real = ~virtual
    Pn = P[real].numpy().astype(float)
    assert np.all(a[real].numpy() >= Pn.min(axis=1) - 1e-6) and np.all(a[real].numpy() <= Pn.max(axis=1) + 1e-6)
    pi = model.actor(data.observations)
    assert th.isfinite(model._penalty(pi, data.observations))
    with pytest.raises(ValueError, match="learning_starts"):
        TrainConfig(her=True, learning_starts=100)
