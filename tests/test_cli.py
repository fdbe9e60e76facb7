import json
import subprocess
import sys

import yaml

from visuomotor.cli import EXAMPLE_SCENARIO, main


def test_example_scenario_is_valid_and_runs(tmp_path, capsys):
    path = tmp_path / "s.yaml"
    assert main(["servo", "--example"]) == 0
    path.write_text(capsys.readouterr().out)
    assert yaml.safe_load(path.read_text()) == yaml.safe_load(EXAMPLE_SCENARIO)
    out = tmp_path / "run"
    code = main(["servo", "--scenario", str(path), "--out", str(out)])
    run = json.loads((out / "run.json").read_text())
    assert code == (0 if run["summary"]["success"] else 1)
    assert run["summary"]["method"] == "hdvs" and run["summary"]["converged"]
    assert (out / "run_errors.png").is_file() and (out / "run_image.png").is_file()


def test_method_override_and_json_scenario(tmp_path):
    sc = {"target": {"tag_size": 0.2}, "initial": {"cMo": [0.0, 0.0, 1.0, 0, 0, 1.0]},
          "desired": {"cdMo": [0, 0, 0.8, 0, 0, 0]}, "max_iterations": 500}
    path = tmp_path / "s.json"
    path.write_text(json.dumps(sc))
    assert main(["servo", "--scenario", str(path), "--method", "pbvs", "--out", str(tmp_path / "o"), "--no-plots"]) == 0
    run = json.loads((tmp_path / "o" / "run.json").read_text())
    assert run["summary"]["method"] == "pbvs" and run["scenario"]["method"] == "pbvs"


def test_bad_scenario_exits_2_with_the_field_named(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text("initial: {cMo: [0, 0, 1, 0, 0, 0]}\ndesired: {cdMo: [0, 0, 0.8, 0, 0, 0]}\ngain: -1\n")
    assert main(["servo", "--scenario", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "gain" in capsys.readouterr().err


def test_help_everywhere():
    for args in (["--help"], ["servo", "--help"], ["bench", "--help"], ["bench", "servo", "--help"]):
        proc = subprocess.run([sys.executable, "-m", "visuomotor.cli", *args], capture_output=True, text=True)
        assert proc.returncode == 0 and "usage" in proc.stdout


def test_bench_round_trip_and_resume(tmp_path):
    out = tmp_path / "bench"
    assert main(["bench", "servo", "--quick", "--suites", "case1", "--out", str(out), "--workers", "1",
                 "--no-progress"]) == 0
    res = json.loads((out / "results.json").read_text())
    assert len(res["records"]) == 19 and (out / "report.html").is_file() and (out / "report.md").is_file()
    assert all(r["joint_limit_violations"] == 0 for r in res["records"])
    lines = (out / "partial.jsonl").read_text().splitlines()
    (out / "partial.jsonl").write_text("\n".join(lines[:5]) + "\n{\"torn")  # interrupted mid-write
    assert main(["bench", "servo", "--quick", "--suites", "case1", "--out", str(out), "--workers", "1",
                 "--no-progress"]) == 0
    res2 = json.loads((out / "results.json").read_text())
    assert [r["id"] for r in res2["records"]] == [r["id"] for r in res["records"]]
    assert [r["iterations"] for r in res2["records"]] == [r["iterations"] for r in res["records"]]


def test_example_scenarios_run(tmp_path):
    from pathlib import Path

    from visuomotor.sim.loop import simulate
    from visuomotor.sim.scenario import load_scenario

    files = sorted((Path(__file__).parent.parent / "examples" / "scenarios").glob("*.yaml"))
    assert len(files) >= 4
    outcomes = {f.stem: simulate(load_scenario(f)).summary for f in files}
    assert outcomes["roll_180_ibvs"]["status"] == "diverged"  # the classic failure, kept visible
    assert outcomes["panda_miscalibrated_hdvs"]["converged"]
    assert outcomes["moving_target_tracking"]["status"] == "tracked"
    assert outcomes["as_coded_preset"]["converged"] and outcomes["as_coded_preset"]["method"] == "hdvs_as_coded"


def test_random_suite_cases_with_both_learned_laws():
    from visuomotor.bench.cases import random_cases, random_nn_cases

    models = {"thesis": "t.npz", "camera": "c.npz", "camera30": "c30.npz"}
    full = random_cases(True, models)
    learned = random_nn_cases(True, models)
    labels = {c.label for c in learned}
    assert labels == {"hdvs_nn", "hdvs_nn_zeroed", "hdvs_nn_camera", "hdvs_nn_camera30"}
    assert {c.id for c in learned} <= {c.id for c in full}  # random includes random_nn's cases (deduplicated)
    cam = next(c for c in learned if c.label == "hdvs_nn_camera")
    assert cam.scenario["hdvs_nn"] == {"model": "c.npz", "zero_at_goal": True}
    assert {c.label for c in random_cases(True, "t.npz")} >= {"hdvs_nn", "hdvs_nn_zeroed"}  # a single file: thesis


def test_bench_learned_laws_suite(tmp_path):
    out = tmp_path / "bench"
    assert main(["bench", "servo", "--quick", "--suites", "random_nn", "--out", str(out), "--no-progress"]) == 0
    res = json.loads((out / "results.json").read_text())
    by = {}
    for r in res["records"]:
        by.setdefault(r["method"], []).append(r)
    assert set(by) == {"hdvs_nn", "hdvs_nn_zeroed", "hdvs_nn_camera", "hdvs_nn_camera30"} and len(by["hdvs_nn_camera"]) == 4 * 24
    # the zeroed networks reach the goal from most starts; the raw network settles off the goal
    for label in ("hdvs_nn_zeroed", "hdvs_nn_camera", "hdvs_nn_camera30"):
        assert sum(r["success"] for r in by[label]) >= 0.8 * len(by[label])
    assert sum(r["success"] for r in by["hdvs_nn"]) < 0.2 * len(by["hdvs_nn"])
    assert "camera premise" in (out / "report.md").read_text()
