"""LBMPC baseline (thesis ch. 4, parameters ours): ℓ1 / box∩ℓ1 projections, LSTM dynamics fitting on a known
linear system, CEM planning under the constraints, persistence and config validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from visuomotor.contact.lbmpc import (
    CEMConfig,
    CEMPlanner,
    DynamicsDataset,
    DynamicsTrainConfig,
    LBMPCConfig,
    LSTMDynamics,
    episode_arrays,
    fit_dynamics,
    make_path_following_cost,
    multi_step_error,
    normalization_stats,
    project_box_l1,
    project_l1_ball,
    split_episodes,
)

# ------------------------------------------------------------------------------------------------ projections

vecs = st.integers(1, 7).flatmap(
    lambda m: arrays(np.float64, (m,), elements=st.floats(-10, 10, allow_nan=False, allow_subnormal=False))
)
radii = st.floats(0.05, 8.0)


def _max_linear_l1(g: np.ndarray, r: float) -> float:
    """max_{‖y‖₁ ≤ r} ⟨g, y⟩ = r‖g‖∞."""
    return r * float(np.abs(g).max())


def _max_linear_box_l1(g: np.ndarray, r: float, b: float = 1.0) -> float:
    """max of ⟨g, y⟩ over [-b, b]^m ∩ ℓ1(r): fractional knapsack on |g| (exact)."""
    tot, budget = 0.0, r
    for a in np.sort(np.abs(g))[::-1]:
        take = min(b, budget)
        tot += a * take
        budget -= take
        if budget <= 0:
            break
    return tot


@given(vecs, radii)
def test_l1_projection_feasible_idempotent_optimal(v: np.ndarray, r: float) -> None:
    p = project_l1_ball(v, r)
    assert np.abs(p).sum() <= r * (1 + 1e-12) + 1e-12
    np.testing.assert_allclose(project_l1_ball(p, r), p, atol=1e-12)
    if np.abs(v).sum() <= r:
        np.testing.assert_array_equal(p, v)
    # optimality (variational inequality) ⟨v − p, y − p⟩ ≤ 0 for every y in the ball ⇔ r‖v−p‖∞ ≤ ⟨v−p, p⟩
    g = v - p
    assert _max_linear_l1(g, r) <= float(g @ p) + 1e-9 * (1 + np.abs(v).sum())
    # and against random feasible points
    rng = np.random.default_rng(0)
    y = project_l1_ball(rng.normal(size=(64, v.size)) * r, r)
    assert np.all(np.linalg.norm(y - v, axis=1) >= np.linalg.norm(p - v) - 1e-9)


@given(vecs, radii)
def test_box_l1_projection_feasible_idempotent_optimal(v: np.ndarray, r: float) -> None:
    m = v.size
    p = project_box_l1(v, r, 1.0)
    assert np.all(np.abs(p) <= 1.0 + 1e-12)
    assert np.abs(p).sum() <= r * (1 + 1e-12) + 1e-12
    np.testing.assert_allclose(project_box_l1(p, r, 1.0), p, atol=1e-12)
    g = v - p
    assert _max_linear_box_l1(g, r) <= float(g @ p) + 1e-9 * (1 + np.abs(v).sum())
    rng = np.random.default_rng(1)
    y = project_box_l1(rng.uniform(-1, 1, size=(64, m)) * 2, r, 1.0)
    assert np.all(np.linalg.norm(y - v, axis=1) >= np.linalg.norm(p - v) - 1e-9)
    # special cases: the ball inside the box, the box inside the ball
    if r <= 1.0:
        np.testing.assert_allclose(p, project_l1_ball(v, r), atol=1e-12)
    if r >= m:
        np.testing.assert_allclose(p, np.clip(v, -1, 1), atol=1e-15)


def test_box_l1_is_not_clip_then_ball() -> None:
    v = np.array([3.0, 0.5])
    p = project_box_l1(v, 1.2)
    np.testing.assert_allclose(p, [1.0, 0.2])  # θ = 0.3: clip(3 − 0.3) = 1, 0.5 − 0.3 = 0.2
    naive = project_l1_ball(np.clip(v, -1, 1), 1.2)
    assert np.linalg.norm(p - v) < np.linalg.norm(naive - v) - 1e-6


def test_projection_vectorised_torch_and_brute_force() -> None:
    rng = np.random.default_rng(2)
    V = rng.normal(size=(6, 5, 3)) * 2
    P = project_box_l1(V, 1.3)
    for v, p in zip(V.reshape(-1, 3), P.reshape(-1, 3)):
        np.testing.assert_allclose(project_box_l1(v, 1.3), p, atol=1e-14)
        # brute force: bisection on θ of Σ clip(|v| − θ, 0, 1) = r
        a = np.abs(v)
        if np.minimum(a, 1).sum() > 1.3:
            lo, hi = 0.0, a.max()
            for _ in range(200):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if np.clip(a - mid, 0, 1).sum() > 1.3 else (lo, mid)
            np.testing.assert_allclose(np.sign(v) * np.clip(a - lo, 0, 1), p, atol=1e-9)
    Pt = project_box_l1(torch.as_tensor(V, dtype=torch.float32), 1.3)
    assert isinstance(Pt, torch.Tensor) and Pt.dtype == torch.float32
    np.testing.assert_allclose(Pt.numpy(), P, atol=1e-5)
    Pl = project_l1_ball(torch.as_tensor(V), 0.7)
    np.testing.assert_allclose(Pl.numpy(), project_l1_ball(V, 0.7), atol=1e-14)
    with pytest.raises(ValueError, match="radius"):
        project_l1_ball(V, 0.0)
    with pytest.raises(ValueError, match="radius"):
        project_box_l1(V, float("nan"))


# ------------------------------------------------------------------------------------------------ toy system

A = np.array([[0.95, 0.05], [-0.05, 0.95]])
B = 0.1 * np.eye(2)
U_MAX = 1.0
GOAL = np.array([0.5, -0.3])  # steady-state action (I − A)g/0.1 = (0.4, 0.1), ‖·‖₁ = 0.5 ≤ U_MAX


def _true_step(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    return A @ x + B @ u


def _episodes(n: int, T: int, seed: int, noise: float = 1e-3) -> list[dict[str, np.ndarray]]:
    rng = np.random.default_rng(seed)
    eps = []
    for _ in range(n):
        x = rng.uniform(-1, 1, 2)
        X, U = [x], []
        u = np.zeros(2)
        for _ in range(T):
            u = project_box_l1(0.7 * u + 0.6 * rng.normal(size=2), U_MAX)  # smooth exploratory actions
            x = _true_step(x, u) + noise * rng.normal(size=2)
            X.append(x)
            U.append(u)
        eps.append({"observation": np.array(X), "action": np.array(U)})
    return eps


FIT = dict(hidden_size=32, warmup=4, rollout_horizon=6, batch_size=64, max_epochs=30, patience=5, seed=0)


@pytest.fixture(scope="module")
def fitted():
    eps = _episodes(30, 40, seed=0)
    model, hist = fit_dynamics(eps, FIT)
    return model, hist, eps


def test_episode_layouts_and_dataset() -> None:
    ep = _episodes(1, 10, seed=3)[0]
    X, U = episode_arrays(ep)
    alt = {"observation": ep["observation"][:-1], "next_observation": ep["observation"][1:], "action": ep["action"]}
    X2, U2 = episode_arrays(alt)
    np.testing.assert_array_equal(X, X2)
    np.testing.assert_array_equal(U, U2)
    bad = dict(alt, next_observation=alt["next_observation"] + 1.0)
    with pytest.raises(ValueError, match="contiguous"):
        episode_arrays(bad)
    with pytest.raises(ValueError, match="T\\+1"):
        episode_arrays({"observation": X[:-3], "action": U})
    ds = DynamicsDataset([ep, ep], window=4, stride=2)
    assert len(ds) == 2 * 4 and ds.x.shape == (8, 5, 2) and ds.u.shape == (8, 4, 2)
    np.testing.assert_allclose(ds[1][0].numpy(), X[2:7], rtol=1e-6)
    eps = _episodes(10, 5, seed=4)
    tr, va = split_episodes(eps, 0.3, seed=0)
    assert len(tr) == 7 and len(va) == 3 and not ({id(e) for e in tr} & {id(e) for e in va})
    st_ = normalization_stats(tr)
    assert st_.dx_std.shape == (2,) and np.all(st_.dx_std > 0)


def test_fit_linear_system(fitted) -> None:
    model, hist, _ = fitted
    assert len(hist.train_loss) == len(hist.val_loss) >= 5
    assert hist.val_loss[hist.best_epoch] < 0.2 * hist.val_loss[0]
    assert min(hist.val_loss) == hist.best_loss
    test = _episodes(8, 40, seed=11)
    err = multi_step_error(model, test, warmup=4, horizon=8)  # (8, 2) RMS, 8-step open loop
    x_std = np.concatenate([e["observation"] for e in test]).std(0)
    assert err.shape == (8, 2)
    assert np.all(err[-1] < 0.05 * x_std), (err, x_std)
    # much better than "nothing changes" after 8 steps
    ds = DynamicsDataset(test, 12)
    hold = np.sqrt(((ds.x[:, -1] - ds.x[:, 4]).numpy() ** 2).mean(0))
    assert np.all(err[-1] < 0.2 * hold)
    # batched rollout equals per-sequence rollouts and the one-step prediction matches the true system
    rng = np.random.default_rng(5)
    U = torch.as_tensor(project_box_l1(rng.normal(size=(3, 5, 2)), U_MAX), dtype=torch.float32)
    X0 = torch.tensor([0.2, -0.1])
    with torch.no_grad():
        Xb = model.rollout(None, X0, U)
        for k in range(3):
            torch.testing.assert_close(model.rollout(None, X0, U[k : k + 1])[0], Xb[k], atol=1e-6, rtol=1e-5)


def test_fit_deterministic() -> None:
    eps = _episodes(6, 20, seed=7)
    cfg = dict(FIT, hidden_size=8, max_epochs=3)
    m1, h1 = fit_dynamics(eps, cfg)
    torch.manual_seed(123)
    before = torch.rand(1)
    torch.manual_seed(123)
    m2, h2 = fit_dynamics(eps, DynamicsTrainConfig(**cfg, progress=True))  # the bar changes nothing
    assert torch.rand(1) == before  # global RNG untouched
    assert h1.train_loss == h2.train_loss and h1.val_loss == h2.val_loss
    for (k, a), (_, b) in zip(m1.state_dict().items(), m2.state_dict().items()):
        assert torch.equal(a, b), k
    with pytest.raises(ValueError, match="shorter than"):
        fit_dynamics(_episodes(3, 5, seed=0), FIT)


def test_save_load_identical(fitted, tmp_path) -> None:
    model = fitted[0]
    path = model.save(tmp_path / "sub" / "lstm.pt")
    assert (tmp_path / "sub" / "lstm.pt.json").exists()
    assert not [p for p in (tmp_path / "sub").iterdir() if p.name.endswith(".tmp")]
    loaded = LSTMDynamics.load(path)
    assert loaded.config == model.config
    rng = np.random.default_rng(8)
    U = torch.as_tensor(project_box_l1(rng.normal(size=(16, 8, 2)), U_MAX), dtype=torch.float32)
    hist = (rng.normal(size=(4, 2)), project_box_l1(rng.normal(size=(4, 2)), U_MAX))
    with torch.no_grad():
        a = model.rollout(model.warmup(*hist), torch.tensor([0.1, 0.2]), U)
        b = loaded.rollout(loaded.warmup(*hist), torch.tensor([0.1, 0.2]), U)
    assert torch.equal(a, b)
    (tmp_path / "junk.pt").write_bytes(b"not a model")
    with pytest.raises(ValueError, match="not a saved LSTMDynamics"):
        LSTMDynamics.load(tmp_path / "junk.pt")


# ------------------------------------------------------------------------------------------------ planner


def _quadratic_cost(X: np.ndarray, U: np.ndarray) -> np.ndarray:
    return ((X - GOAL) ** 2).sum((-1, -2)) + 1e-3 * (U**2).sum((-1, -2))


def _closed_loop(policy, steps: int = 40) -> float:
    x = np.array([-0.4, 0.4])
    tot = 0.0
    for _ in range(steps):
        u = policy(x)
        assert np.all(np.abs(u) <= 1.0) and np.abs(u).sum() <= U_MAX + 1e-12
        x = _true_step(x, u)
        tot += float(((x - GOAL) ** 2).sum())
    return tot / steps


def test_cem_drives_to_goal_under_constraints(fitted) -> None:
    model = fitted[0]
    planner = CEMPlanner(model, _quadratic_cost, dict(u_max=U_MAX, seed=0))
    plans = []

    def mpc(x):
        u = planner.act(x)
        plans.append(planner.last_plan)
        return u

    cem = _closed_loop(mpc)
    zero = _closed_loop(lambda x: np.zeros(2))
    rng = np.random.default_rng(0)
    rand = np.mean([_closed_loop(lambda x: project_box_l1(rng.uniform(-1, 1, 2), U_MAX)) for _ in range(5)])
    assert cem < 0.5 * zero and cem < 0.5 * rand, (cem, zero, rand)
    P = np.stack(plans)  # every planned sequence is feasible
    assert np.all(np.abs(P) <= 1.0) and np.all(np.abs(P).sum(-1) <= U_MAX + 1e-12)
    assert len(planner.history[0]) == planner.config.history_length
    # it ends near the goal
    x = np.array([-0.4, 0.4])
    planner.reset()
    for _ in range(60):
        x = _true_step(x, planner.act(x))
    assert np.linalg.norm(x - GOAL) < 0.05, x


def test_cem_deterministic_and_torch_cost(fitted) -> None:
    model = fitted[0]
    cfg = CEMConfig(u_max=0.6, samples=64, seed=3)
    x = np.array([0.3, 0.1])
    p1 = CEMPlanner(model, _quadratic_cost, cfg)
    a1 = [p1.act(x), p1.act(x)]
    p1.reset()
    a1b = [p1.act(x), p1.act(x)]
    goal = torch.as_tensor(GOAL, dtype=torch.float32)
    p2 = CEMPlanner(model, lambda X, U: ((X - goal) ** 2).sum((-1, -2)) + 1e-3 * (U**2).sum((-1, -2)),
                    LBMPCConfig(planner=cfg.model_copy(update={"cost_input": "torch"})))
    a2 = [p2.act(x), p2.act(x)]
    for u, v, w in zip(a1, a1b, a2):
        np.testing.assert_array_equal(u, v)
        np.testing.assert_allclose(u, w, atol=1e-6)
        assert np.abs(u).sum() <= 0.6 + 1e-12
    # explicit history + thesis cost (eq. 4.9) runs and respects the constraints
    cost = make_path_following_cost(d_index=0, s_index=1, path_length=0.2)
    X = np.zeros((3, 4, 2))
    X[..., 0], X[..., 1] = 0.01, 0.1
    np.testing.assert_allclose(cost(X, np.zeros((3, 4, 2))), 4 * (1000 * 1e-4 + 10 * 0.1 / 0.2))
    p3 = CEMPlanner(model, cost, dict(u_max=1.5, samples=32, iterations=2, return_mode="best"))
    u = p3.act(x, history=(np.zeros((2, 2)), np.zeros((2, 2))), record=False)
    assert u.shape == (2,) and np.abs(u).sum() <= 1.5 + 1e-12 and len(p3.history[0]) == 0
    with pytest.raises(ValueError, match="one cost per sample"):
        CEMPlanner(model, lambda X, U: np.zeros(3), dict(samples=8)).act(x)


# ------------------------------------------------------------------------------------------------ config


@pytest.mark.parametrize(
    "field, value",
    [
        ("samples", 0),
        ("horizon", 0),
        ("iterations", 0),
        ("u_max", 0.0),
        ("u_max", -1.0),
        ("u_max", float("nan")),
        ("init_std", float("nan")),
        ("init_std", float("inf")),
        ("elite_frac", 0.0),
        ("elite_frac", 1.5),
        ("momentum", 1.0),
        ("history_length", -1),
        ("return_mode", "median"),
        ("unknown_key", 1),
    ],
)
def test_bad_planner_config(field: str, value) -> None:
    with pytest.raises(ValueError, match=field):
        CEMConfig(**{field: value})


@pytest.mark.parametrize(
    "field, value",
    [("hidden_size", 0), ("learning_rate", float("nan")), ("val_fraction", 1.0), ("rollout_horizon", 0),
     ("batch_size", 0), ("seed", -1)],
)
def test_bad_dynamics_config(field: str, value) -> None:
    with pytest.raises(ValueError, match=field):
        DynamicsTrainConfig(**{field: value})
    with pytest.raises(ValueError, match=field):
        LBMPCConfig(dynamics={field: value})


def test_planner_checks_u_max_against_action_dim() -> None:
    model = LSTMDynamics(3, 2, hidden_size=4)
    with pytest.raises(ValueError, match="u_max"):
        CEMPlanner(model, _quadratic_cost, dict(u_max=2.5))
    CEMPlanner(model, _quadratic_cost, dict(u_max=2.0))
    with pytest.raises(ValueError, match="min_std"):
        CEMConfig(init_std=0.1, min_std=0.2)
    assert math.isclose(LBMPCConfig().planner.elite_frac, 0.1)
