"""Disassembly planning and execution: plan generation, scheduling, symbolic re-planning, the behaviour tree's
fallback semantics, resume, and one end-to-end run in the simulated cell on a two-module pack."""

from __future__ import annotations

import io
import json
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from visuomotor.disassembly.outcome import Outcome
from visuomotor.disassembly.pack import load_pack
from visuomotor.disassembly.referee import Verdict
from visuomotor.planning import pddl
from visuomotor.planning.allocation import OPERATOR
from visuomotor.planning.executor import Interrupted, SceneState
from visuomotor.planning.operator import PromptOperator
from visuomotor.planning.plan import Plan, PlanError, StepInfo, Task, build_plan
from visuomotor.planning.run import DisassembleConfig, disassemble, parse_fault_spec, prepare
from visuomotor.planning.schedule import check_precedence, list_schedule, single_arm_schedule
from visuomotor.planning.templates import TemplateError, load_templates


# ---------------------------------------------------------------------------------------------------- plans
@pytest.fixture(scope="module")
def leaf():
    return load_pack("leaf2011")


def test_leaf_front_stack_plan_follows_the_pack(leaf):
    plan = build_plan(leaf, ["front_lh"])
    g = plan.graph
    assert nx.is_directed_acyclic_graph(g)
    tasks = plan.tasks
    # "remove end-plate bolts" expands to exactly the fasteners that hold the end plate
    ep_bolts = {t.target for t in tasks.values() if t.step == 23}
    assert ep_bolts == set(leaf.components["front_lh.end_plate"].fasteners)
    # the end plate comes off after its bolts, the first module after the end plate
    assert all(nx.has_path(g, f"23.unbolt.{b}", "24.remove_part.front_lh.end_plate") for b in ep_bolts)
    assert nx.has_path(g, "24.remove_part.front_lh.end_plate", "25.sort.front_lh.m01")
    assert nx.has_path(g, "02.remove_part.upper_case", "25.sort.front_lh.m12")
    # every module of the stack is sorted, none of the other stacks
    sorted_ = {t.target for t in tasks.values() if t.skill == "sort"}
    assert sorted_ == set(leaf.stacks["front_lh"].modules)
    # the thesis' counts stay visible; steps of parts the model does not have are listed, not silently dropped
    assert plan.thesis_counts == {"M": 10, "S-At": 13, "At": 5}
    status = {s.step: s.status for s in plan.steps}
    assert len(status) == 28 and status[9] == "not in this pack" and status[26] == "beyond the goal"
    assert status[2] == status[23] == status[25] == "planned"
    for t in tasks.values():
        leaf.get(t.target)
        assert t.level in ("M", "S-At", "At")
        assert (t.level == "M") <= (not t.automatic)


def test_second_pack_gets_its_own_plan():
    pack = load_pack("generic_prismatic")
    plan = build_plan(pack)
    mods = {t.target for t in plan.tasks.values() if t.skill == "sort"}
    assert mods == {m.id for m in pack.modules()}
    leaf_plan = build_plan(load_pack("leaf2011"), ["front_lh"])
    assert plan.counts() != leaf_plan.counts() or plan.graph.number_of_nodes() != leaf_plan.graph.number_of_nodes()
    status = {s.step: s.status for s in plan.steps}
    assert status[7] == "not in this pack"  # no battery member pipe in this pack
    plan.validate(pack)


def test_bad_inputs_are_rejected_with_the_field(tmp_path, leaf):
    with pytest.raises(PlanError, match="valid stacks"):
        build_plan(leaf, ["front_middle"])
    bad = tmp_path / "t.yaml"
    bad.write_text("steps:\n  - {step: 1, name: x, level: Z, actions: [{skill: unbolt, fasteners: {of: [a]}}]}\n")
    with pytest.raises(TemplateError, match="level"):
        load_templates(bad)
    bad.write_text("steps:\n  - {step: 1, name: x, level: M, actions: [{skill: unbolt, components: {type: [a]}}]}\n")
    with pytest.raises(TemplateError, match="fasteners"):
        load_templates(bad)
    with pytest.raises(ValueError, match="valid faults"):
        parse_fault_spec("seized_bolts:0.1")
    assert parse_fault_spec("all:0.1")["pose_error"] == 0.1
    # a pack part that blocks the goal but that no template removes is named
    only_sort = tmp_path / "s.yaml"
    only_sort.write_text("steps:\n  - {step: 25, name: sort, level: S-At, actions: "
                         "[{skill: sort, components: {type: [module]}}]}\n")
    with pytest.raises(PlanError, match="no step template removes it"):
        build_plan(load_pack("mini_stack"), templates=load_templates(only_sort))


def test_cycle_is_reported(leaf):
    plan = build_plan(load_pack("mini_stack"))
    a, b = list(nx.topological_sort(plan.graph))[:2]
    plan.graph.add_edge(b, a)
    plan.graph.add_edge(a, b)
    with pytest.raises(PlanError, match="cycle"):
        plan.validate(load_pack("mini_stack"))


# ---------------------------------------------------------------------------------------------------- schedule
def _random_plan(n: int, edges: list[tuple[int, int]], zones: list[int]) -> Plan:
    g = nx.DiGraph()
    for i in range(n):
        t = Task(id=f"t{i}", step=1, step_name="x", level="At", skill="unbolt", target=f"t{i}", target_kind="fastener",
                 target_type="x", tools=("nutrunner",), force_limit_n=40, expected_s=10 + 7 * (i % 3), manual_s=30,
                 assist=None, stack=None, position_p=[0, 0, 0], zone=f"z{zones[i]}")
        g.add_node(t.id, task=t)
    for u, v in edges:
        if u < v:
            g.add_edge(f"t{u}", f"t{v}")
    return Plan("x", [], "modules", g, [StepInfo(1, "x", "", "At", "planned")], {})


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 14).flatmap(lambda n: st.tuples(
    st.just(n), st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=2 * n),
    st.lists(st.integers(0, 2), min_size=n, max_size=n), st.lists(st.sampled_from(["a1", "a2", OPERATOR]),
                                                                  min_size=n, max_size=n))))
def test_list_schedule_respects_precedence_executors_and_zones(data):
    n, edges, zones, ex = data
    plan = _random_plan(n, edges, zones)
    assign = {f"t{i}": ex[i] for i in range(n)}
    s = list_schedule(plan, assign)
    assert check_precedence(plan, s.slots) == 0
    slots = list(s.slots.values())
    for i, a in enumerate(slots):
        for b in slots[i + 1:]:
            overlap = a.start_s < b.end_s - 1e-9 and b.start_s < a.end_s - 1e-9
            if a.executor == b.executor or plan.task(a.task).zone == plan.task(b.task).zone:
                assert not overlap
    one = single_arm_schedule(plan, assign, tool_change_s=0.0)
    assert s.makespan_s <= one.makespan_s + 1e-9
    assert one.makespan_s == pytest.approx(sum(sl.end_s - sl.start_s for sl in one.slots.values()))


def test_planning_and_symbolic_replanning_agree_on_mini_pack():
    prep = prepare(DisassembleConfig(pack="mini_stack"))
    plan = prep["plan"]
    assert prep["symbolic"].status in ("solved", "fallback")
    if pddl.available():
        assert prep["symbolic"].engine == "fast-downward" and prep["symbolic"].status == "solved"
    assert pddl.valid_order(plan, prep["symbolic"].order) and pddl.valid_order(plan, prep["fallback"].order)
    assert prep["comparison"].agree
    # every M task goes to the operator, in both answers
    for tid, t in plan.tasks.items():
        if not t.automatic:
            assert prep["symbolic"].executor[tid] == OPERATOR == prep["fallback"].executor[tid]
    # re-planning a remainder: an arm ruled out of a task sends it to the operator
    cap = {k: [a for a in v if a != OPERATOR] for k, v in prep["candidates"].items()}
    bolt = next(t for t, v in cap.items() if v and plan.task(t).skill == "unbolt")
    cap[bolt] = []
    done = {next(iter(nx.topological_sort(plan.graph)))}
    re = pddl.solve(plan, cap, done)
    assert re.executor[bolt] == OPERATOR and pddl.valid_order(plan, re.order, done)


# ---------------------------------------------------------------------------------------------------- executor
class Scripted:
    """A stand-in for the physics: outcomes by (task target, attempt), success otherwise; records the calls."""

    def __init__(self, fail: dict[str, list[str]] | None = None) -> None:
        self.fail = fail or {}
        self.calls: list[tuple[str, str | None]] = []

    def __call__(self, pack, setup, state, skill, target, seed, faults, module_states, arm_id=None, skill_config=None):
        k = sum(1 for t, _ in self.calls if t == target)
        self.calls.append((target, arm_id))
        reasons = self.fail.get(target, [])
        reason = reasons[k] if k < len(reasons) else None
        out = Outcome(skill=skill, target=target, arm=arm_id, success=reason is None, reason=reason,
                      sim_time_s=10.0 + (seed % 7), force_limit_n=40.0)
        if skill == "sort" and reason is None:
            out.measurements["decision"] = "reuse"
        return out, Verdict(reason is None), None


def _log(path: Path) -> list[dict]:
    return [json.loads(x) for x in (path / "log.jsonl").read_text().splitlines()]


def test_failure_retries_then_hands_over_and_m_steps_never_run_automatically(tmp_path):
    fake = Scripted({"stack_lh.end_plate.b01": ["engagement_failed", "engagement_failed"],
                     "stack_lh.end_plate.b02": ["engagement_failed"]})
    s = disassemble(DisassembleConfig(pack="mini_stack", retries=2), tmp_path, runner=fake, report=False)
    assert s["completed"] and s["precedence_violations"] == 0
    log = _log(tmp_path)
    att = [r for r in log if r["type"] == "attempt"]
    b1 = [r for r in att if r["target"] == "stack_lh.end_plate.b01"]
    assert [r["executor"] for r in b1] == ["auto", "auto", "teleop"]
    assert b1[-1]["handed_over_after"] == "engagement_failed"
    b2 = [r for r in att if r["target"] == "stack_lh.end_plate.b02"]
    assert [(r["executor"], r["outcome"]) for r in b2] == [("auto", "failure"), ("auto", "success")]
    # M tasks (the clipped bus-bar cover) never reach the physics
    plan = build_plan(load_pack("mini_stack"))
    manual = {t.target for t in plan.tasks.values() if t.level == "M"}
    assert manual and not manual & {t for t, _ in fake.calls}
    assert s["retries"] >= 1 and s["failures_by_reason"] == {"engagement_failed": 3}
    assert not any(r["type"] == "replan" for r in log)  # a transient failure rules nothing out: no re-planning


def test_fallback_hands_over_in_the_same_tick_as_the_last_failure(tmp_path):
    import py_trees
    from visuomotor.planning.executor import Execution, task_tree
    from visuomotor.planning.operator import SimulatedOperator

    prep = prepare(DisassembleConfig(pack="mini_stack"))
    plan = prep["plan"]
    tid = "23.unbolt.stack_lh.end_plate.b01"
    state = SceneState(order=[tid], assign=dict(prep["assign"]),
                       capable={k: [a for a in v if a != OPERATOR] for k, v in prep["candidates"].items()})
    fake = Scripted({"stack_lh.end_plate.b01": ["engagement_failed"] * 5})
    ex = Execution(prep["pack"], prep["setup"], plan, state, SimulatedOperator(), {}, 0, None, retries=2, runner=fake)
    tree = py_trees.trees.BehaviourTree(task_tree(ex, tid))
    tree.tick()
    assert tree.root.status == py_trees.common.Status.RUNNING and len(fake.calls) == 1  # Retry: 1 of 2
    tree.tick()
    assert tree.root.status == py_trees.common.Status.SUCCESS and len(fake.calls) == 2  # failed, operator took it
    assert state.done[tid]["executor"] == "teleop"


def test_learned_incapability_skips_futile_attempts(tmp_path):
    # a socket that does not fit: every other bolt of that kind goes straight to the operator
    fake = Scripted({"stack_lh.end_plate.b01": ["tool_mismatch"]})
    s = disassemble(DisassembleConfig(pack="mini_stack", retries=3), tmp_path, runner=fake, report=False)
    assert s["completed"]
    bolts = [t for t, _ in fake.calls if t.startswith("stack_lh.end_plate.b")]
    assert bolts.count("stack_lh.end_plate.b01") == 1
    done = json.loads((tmp_path / "state.json").read_text())["done"]
    order = json.loads((tmp_path / "state.json").read_text())["order"]
    later = [t for t in order if t.startswith("23.") and order.index(t) > order.index("23.unbolt.stack_lh.end_plate.b01")]
    assert later and all(done[t]["executor"] == "teleop" for t in later)
    rp = [r for r in _log(tmp_path) if r["type"] == "replan"]
    assert rp and rp[0]["reason"] == "tool_mismatch" and rp[0]["agree"]


def test_resume_reaches_the_same_final_state(tmp_path):
    cfg = DisassembleConfig(pack="mini_stack", faults=parse_fault_spec("all:0.3"), seed=3)
    fail = {"stack_lh.end_plate.b03": ["engagement_failed"], "stack_lh.m02": ["vacuum_low", "vacuum_low"]}
    full = disassemble(cfg, tmp_path / "a", runner=Scripted(fail), report=False)
    with pytest.raises(Interrupted):
        disassemble(cfg, tmp_path / "b", runner=Scripted(fail), stop_after=5, report=False)
    done_before = set(json.loads((tmp_path / "b" / "state.json").read_text())["done"])
    assert len(done_before) == 5
    fake = Scripted(fail)
    resumed = disassemble(cfg, tmp_path / "b", resume=True, runner=fake, report=False)
    redone = {t.split(".", 2)[2] for t in done_before} & {t for t, _ in fake.calls}
    assert not redone  # nothing finished before the interruption runs again
    a = SceneState.load(tmp_path / "a" / "state.json").final()
    b = SceneState.load(tmp_path / "b" / "state.json").final()
    assert a == b
    assert resumed["makespan_s"] == full["makespan_s"] and resumed["completed"]
    # the resumed log has one line per attempt, as the uninterrupted one
    strip = lambda rs: [(r["task"], r["executor"], r["outcome"]) for r in rs if r["type"] == "attempt"]  # noqa: E731
    assert strip(_log(tmp_path / "a")) == strip(_log(tmp_path / "b"))
    with pytest.raises(PlanError, match="different configuration"):
        disassemble(cfg.model_copy(update={"seed": 4}), tmp_path / "b", resume=True, runner=fake, report=False)


def test_prompt_operator_confirms_or_aborts(tmp_path):
    out = io.StringIO()
    s = disassemble(DisassembleConfig(pack="mini_stack", operator="prompt"), tmp_path / "y", runner=Scripted(),
                    operator=PromptOperator(io.StringIO("y\n" * 50), out), report=False)
    assert s["completed"] and "done? [y" in out.getvalue()
    s = disassemble(DisassembleConfig(pack="mini_stack", operator="prompt"), tmp_path / "a", runner=Scripted(),
                    operator=PromptOperator(io.StringIO("y\na\n"), io.StringIO()), report=False)
    assert not s["completed"] and "aborted" in (s["aborted"] or "")


# ---------------------------------------------------------------------------------------------------- end to end
def test_end_to_end_two_module_stack_in_the_cell(tmp_path):
    """The real thing: every automatic attempt runs its skill in MuJoCo; the fallback catches every failure."""
    s = disassemble(DisassembleConfig(pack="mini_stack", seed=0), tmp_path, report=False)
    assert s["completed"] and s["precedence_violations"] == 0
    assert s["steps_done"] == s["steps_total"] == 16
    assert s["steps_auto"] >= 5  # most of the robot's tasks succeed in the simulated cell
    assert sum(s["modules_sorted"].values()) == 2
    state = json.loads((tmp_path / "state.json").read_text())
    pack = load_pack("mini_stack")
    assert set(state["removed"]) >= {m.id for m in pack.modules()}
    att = [r for r in _log(tmp_path) if r["type"] == "attempt" and r["executor"] == "auto"]
    assert att and all(r["peak_force_n"] <= 40.0 or r["outcome"] == "failure" for r in att)
    assert np.isfinite(s["makespan_s"]) and s["makespan_s"] > 0
    # the simulated person teleoperates a handed-over At/S-At task in the cell (the arm's tool, the run's state)
    # before working by hand; an M step is done by hand
    takeovers = [r for r in _log(tmp_path) if r["type"] == "attempt" and r["executor"] == "teleop"
                 and r.get("handed_over_after")]
    assert takeovers and all("teleoperat" in r["note"] for r in takeovers if r["target"] != "stack_lh.frame")
    manual = [r for r in _log(tmp_path) if r["type"] == "attempt" and r["level"] == "M"]
    assert manual and all(r["note"] == "by hand" for r in manual)
