r"""Execution: a py_trees behaviour tree compiled from the plan, run in the simulated cell, with checkpoints.

Each task becomes ::

    Sequence(task)                                  M task:  Sequence(task)
    ├── Selector(auto or operator)                           ├── Operator(task)
    │   ├── Sequence                                         └── Commit(task)
    │   │   ├── HasArm(task)
    │   │   └── Retry(n)
    │   │       └── Sequence(attempt)
    │   │           ├── Perceive(task)   the target is there and free; the arm is still capable
    │   │           ├── Act(task)        the skill (its own approach, servoing, action and retreat)
    │   │           └── Verify(task)     the referee's verdict and the guards (force limit, grasp, cut path)
    │   └── Operator(task)               takes over in the same tick as the last failed attempt
    └── Commit(task)                     scene state, timeline, checkpoint

and the root is a memory ``Sequence`` of the tasks in the planned order. ``Retry`` gives a failed attempt another
try on the next tick (py_trees returns RUNNING for it) and fails after ``n`` failures, and the ``Selector`` then
hands the task to the operator in the same tick. An M task never runs automatically.

After every failed attempt the executor learns what the failure says about the arm — a seized bolt, a stuck
part, an unreachable target or a collision rules the arm out for that task, a missing tool, a socket that does
not fit or a payload too heavy for all tasks of that kind — and, when that changed what an arm can do, re-plans
the remaining tasks symbolically (:mod:`visuomotor.planning.pddl`, Fast Downward, checked against the topological
fallback): a task whose arm can no longer do it gets the symbolic plan's executor (another capable arm, else the
operator directly); the others keep their allocation.

**Scene state.** What has come off the pack (and where modules went), the timeline of every executor, the
capabilities learnt and the outcome of every task; saved atomically to ``state.json`` after every task. A killed
run resumes from it without redoing finished tasks: every random draw (faults, perception noise, the operator's
times, a staged module's pose) depends only on the seed, the task and the attempt, so a resumed run reaches the
same final state as an uninterrupted one.

**Timeline.** The physics of tasks runs one after another (each in a cell built from the state its predecessors
left); the timeline places each attempt at the earliest time its predecessors, its executor and its zone allow
(:mod:`visuomotor.planning.schedule`), so arms work in parallel where the plan and the zone lock allow. Arms
never share a zone at the same time, so tasks that overlap in time do not interact physically.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import py_trees
from py_trees.common import Status

from visuomotor.disassembly.faults import APPLICABLE, ActiveFaults, sample_faults
from visuomotor.disassembly.pack import PackModel
from visuomotor.disassembly.scene import CellState
from visuomotor.disassembly.setups import SetupSpec
from visuomotor.disassembly.trial import run_task, staged_pose
from visuomotor.io import write_json_atomic
from visuomotor.planning import pddl
from visuomotor.planning.allocation import OPERATOR
from visuomotor.planning.operator import Operator, task_rng
from visuomotor.planning.plan import Plan, Task

#: faults that belong to the target and stay for every attempt (the others are drawn anew per attempt)
PERSISTENT_FAULTS = ("seized_bolt", "stuck_part")
#: failure reasons after which the arm cannot do this task (a retry would fail the same way)
RULES_OUT_TASK = ("bolt_seized", "part_stuck", "unreachable", "collision", "blocked")
#: failure reasons after which the arm cannot do any task of the same skill and target type
RULES_OUT_KIND = ("no_tool", "tool_mismatch", "payload_exceeded")


class Interrupted(RuntimeError):
    """Raised by a run told to stop after a number of tasks (tests of resume)."""


@dataclass
class SceneState:
    """The run's state (see the module docstring); JSON-serialisable."""

    order: list[str]
    assign: dict[str, str]
    capable: dict[str, list[str]]
    removed: list[str] = field(default_factory=list)
    relocated: dict[str, list[list[float]]] = field(default_factory=dict)
    done: dict[str, dict[str, Any]] = field(default_factory=dict)  # task → executor, start/end, attempts, ...
    bins: dict[str, list[str]] = field(default_factory=dict)  # category → parts
    free_at: dict[str, float] = field(default_factory=dict)
    zone_free: dict[str, float] = field(default_factory=dict)
    cursor: dict[str, float] = field(default_factory=dict)  # end of a task's last attempt so far
    first_start: dict[str, float] = field(default_factory=dict)
    busy: dict[str, float] = field(default_factory=dict)  # time executors spent on a task (all its attempts)
    attempts: dict[str, int] = field(default_factory=dict)
    log_lines: int = 0
    aborted: str | None = None

    def cell_state(self) -> CellState:
        return CellState(set(self.removed), {k: np.asarray(v, dtype=float) for k, v in self.relocated.items()})

    def save(self, path: Path) -> None:
        write_json_atomic(path, asdict(self))

    @classmethod
    def load(cls, path: Path) -> "SceneState":
        return cls(**json.loads(path.read_text()))

    def final(self) -> dict[str, Any]:
        """What a resumed run must reproduce: the removed parts, the bins and every task's result."""
        return {"removed": sorted(self.removed), "bins": {k: sorted(v) for k, v in self.bins.items()},
                "done": {k: {kk: vv for kk, vv in v.items() if kk != "wall_s"} for k, v in self.done.items()}}


class Execution:
    """Everything the behaviours share: pack, set-up, plan, state, operator and the output files."""

    def __init__(self, pack: PackModel, setup: SetupSpec, plan: Plan, state: SceneState, operator: Operator,
                 faults: dict[str, float], seed: int, out: Path | None, retries: int = 2, replan: bool = True,
                 engine: str = pddl.ENGINE, module_states: dict[str, Any] | None = None,
                 stop_after: int | None = None, progress: Callable[[str], None] | None = None,
                 runner: Callable[..., Any] | None = None) -> None:
        self.pack, self.setup, self.plan, self.state, self.operator = pack, setup, plan, state, operator
        self.faults, self.seed, self.out, self.retries = faults, seed, out, retries
        self.replan_enabled, self.engine = replan, engine
        if module_states is None:
            from visuomotor.disassembly.electrical import module_states as _states

            module_states = _states(pack, seed)  # the modules' true health: one draw per run, whoever sorts them
        self.module_states = module_states
        self.stop_after, self.committed_now = stop_after, 0
        self.progress = progress or (lambda s: None)
        self.current: dict[str, Any] = {}  # the attempt in progress: outcome, verdict, reason
        self.replans: list[dict[str, Any]] = []
        #: runs one skill in the cell (:func:`visuomotor.disassembly.trial.run_task`; tests may script it)
        self.runner = runner or run_task
        operator.bind(self)

    # -------------------------------------------------------------------------------------------- outputs
    def log(self, record: dict[str, Any]) -> None:
        self.state.log_lines += 1
        if self.out is not None:
            with open(self.out / "log.jsonl", "a") as fh:
                fh.write(json.dumps(record) + "\n")

    def checkpoint(self) -> None:
        if self.out is not None:
            self.state.save(self.out / "state.json")

    # -------------------------------------------------------------------------------------------- timeline
    def earliest(self, tid: str, executor: str) -> float:
        t = self.plan.task(tid)
        st = self.state
        preds = [st.done[p]["end_s"] for p in self.plan.graph.predecessors(tid) if p in st.done]
        return max([st.free_at.get(executor, 0.0), st.zone_free.get(t.zone, 0.0), st.cursor.get(tid, 0.0)] + preds)

    def occupy(self, tid: str, executor: str, start: float, dur: float) -> float:
        st = self.state
        end = start + dur
        st.free_at[executor] = end
        st.zone_free[self.plan.task(tid).zone] = end
        st.cursor[tid] = end
        st.first_start.setdefault(tid, start)
        st.busy[tid] = st.busy.get(tid, 0.0) + dur
        return end

    # -------------------------------------------------------------------------------------------- learning
    def learn(self, tid: str, arm: str, reason: str | None) -> list[str]:
        """Capabilities the failure rules out; returns the tasks whose candidates changed."""
        st = self.state
        changed = []
        if reason in RULES_OUT_TASK:
            if arm in st.capable.get(tid, []):
                st.capable[tid] = [a for a in st.capable[tid] if a != arm]
                changed.append(tid)
        elif reason in RULES_OUT_KIND:
            t0 = self.plan.task(tid)
            for n, t in self.plan.tasks.items():
                if n in st.done or t.skill != t0.skill or t.target_type != t0.target_type:
                    continue
                if arm in st.capable.get(n, []):
                    st.capable[n] = [a for a in st.capable[n] if a != arm]
                    changed.append(n)
        return changed

    def replan(self, tid: str, reason: str | None) -> None:
        done = set(self.state.done) | {tid}
        remaining = [n for n in self.state.order if n not in done]
        if not remaining or not self.replan_enabled:
            return
        t0 = time.perf_counter()
        sym = pddl.solve(self.plan, self.state.capable, done, engine=self.engine)
        fb = pddl.topological_fallback(self.plan, self.state.capable, done)
        cmp = pddl.compare(self.plan, sym, fb, done)
        took = time.perf_counter() - t0
        chosen = sym if sym.status == "solved" and pddl.valid_order(self.plan, sym.order, done) else fb
        changed = []
        for n in remaining:
            cur = self.state.assign.get(n, OPERATOR)
            if cur != OPERATOR and cur in self.state.capable.get(n, []):
                continue  # its arm can still do it: the allocation stands
            new = chosen.executor.get(n, OPERATOR)
            if new != cur:
                changed.append(n)
            self.state.assign[n] = new
        rec = {"type": "replan", "after": tid, "reason": reason, "engine": sym.engine, "status": sym.status,
               "message": sym.message, "solve_s": sym.solve_s, "replan_s": took, "tasks": len(remaining),
               "agree": cmp.agree, "executor_differs": cmp.executor_differs[:20], "invalid_orders": cmp.invalid_orders,
               "used": chosen.engine, "reassigned": changed[:20], "n_reassigned": len(changed)}
        self.replans.append(rec)
        self.log(rec)

    # -------------------------------------------------------------------------------------------- actions
    def attempt_faults(self, task: Task, k: int) -> ActiveFaults:
        app = APPLICABLE.get(task.skill, ())
        persist = {f: p for f, p in self.faults.items() if f in app and f in PERSISTENT_FAULTS}
        trans = {f: p for f, p in self.faults.items() if f in app and f not in PERSISTENT_FAULTS}
        a = sample_faults(persist, task_rng(self.seed, f"persist:{task.id}")).faults
        b = sample_faults(trans, task_rng(self.seed, f"fault:{task.id}:{k}")).faults
        return ActiveFaults({**a, **b})

    def run_auto(self, tid: str) -> tuple[bool, str | None]:
        """One automatic attempt: physics, referee, guards. Returns (ok, reason)."""
        task = self.plan.task(tid)
        st = self.state
        arm = st.assign[tid]
        k = st.attempts.get(tid, 0)
        st.attempts[tid] = k + 1
        if task.assist == "stage" and task.target not in st.relocated:
            res = self.operator.assist(task, "stage", self.seed)
            start = self.earliest(tid, OPERATOR)
            end = self.occupy(tid, OPERATOR, start, res.duration_s)
            self.log({"type": "attempt", "task": tid, "name": f"{task.step_name} (assist: stage)", "level": task.level,
                      "step": task.step, "target": task.target, "executor": "teleop", "arm": None,
                      "attempt": 0, "start_s": start, "end_s": end, "outcome": "success" if res.done else "failure",
                      "reason": None if res.done else "aborted", "note": res.note})
            if not res.done:
                st.aborted = f"operator aborted the assist of {tid}"
                return False, "aborted"
            pose = staged_pose(self.pack, self.setup, task.target, task_rng(self.seed, f"stage:{tid}"))
            st.relocated[task.target] = pose.tolist()
        faults = self.attempt_faults(task, k)
        seed = int(task_rng(self.seed, f"physics:{tid}:{k}").integers(0, 2**31 - 1))
        w0 = time.perf_counter()
        outcome, verdict, _ = self.runner(self.pack, self.setup, st.cell_state(), task.skill, task.target, seed, faults,
                                       self.module_states, arm_id=arm,
                                       skill_config={"force_limit_n": task.force_limit_n})
        wall = time.perf_counter() - w0
        start = self.earliest(tid, arm)
        end = self.occupy(tid, arm, start, outcome.sim_time_s)
        reason = outcome.reason
        ok = outcome.success and verdict.success
        if outcome.success and not verdict.success:
            reason = f"verify:{verdict.reason}"  # a claimed success the referee rejects: caught, not silent
        if ok and outcome.peak_force_n > task.force_limit_n:
            ok, reason = False, "force_limit"
        rec = {"type": "attempt", "task": tid, "name": task.step_name, "level": task.level, "step": task.step,
               "target": task.target, "executor": "auto", "arm": arm, "attempt": k + 1, "start_s": start,
               "end_s": end, "outcome": "success" if ok else "failure", "reason": None if ok else reason,
               "faults": faults.names(), "peak_force_n": outcome.peak_force_n, "wall_s": wall,
               "message": outcome.message}
        self.log(rec)
        self.current = {"ok": ok, "reason": reason, "outcome": outcome, "executor": "auto", "arm": arm}
        self.progress(f"{tid}: auto ({arm}) {'ok' if ok else reason} {outcome.sim_time_s:.0f} s sim, {wall:.1f} s wall")
        if not ok:
            if self.learn(tid, arm, reason):
                self.replan(tid, reason)
        return ok, reason

    def run_operator(self, tid: str) -> bool:
        task = self.plan.task(tid)
        st = self.state
        reason = self.current.get("reason") if self.current.get("task") == tid else None
        res = self.operator.perform(task, reason, self.seed)
        start = self.earliest(tid, OPERATOR)
        end = self.occupy(tid, OPERATOR, start, res.duration_s)
        self.log({"type": "attempt", "task": tid, "name": task.step_name, "level": task.level, "step": task.step,
                  "target": task.target, "executor": "teleop", "arm": None, "attempt": st.attempts.get(tid, 0) + 1,
                  "start_s": start, "end_s": end, "outcome": "success" if res.done else "failure",
                  "reason": None if res.done else "aborted", "handed_over_after": reason, "note": res.note})
        self.progress(f"{tid}: operator {'done' if res.done else 'ABORTED'} {res.duration_s:.0f} s")
        if not res.done:
            st.aborted = f"operator aborted {tid}"
            return False
        self.current = {"task": tid, "ok": True, "executor": "teleop", "handed_over_after": reason}
        return True

    def commit(self, tid: str) -> None:
        task = self.plan.task(tid)
        st = self.state
        executor = self.current.get("executor", "teleop")
        cat = None
        if executor == "auto":
            m = self.current["outcome"].measurements
            cat = m.get("bin_category")
            decision = m.get("decision")
        else:
            decision = self._operator_sort(task) if task.skill == "sort" else None
            cat = decision or (self.pack.get(task.target).bin if hasattr(self.pack.get(task.target), "bin") else None)
        if task.skill == "sort" and decision:
            cat = decision
        st.removed.append(task.target)
        st.relocated.pop(task.target, None)
        st.bins.setdefault(cat or "recycle", []).append(task.target)
        st.done[tid] = {"executor": executor, "arm": self.current.get("arm"), "start_s": st.first_start.get(tid, 0.0),
                        "end_s": st.cursor.get(tid, 0.0), "busy_s": st.busy.get(tid, 0.0),
                        "attempts": st.attempts.get(tid, 0),
                        "handed_over_after": self.current.get("handed_over_after"), "bin": cat}
        self.current = {}
        self.checkpoint()
        self.committed_now += 1
        if self.stop_after is not None and self.committed_now >= self.stop_after:
            raise Interrupted(f"stopped after {self.committed_now} task(s) as asked")

    def _operator_sort(self, task: Task) -> str:
        """The operator measures the module on the test bed and decides as the robot's sorting policy would."""
        states = self.module_states
        c = self.pack.components[task.target]
        mt = self.pack.module_types.get(c.module_type or "")
        m = self.setup.test.measure(states[task.target], task_rng(self.seed, f"measure:{task.id}"))
        series = mt.series if mt is not None else 1
        r_new = mt.internal_resistance_ohm if mt is not None else m.resistance_ohm
        return self.setup.sorting.decide(m, series, r_new)


# ------------------------------------------------------------------------------------------------------------
# behaviours
# ------------------------------------------------------------------------------------------------------------
class _Leaf(py_trees.behaviour.Behaviour):
    def __init__(self, name: str, ex: Execution, tid: str) -> None:
        super().__init__(name)
        self.ex, self.tid = ex, tid


class HasArm(_Leaf):
    def update(self) -> Status:
        return Status.SUCCESS if self.ex.state.assign.get(self.tid, OPERATOR) != OPERATOR else Status.FAILURE


class Perceive(_Leaf):
    """The target is still on the pack, nothing blocks it, and its arm is still capable."""

    def update(self) -> Status:
        st, t = self.ex.state, self.ex.plan.task(self.tid)
        arm = st.assign.get(self.tid, OPERATOR)
        if st.aborted or arm == OPERATOR or arm not in st.capable.get(self.tid, []):
            return Status.FAILURE
        if t.target in st.removed:
            return Status.FAILURE
        left = [b for b in self.ex.pack.blockers(t.target) if b not in st.removed]
        return Status.FAILURE if left else Status.SUCCESS


class Act(_Leaf):
    def update(self) -> Status:
        ok, reason = self.ex.run_auto(self.tid)
        self.ex.current["task"] = self.tid
        return Status.SUCCESS if ok else Status.FAILURE


class Verify(_Leaf):
    def update(self) -> Status:
        return Status.SUCCESS if self.ex.current.get("ok") else Status.FAILURE


class OperatorTakes(_Leaf):
    def update(self) -> Status:
        if self.ex.state.aborted:
            return Status.FAILURE
        return Status.SUCCESS if self.ex.run_operator(self.tid) else Status.FAILURE


class Commit(_Leaf):
    def update(self) -> Status:
        self.ex.commit(self.tid)
        return Status.SUCCESS


def task_tree(ex: Execution, tid: str) -> py_trees.behaviour.Behaviour:
    t = ex.plan.task(tid)
    if not t.automatic:
        return py_trees.composites.Sequence(f"{tid}", memory=True, children=[
            OperatorTakes(f"operator {tid}", ex, tid), Commit(f"commit {tid}", ex, tid)])
    attempt = py_trees.composites.Sequence(f"attempt {tid}", memory=True, children=[
        Perceive(f"perceive {tid}", ex, tid), Act(f"act {tid}", ex, tid), Verify(f"verify {tid}", ex, tid)])
    auto = py_trees.composites.Sequence(f"auto {tid}", memory=True, children=[
        HasArm(f"has arm {tid}", ex, tid),
        py_trees.decorators.Retry(f"retry {tid}", attempt, num_failures=ex.retries)])
    fallback = py_trees.composites.Selector(f"auto or operator {tid}", memory=True, children=[
        auto, OperatorTakes(f"operator {tid}", ex, tid)])
    return py_trees.composites.Sequence(f"{tid}", memory=True, children=[fallback, Commit(f"commit {tid}", ex, tid)])


def compile_tree(ex: Execution, tasks: list[str]) -> py_trees.composites.Sequence:
    return py_trees.composites.Sequence("disassembly", memory=True, children=[task_tree(ex, t) for t in tasks])


def execute(ex: Execution, max_ticks: int = 100000) -> Status:
    """Tick the tree of the tasks not yet done until it succeeds or fails."""
    todo = [t for t in ex.state.order if t not in ex.state.done]
    root = compile_tree(ex, todo)
    tree = py_trees.trees.BehaviourTree(root)
    for _ in range(max_ticks):
        tree.tick()
        if root.status in (Status.SUCCESS, Status.FAILURE):
            return root.status
    return root.status
