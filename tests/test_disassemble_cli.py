"""``visuomotor disassemble`` and ``visuomotor bench disassembly`` without physics: listing and planning only, input
validation, and the report writer and the benchmark on runs whose skills are scripted (``runner=``)."""

import json

import pytest

from visuomotor.cli import main
from visuomotor.disassembly.outcome import Outcome
from visuomotor.disassembly.referee import Verdict
from visuomotor.planning.allocation import OPERATOR
from visuomotor.planning.run import DisassembleConfig, disassemble, parse_fault_spec


def fake_runner(pack, setup, cell_state, skill, target, seed, faults, module_states, arm_id=None, skill_config=None):
    """Scripted physics: the first end-plate bolt always collides (the arm is ruled out, the operator takes over),
    an attempt with an active fault fails with ``target_not_found`` (retried), everything else succeeds in 30 s; a
    sorted module goes to ``reuse``."""
    names = faults.names() if hasattr(faults, "names") else list(faults or [])
    meas = {"bin_category": "reuse", "decision": "reuse"} if skill == "sort" else {}
    if target.endswith("end_plate.b01"):
        out = Outcome(skill=skill, target=target, arm=arm_id, success=False, reason="collision", sim_time_s=7.0)
    elif names:
        out = Outcome(skill=skill, target=target, arm=arm_id, success=False, reason="target_not_found",
                      sim_time_s=12.0)
    else:
        out = Outcome(skill=skill, target=target, arm=arm_id, success=True, force_limit_n=40.0, sim_time_s=30.0,
                      measurements=meas)
    return out, Verdict(out.success), None


# ==== listing and planning ========================================================================================
@pytest.mark.parametrize("pack", ["mini_stack", "generic_prismatic"])
def test_list_steps(capsys, pack):
    assert main(["disassemble", "--pack", pack, "--list-steps"]) == 0
    out = capsys.readouterr().out
    assert f"plan of {pack}" in out and "tasks" in out
    assert "planned" in out and "beyond the goal" in out
    assert "electrical test & sort modules" in out
    assert "thesis Table 5.1" in out and "M " in out and "S-At" in out and "At " in out
    lines = [ln for ln in out.splitlines() if ln[:4].strip().isdigit()]
    assert len(lines) == 28  # every row of Table 5.1


def test_list_steps_stacks_repeatable_and_comma_list(capsys):
    assert main(["disassemble", "--stack", "front-left", "--stack", "rear", "--list-steps"]) == 0
    assert "stacks front_lh, rear" in capsys.readouterr().out
    assert main(["disassemble", "--stack", "front-left,front_rh", "--list-steps"]) == 0
    assert "stacks front_lh, front_rh" in capsys.readouterr().out


@pytest.mark.parametrize("pack", ["mini_stack", "generic_prismatic"])
def test_plan_only(tmp_path, capsys, pack):
    out = tmp_path / "o"
    assert main(["disassemble", "--pack", pack, "--setup", "1", "--plan-only", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "planned makespan" in text and "single arm" in text and "planning time" in text
    plan = json.loads((out / "plan.json").read_text())
    assert plan["summary"]["pack"] == pack
    assert len(plan["tasks"]) == plan["summary"]["tasks"] > 0
    assert plan["schedule"]["makespan_s"] > 0 and plan["single_arm_schedule"]["makespan_s"] > 0
    assert {s["task"] for s in plan["schedule"]["slots"]} == {t["id"] for t in plan["tasks"]}
    assert sorted(p.name for p in out.iterdir()) == ["command.json", "plan.json"]  # nothing executed


@pytest.mark.parametrize("args, expect", [
    (["--pack", "nope"], ["unknown pack", "leaf2011", "mini_stack", "generic_prismatic"]),
    (["--pack", "mini_stack", "--stack", "front-left"], ["unknown stack", "stack_lh"]),
    (["--stack", "middle"], ["unknown stack", "front_lh", "front_rh", "rear", "front-left"]),
    (["--setup", "9"], ["unknown setup", "setup1", "setup3"]),
    (["--faults", "nope:0.1"], ["unknown fault", "seized_bolt", "pose_error"]),
    (["--faults", "all:2"], ["probability", "[0, 1]"]),
    (["--faults", "all:x"], ["all:P"]),
    (["--operator", "robot"], ["unknown operator", "simulated", "prompt"]),
    (["--param", "module_mass_kg"], ["NAME=NUMBER"]),
    (["--seed", "-1"], ["seed"]),
    (["--retries", "0"], ["retries"]),
])
def test_disassemble_bad_input_exits_2(tmp_path, capsys, args, expect):
    out = tmp_path / "o"
    assert main(["disassemble", *args, "--plan-only", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1, err
    for word in expect:
        assert word in err, (word, err)
    assert not out.exists()


@pytest.mark.parametrize("args, expect", [
    (["--rates", "0,2"], ["[0, 1]"]),
    (["--rates", "a"], ["--rates"]),
    (["--pack", "nope"], ["unknown pack", "leaf2011"]),
    (["--stack", "middle"], ["unknown stack", "front_lh"]),
    (["--setup", "setup9"], ["unknown setup", "setup1"]),
    (["--seeds", "0"], ["seeds"]),
])
def test_bench_disassembly_bad_input_exits_2(tmp_path, capsys, args, expect):
    out = tmp_path / "b"
    assert main(["bench", "disassembly", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    for word in expect:
        assert word in err, (word, err)
    assert not out.exists()


def test_parse_fault_spec_forms():
    from visuomotor.disassembly.faults import FAULTS

    assert parse_fault_spec("all:0.1") == {f: 0.1 for f in FAULTS}
    assert parse_fault_spec("seized_bolt:0.2,pose_error:0.1") == {"seized_bolt": 0.2, "pose_error": 0.1}


# ==== the report of a scripted run ================================================================================
def test_report_of_a_scripted_run(tmp_path):
    from PIL import Image

    from visuomotor.planning.report import executors, read_log, write_report_from_dir

    out = tmp_path / "run"
    lines: list[str] = []
    cfg = DisassembleConfig(pack="mini_stack", faults=parse_fault_spec("all:0.5"), seed=3)
    summary = disassemble(cfg, out, progress=lines.append, runner=fake_runner)
    assert summary["completed"] and summary["steps_done"] == summary["steps_total"] == 16
    assert summary["precedence_violations"] == 0
    assert summary["takeovers_by_cause"].get("collision", 0) >= 1
    assert lines and all(":" in ln for ln in lines)
    for name in ("config.json", "plan.json", "state.json", "log.jsonl", "summary.json", "report.html", "report.md",
                 "figures/gantt.png", "figures/plan_graph.png", "figures/pack_state.png"):
        assert (out / name).is_file(), name
    for name in ("gantt.png", "plan_graph.png", "pack_state.png"):
        w, h = Image.open(out / "figures" / name).size
        assert w > 400 and h > 200, (name, w, h)
    # the Gantt rows: every arm the plan or the run used, and the operator last
    state = json.loads((out / "state.json").read_text())
    plan = json.loads((out / "plan.json").read_text())
    records = read_log(out)
    rows = executors(records, state, plan)
    used = {r["arm"] for r in records if r.get("type") == "attempt" and r.get("arm")}
    planned_arms = {e for e in plan["assign"].values() if e != OPERATOR}
    assert used and used <= set(rows) and planned_arms <= set(rows)
    assert rows[-1] == OPERATOR and rows.count(OPERATOR) == 1
    html = (out / "report.html").read_text()
    assert "executors " + ", ".join(rows) in html
    for word in ("Headline", "Table 5.1 step by step", "electrical test &amp; sort modules", "collision",
                 "Attempt log", "figures/gantt.png", "figures/plan_graph.png", "figures/pack_state.png",
                 "automated share", "precedence violations", "thesis"):
        assert word in html, word
    md = (out / "report.md").read_text()
    assert "| 25 | electrical test & sort modules | S-At |" in md
    # the attempt log lists failures and the operator's takeover after the collision
    assert any(r.get("outcome") == "failure" and r.get("reason") == "collision" for r in records)
    assert any(r.get("executor") == "teleop" and r.get("handed_over_after") == "collision" for r in records)
    # rebuilt from the files alone
    (out / "report.html").unlink()
    assert write_report_from_dir(out).is_file()


# ==== the benchmark on scripted runs ==============================================================================
def test_bench_disassembly_quick_scripted_and_resume(tmp_path):
    from visuomotor.bench.disassembly import run_disassembly_bench

    out = tmp_path / "bench"
    log: list[str] = []
    res = run_disassembly_bench(out, quick=True, progress=False, log=log.append, runner=fake_runner)
    assert res["config"]["pack"] == "mini_stack" and res["config"]["rates"] == [0.0, 0.3]
    assert [r["id"] for r in res["runs"]] == ["0_s0", "0.3_s0"]
    for r in res["runs"]:
        assert r["status"] == "ok", r.get("error")
        assert (out / r["folder"] / "summary.json").is_file() and (out / r["folder"] / "report.html").is_file()
    assert [g["rate"] for g in res["rates"]] == [0.0, 0.3]
    zero = res["rates"][0]
    assert zero["completed"]["k"] == 1 and zero["completed"]["ci95"][0] < 1.0
    ids = {t["id"]: t for t in res["targets"]}
    for tid in ("completion/0", "completion/0.3", "precedence", "automated_share/0", "makespan_ratio/0",
                "makespan_ratio/planned", "planning_s", "replan_s"):
        assert tid in ids, tid
        assert ids[tid]["display"]
    # the scripted collision leaves an At task to the operator at rate 0: the automated-share target is missed
    assert ids["automated_share/0"]["passed"] is False and ids["automated_share/0"]["value"] < 1.0
    assert ids["precedence"]["passed"] is True
    assert ids["completion/0"]["passed"] is True
    html = (out / "report.html").read_text()
    assert "MISS" in html and "PASS" in html and "figures/dis_completion.png" in html
    for name in ("dis_completion.png", "dis_makespan.png", "dis_takeovers.png", "dis_planning_time.png"):
        assert (out / "figures" / name).is_file(), name
    saved = json.loads((out / "results.json").read_text())
    assert saved["targets"] == json.loads(json.dumps(res["targets"]))
    # resume: finished runs are reused, not rerun
    log.clear()
    res2 = run_disassembly_bench(out, quick=True, progress=False, log=log.append, runner=fake_runner, resume=True)
    assert any("resuming: 2 of 2" in m for m in log)
    assert all(r.get("reused") for r in res2["runs"])
    assert [t["passed"] for t in res2["targets"]] == [t["passed"] for t in res["targets"]]


def test_bench_targets_from_synthetic_summaries():
    from visuomotor.bench.disassembly import aggregate, evaluate_targets

    def rec(rate, seed, **kw):
        s = {"completed": True, "automated_share": 1.0, "auto_capable_tasks": 10, "steps_auto": 10,
             "steps_teleop": 2, "steps_total": 12, "retries": 0, "makespan_s": 600.0, "single_arm_makespan_s": 1000.0,
             "makespan_ratio": 0.6, "planned_makespan_ratio": 0.65, "planning_s": 0.2, "replans": 0,
             "replan_s_max": None, "precedence_violations": 0, "takeovers_by_cause": {"M step": 2}}
        s.update(kw)
        return {"id": f"{rate:g}_s{seed}", "rate": rate, "seed": seed, "status": "ok", "summary": s, "wall_s": 1.0}

    runs = [rec(0.0, 0), rec(0.0, 1, makespan_ratio=0.75), rec(0.3, 0, completed=False, precedence_violations=None,
                                                                 replans=3, replan_s_max=1.4)]
    rows = aggregate(runs, [0.0, 0.3])
    assert rows[0]["completed"]["rate"] == 1.0 and rows[1]["completed"]["rate"] == 0.0
    t = {x["id"]: x for x in evaluate_targets(rows, runs)}
    assert t["completion/0"]["passed"] is True and t["completion/0.3"]["passed"] is False
    assert t["automated_share/0"]["passed"] is True
    assert t["makespan_ratio/0"]["passed"] is False and t["makespan_ratio/0"]["value"] == 0.75
    assert t["makespan_ratio/planned"]["passed"] is True
    assert t["planning_s"]["passed"] is True
    assert t["replan_s"]["passed"] is False and "1.400" in t["replan_s"]["display"]
    assert t["precedence"]["passed"] is True and "not checked" in t["precedence"]["display"]
