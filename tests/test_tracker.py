"""The model-based edge tracker (visuomotor.vision.model_tracker) on rendered frames with ground truth."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from visuomotor.perception.sequences import ObjectScene, look_at_object, module_model, perturb, pose_error
from visuomotor.vision.model_tracker import BoxModel, EdgeTracker, coarse_pose_from_box, refine


@pytest.fixture(scope="module")
def scene():
    sc = ObjectScene(module_model())
    yield sc
    sc.close()


@settings(max_examples=40, deadline=None)
@given(v=st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6), p=st.lists(st.floats(-0.1, 0.1), min_size=3,
                                                                                 max_size=3),
       ang=st.floats(0, 2 * np.pi))
def test_point_to_line_residual_jacobian_matches_finite_differences(v, p, ang) -> None:
    """e(v) = nᵀ(x_m − π(exp(v)⁻¹ cMo X)): the tracker's Jacobian −nᵀ L_x is its derivative at v = 0."""
    from visuomotor.features import point_interaction
    from visuomotor.spatial import exp_map, inverse

    cMo = look_at_object(np.array([0.2, -0.1, 0.5]))
    X = np.asarray(p)
    n = np.array([np.cos(ang), np.sin(ang)])
    x_m = np.array([0.01, -0.02])

    def e(twist: np.ndarray) -> float:
        c = inverse(exp_map(twist, 1.0)) @ cMo
        P = c[:3, :3] @ X + c[:3, 3]
        return float(n @ (x_m - P[:2] / P[2]))

    P = cMo[:3, :3] @ X + cMo[:3, 3]
    J = -n @ point_interaction((P[:2] / P[2])[None], np.array([P[2]]))
    d = np.asarray(v) / max(np.linalg.norm(v), 1e-9)
    h = 1e-6
    fd = (e(h * d) - e(-h * d)) / (2 * h)
    assert abs(fd - J @ d) < 1e-5 * max(1.0, abs(fd))


@pytest.mark.parametrize("t_mm,r_deg", [(5, 2), (15, 4)])
def test_the_tracker_recovers_a_known_pose_from_a_perturbed_start(scene, t_mm: float, r_deg: float) -> None:
    cMo = look_at_object(np.array([0.25, -0.2, 0.45]))
    img = scene.render(cMo)
    tr = EdgeTracker(module_model(), scene.K)
    tr.init(perturb(cMo, t_mm / 1000, np.radians(r_deg), np.random.default_rng(0)))
    e0 = pose_error(tr.cMo, cMo)
    for _ in range(4):
        r = tr.track(img)
    e = pose_error(tr.cMo, cMo)
    assert r.ok and r.found > 0.8 * r.sites
    assert e[0] < 0.5e-3 and np.degrees(e[1]) < 0.2, (e0, e)


def test_init_without_clicks_from_a_box_and_an_orientation_prior(scene) -> None:
    """Coarse pose from the detection box and the model (prior 8° off), then refinement: millimetres."""
    from visuomotor.spatial import rotation_from_thetau

    m = module_model()
    cMo = look_at_object(np.array([0.0, -0.4, 0.6]))
    img = scene.render(cMo)
    pts = np.concatenate([m.corners(k) for k in range(len(m.c))]) @ cMo[:3, :3].T + cMo[:3, 3]
    uv = pts[:, :2] / pts[:, 2:3] * scene.f_px + scene.K[:2, 2]
    box = np.r_[uv.min(axis=0), uv.max(axis=0)] + np.array([3.0, -2.0, -3.0, 2.0])
    cRo = cMo[:3, :3] @ rotation_from_thetau(np.array([0.6, -0.8, 0.0]) * np.radians(8))
    c0 = coarse_pose_from_box(box, m, scene.K, cRo)
    assert pose_error(c0, cMo)[0] > 0.005  # really coarse
    r = refine(EdgeTracker(m, scene.K), img, c0)
    e = pose_error(r.cMo, cMo)
    assert r.ok and e[0] < 2e-3 and np.degrees(e[1]) < 0.5, e


def test_a_blank_view_is_a_loss_of_track_not_a_pose(scene) -> None:
    cMo = look_at_object(np.array([0.25, -0.2, 0.45]))
    tr = EdgeTracker(module_model(), scene.K)
    tr.init(cMo)
    blank = np.full((scene.height, scene.width, 3), 90, np.uint8)
    r = tr.track(blank)
    assert not r.ok and np.allclose(r.cMo, cMo)
    with pytest.raises(ValueError, match="init"):
        EdgeTracker(module_model(), scene.K).track(blank)


def test_a_sequence_with_a_full_occlusion_is_lost_then_recovered(tmp_path) -> None:
    from visuomotor.bench.track_report import write_track
    from visuomotor.perception.track_run import TrackScenario, run_sequence

    res = run_sequence(TrackScenario(frames=30, occlusion=(12, 16), seed=1), keep_frames=3)
    s = res["summary"]
    assert s["occluded_lost"] is True and s["recovered_after_frames"] is not None and s["recovered_after_frames"] <= 2
    assert s["median_t_err_mm"] < 2.0 and s["median_r_err_deg"] < 0.5
    assert len(res["overlays"]) == 3
    write_track(tmp_path, res)
    assert (tmp_path / "track.json").is_file() and (tmp_path / "report.html").is_file()


def test_bad_track_scenarios(tmp_path) -> None:
    from visuomotor.cli import main
    from visuomotor.perception.track_run import TrackScenario

    with pytest.raises(ValueError, match="occlusion"):
        TrackScenario(frames=10, occlusion=(5, 20))
    with pytest.raises(ValueError, match="unknown object"):
        TrackScenario(object="flux_capacitor").model()
    p = tmp_path / "bad.yaml"
    p.write_text("frames: 1\n")
    assert main(["track", "--scenario", str(p), "--out", str(tmp_path / "o")]) == 2
    assert main(["track", "--scenario", str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "o")]) == 2
    assert BoxModel.box((0.1, 0.1, 0.1)).corners(0).shape == (8, 3)


@pytest.mark.parametrize("mode", ["klt", "hybrid"])
def test_klt_and_hybrid_modes_track_a_textured_object(mode: str) -> None:
    """KLT points on the printed faces, seeded at the edge-refined pose, follow the orbit; hybrid stacks them with
    the moving edges in one robust update."""
    from visuomotor.perception.track_run import TrackScenario, run_sequence

    s = run_sequence(TrackScenario(frames=30, occlusion=None, texture=True, tracker={"mode": mode}, seed=2))["summary"]
    assert s["lost_visible_frames"] == 0
    assert s["median_t_err_mm"] < 2.0 and s["median_r_err_deg"] < 0.5, s


def test_cli_track_runs_the_example_scenario(tmp_path) -> None:
    """The shipped example, shortened: exit 0 or 1 (targets), never 2; track.json and the report are written."""
    import json

    import yaml

    from visuomotor.cli import main

    from pathlib import Path

    spec = yaml.safe_load((Path(__file__).resolve().parents[1] / "examples" / "track_module.yaml").read_text())
    spec.update(frames=24, occlusion=[10, 14])
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(spec))
    rc = main(["track", "--scenario", str(p), "--out", str(tmp_path / "o"), "--video"])
    assert rc in (0, 1)
    d = json.loads((tmp_path / "o" / "track.json").read_text())
    assert d["scenario"]["tracker"]["mode"] == "hybrid" and len(d["frames"]) == 24
    assert (tmp_path / "o" / "track.gif").is_file() and d["summary"]["median_t_err_mm"] < 2.0


def test_rendered_servo_loop_converges_on_a_tracked_module_without_a_tag() -> None:
    """``render.perception: tracker``: the marker arm holds a module-sized box, the corners come from the tracker."""
    from visuomotor.sim.loop import simulate
    from visuomotor.sim.scenario import ScenarioError, scenario_from_dict

    base = {"camera": {"px": 554.256, "py": 554.256, "u0": 320, "v0": 240}, "robot": "panda",
            "initial": {"cMo": [0.05, -0.03, 0.75, 0.1, -0.1, 0.4]}, "desired": {"cdMo": [0, 0, 0.6, 0, 0, 0]},
            "method": "hdvs", "max_iterations": 600, "render": {"enabled": True, "perception": "tracker"}}
    s = simulate(scenario_from_dict(base)).summary
    assert s["converged"] and s["detection_rate"] == 1.0 and s["final_position_error_m"] < 0.01
    with pytest.raises(ScenarioError, match="takes its target points"):
        scenario_from_dict({**base, "target": {"points": [[-0.1, -0.1, 0], [0.1, -0.1, 0], [0.1, 0.1, 0],
                                                          [-0.1, 0.1, 0]]}})
    with pytest.raises(ScenarioError, match="object_size_m"):
        scenario_from_dict({**base, "render": {"enabled": True, "perception": "tracker",
                                               "object_size_m": [0.3, 0.2, -1.0]}})


def test_cli_bench_tracked_servo_round_trip(tmp_path) -> None:
    import json

    from visuomotor.cli import main

    assert main(["bench", "tracked-servo", "--starts", "0", "--out", str(tmp_path)]) == 2
    assert main(["bench", "tracked-servo", "--starts", "1", "--out", str(tmp_path)]) in (0, 1)
    d = json.loads((tmp_path / "results.json").read_text())
    assert len(d["runs"]) == 3 and {r["method"] for r in d["rows"]} == {"ibvs_current", "pbvs", "hdvs"}
    assert (tmp_path / "report.html").is_file()
