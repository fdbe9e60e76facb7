"""Issue 18: bound relaxation schedules, free vs bounded deployment, vectorised training, the Table 3.2 protocol."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import visuomotor.envs  # noqa: F401
from visuomotor.rl import hull
from visuomotor.rl.aorld import AORLDTD3, boosted_points, inflated_projection, project_through_face, relax_level
from visuomotor.rl.table32 import Table32Config, draw_starts, evaluate_protocol, improvement, run_method, trial_seed
from visuomotor.rl.train import TrainConfig, build_model, make_env, read_monitor, train

SMALL = {"learning_starts": 100, "batch_size": 32, "net_arch": [16, 16], "checkpoint_every": 1000, "eval_every": 0}

vec7 = st.lists(st.floats(-1.5, 1.5, allow_nan=False), min_size=7, max_size=7)


# ------------------------------------------------------------------------------------------------ geometry
@settings(max_examples=60, deadline=None)
@given(a=vec7, pts=st.lists(vec7, min_size=3, max_size=3), margin=st.floats(0.0, 1.0), w=st.lists(st.floats(0.01, 1), min_size=3, max_size=3))
def test_inflated_projection_is_the_nearest_point_of_the_inflated_hull(a, pts, margin, w) -> None:  # type: ignore[no-untyped-def]
    a, P = np.array([a]), np.array([pts])
    y = inflated_projection(a, P, margin)
    # in the region: within the margin of the hull
    assert hull.hull_distance(y, P)[0] <= margin + 1e-7
    # nearest: no point of the region (a hull point moved by ≤ margin) is closer to a
    h = (np.array(w) / np.sum(w)) @ P[0]
    rng = np.random.default_rng(0)
    for _ in range(5):
        d = rng.normal(size=7)
        cand = h + margin * rng.random() * d / np.linalg.norm(d)
        assert np.linalg.norm(a[0] - y[0]) <= np.linalg.norm(a[0] - cand) + 1e-9
    # points of the region are left where they are (the inflated set contains the hull)
    assert np.allclose(inflated_projection(h[None], P, margin), h[None], atol=1e-9)


def test_zero_margin_is_the_exact_hull_projection() -> None:
    rng = np.random.default_rng(1)
    a, P = rng.normal(size=(50, 7)), rng.normal(size=(50, 3, 7))
    assert np.allclose(inflated_projection(a, P, 0.0), hull.project_onto_hull(a, P))
    with pytest.raises(ValueError, match="margin"):
        inflated_projection(a, P, -0.1)


@settings(max_examples=40, deadline=None)
@given(pts=st.lists(vec7, min_size=3, max_size=3), b1=st.floats(0, 2), db=st.floats(0, 2), w=st.lists(st.floats(0.01, 1), min_size=4, max_size=4))
def test_boosted_region_contains_the_hull_and_grows_with_the_boost(pts, b1, db, w) -> None:  # type: ignore[no-untyped-def]
    P = np.array(pts)
    w = np.array(w) / np.sum(w)
    inner = (w[:3] / w[:3].sum()) @ P  # a hull point
    assert hull.in_hull(inner, boosted_points(P, b1), tol=1e-6)
    x = w @ boosted_points(P, b1)  # a point of the b1 region lies in the larger b1 + db region
    assert hull.in_hull(x, boosted_points(P, b1 + db), tol=1e-6)
    # boost 0: the region is the hull itself
    a = np.full(7, 3.0)
    assert np.allclose(hull.project_onto_hull(a, boosted_points(P, 0.0)), hull.project_onto_hull(a, P), atol=1e-8)


@settings(max_examples=30, deadline=None)
@given(a=vec7, pts=st.lists(vec7, min_size=3, max_size=3), margin=st.sampled_from([0.0, 0.3]), boost=st.sampled_from([0.0, 1.5]))
def test_differentiable_projection_matches_the_exact_one_and_its_finite_differences(a, pts, margin, boost) -> None:  # type: ignore[no-untyped-def]
    import torch as th

    P = boosted_points(np.array([pts]), boost)
    a = np.array([a])
    at = th.tensor(a, dtype=th.float64, requires_grad=True)
    y = project_through_face(at, th.tensor(P), margin)
    assert np.allclose(y.detach().numpy(), inflated_projection(a, P, margin), atol=1e-7)
    J = th.autograd.functional.jacobian(lambda x: project_through_face(x, th.tensor(P), margin), at)[0, :, 0, :].numpy()
    h = 1e-6

    def regime(x: np.ndarray) -> tuple:  # the active face and whether the margin binds
        proj, w = hull.project_with_weights(x, P)
        return tuple((w[0] > 1e-9).tolist()) + (bool(np.linalg.norm(x - proj) > margin),)

    steps = [a + s * h * e for e in np.eye(7) for s in (-1, 1)]
    if all(regime(x) == regime(a) for x in steps):  # smooth here (the set of kinks has measure zero)
        fd = np.stack([(inflated_projection(a + h * e, P, margin) - inflated_projection(a - h * e, P, margin))[0] / (2 * h)
                       for e in np.eye(7)], axis=1)
        assert np.allclose(J, fd, atol=1e-5)


def test_relax_level_ramps_monotonically() -> None:
    ts = np.arange(0, 1200, 7)
    lv = [relax_level(t, 200, 900, 0.8) for t in ts]
    assert lv[0] == 0.0 and lv[-1] == pytest.approx(0.8)
    assert np.all(np.diff(lv) >= 0)
    assert relax_level(550, 200, 900, 0.8) == pytest.approx(0.4)
    assert relax_level(300, 300, 300, 0.5) == 0.5  # start == end: a step


# ------------------------------------------------------------------------------------------------ training
def _model(steps: int, **fields):  # type: ignore[no-untyped-def]
    cfg = TrainConfig(variant="hp", total_timesteps=steps, **{**SMALL, **fields})
    model = build_model(cfg, make_env(cfg))
    model.learn(steps)
    return model


def test_zero_relaxation_reproduces_hp_exactly() -> None:
    a = _model(220)
    for kind in ("margin", "boost"):
        b = _model(220, relax=kind, relax_max=0.0)
        ra, rb = a.replay_buffer, b.replay_buffer
        assert np.array_equal(ra.actions[:ra.pos], rb.actions[:rb.pos]), kind
        for pa, pb in zip(a.actor.parameters(), b.actor.parameters()):
            assert np.array_equal(pa.detach().numpy(), pb.detach().numpy()), kind


def test_margin_relaxation_executes_within_the_inflated_hull_and_leaves_it_sometimes() -> None:
    model = _model(400, relax="margin", relax_max=0.6, relax_start=0.25, relax_end=0.5)
    rb = model.replay_buffer
    a = rb.actions[:rb.pos, 0].astype(float)
    P = rb.observations["expert_actions"][:rb.pos, 0].astype(float)
    valid = np.abs(P).sum(axis=(1, 2)) > 0
    t = np.arange(rb.pos)
    m = np.array([relax_level(i + 1, model.relax_start, model.relax_end, 0.6) for i in t])
    d = hull.hull_distance(a[valid], P[valid])
    assert np.all(d <= m[valid] + 1e-5)  # never beyond the margin of its step
    late = valid & (t > model.relax_end)
    assert np.any(hull.hull_distance(a[late], P[late]) > 1e-3)  # and it does use the wider region
    assert model.relax_now() == pytest.approx(0.6)


def test_free_probability_executes_free_actions_at_the_scheduled_rate() -> None:
    model = _model(500, relax="free_prob", relax_max=1.0, relax_start=0.2, relax_end=0.2)
    assert model.bound_stats["free"] == model.bound_stats["actions"]  # p = 1 from step 100 on
    m2 = _model(300, relax="free_prob", relax_max=0.0)
    assert m2.bound_stats["free"] == 0


def test_projected_actor_trains_and_keeps_executed_actions_in_the_region() -> None:
    model = _model(300, projected_actor=True, relax="boost", relax_max=1.0, relax_start=0.3, relax_end=0.6)
    vals = model.logger.name_to_value
    assert np.isfinite(vals["train/actor_loss"]) and np.isfinite(vals["train/critic_loss"])
    rb = model.replay_buffer
    a = rb.actions[:rb.pos, 0].astype(float)
    P = rb.observations["expert_actions"][:rb.pos, 0].astype(float)
    valid = np.abs(P).sum(axis=(1, 2)) > 0
    assert hull.in_hull(a[valid], boosted_points(P[valid], 1.0), tol=1e-5).all()  # within the final region
    with pytest.raises(ValueError, match="projected_actor"):
        TrainConfig(variant="hl", projected_actor=True)


def test_bad_relaxation_settings_raise() -> None:
    with pytest.raises(ValueError, match="relax needs a bounded variant"):
        TrainConfig(variant="none", relax="margin", relax_max=0.5)
    with pytest.raises(ValueError, match="probability"):
        TrainConfig(variant="hp", relax="free_prob", relax_max=2.0)
    with pytest.raises(ValueError, match="relax_end"):
        TrainConfig(variant="hp", relax="margin", relax_max=0.5, relax_start=0.8, relax_end=0.2)
    with pytest.raises(ValueError, match="region_coef"):
        TrainConfig(variant="cl", region_coef=1.0)
    env = make_env(TrainConfig(variant="hp"))
    with pytest.raises(ValueError, match="relax must be one of"):
        AORLDTD3("MultiInputPolicy", env, variant="hp", relax="bogus")
    with pytest.raises(ValueError, match="hp_mode='exact'"):
        AORLDTD3("MultiInputPolicy", env, variant="hp", relax="margin", relax_max=0.1, hp_mode="legacy_alg7")


def test_free_and_bounded_deployment_of_a_saved_model(tmp_path: Path) -> None:
    model = _model(250)
    model.save(tmp_path / "m.zip")
    loaded = AORLDTD3.load(tmp_path / "m.zip", device="cpu")
    env = make_env(TrainConfig(variant="hp"))
    differs = 0
    obs, _ = env.reset(seed=3)
    for _ in range(30):
        free = loaded.deployed_predict(obs, "free")
        bounded = loaded.deployed_predict(obs, "bounded")
        assert np.allclose(free, loaded.predict(obs, deterministic=True)[0])
        P = obs["expert_actions"].astype(float)
        assert hull.in_hull(loaded.policy.scale_action(bounded).astype(float), P, tol=1e-5)
        differs += int(not np.allclose(free, bounded, atol=1e-4))
        obs, _, term, trunc, _ = env.step(bounded)
        if term or trunc:
            obs, _ = env.reset()
    assert differs > 0  # the young actor's own output is not in the hull: the two modes are not the same policy
    with pytest.raises(ValueError, match="deploy"):
        loaded.deployed_predict(obs, "sideways")


def test_vectorised_training_runs_resumes_and_logs(tmp_path: Path) -> None:
    cfg = TrainConfig(variant="hp", n_envs=2, gradient_steps=1, total_timesteps=1000, checkpoint_every=300,
                      **{k: v for k, v in SMALL.items() if k != "checkpoint_every"})
    s = train(cfg, tmp_path, progress=False)
    assert s["timesteps"] >= 1000 and s["n_envs"] == 2
    assert s["gradient_steps_per_env_step"] == 0.5
    eps = read_monitor(tmp_path / "monitor.csv")
    assert len(eps) >= 2  # 500 steps in each of two envs with ≤ 400-step episodes: both finished one
    more = cfg.model_copy(update={"total_timesteps": 1400})
    s2 = train(more, tmp_path, progress=False)
    assert s2["resumed_from"] >= 900 and s2["timesteps"] >= 1400
    assert len(read_monitor(tmp_path / "monitor.csv")) >= len(eps)  # the resume appended, it did not truncate
    with pytest.raises(ValueError, match="n_envs"):
        TrainConfig(variant="hp", n_envs=2, her=True, learning_starts=1000)


# ------------------------------------------------------------------------------------------------ protocol
def test_start_filter_and_fixed_start_resets() -> None:
    env = gym.make("visuomotor/VisualServo-v0")
    base = env.unwrapped
    cfg = Table32Config(starts=3, trials=2)
    starts = draw_starts(env, cfg)
    assert len(starts) == 3 and all(base.start_visible(s["q"], s["wMo"]) for s in starts)
    # the tag turned away from the camera (or moved out of view) fails the filter and the reset
    away = np.array(starts[0]["wMo"])
    away[:3, 3] += np.array([3.0, 0.0, 0.0])
    assert not base.start_visible(starts[0]["q"], away)
    with pytest.raises(ValueError, match="not fully visible"):
        env.reset(seed=1, options={"start": {"q": starts[0]["q"], "wMo": away.tolist()}})
    with pytest.raises(ValueError, match="needs 'q'"):
        env.reset(seed=1, options={"start": {"q": [0.0] * 3}})
    # a fixed start: same joints and tag pose, the domain redrawn per trial seed
    cams = []
    for j in range(2):
        env.reset(seed=trial_seed(cfg, 0, j), options={"start": starts[0]})
        assert np.allclose(base.q, starts[0]["q"]) and np.allclose(base.wMo, starts[0]["wMo"])
        cams.append((base.believed.px, base.noise_std))
    assert cams[0] != cams[1]


def test_protocol_runs_the_same_episodes_for_every_method() -> None:
    from visuomotor.rl.evaluate import expert_methods

    cfg = Table32Config(starts=2, trials=2)
    experts = expert_methods()
    starts = draw_starts(experts["ibvs"][1], cfg)
    e1 = run_method(*experts["ibvs"], starts, cfg)
    e2 = run_method(*experts["ibvs"], starts, cfg)
    assert [e["return"] for e in e1] == [e["return"] for e in e2]  # deterministic
    assert len(e1) == 4 and {(e["start"], e["trial"]) for e in e1} == {(0, 0), (0, 1), (1, 0), (1, 1)}
    # a "group" that is the IBVS expert itself: improvement exactly 0, target not met
    res = evaluate_protocol(experts, {"ibvs-copy": {0: experts["ibvs"]}}, cfg)
    best = res["best_expert"]["return"]
    assert best == max(v["summary"]["return"] for v in res["experts"].values())
    g = res["groups"]["ibvs-copy"]["summary"]
    if res["best_expert"]["name"] == "ibvs":
        assert g["improvement"] == pytest.approx(0.0)
    assert not g["target_met"]  # one seed < the four required
    assert improvement(-90.0, -100.0) == pytest.approx(0.1)
    json.dumps(res)  # JSON-ready


def test_evaluate_table32_cli(tmp_path: Path) -> None:
    from visuomotor.cli import main

    run = tmp_path / "run"
    cfg = TrainConfig(variant="hp", total_timesteps=150, **SMALL)
    train(cfg, run, progress=False)
    out = tmp_path / "t32"
    rc = main(["evaluate", "vs", str(run), "--protocol", "table32", "--starts", "2", "--trials", "1", "--quiet",
               "--out", str(out)])
    assert rc == 1  # a 150-step policy does not beat the experts in 4 seeds
    res = json.loads((out / "table32.json").read_text())
    assert set(res["groups"]) == {"hp@0k [bounded]", "hp@0k [free]"}
    assert (out / "report.html").exists() and "Thesis Table 3.2" in (out / "report.md").read_text()
    assert main(["evaluate", "vs", str(tmp_path), "--protocol", "table32", "--out", str(out)]) == 2  # not a run
    # the default protocol evaluates each requested deployment mode as its own method
    out2 = tmp_path / "starts"
    assert main(["evaluate", "vs", str(run), "--episodes", "2", "--deploy", "bounded", "free", "--no-experts",
                 "--out", str(out2)]) == 0
    assert set(json.loads((out2 / "evaluation.json").read_text())) == {"run [bounded]", "run [free]"}


def test_throughput_bench_measures_each_configuration(tmp_path: Path) -> None:
    from visuomotor.bench.rl_throughput import run

    data = run(tmp_path, grid=((1, 1.0), (2, 0.5)), steps=120, warmup=100, update_probe=20, sbx=False, log=lambda m: None)
    rows = data["grid"]
    assert [(r["n_envs"], r["updates_per_env_step"]) for r in rows] == [(1, 1.0), (2, 0.5)]
    for r in rows:
        assert r["env_steps_per_s"] > 0 and r["updates_per_s"] > 0 and r["update_only_per_s"] > 0
        # updates per env step as configured: 120 steps → 120 updates (1 env) and 60 (2 envs, 1 per 2 steps)
        assert r["updates_per_s"] * r["wall_s"] == pytest.approx(120 * r["updates_per_env_step"], abs=2)
    assert data["sbx"]["installed"] is None
    assert (tmp_path / "report.html").exists() and json.loads((tmp_path / "rl_throughput.json").read_text())["grid"]
    with pytest.raises(ValueError, match="positive integer"):
        run(tmp_path, grid=((3, 0.5),), steps=10, sbx=False, log=lambda m: None)


def test_sweep_named_configurations() -> None:
    from pydantic import ValidationError

    from visuomotor.rl.sweep import SweepConfig

    cfg = SweepConfig(variants=["hp-boost", "hp"], configs={"hp-boost": {"variant": "hp", "relax": "boost", "relax_max": 2}})
    assert cfg.run_fields("hp-boost")["relax"] == "boost" and cfg.run_fields("hp") == {"variant": "hp"}
    TrainConfig(**{**cfg.run_fields("hp-boost"), "total_timesteps": 1000})  # a valid TrainConfig
    with pytest.raises(ValidationError, match="variants must be distinct names"):
        SweepConfig(variants=["hp-boost"])
    with pytest.raises(ValidationError, match="needs a label"):
        SweepConfig(variants=["hp"], configs={"hp": {"variant": "hp"}})
    with pytest.raises(ValidationError, match="needs a label"):
        SweepConfig(variants=["x"], configs={"x": {"variant": "bogus"}})
