"""``visuomotor cell`` and ``visuomotor bench cell``: validation, one real round trip, aggregation and resume on
synthetic trial summaries, and a one-trial real benchmark."""

import json
import math

import pytest

from visuomotor.bench import cell as bc
from visuomotor.bench.stats import wilson_interval
from visuomotor.cli import main
from visuomotor.disassembly.faults import APPLICABLE
from visuomotor.disassembly.pack import load_pack
from visuomotor.disassembly.skills import SKILLS
from visuomotor.disassembly.trial import target_pool

SUMMARY_KEYS = {"success", "reason", "message", "sim_time_s", "wall_time_s", "peak_force_n", "force_limit_n",
                "recoveries", "phases", "measurements", "limits", "verdict_success", "verdict_reason",
                "silent_failure", "physics_real_time_factor", "render_ms_per_frame", "faults"}


# ==== cell: listing and validation (no simulation) ================================================================
def test_cell_list(capsys):
    assert main(["cell", "--list"]) == 0
    out = capsys.readouterr().out
    pack = load_pack("leaf2011")
    for skill in SKILLS:
        assert f"  {skill}:" in out and target_pool(pack, skill)[0] in out
        for fault in APPLICABLE.get(skill, ()):
            assert fault in out
    for word in ("leaf2011", "setup1", "setup3", "overview_front", "seized_bolt", "pose_error", "front_lh.m01"):
        assert word in out


@pytest.mark.parametrize("args, expect", [
    (["--pack", "nope", "--skill", "unbolt"], ["unknown pack", "leaf2011"]),
    (["--skill", "nope"], ["unknown skill", "unbolt", "remove_part", "sort"]),
    (["--skill", "unbolt", "--setup", "nope"], ["unknown setup", "setup1", "setup3"]),
    (["--skill", "unbolt", "--target", "nope"], ["unknown pack item", "front_lh.bb03.b01", "front_lh.bb05.b02"]),
    (["--skill", "unbolt", "--target", "front_lh.m01"], ["threaded fastener", "front_lh.bb03.b01"]),
    (["--skill", "sort", "--target", "front_lh.bb03.b01"], ["module", "front_lh.m02"]),
    (["--skill", "unbolt", "--faults", "nope"], ["unknown fault", "seized_bolt", "pose_error"]),
    (["--skill", "unbolt", "--faults", "stuck_part"], ["do not apply", "seized_bolt", "misaligned_bolt"]),
    (["--skill", "unbolt", "--faults", "seized_bolt:1.5"], ["probability"]),
    (["--skill", "unbolt", "--camera", "nope"], ["unknown camera", "overview_front", "ur_wrench/eye"]),
    ([], ["--skill is required", "unbolt"]),
])
def test_cell_bad_input_exits_2_listing_valid_names(tmp_path, capsys, args, expect):
    out = tmp_path / "o"
    assert main(["cell", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    for word in expect:
        assert word in err, (word, err)
    assert not out.exists()  # validated before any simulation or output


# ==== cell: one real trial with video =============================================================================
def test_cell_round_trip_with_video(tmp_path, capsys):
    from PIL import Image

    out = tmp_path / "run"
    code = main(["cell", "--skill", "unbolt", "--seed", "0", "--out", str(out), "--video", "--fps", "1"])
    line = capsys.readouterr().out.strip()
    assert len(line.splitlines()) == 1 and "unbolt" in line and str(out / "run.json") in line
    run = json.loads((out / "run.json").read_text())
    assert set(run) == {"config", "summary", "trace"}
    s = run["summary"]
    assert SUMMARY_KEYS <= set(s)
    # the skills are being developed: assert consistency, not success
    assert code == (0 if s["success"] and s["verdict_success"] else 1)
    assert s["silent_failure"] == (s["success"] and not s["verdict_success"])
    assert run["config"]["skill"] == "unbolt" and run["config"]["setup"] == "setup1"
    assert run["config"]["target"] == target_pool(load_pack("leaf2011"), "unbolt")[0]
    assert run["config"]["video"] and s["render_ms_per_frame"] > 0
    assert isinstance(run["trace"]["t"], list) and len(run["trace"]["t"]) == len(run["trace"]["force"]) > 10
    with Image.open(out / "run.gif") as gif:
        assert gif.n_frames > 3 and gif.size == tuple(run["config"]["video_size"])


# ==== aggregation on synthetic summaries ==========================================================================
def _summary(success=True, verified=None, reason=None, faults=(), sim=10.0, peak=12.0, limit=40.0, rtf=15.0,
             joint_range=0, torque_sat=0, recoveries=()):
    verified = success if verified is None else verified
    return {"success": success, "reason": None if success else reason, "message": "", "sim_time_s": sim,
            "wall_time_s": sim / 5, "peak_force_n": peak, "force_limit_n": limit, "recoveries": list(recoveries),
            "phases": [], "measurements": {}, "verdict_success": verified,
            "verdict_reason": None if verified else "dropped_outside_bin",
            "limits": {"arm_a": {"torque_saturated": torque_sat, "joint_range": joint_range, "joint_speed": 0,
                                 "steps": 100, "max_speed_ratio": 0.3, "max_torque_ratio": 0.5},
                       "arm_b": {"torque_saturated": 0, "joint_range": 0, "joint_speed": 0, "steps": 100,
                                 "max_speed_ratio": 0.0, "max_torque_ratio": 0.1}},
            "silent_failure": bool(success and not verified), "physics_real_time_factor": rtf,
            "render_ms_per_frame": None, "faults": {f: {"factor": 2.0} for f in faults}}


def _rec(skill, cond, seed, summary=None, error=None):
    r = {"id": f"{skill}/{cond}/s{seed}", "key": "k", "skill": skill, "condition": cond, "seed": seed,
         "target": f"t{seed % 2}", "wall_s": 1.0}
    if error:
        r.update(status="error", error=error)
    else:
        r.update(status="ok", summary=summary)
    return r


def _synthetic():
    recs = [_rec("unbolt", "nominal", k, _summary(sim=10.0 + k)) for k in range(9)]
    # a silent failure, above the force limit
    recs.append(_rec("unbolt", "nominal", 9, _summary(success=True, verified=False, peak=45.0, sim=19.0)))
    recs += [_rec("unbolt", "seized_bolt", k, _summary(False, reason="bolt_seized", faults=["seized_bolt"]))
             for k in range(8)]
    recs.append(_rec("unbolt", "seized_bolt", 8, _summary(False, reason="timeout", faults=["seized_bolt"],
                                                            joint_range=3, torque_sat=2)))
    recs.append(_rec("unbolt", "seized_bolt", 9, error="RuntimeError: boom"))
    recs += [_rec("sort", "nominal", k, _summary(rtf=4.0, recoveries=["regrasp"] if k == 0 else ())) for k in range(3)]
    return recs


def test_aggregate_rates_histograms_and_limits():
    groups = bc.aggregate(_synthetic())
    assert [(g["skill"], g["condition"]) for g in groups] == [("unbolt", "nominal"), ("unbolt", "seized_bolt"),
                                                              ("sort", "nominal")]
    nom, seized, sort = groups
    assert nom["n"] == 10 and nom["claimed"]["k"] == 10 and nom["verified"]["k"] == 9
    assert nom["verified"]["ci95"] == pytest.approx(list(wilson_interval(9, 10)))
    assert nom["silent_failures"] == 1 and nom["outcomes"] == {"success": 9, "silent_failure": 1}
    assert nom["handled"] is None
    assert nom["peak_force_n"]["max"] == 45.0 and nom["peak_force_n"]["above_limit"] == 1
    assert nom["peak_force_n"]["max_ratio"] == pytest.approx(45 / 40)
    assert nom["sim_time_s"]["mean"] == pytest.approx(sum(10.0 + k for k in range(10)) / 10)
    assert nom["targets"] == {"t0": 5, "t1": 5}
    assert seized["n"] == 10 and seized["errors"] == 1 and seized["verified"]["k"] == 0
    assert seized["handled"]["k"] == 8 and seized["handled"]["n"] == 10  # timeout and the crash are mishandled
    assert seized["outcomes"] == {"bolt_seized": 8, "timeout": 1, "error": 1}
    assert seized["limits"]["joint_range"] == 3 and seized["limits"]["torque_saturated"] == 2
    assert seized["limits"]["total"] == 5 and seized["limits"]["trials_with_violations"] == 1
    assert seized["limits"]["by_arm"] == {"arm_a": 5}
    assert sort["physics_rtf"]["median"] == 4.0 and sort["trials_with_recovery"] == 1
    assert sort["recoveries"] == {"regrasp": 1}


def test_targets_pass_fail_with_numbers():
    groups = bc.aggregate(_synthetic())
    render = bc.render_speed({"id": "render", "status": "ok", "frames": 50, "video_size": [480, 360],
                              "summary": {"render_ms_per_frame": 20.0, "success": True}})
    assert render["fps"] == pytest.approx(50.0)
    t = {x["id"]: x for x in bc.evaluate_targets(groups, render)}
    assert t["nominal_success/unbolt"]["passed"] is False and t["nominal_success/unbolt"]["value"] == 0.9
    assert "9/10" in t["nominal_success/unbolt"]["display"]
    assert t["nominal_success/sort"]["passed"] is True
    assert t["fault_handled/unbolt/seized_bolt"]["passed"] is False
    assert t["fault_handled/unbolt/seized_bolt"]["value"] == pytest.approx(0.8)
    assert t["silent_failures"]["passed"] is False and t["silent_failures"]["value"] == 1
    assert t["force_limit"]["passed"] is False and t["force_limit"]["value"] == 1
    assert t["joint_torque_limits"]["passed"] is False and t["joint_torque_limits"]["value"] == 5
    # medians of the groups 15, 15, 4 -> 15
    assert t["real_time_factor"]["passed"] is True and t["real_time_factor"]["value"] == pytest.approx(15.0)
    assert t["render_fps"]["passed"] is True
    none = {x["id"]: x for x in bc.evaluate_targets([], None)}
    assert none["render_fps"]["passed"] is None and none["silent_failures"]["passed"] is None


def test_report_from_synthetic_results(tmp_path):
    from visuomotor.bench.cell_report import write_cell_report

    recs = _synthetic()
    groups = bc.aggregate(recs)
    res = {"schema": bc.SCHEMA, "config": {"pack": "leaf2011", "skills": ["unbolt", "sort"], "seeds": 10,
                                           "conditions": {"unbolt": ["nominal", "seized_bolt"], "sort": ["nominal"]}},
           "machine": {}, "wall_time_s": 1.0, "groups": groups, "render": None,
           "targets": bc.evaluate_targets(groups, None), "dynamic_servo": None, "trials": recs}
    html = write_cell_report(tmp_path, res).read_text()
    md = (tmp_path / "report.md").read_text()
    for text in (html, md):
        assert "FAIL" in text and "PASS" in text and "seized_bolt" in text and "RuntimeError: boom" in text
    for name in ("cell_success.png", "cell_outcomes.png", "cell_sim_time.png", "cell_peak_force.png"):
        assert (tmp_path / "figures" / name).stat().st_size > 1000
    assert "could not be drawn" not in md


# ==== checkpoint and resume (fake trials) =========================================================================
def test_checkpoint_torn_line_key_and_errors(tmp_path):
    spec = bc.TrialSpec("unbolt", "nominal", 0, "front_lh.bb03.b01")
    other = bc.TrialSpec("unbolt", "nominal", 1, "front_lh.bb03.b02")
    crashed = bc.TrialSpec("unbolt", "seized_bolt", 0, "front_lh.bb03.b01")
    ck = bc.Checkpoint(tmp_path / "t.jsonl", resume=False)
    ck.append({"id": spec.id, "key": spec.key, "status": "ok", "summary": {"x": math.nan}})
    ck.append({"id": other.id, "key": "stale", "status": "ok"})
    ck.append({"id": crashed.id, "key": crashed.key, "status": "error"})
    ck.close()
    with open(tmp_path / "t.jsonl", "a") as f:
        f.write('{"id": "torn')
    ck = bc.Checkpoint(tmp_path / "t.jsonl", resume=True)
    assert ck.done(spec)["summary"] == {"x": None}  # NaN written as null
    assert ck.done(other) is None  # another configuration under the same id
    assert ck.done(crashed) is None  # crashed trials are rerun
    assert (tmp_path / "t.jsonl").read_text().count("\n") == 3  # the torn line is gone
    ck.close()
    assert bc.Checkpoint(tmp_path / "t.jsonl", resume=False).done(spec) is None
    assert not (tmp_path / "t.jsonl").exists()


def test_bench_resume_skips_done_trials(tmp_path, monkeypatch):
    calls = []

    def fake_run_one(spec, gif=None):
        calls.append(spec.id)
        fault = [] if spec.condition == "nominal" else [spec.condition]
        return {"id": spec.id, "key": spec.key, "skill": spec.skill, "condition": spec.condition,
                "seed": spec.seed, "target": spec.target, "status": "ok", "wall_s": 0.0,
                "summary": _summary(success=not fault, reason="bolt_seized" if fault else None, faults=fault)}

    monkeypatch.setattr(bc, "run_one", fake_run_one)
    kw = dict(skills=["unbolt"], workers=1, render=False, with_dynamic_servo=False, progress=False, log=lambda m: None)
    n_cond = 1 + len(APPLICABLE["unbolt"])
    res = bc.run_cell_bench(tmp_path, seeds=2, **kw)
    assert len(calls) == 2 * n_cond and len(res["trials"]) == 2 * n_cond
    assert [g["condition"] for g in res["groups"]] == ["nominal", *APPLICABLE["unbolt"]]
    pool = target_pool(load_pack("leaf2011"), "unbolt")
    assert [r["target"] for r in res["trials"][:2]] == pool[:2]  # targets cycle through the pool by seed
    calls.clear()
    bc.run_cell_bench(tmp_path, seeds=2, resume=True, **kw)
    assert calls == []
    bc.run_cell_bench(tmp_path, seeds=3, resume=True, **kw)
    assert sorted(calls) == sorted(f"unbolt/{c}/s2" for c in ["nominal", *APPLICABLE["unbolt"]])
    calls.clear()
    res = bc.run_cell_bench(tmp_path, seeds=3, **kw)  # without --resume: start over
    assert len(calls) == 3 * n_cond
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["schema"] == bc.SCHEMA and len(saved["trials"]) == 3 * n_cond
    assert (tmp_path / "report.html").is_file() and (tmp_path / "report.md").is_file()
    assert len((tmp_path / bc.CHECKPOINT).read_text().splitlines()) == 3 * n_cond


def test_pool_runs_in_spawned_workers():
    items = [{"status": "ok", "summary": {"success": k % 2 == 0, "verdict_success": True, "reason": "timeout"}}
             for k in range(4)]
    assert sorted(bc._execute(items, 2, fn=bc.outcome_of)) == ["success", "success", "timeout", "timeout"]


def test_bench_cell_bad_names_exit_2(tmp_path, capsys):
    assert main(["bench", "cell", "--skills", "nope", "--out", str(tmp_path)]) == 2
    assert "unbolt" in capsys.readouterr().err
    assert main(["bench", "cell", "--skills", "unbolt", "--conditions", "stuck_part", "--out", str(tmp_path)]) == 2
    assert "seized_bolt" in capsys.readouterr().err


# ==== a one-trial real benchmark ==================================================================================
def test_bench_cell_one_real_trial(tmp_path, capsys):
    out = tmp_path / "bench"
    assert main(["bench", "cell", "--skills", "unbolt", "--conditions", "nominal", "--seeds", "1", "--workers", "1",
                 "--no-render", "--without-dynamic-servo", "--no-progress", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "[1/1] unbolt/nominal/s0" in printed and "report.html" in printed
    res = json.loads((out / "results.json").read_text())
    assert res["config"]["conditions"] == {"unbolt": ["nominal"]} and len(res["trials"]) == 1
    rec = res["trials"][0]
    assert rec["status"] == "ok", rec.get("traceback")
    assert SUMMARY_KEYS <= set(rec["summary"])
    g = res["groups"][0]
    assert g["n"] == 1 and g["verified"]["k"] == int(bool(rec["summary"]["verdict_success"]))
    assert {t["id"] for t in res["targets"]} >= {"nominal_success/unbolt", "silent_failures", "real_time_factor"}
    assert (out / "report.html").is_file() and (out / "report.md").is_file()
    assert (out / "figures" / "cell_success.png").is_file()


def test_help():
    for args in (["cell", "--help"], ["bench", "cell", "--help"]):
        with pytest.raises(SystemExit) as exc:
            main(args)
        assert exc.value.code == 0
