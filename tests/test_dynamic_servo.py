"""Visual servoing with the camera arm in MuJoCo dynamics (``visuomotor servo --backend mujoco``)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from visuomotor.sim.scenario import ScenarioError, scenario_from_dict

pytest.importorskip("mujoco")

from visuomotor.sim.dynamic_loop import DynamicSimulation, physics_substeps, simulate_dynamic  # noqa: E402

CAMERA = {"px": 554.256, "py": 554.256, "u0": 320.0, "v0": 240.0, "width": 640, "height": 480}


def _scenario(**over):
    """A calibrated Panda looking at a 12 cm tag 0.45 m away, goal 0.4 m straight above it; projected corners."""
    sc = {
        "camera": CAMERA, "target": {"tag_size": 0.12}, "robot": "panda", "method": "hdvs",
        "initial": {"cMo": [0.05, -0.03, 0.45, 0.1, -0.1, 0.3]}, "desired": {"cdMo": [0.0, 0.0, 0.4, 0.0, 0.0, 0.0]},
        "max_iterations": 400, "dynamics": {"detection": "projected", "latency_frames": 1},
    }
    sc.update(over)
    return sc


def test_calibrated_panda_converges_within_its_limits():
    res = simulate_dynamic(scenario_from_dict(_scenario()))
    s = res.summary
    assert s["status"] == "converged" and s["success"]
    assert s["final_position_error_m"] < 5e-3 and s["final_orientation_error_deg"] < 1.0
    assert s["backend"] == "mujoco" and s["latency_frames"] == 1 and s["detection"] == "projected"
    n, h = physics_substeps(0.025, 0.002)
    assert (n, h) == (13, 0.025 / 13) and s["physics_dt"] == pytest.approx(h) and s["physics_substeps"] == 13
    # the limit monitor: no torque saturation, no joint beyond its range or speed limit
    assert s["torque_saturation_steps"] == 0 and s["joint_range_violation_steps"] == 0
    assert s["joint_speed_violation_steps"] == 0 and s["joint_limit_violations"] == 0
    assert 0.0 < s["peak_torque_ratio"] < 1.0 and s["peak_speed_ratio"] < 1.0
    assert s["limit_monitor"]["steps"] == 13 * s["iterations"]
    assert s["real_time_factor"] > 0.0
    # the simulated arm lags its reference but tracks it; joints stay inside the range
    robot = DynamicSimulation(scenario_from_dict(_scenario())).robot
    assert np.all(res.q >= robot.q_min) and np.all(res.q <= robot.q_max)
    assert np.abs(res.q - res.q_ref).max() < 0.05
    assert res.to_dict().keys() == {"scenario", "summary", "iterations", "desired_pixels"}


def test_same_run_twice_is_identical():
    sim = DynamicSimulation(scenario_from_dict(_scenario(max_iterations=30, noise={"pixel_std": 0.5})))
    a, b = sim.run(), sim.run()
    assert np.array_equal(a.q, b.q) and np.array_equal(a.error, b.error, equal_nan=True)


def _overshoot(res) -> float:
    """How far the mean x feature error went past zero, against its start (a lateral-offset start)."""
    ex = res.error[:, 0::2].mean(axis=1)
    return float(max(0.0, -np.nanmin(ex * np.sign(ex[0]))))


def test_latency_delays_the_first_commands_and_adds_overshoot():
    # lateral offset, PBVS with a constant gain of 8/s: λ·dt = 0.2 gives e_{k+1} = e_k − 0.2·e_{k−L}, monotone
    # for L = 0 and oscillatory with an overshoot that grows with L — the arm's own tracking lag only adds to it
    runs = {}
    for L in (0, 2, 4):
        sc = _scenario(method="pbvs", gain=8.0, initial={"cMo": [0.06, 0.0, 0.4, 0.0, 0.0, 0.0]},
                       max_iterations=200)
        runs[L] = simulate_dynamic(scenario_from_dict(sc), latency_frames=L)
        assert runs[L].summary["status"] == "converged" and runs[L].summary["latency_frames"] == L
    for L in (2, 4):
        r = runs[L]
        assert np.all(r.twist[:L] == 0.0) and np.all(r.qd[:L] == 0.0)  # nothing has arrived yet: the arm holds
        assert np.abs(r.wMc[: L + 1, :3, 3] - r.wMc[0, :3, 3]).max() < 1e-6
        # the first command comes from the same (start) frame as without latency
        assert np.allclose(r.twist[L], runs[0].twist[0], atol=1e-12) and np.abs(r.twist[L]).max() > 0.1
    over = {L: _overshoot(r) for L, r in runs.items()}
    assert over[0] < 1e-3 < over[2] < over[4]


def test_rendered_detection_runs_a_few_iterations():
    sc = _scenario(max_iterations=4, dynamics={"detection": "rendered", "latency_frames": 0})
    res = simulate_dynamic(scenario_from_dict(sc))
    s = res.summary
    assert s["status"] == "max_iterations" and s["iterations"] == 4 and s["detection"] == "rendered"
    assert s["detection_rate"] == 1.0 and s["render_ms"] > 0 and s["detect_ms"] > 0
    assert np.abs(res.pixels - res.true_pixels).max() < 1.5  # detected corners ≈ projected ones
    assert np.abs(res.twist[0]).max() > 0.0 and res.error_sq[-1] < res.error_sq[0]


@pytest.mark.parametrize("dynamics, field, accepted", [
    ({"latency_frames": 11}, "dynamics.latency_frames", "[0, 10]"),
    ({"latency_frames": -1}, "dynamics.latency_frames", "[0, 10]"),
    ({"physics_dt": 0.02}, "dynamics.physics_dt", "[0.0005, 0.01]"),
    ({"physics_dt": 1e-4}, "dynamics.physics_dt", "[0.0005, 0.01]"),
    ({"joint_stiffness_scale": 20}, "dynamics.joint_stiffness_scale", "[0.1, 10]"),
    ({"detection": "raytraced"}, "dynamics.detection", "rendered"),
    ({"latency": 1}, "dynamics.latency", "extra"),
])
def test_invalid_dynamics_values_name_the_field(dynamics, field, accepted):
    with pytest.raises(ScenarioError, match=field) as err:
        scenario_from_dict(_scenario(dynamics=dynamics))
    assert accepted.lower() in str(err.value).lower()


def test_backend_requirements_are_explicit():
    with pytest.raises(ScenarioError, match="needs robot"):
        DynamicSimulation(scenario_from_dict(_scenario(robot=None)))
    pts = [[-0.06, -0.06, 0.0], [0.06, -0.06, 0.0], [0.06, 0.06, 0.0], [-0.06, 0.06, 0.0]]
    with pytest.raises(ScenarioError, match="target.tag_size"):
        DynamicSimulation(scenario_from_dict(_scenario(target={"points": pts}, dynamics={"detection": "rendered"})))
    with pytest.raises(ScenarioError, match=r"latency_frames.*\[0, 10\]"):
        DynamicSimulation(scenario_from_dict(_scenario()), latency_frames=12)


def test_kinematic_loop_ignores_the_dynamics_block():
    from visuomotor.sim.loop import simulate

    base = _scenario(max_iterations=60)
    a = simulate(scenario_from_dict(base))
    b = simulate(scenario_from_dict({k: v for k, v in base.items() if k != "dynamics"}))
    assert np.array_equal(a.q, b.q) and a.summary["iterations"] == b.summary["iterations"]


def test_cli_backend_mujoco(tmp_path, capsys):
    from visuomotor.cli import main

    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(_scenario(max_iterations=300)))
    out = tmp_path / "run"
    assert main(["servo", "--scenario", str(path), "--backend", "mujoco", "--latency", "0", "--out", str(out),
                 "--no-plots"]) == 0
    assert "mujoco backend: latency 0" in capsys.readouterr().out
    run = json.loads((out / "run.json").read_text())
    s = run["summary"]
    assert s["backend"] == "mujoco" and s["latency_frames"] == 0 and s["converged"]
    assert s["torque_saturation_steps"] == 0 and s["real_time_factor"] > 0
    # same run.json schema as the kinematic backend
    kin = tmp_path / "kin"
    assert main(["servo", "--scenario", str(path), "--out", str(kin), "--no-plots"]) == 0
    run_k = json.loads((kin / "run.json").read_text())
    assert run_k["summary"]["backend"] == "kinematic"
    assert run.keys() == run_k.keys() and run["iterations"].keys() == run_k["iterations"].keys()
    assert set(run_k["summary"]) <= set(s)


def test_cli_backend_mujoco_errors_exit_2(tmp_path, capsys):
    from visuomotor.cli import main

    path = tmp_path / "free.yaml"
    path.write_text(yaml.safe_dump(_scenario(robot=None)))
    assert main(["servo", "--scenario", str(path), "--backend", "mujoco", "--out", str(tmp_path / "o")]) == 2
    assert "mujoco backend needs robot" in capsys.readouterr().err
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(_scenario()))
    assert main(["servo", "--scenario", str(path), "--latency", "1", "--out", str(tmp_path / "o")]) == 2
    assert "--latency needs --backend mujoco" in capsys.readouterr().err
    assert main(["servo", "--scenario", str(path), "--backend", "mujoco", "--latency", "11",
                 "--out", str(tmp_path / "o")]) == 2
    assert "[0, 10]" in capsys.readouterr().err


def test_dynamic_case1_quick_results_and_blocks(tmp_path):
    from visuomotor.bench.dynamic_servo import dynamic_case1_blocks, run_dynamic_case1
    from visuomotor.reporting import Image, Para, Table, render_markdown

    res = run_dynamic_case1(tmp_path, quick=True, progress=False)
    assert json.loads((tmp_path / "dynamic_case1.json").read_text())["config"] == res["config"]
    assert res["config"]["detection"] == "projected" and res["config"]["latencies"] == [0, 2]
    recs = res["records"]
    assert len(recs) == 2 * 3 and {r["backend"] for r in recs} == {"kinematic", "mujoco"}
    for r in recs:
        assert {"success", "status", "iterations", "final_error", "final_position_error_m", "peak_torque_ratio",
                "limit_violations", "real_time_factor", "curve"} <= set(r)
        assert len(r["curve"]["t"]) == len(r["curve"]["error_sq"]) >= 2
    assert all(r["peak_torque_ratio"] > 0 for r in recs if r["backend"] == "mujoco")
    blocks = dynamic_case1_blocks(res, tmp_path)
    table = next(b for b in blocks if isinstance(b, Table))
    assert table.columns == ["scenario", "method", "kinematic", "latency 0", "latency 2"] and len(table.rows) == 2
    image = next(b for b in blocks if isinstance(b, Image))
    assert (tmp_path / image.src).is_file()
    claims = [b for b in blocks if isinstance(b, Para) and "reproduced" in b.text]
    assert len(claims) == len(res["claims"]) == 2  # the PBVS claim (its scenario) and the HDVS one
    assert "dynamic_case1_errors.png" in render_markdown(blocks)


@pytest.mark.parametrize("robot", ["iiwa", "ur10e"])
def test_other_arms_converge_in_dynamics(robot):
    s = simulate_dynamic(scenario_from_dict(_scenario(robot=robot))).summary
    assert s["status"] == "converged" and s["torque_saturation_steps"] == 0
    assert s["joint_range_violation_steps"] == 0 and s["joint_speed_violation_steps"] == 0
