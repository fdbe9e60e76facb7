"""Fault injection in the servo loops and the loop's reactions (visuomotor.sim.faults)."""

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from visuomotor.sim.faults import FaultSpec, MeasurementScreen, reorder_corners, schedule
from visuomotor.sim.loop import simulate
from visuomotor.sim.scenario import ScenarioError, scenario_from_dict

PANDA = {"target": {"tag_size": 0.2}, "initial": {"cMo": [0.05, -0.03, 0.9, 0.1, -0.15, 0.6]},
         "desired": {"cdMo": [0, 0, 0.7, 0, 0, 0]}, "robot": "panda", "method": "hdvs", "noise": {"pixel_std": 0.3},
         "max_iterations": 400}


def _run(*events, **extra):
    faults = {"events": list(events), **extra.pop("faults", {})}
    return simulate(scenario_from_dict({**PANDA, **extra, "faults": faults}))


def test_schedule_covers_each_episode_and_is_seeded():
    spec = FaultSpec(kind="dropped_frame", at=[2, 10], duration_steps=3)
    a = schedule(spec, 20, np.random.default_rng(0))
    assert np.flatnonzero(a).tolist() == [2, 3, 4, 10, 11, 12]
    r = FaultSpec(kind="dropped_frame", rate=0.1)
    assert (schedule(r, 500, np.random.default_rng(1)) == schedule(r, 500, np.random.default_rng(1))).all()
    assert 20 < schedule(r, 500, np.random.default_rng(1)).sum() < 80
    with pytest.raises(ValueError, match="needs a rate"):
        FaultSpec(kind="nan_corners")


def test_a_clean_run_is_unchanged_by_an_empty_faults_block():
    clean = simulate(scenario_from_dict(PANDA))
    empty = simulate(scenario_from_dict({**PANDA, "faults": {"events": []}}))
    assert np.array_equal(clean.twist, empty.twist)
    assert empty.summary["faults"] == {"injected": {}, "reactions": {}, "nonfinite_commands": 0}
    idle = _run({"kind": "corner_order", "at": [10_000]})  # the screen runs, nothing is injected
    assert np.array_equal(clean.twist, idle.twist) and idle.summary["faults"]["reactions"] == {}


@pytest.mark.parametrize("kind, reason", [("dropped_frame", "no_frame"), ("nan_corners", "non_finite_corners"),
                                          ("missing_corners", "wrong_corner_count")])
def test_a_missing_or_broken_measurement_is_held_with_zero_twist(kind, reason):
    r = _run({"kind": kind, "at": [5], "duration_steps": 4, "corners": 2})
    s = r.summary
    assert s["faults"]["injected"] == {kind: 4} and s["faults"]["reactions"] == {reason: 4}
    assert np.allclose(r.twist[5:9], 0.0) and not np.allclose(r.twist[9], 0.0)
    assert s["converged"] and s["joint_limit_violations"] == 0 and np.isfinite(r.qd).all()


def test_a_wrong_corner_order_is_restored_and_the_run_is_the_clean_one():
    clean = simulate(scenario_from_dict(PANDA))
    r = _run({"kind": "corner_order", "at": [3, 40], "duration_steps": 5})
    assert r.summary["faults"]["reactions"] == {"reordered": 10}
    assert np.array_equal(r.twist, clean.twist) and r.summary["iterations"] == clean.summary["iterations"]


def test_reorder_corners_picks_the_cyclic_shift_nearest_the_last_corners():
    prev = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
    got, moved = reorder_corners(np.roll(prev, 1, axis=0) + 0.3, prev)
    assert moved and np.allclose(got, prev + 0.3)
    same, moved = reorder_corners(prev + 0.3, prev)
    assert not moved and np.allclose(same, prev + 0.3)


def test_a_late_measurement_is_held_unless_it_is_young_enough():
    # steps 10..15 receive the frames of steps 7..12; frames 7-9 are not newer than frame 9, already used
    spike = {"kind": "latency_spike", "at": [10], "duration_steps": 6, "delay_steps": 3}
    late = _run(spike, faults={"max_age_steps": 1})
    assert late.summary["faults"]["reactions"] == {"late_frame": 5, "stale_frame": 1}
    assert np.allclose(late.twist[10:16], 0.0) and not np.allclose(late.twist[16], 0.0)
    ok = _run(spike, faults={"max_age_steps": 3})  # frames 10-12, three periods old, are used
    assert ok.summary["faults"]["reactions"] == {"late_frame": 2, "stale_frame": 1}
    assert np.allclose(ok.twist[10:13], 0.0) and not np.allclose(ok.twist[13:16], 0.0)


def test_a_frozen_camera_is_held_then_ends_the_run_as_camera_frozen():
    short = _run({"kind": "frozen_camera", "at": [5], "duration_steps": 3})
    assert short.summary["faults"]["reactions"] == {"stale_frame": 3} and short.summary["converged"]
    long = _run({"kind": "frozen_camera", "at": [5], "duration_steps": 50}, max_lost_steps=10)
    assert long.summary["status"] == "camera_frozen" and long.summary["iterations"] == 14
    assert long.summary["faults"]["reactions"] == {"stale_frame": 10}


def test_a_stuck_joint_is_detected_from_the_encoders_and_ends_the_run():
    r = _run({"kind": "joint_stuck", "at": [5], "duration_steps": 1000, "joint": 3})
    s = r.summary
    assert s["status"] == "joint_fault" and s["faults"]["reactions"] == {"joint_fault": 1}
    assert s["iterations"] == 7  # three periods off the commanded step (5, 6, 7), then no further command
    assert np.allclose(r.q[6:, 3], r.q[5, 3]) and not np.allclose(r.q[6:, 2], r.q[5, 2])
    with pytest.raises(ValueError, match="joint_stuck joint must be within 0..6"):
        _run({"kind": "joint_stuck", "at": [5], "joint": 9})
    with pytest.raises(ScenarioError, match="joint_stuck needs a robot"):
        scenario_from_dict({**PANDA, "robot": None, "faults": {"events": [{"kind": "joint_stuck", "at": [1]}]}})


def test_a_non_finite_law_output_is_a_numerical_failure(monkeypatch):
    from visuomotor.servo import Servo

    real = Servo.compute

    def broken(self, m, t):
        out = real(self, m, t)
        out.twist = np.full(6, np.nan) if t > 0.2 else out.twist
        return out

    monkeypatch.setattr(Servo, "compute", broken)
    r = _run({"kind": "dropped_frame", "at": [300]}, max_lost_steps=5)
    assert r.summary["status"] == "numerical_failure"
    assert r.summary["faults"]["reactions"]["non_finite_twist"] == 5 and np.isfinite(r.twist).all()


def test_the_screen_never_goes_back_in_time():
    screen = MeasurementScreen(4)
    uv = np.zeros((4, 2))
    assert screen.accept(uv, 3, 3) == (uv, None)
    assert screen.accept(uv, 3, 4) == (None, "stale_frame")
    assert screen.accept(uv, 2, 4) == (None, "late_frame")
    assert screen.reactions == {"stale_frame": 1, "late_frame": 1}


_EVENT = st.fixed_dictionaries({
    "kind": st.sampled_from(["dropped_frame", "nan_corners", "missing_corners", "corner_order", "latency_spike",
                             "frozen_camera", "joint_stuck"]),
    "rate": st.floats(0.01, 0.5), "duration_steps": st.integers(1, 20), "corners": st.integers(1, 4),
    "delay_steps": st.integers(1, 10), "joint": st.integers(0, 6),
})


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(events=st.lists(_EVENT, min_size=1, max_size=4), seed=st.integers(0, 1000),
       method=st.sampled_from(["ibvs", "pbvs", "hdvs", "hvs"]))
def test_no_fault_schedule_gives_a_non_finite_or_out_of_limit_command(events, seed, method):
    r = simulate(scenario_from_dict({**PANDA, "method": method, "max_iterations": 80, "seed": seed,
                                     "faults": {"events": events}}))
    s = r.summary
    assert np.isfinite(r.twist).all() and np.isfinite(r.qd).all() and np.isfinite(r.q).all()
    assert s["joint_limit_violations"] == 0 and s["faults"]["nonfinite_commands"] == 0
    assert s["status"] in ("converged", "max_iterations", "features_lost", "camera_frozen", "perception_late",
                           "joint_fault")


def test_measurement_faults_on_the_mujoco_backend():
    from visuomotor.sim.dynamic_loop import simulate_dynamic

    sc = scenario_from_dict({**PANDA, "max_iterations": 40,
                             "faults": {"events": [{"kind": "dropped_frame", "at": [5], "duration_steps": 3}]}})
    r = simulate_dynamic(sc, 0)
    assert r.summary["faults"]["reactions"] == {"no_frame": 3} and np.allclose(r.twist[5:8], 0.0)
    with pytest.raises(ScenarioError, match="kinematic backend only"):
        simulate_dynamic(scenario_from_dict({**PANDA, "faults": {"events": [{"kind": "joint_stuck", "at": [1]}]}}))


def test_servo_cli_runs_a_faults_block_and_rejects_a_bad_one(tmp_path, capsys):
    import yaml

    from visuomotor.cli import main

    good = tmp_path / "good.yaml"
    good.write_text(yaml.safe_dump({**PANDA, "faults": {"events": [{"kind": "nan_corners", "rate": 0.05}]}}))
    assert main(["servo", "--scenario", str(good), "--out", str(tmp_path / "run"), "--no-plots"]) == 0
    assert "reactions: non_finite_corners" in capsys.readouterr().out
    assert "faults" in json.loads((tmp_path / "run" / "run.json").read_text())["summary"]
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**PANDA, "faults": {"events": [{"kind": "nan_corners", "rate": 2.0}]}}))
    assert main(["servo", "--scenario", str(bad), "--out", str(tmp_path / "bad")]) == 2
    assert "rate" in capsys.readouterr().err


def test_bench_faults_round_trip(tmp_path):
    from visuomotor.cli import main

    assert main(["bench", "faults", "--quick", "--methods", "hdvs", "--workers", "1", "--out", str(tmp_path)]) == 0
    res = json.loads((tmp_path / "results.json").read_text())
    rows = {r["kind"]: r for r in res["rows"]}
    assert set(rows) == {"none", "dropped_frame", "nan_corners", "missing_corners", "corner_order", "latency_spike",
                         "frozen_camera", "joint_stuck", "all"}
    assert rows["none"]["reactions"] == {} and rows["none"]["converged"] == 2
    assert all(r["injected_steps"] and r["reactions"] for k, r in rows.items() if k != "none")
    assert all(t["passed"] for t in res["targets"]) and res["crashed_trials"] == 0
    assert (tmp_path / "report.md").is_file() and (tmp_path / "figures" / "converged.png").is_file()
    assert main(["bench", "faults", "--methods", "bogus", "--out", str(tmp_path)]) == 2


# ------------------------------------------------------------------------------------------- stalls and reach
def test_stall_status_names_why_a_run_no_longer_improves():
    from visuomotor.sim.stall import stall_status

    flat = np.full(101, 0.5) + 1e-4 * np.sin(np.arange(101))
    falling = np.geomspace(0.5, 0.01, 101)
    clamped, free = np.ones(100, bool), np.zeros(100, bool)
    w_ok, w_low = np.full(100, 0.05), np.full(100, 1e-5)
    assert stall_status(flat, clamped, w_ok, 1e-3, 1e-4) == "joint_limit_stall"
    assert stall_status(flat, free, w_low, 1e-3, 1e-4) == "singular"
    assert stall_status(flat, free, w_ok, 1e-3, 1e-4) is None  # a local minimum is not ended early
    assert stall_status(falling, clamped, w_low, 1e-3, 1e-4) is None  # still improving
    assert stall_status(np.full(101, np.nan), clamped, w_ok, 1e-3, 1e-4) is None
    assert stall_status(flat * 1e-2, clamped, w_ok, 1e-3, 1e-4) is None  # held close to the goal: may still converge


# a tag 1.2 m below and 0.3 m beside the camera, to be seen from 0.3 m: beyond the Panda's reach
FAR = {"initial": {"cMo": [0.3, 0.0, 1.2, 0, 0, 0]}, "desired": {"cdMo": [0, 0, 0.3, 0, 0, 0]},
       "max_iterations": 1500, "noise": {"pixel_std": 0.0}}


def _panda(**extra):
    from visuomotor.bench.cases import _panda_base, _with_method

    return scenario_from_dict({**_with_method(_panda_base("far", [0, 0, 0.5, 0, 0, 0]), "hdvs"), **FAR, **extra})


def test_a_run_clamped_at_its_joint_limits_ends_as_joint_limit_stall():
    r = simulate(_panda())
    assert r.summary["status"] == "joint_limit_stall" and r.summary["iterations"] < 600
    assert r.summary["clamped_steps"] >= 90 and r.summary["joint_limit_violations"] == 0
    long = simulate(_panda(stop={"stall_window": 0}))
    assert long.summary["status"] == "max_iterations" and long.summary["iterations"] == 1500
    assert long.summary["final_error"] > 0.5 * r.summary["final_error"]  # running on did not help


def test_a_run_stuck_near_a_singularity_ends_as_singular():
    r = simulate(_panda(initial={"cMo": [0.45, 0.0, 0.9, 0, 0, 0]}, desired={"cdMo": [0, 0, 0.3, 0, 0, 2.5]}))
    assert r.summary["status"] == "singular" and r.summary["manipulability_min"] < 1e-3


def test_the_reachability_pre_check_reports_an_unreachable_goal_before_the_run():
    from visuomotor.sim.loop import Simulation

    sim = Simulation(_panda(stop={"check_reachable": True}))
    assert not sim.goal_reachable()
    r = sim.run()
    assert r.summary["status"] == "unreachable_goal" and r.summary["iterations"] == 0
    near = Simulation(_panda(stop={"check_reachable": True}, initial={"cMo": [0.3, 0.0, 0.9, 0, 0, 0]}))
    assert near.goal_reachable() and near.run().summary["status"] == "converged"


def test_the_mujoco_backend_also_checks_reachability():
    from visuomotor.sim.dynamic_loop import simulate_dynamic

    r = simulate_dynamic(_panda(stop={"check_reachable": True}), 0)
    assert r.summary["status"] == "unreachable_goal" and r.summary["iterations"] == 0


def test_a_run_held_at_a_limit_close_to_its_goal_is_not_ended_as_stalled():
    from visuomotor.bench.cases import CASE1, _panda_base, _with_method

    # thesis case 1, far roll: about 600 iterations clamped near 10x the threshold, then converged
    r = simulate(scenario_from_dict(_with_method(_panda_base("c1", CASE1["c1_far_roll"]), "hdvs")))
    assert r.summary["status"] == "converged" and r.summary["clamped_steps"] > 300
