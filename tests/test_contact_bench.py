"""Contact baselines, the workspace-bound wrapper, contact training (checkpoint/resume incl. the DR curriculum)
and a CLI round trip of the chapter-4 benchmark in its quick configuration."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import visuomotor  # noqa: F401
from visuomotor.contact.baselines import (
    AdmittanceController,
    FDMPathFollower,
    ForceBandController,
    HumanLikeDemonstrator,
    run_episode,
)
from visuomotor.contact.workspace import ConvexHullWorkspace
from visuomotor.envs.contact_path import ContactPathEnv
from visuomotor.envs.workspace_bound import WorkspaceBoundWrapper


def _metrics(ep: dict) -> tuple[float, float]:
    e, c = ep["tracking_error"], ep["in_contact"]
    first = int(np.argmax(c))
    return float(np.sqrt(np.mean(e[first:] ** 2))), float(np.mean(ep["force_norm"][first + 20:]))


@pytest.mark.parametrize("k, mu", [(1e4, 0.1), (9.8e8, 1.4)])
def test_force_controllers_hold_their_force_and_finish(k: float, mu: float) -> None:
    env = ContactPathEnv()
    band = run_episode(env, ForceBandController(), seed=0, options={"stiffness": k, "friction": mu})
    adm = run_episode(env, AdmittanceController(force=6.0), seed=0, options={"stiffness": k, "friction": mu})
    for ep in (band, adm):
        assert ep["success"] and ep["tcp"].shape == (ep["steps"], 3) and ep["force"].shape == (ep["steps"], 3)
    rmse, _ = _metrics(band)
    assert rmse < 0.5e-3
    first = int(np.argmax(band["in_contact"]))
    fz = band["normal_force"][first + 20:]
    assert np.median(fz) == pytest.approx(6.0, abs=2.5)  # inside or next to the 4–8 N band
    _, f_adm = _metrics(adm)
    assert f_adm == pytest.approx(6.0 * np.sqrt(1 + mu**2), rel=0.35)  # normal 6 N plus Coulomb drag


def test_fdm_baselines_track_in_joint_space_and_high_gains_beat_low() -> None:
    env = ContactPathEnv()
    rm = {}
    for gains in ("high", "low"):
        ep = run_episode(env, FDMPathFollower(gains), seed=0, options={"stiffness": 1e6, "friction": 0.5})
        assert np.all(np.isfinite(ep["tcp"]))
        rm[gains] = float(np.sqrt(np.mean(ep["tracking_error"] ** 2)))
    assert rm["high"] < rm["low"] < 0.02
    with pytest.raises(ValueError, match="gains"):
        FDMPathFollower("medium")


def test_human_like_demonstrator_is_imperfect_but_reproducible() -> None:
    env = ContactPathEnv(dr="uniform")  # (a curriculum would widen its window between the episodes)
    a = run_episode(env, HumanLikeDemonstrator(seed=3), seed=1)
    b = run_episode(env, HumanLikeDemonstrator(seed=3), seed=1)
    clean = run_episode(env, AdmittanceController(), seed=1)
    np.testing.assert_array_equal(a["tcp"], b["tcp"])
    assert np.sqrt(np.mean(a["tracking_error"] ** 2)) > 1.5 * np.sqrt(np.mean(clean["tracking_error"] ** 2))


def test_workspace_wrapper_keeps_the_commanded_tcp_inside() -> None:
    env = ContactPathEnv(start_height=0.004)
    env.reset(seed=0)
    lo = env.p_start + np.array([-0.01, -0.005, -0.01])
    hi = env.p_end + np.array([0.01, 0.005, 0.006])
    box = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    ws = ConvexHullWorkspace(box)
    w = WorkspaceBoundWrapper(env, ws)
    w.reset(seed=0)
    rng = np.random.default_rng(0)
    bounded = 0
    for _ in range(150):
        a = rng.uniform(-1, 1, 3).astype(np.float32)
        a[0] = 1.0  # keep pushing sideways out of the region
        _, _, term, trunc, info = w.step(a)
        bounded += info["bounded"]
        assert ws.distance(env.p + 0.0) < 2e-4  # the commanded target was inside; only compliance may exceed it
        if term or trunc:
            break
    assert bounded > 0 and w.bounded_steps == bounded
    with pytest.raises(TypeError, match="contact environment"):
        import gymnasium as gym

        WorkspaceBoundWrapper(gym.make("Pendulum-v1"), ws)


def test_contact_training_resumes_with_the_curriculum_counter(tmp_path: Path) -> None:
    from visuomotor.rl.train import TrainConfig, read_monitor, train

    cfg = TrainConfig(task="contact", total_timesteps=1200, preset="contact_fast", learning_starts=300,
                      checkpoint_every=600, eval_every=0, net_arch=[32, 32], batch_size=64, env={"max_episode_steps": 150})
    s1 = train(cfg.model_copy(update={"total_timesteps": 600}), tmp_path, progress=False)
    assert s1["timesteps"] == 600 and s1["task"] == "contact"
    s2 = train(cfg, tmp_path, progress=False)
    assert s2["resumed_from"] == 600 and s2["timesteps"] == 1200
    eps = read_monitor(tmp_path / "monitor.csv")
    assert len(eps) >= 4 and all(np.isfinite(e["r"]) for e in eps)
    with pytest.raises(ValueError, match="variant must be 'none'"):
        TrainConfig(task="contact", variant="hp")
    with pytest.raises(ValueError, match="workspace"):
        TrainConfig(task="contact", workspace={"method": "blob"})


def test_bench_contact_quick_cli_round_trip(tmp_path: Path) -> None:
    from visuomotor.cli import main

    out = tmp_path / "bench"
    assert main(["bench", "contact", "--quick", "--out", str(out)]) == 0
    res = json.loads((out / "results.json").read_text())
    for stage in ("throughput", "demonstrations", "training", "lbmpc", "cases", "heightmaps", "bounded_trials"):
        assert stage in res, stage
    assert set(res["cases"]) == {"case1", "case2", "case3", "case4"}
    assert {"rl", "lbmpc", "fdm_h", "fdm_l", "hybrid", "admittance"} <= set(res["cases"]["case1"]["methods"])
    v = res["demonstrations"]["volumes"]
    assert v["matlab_s0.1"]["volume_m3"] >= v["matlab_s0.4"]["volume_m3"] - 1e-12
    assert v["hull"]["volume_m3"] >= v["matlab_s0.1"]["volume_m3"] - 1e-12
    from visuomotor.contact.demonstrations import load_episodes

    eps, attrs = load_episodes(out / "demonstrations.h5")
    assert len(eps) == 3 and attrs["format"] == "visuomotor-demonstrations"
    md = (out / "report.md").read_text()
    assert "Table 4.3" in md and "Table 4.6" in md and (out / "report.html").exists()
    assert (out / "figures" / "cases_error.png").exists()
    for case in res["cases"].values():  # the safety layer's force limit held everywhere
        assert all(m["max_force_n"] <= 200.0 + 1e-9 for m in case["methods"].values())
    # a rerun with the same configuration skips the finished stages: nothing is recomputed or rewritten
    mtime = (out / "results.json").stat().st_mtime_ns
    assert main(["bench", "contact", "--quick", "--out", str(out), "--stages", "cases"]) == 0
    again = json.loads((out / "results.json").read_text())
    assert again["timings_s"] == res["timings_s"] and again["cases"] == res["cases"]
    assert (out / "results.json").stat().st_mtime_ns == mtime


def test_seed_sweep_on_ray_collects_case_rmses(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    from visuomotor.bench.contact import sweep_contact

    data = sweep_contact([0, 1], tmp_path, episodes=1, backend="ray", workers=2, progress=False)
    assert set(data["runs"]) == {"seed0", "seed1"} and set(data["aggregate"]) == {"case1", "case2", "case3", "case4"}
    assert all(len(a["rmse_tracking_mm"]) == 2 for a in data["aggregate"].values())
    assert (tmp_path / "seed0" / "cases.json").exists() and (tmp_path / "sweep.json").exists()
    with pytest.raises(ValueError, match="seeds"):
        sweep_contact([1, 1], tmp_path)
