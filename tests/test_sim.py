import numpy as np
import pytest

from visuomotor.sim.loop import Simulation, simulate
from visuomotor.sim.scenario import ScenarioError, load_scenario, scenario_from_dict

BASE = {"target": {"tag_size": 0.2}, "initial": {"cMo": [0.05, -0.03, 0.9, 0.1, -0.15, 0.6]},
        "desired": {"cdMo": [0, 0, 0.7, 0, 0, 0]}}


def test_scenario_validation_names_fields():
    with pytest.raises(ScenarioError, match="foo: Extra inputs"):
        scenario_from_dict({**BASE, "foo": 1})
    with pytest.raises(ScenarioError, match=r"dt: Input should be greater than 0"):
        scenario_from_dict({**BASE, "dt": -0.1})
    with pytest.raises(ScenarioError, match="initial.cMo"):
        scenario_from_dict({**BASE, "initial": {"cMo": [0, 0, 1]}})
    with pytest.raises(ScenarioError, match="method must be one of"):
        scenario_from_dict({**BASE, "method": "magic"})
    with pytest.raises(ScenarioError, match="preset must be one of"):
        scenario_from_dict({**BASE, "preset": "fastest"})
    with pytest.raises(ScenarioError, match="either believed_camera or miscalibration"):
        scenario_from_dict({**BASE, "believed_camera": {"px": 700}, "miscalibration": {"fraction": 0.1}})
    with pytest.raises(ScenarioError, match="camera.px"):
        scenario_from_dict({**BASE, "camera": {"px": 0}})
    with pytest.raises(ScenarioError, match="noise.pixel_std"):
        scenario_from_dict({**BASE, "noise": {"pixel_std": 100}})
    with pytest.raises(ValueError, match="behind the camera"):
        Simulation(scenario_from_dict({**BASE, "desired": {"cdMo": [0, 0, -0.5, 0, 0, 0]}}))
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario("/nonexistent.yaml")


def test_presets_fill_defaults_under_given_keys():
    s = scenario_from_dict({**BASE, "preset": "as_coded", "robot": "panda", "method": "hdvs", "dt": 0.01})
    assert s.method == "hdvs_as_coded" and s.continuous_start == 4.0 and s.dt == 0.01
    assert s.robot is not None and s.robot.dls.mode == "none" and not s.robot.null_space.enabled
    t = scenario_from_dict({**BASE, "preset": "thesis"})
    assert t.gain_norm == "l2_e" and t.robot is None
    d = scenario_from_dict(BASE)
    assert d.gain.at_zero == 4.0 and d.dt == 0.025 and d.gain_norm == "inf_of_Lpinv_e"  # type: ignore[union-attr]


def test_runs_are_deterministic_per_seed():
    sc = scenario_from_dict({**BASE, "noise": {"pixel_std": 1.0}, "seed": 3})
    a, b = simulate(sc), simulate(sc)
    assert np.array_equal(a.error, b.error) and a.summary["iterations"] == b.summary["iterations"]
    c = simulate(scenario_from_dict({**BASE, "noise": {"pixel_std": 1.0}, "seed": 4}))
    assert not np.array_equal(a.error[1:5], c.error[1:5])


def test_teach_mode_reaches_the_true_goal_despite_miscalibration():
    for method in ("ibvs", "pbvs", "hdvs"):
        r = simulate(scenario_from_dict({**BASE, "method": method, "miscalibration": {"fraction": 0.2},
                                         "stop": {"error_sq_below": 1e-10}, "max_iterations": 3000}))
        assert r.summary["converged"], method
        assert r.summary["final_position_error_m"] < 1e-3, method


def test_model_mode_with_miscalibration_misses_the_true_goal():
    r = simulate(scenario_from_dict({**BASE, "desired": {"cdMo": [0, 0, 0.7, 0, 0, 0], "mode": "model"},
                                     "miscalibration": {"fraction": 0.2}, "method": "pbvs"}))
    assert r.summary["converged"]
    assert r.summary["final_position_error_m"] > 0.05  # the believed goal is not the true one


def test_features_leaving_the_image_give_zero_twist_and_are_reported():
    r = simulate(scenario_from_dict({
        "camera": {"px": 600, "py": 600}, "target": {"tag_size": 0.12}, "method": "pbvs", "preset": "visp_parity",
        "initial": {"cMo": [-0.249, -0.158, 1.441, -1.093, -0.871, -0.415]}, "desired": {"cdMo": [0, 0, 0.6, 0, 0, 0]},
        "max_lost_steps": 5,
    }))
    assert r.summary["status"] == "features_lost" and r.summary["lost_steps"] == 5
    assert r.summary["fov_fraction"] < 1.0
    assert np.allclose(r.twist[~r.visible], 0.0)


def test_robot_run_respects_limits_and_records_manipulability():
    r = simulate(scenario_from_dict({**BASE, "robot": {"name": "panda", "null_space": {"gain": 10.0}},
                                     "method": "hdvs", "miscalibration": {"fraction": 0.2}}))
    s = r.summary
    assert s["converged"] and s["joint_limit_violations"] == 0
    assert 0.0 < s["manipulability_min"] <= s["manipulability_mean"]
    assert s["null_space_leakage_max"] < 1e-9
    assert r.q is not None and r.q.shape[1] == 7


@pytest.mark.parametrize("robot", ["iiwa", "ur10e"])
def test_other_robots_servo(robot):
    r = simulate(scenario_from_dict({**BASE, "robot": robot, "method": "hdvs"}))
    assert r.summary["converged"] and r.summary["joint_limit_violations"] == 0


def test_moving_targets_are_tracked():
    traj = simulate(scenario_from_dict({
        **BASE, "initial": {"cMo": [0, 0, 0.7, 0, 0, 0]}, "max_iterations": 300,
        "target": {"tag_size": 0.2, "motion": {"type": "trajectory", "amplitude": [0.05, 0.05, 0.0, 0, 0, 0.2],
                                               "frequency": 0.2}},
    }))
    assert traj.summary["status"] == "tracked" and traj.summary["fov_fraction"] == 1.0
    arm = simulate(scenario_from_dict({
        **BASE, "robot": "panda", "initial": {"cMo": [0, 0, 0.7, 0, 0, 0]}, "max_iterations": 300,
        "target": {"tag_size": 0.2, "motion": {"type": "second_arm", "frequency": 0.1}},
    }))
    assert arm.summary["status"] == "tracked" and arm.summary["joint_limit_violations"] == 0
    assert arm.summary["rmse_image"] < 0.05


def test_run_json_schema():
    r = simulate(scenario_from_dict({**BASE, "max_iterations": 50}))
    d = r.to_dict()
    assert {"converged", "iterations", "final_error"} <= set(d["summary"])
    it = d["iterations"]
    n = r.summary["iterations"] + 1
    assert len(it["error"]) == n and np.asarray(it["camera_pose_wMc"]).shape == (n, 6)


def test_desired_features_as_a_teach_image():
    from visuomotor.camera import PinholeCamera
    from visuomotor.spatial import pose_from_vector

    cam = PinholeCamera(800, 800, 320, 240)
    h = 0.1
    P = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]])
    T = pose_from_vector([0.02, -0.01, 0.7, 0.0, 0.1, 0.2])
    uv, _ = cam.project(P @ T[:3, :3].T + T[:3, 3])
    r = simulate(scenario_from_dict({**BASE, "desired": {"features": uv.tolist()}, "miscalibration": {"fraction": 0.1},
                                     "stop": {"error_sq_below": 1e-10}, "max_iterations": 3000}))
    assert r.summary["converged"] and r.summary["final_position_error_m"] < 1e-3
    with pytest.raises(ScenarioError, match="exactly one of cdMo"):
        scenario_from_dict({**BASE, "desired": {"cdMo": [0, 0, 1, 0, 0, 0], "features": uv.tolist()}})
    with pytest.raises(ScenarioError, match="one \\[u, v\\] per target point"):
        scenario_from_dict({**BASE, "desired": {"features": uv[:3].tolist()}})


def test_true_pose_error_metric_matches_direct_computation():
    from visuomotor.spatial import inverse, pose_from_vector, thetau_from_rotation

    r = simulate(scenario_from_dict({**BASE, "desired": {"cdMo": [0.02, -0.01, 0.7, 0.0, 0.1, 0.2]},
                                     "max_iterations": 40}))
    cdMo = pose_from_vector([0.02, -0.01, 0.7, 0.0, 0.1, 0.2])
    cdMc = cdMo @ inverse(r.cMo[-1])
    assert np.isclose(r.summary["final_position_error_m"], np.linalg.norm(cdMc[:3, 3]))
    assert np.isclose(r.summary["final_orientation_error_deg"],
                      np.degrees(np.linalg.norm(thetau_from_rotation(cdMc[:3, :3]))), atol=1e-6)


def test_guarded_goal_metrics_and_repeatable_runs():
    """Regressions: the π-twin goal is used by the metrics; a Simulation can be run twice identically."""
    sq = [[-0.1, -0.1, 0], [0.1, -0.1, 0], [0.1, 0.1, 0], [-0.1, 0.1, 0]]
    sim = Simulation(scenario_from_dict({
        "preset": "visp_parity", "target": {"points": sq}, "method": "pbvs", "symmetric_goal_guard": True,
        "initial": {"cMo": [0, 0, 1.0, 0, 0, float(np.deg2rad(170))]}, "desired": {"cdMo": [0, 0, 1.0, 0, 0, 0]},
    }))
    a, b = sim.run(), sim.run()
    assert a.summary["guard_flipped"] and a.summary["converged"]
    assert a.summary["final_orientation_error_deg"] < 5.0 and a.summary["final_pixel_error"] < 3.0  # not ~178°
    assert {k: v for k, v in a.summary.items() if k != "step_time_us"} == {
        k: v for k, v in b.summary.items() if k != "step_time_us"
    }


def test_max_iterations_counts_applied_updates_and_records_the_final_state():
    r = simulate(scenario_from_dict({**BASE, "robot": "panda", "max_iterations": 5}))
    assert r.summary["status"] == "max_iterations" and r.summary["iterations"] == 5
    assert r.error.shape[0] == 6 and np.allclose(r.twist[-1], 0.0) and np.isnan(r.step_time_us[-1])
    sim = Simulation(r.scenario)
    assert np.allclose(sim.robot.fk(r.q[-1]) @ sim.eMc, r.wMc[-1])
    assert np.isclose(r.manipulability[-1], sim.robot.manipulability(r.q[-1]))


def test_bad_starts_and_targets_raise_naming_the_field():
    with pytest.raises(ValueError, match="initial.cMo"):
        Simulation(scenario_from_dict({**BASE, "initial": {"cMo": [0, 0, -1.0, 0, 0, 0]}}))
    with pytest.raises(ValueError, match="initial.cMo"):
        Simulation(scenario_from_dict({**BASE, "initial": {"cMo": [2.0, 0, 1.0, 0, 0, 0]}}))
    with pytest.raises(ScenarioError, match="target.points"):
        scenario_from_dict({**BASE, "target": {"points": [[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]]}})
    with pytest.raises(ScenarioError, match="target.points"):
        scenario_from_dict({**BASE, "target": {"points": [[0, 0, 0], [0.1, 0, 0], [0.2, 0, 0], [0.3, 0, 0]]}})
    with pytest.raises(ScenarioError, match="amplitude"):
        scenario_from_dict({**BASE, "target": {"tag_size": 0.2, "motion": {"type": "trajectory",
                                                                            "amplitude": [float("nan")] * 6}}})
    with pytest.raises(ScenarioError, match="signs"):
        scenario_from_dict({**BASE, "miscalibration": {"fraction": 0.1, "signs": [float("nan"), 0, 0, 0]}})
    with pytest.raises(ScenarioError, match="u0"):
        scenario_from_dict({**BASE, "camera": {"u0": 5000}})


def test_off_centre_target_points():
    """A tilted target whose object origin is behind the camera while all its points are in front."""
    from visuomotor.spatial import pose_from_vector, pose_to_vector

    pts = [[1.0, 1.0, 0], [1.1, 1.0, 0], [1.1, 1.1, 0], [1.0, 1.1, 0]]

    def pose(tilt: float, depth: float) -> list[float]:
        T = pose_from_vector([0, 0, depth, 0, tilt, 0]) @ pose_from_vector([-1.05, -1.05, 0, 0, 0, 0])
        return pose_to_vector(T).tolist()

    start, goal = pose(-0.6, 0.5), pose(-0.3, 0.4)
    assert pose_from_vector(start)[2, 3] < 0  # the origin is behind the camera
    r = simulate(scenario_from_dict({"target": {"points": pts}, "initial": {"cMo": start}, "desired": {"cdMo": goal}}))
    assert r.summary["converged"]


def test_atomic_json_writes_nan_as_null(tmp_path):
    import json

    from visuomotor.io import write_json_atomic

    p = write_json_atomic(tmp_path / "a" / "r.json", {"x": np.array([1.0, np.nan]), "k": np.int64(3), "b": np.bool_(True)})
    assert json.loads(p.read_text()) == {"x": [1.0, None], "k": 3, "b": True}
    assert not list((tmp_path / "a").glob("*.tmp"))
