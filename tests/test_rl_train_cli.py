"""Training runs: checkpoint/resume without lost data; CLI round trips of train / evaluate / sweep."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from visuomotor.cli import main
from visuomotor.rl.train import TrainConfig, read_monitor, train

SMALL = {"learning_starts": 100, "batch_size": 32, "net_arch": [16, 16]}


def test_resume_continues_from_the_checkpoint_with_its_replay_buffer(tmp_path: Path) -> None:
    run = tmp_path / "run"
    cfg = TrainConfig(variant="cl", total_timesteps=400, checkpoint_every=200, **SMALL)
    s1 = train(cfg, run, progress=False)
    assert s1["timesteps"] == 400 and (run / "checkpoints" / "replay_buffer.pkl").exists()
    # an interruption after the checkpoint at 400 steps: more episodes were logged than the checkpoint holds
    with (run / "monitor.csv").open("a") as f:
        f.write("-1.0,400,99.0\n")
    cfg2 = cfg.model_copy(update={"total_timesteps": 700})
    s2 = train(cfg2, run, progress=False)
    assert s2["resumed_from"] == 400 and s2["timesteps"] == 700
    from visuomotor.rl.aorld import AORLDTD3

    model = AORLDTD3.load(run / "checkpoints" / "model.zip")
    model.load_replay_buffer(run / "checkpoints" / "replay_buffer.pkl")
    assert model.replay_buffer.size() == 700  # nothing collected before the interruption was lost
    eps = read_monitor(run / "monitor.csv")
    assert all(e["r"] != -1.0 for e in eps)  # the episode logged after the checkpoint was dropped
    assert eps[-1]["steps"] <= 700
    with pytest.raises(ValueError, match="different configuration"):
        train(cfg2.model_copy(update={"variant": "hl"}), run, progress=False)


def test_threshold_is_recorded_when_the_moving_average_reaches_it(tmp_path: Path) -> None:
    cfg = TrainConfig(variant="hp", total_timesteps=500, threshold=-1e9, threshold_on="train", window=1,
                      stop_at_threshold=True, eval_every=0, **SMALL)
    s = train(cfg, tmp_path / "r", progress=False)
    hit = s["threshold_hit"]
    assert hit is not None and hit["episodes"] == 1 and hit["timesteps"] <= 400
    assert s["timesteps"] < 500  # stopped at the threshold


def test_periodic_evaluation_and_its_threshold(tmp_path: Path) -> None:
    from visuomotor.rl.train import read_evaluations

    cfg = TrainConfig(variant="hp", total_timesteps=400, eval_every=200, eval_episodes=2, threshold=0.0, **SMALL)
    s = train(cfg, tmp_path / "r", progress=False)
    rows = read_evaluations(tmp_path / "r" / "evaluations.csv")
    assert [r["timesteps"] for r in rows] == [0, 200, 400]
    assert all(np.isfinite(r["mean_return"]) for r in rows)
    # a return threshold of 0 is out of reach (r1 < 0 away from the goal) unless an evaluation reached it
    assert (s["threshold_hit"] is None) == all(r["mean_return"] < 0.0 for r in rows)
    assert s["last_eval_return"] == pytest.approx(rows[-1]["mean_return"], abs=1e-5)
    with pytest.raises(ValueError, match="eval_every"):
        TrainConfig(threshold=-1.0, eval_every=0)


def test_cli_train_evaluate_sweep_round_trip(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run = tmp_path / "hl"
    assert main(["train", "vs", "--variant", "hl", "--steps", "850", "--out", str(run), "--no-progress",
                 "--set", json.dumps(SMALL)]) == 0
    assert (run / "model.zip").exists() and (run / "progress" / "progress.csv").exists()
    ev = tmp_path / "eval"
    assert main(["evaluate", "vs", str(run), "--episodes", "2", "--out", str(ev)]) == 0
    res = json.loads((ev / "evaluation.json").read_text())
    assert set(res) == {"ibvs", "pbvs", "hdvs", "hl"}
    assert all(np.isfinite(v["summary"]["return"]["mean"]) for v in res.values())
    assert (ev / "report.html").exists() and (ev / "figures" / "first_start.png").exists()
    assert (ev / "figures" / "training_curves.png").exists()
    sw = tmp_path / "sweep"
    assert main(["sweep", "vs", "--variants", "none", "hp", "--seeds", "0", "--steps", "250", "--eval-episodes", "1",
                 "--set", json.dumps({**SMALL, "eval_episodes": 2}), "--out", str(sw), "--no-progress"]) == 0
    data = json.loads((sw / "sweep.json").read_text())
    assert set(data["aggregate"]["variants"]) == {"none", "hp"}
    assert data["threshold"] == pytest.approx(max(data["expert_threshold_returns"].values()))
    assert data["periodic_eval_seeds"] == [200_000, 200_001]
    assert main(["sweep", "vs", "--out", str(sw), "--report-only"]) == 0
    md = (sw / "report.md").read_text()
    assert "steps to threshold" in md.lower() and (sw / "figures" / "training_curves.png").exists()
    assert main(["train", "vs", "--variant", "hl", "--steps", "0", "--out", str(tmp_path / "x")]) == 2
    assert "total_timesteps" in capsys.readouterr().err


def test_sweep_on_ray_when_installed(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    from visuomotor.rl.sweep import SweepConfig, run_sweep

    cfg = SweepConfig(variants=["hp"], seeds=[0, 1], total_timesteps=200, train={**SMALL, "eval_episodes": 1}, eval_seeds=[5],
                      backend="ray", workers=2)
    data = run_sweep(cfg, tmp_path, progress=False)
    assert data["aggregate"]["variants"]["hp"]["runs"] == 2
