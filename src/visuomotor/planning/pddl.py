r"""Symbolic (re-)planning: the remaining tasks as a PDDL problem, solved offline by Fast Downward.

The model (through unified-planning), grounded on the remaining tasks — a lifted version with quantified
preconditions over all tasks took twice as long to translate for the same answer:

- one fluent ``done_i`` per task;
- ``robot_do_i_a`` for each arm ``a`` capable of task ``i`` (tool, reach, and what failures have taught):
  ``¬done_i ∧ done_p`` for every predecessor ``p`` → ``done_i``, cost 1;
- ``operator_do_i`` only where no arm is capable (an M task, no tool, out of reach, or ruled out by a failure) —
  automatic first is the executor's rule and the planner keeps to it — cost ``OPERATOR_COST``;
- goal: every task done; ``MinimizeActionCosts``.

:func:`solve` runs the engine named ``fast-downward`` (the ``up-fast-downward`` wheel ships the translator and
the search binary; nothing is downloaded). :func:`topological_fallback` is the pure-Python answer to the same
question — a topological order, each task to its first capable arm, else the operator — used when the engine
is not installed or fails; :func:`compare` says where the two disagree (a task one gives to an arm and the
other to the operator, or an order that breaks a precedence).
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field
from typing import Any

import networkx as nx

from visuomotor.planning.allocation import OPERATOR
from visuomotor.planning.plan import Plan

OPERATOR_COST = 20
ENGINE = "fast-downward"


@dataclass
class SymbolicPlan:
    engine: str  # fast-downward | topological
    order: list[str]
    executor: dict[str, str]
    solve_s: float
    status: str = "solved"
    message: str = ""
    cost: int = 0

    def as_dict(self) -> dict[str, Any]:
        return {"engine": self.engine, "status": self.status, "solve_s": self.solve_s, "cost": self.cost,
                "message": self.message, "tasks": len(self.order)}


@dataclass
class Comparison:
    agree: bool
    executor_differs: list[str] = field(default_factory=list)  # tasks: arm in one, operator in the other
    invalid_orders: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return {"agree": self.agree, "executor_differs": self.executor_differs, "invalid_orders": self.invalid_orders}


def _remaining(plan: Plan, done: set[str]) -> nx.DiGraph:
    return plan.graph.subgraph([n for n in plan.graph.nodes if n not in done])


def _cost(executor: dict[str, str]) -> int:
    return sum(OPERATOR_COST if e == OPERATOR else 1 for e in executor.values())


def topological_fallback(plan: Plan, capable: dict[str, list[str]], done: set[str] | None = None) -> SymbolicPlan:
    t0 = time.perf_counter()
    g = _remaining(plan, done or set())
    index = {n: i for i, n in enumerate(plan.graph.nodes)}
    order = list(nx.lexicographical_topological_sort(g, key=lambda n: index[n]))
    ex = {n: next((a for a in capable.get(n, []) if a != OPERATOR), OPERATOR) for n in order}
    return SymbolicPlan("topological", order, ex, time.perf_counter() - t0, cost=_cost(ex))


def available() -> bool:
    try:
        import unified_planning  # noqa: F401
        import up_fast_downward  # noqa: F401
    except ImportError:
        return False
    return True


def _name(s: str) -> str:
    return "x_" + re.sub(r"[^A-Za-z0-9_]", "_", s)


def problem(plan: Plan, capable: dict[str, list[str]], done: set[str] | None = None) -> tuple[Any, dict[str, tuple[str, str]]]:
    """The unified-planning problem of the remaining tasks, grounded: one fluent ``done_i`` per task and one
    action per (task, capable arm) plus an operator action where no arm is capable, each requiring the task's
    predecessors done. Returns (problem, action name → (task, executor))."""
    from unified_planning.model.metrics import MinimizeActionCosts
    from unified_planning.shortcuts import BoolType, Fluent, InstantaneousAction, Int, Not, Problem

    g = _remaining(plan, done or set())
    nodes = list(g.nodes)
    pb = Problem("disassembly")
    done_f = {n: Fluent(f"done_{i}", BoolType()) for i, n in enumerate(nodes)}
    for f in done_f.values():
        pb.add_fluent(f, default_initial_value=False)
    arms = sorted({e for n in nodes for e in capable.get(n, []) if e != OPERATOR})
    costs: dict[Any, Any] = {}
    names: dict[str, tuple[str, str]] = {}
    for i, n in enumerate(nodes):
        pre = [done_f[q]() for q in g.predecessors(n)]
        execs = [e for e in capable.get(n, []) if e != OPERATOR] or [OPERATOR]
        for e in execs:
            name = f"operator_do_{i}" if e == OPERATOR else f"robot_do_{i}_{arms.index(e)}"
            act = InstantaneousAction(name)
            for x in pre:
                act.add_precondition(x)
            act.add_precondition(Not(done_f[n]()))
            act.add_effect(done_f[n](), True)
            pb.add_action(act)
            costs[act] = Int(OPERATOR_COST if e == OPERATOR else 1)
            names[name] = (n, e)
        pb.add_goal(done_f[n]())
    if costs:
        pb.add_quality_metric(MinimizeActionCosts(costs))
    return pb, names


def solve(plan: Plan, capable: dict[str, list[str]], done: set[str] | None = None,
          engine: str = ENGINE) -> SymbolicPlan:
    """Solve with ``engine``; on any engine problem, the topological fallback (``status`` says why)."""
    if not available():
        fb = topological_fallback(plan, capable, done)
        fb.status, fb.message = "fallback", "unified-planning / up-fast-downward not installed"
        return fb
    import unified_planning as up
    from unified_planning.engines import PlanGenerationResultStatus as S
    from unified_planning.shortcuts import OneshotPlanner

    t0 = time.perf_counter()
    up.shortcuts.get_environment().credits_stream = None
    pb, names = problem(plan, capable, done)
    if not pb.goals:
        return SymbolicPlan(engine, [], {}, time.perf_counter() - t0)
    try:
        with OneshotPlanner(name=engine) as planner:
            res = planner.solve(pb)
    except Exception as exc:  # an engine that cannot run here: say so and fall back
        fb = topological_fallback(plan, capable, done)
        fb.status, fb.message = "fallback", f"{engine}: {type(exc).__name__}: {exc}"
        return fb
    if res.status not in (S.SOLVED_SATISFICING, S.SOLVED_OPTIMALLY) or res.plan is None:
        fb = topological_fallback(plan, capable, done)
        fb.status, fb.message = "fallback", f"{engine}: {res.status.name}"
        return fb
    order, ex = [], {}
    for ai in res.plan.actions:
        n, e = names[ai.action.name]
        order.append(n)
        ex[n] = e
    return SymbolicPlan(engine, order, ex, time.perf_counter() - t0, cost=_cost(ex))


def valid_order(plan: Plan, order: list[str], done: set[str] | None = None) -> bool:
    pos = {n: i for i, n in enumerate(order)}
    done = done or set()
    for u, v in plan.graph.edges:
        if v in pos and u not in done and (u not in pos or pos[u] > pos[v]):
            return False
    return set(order) == {n for n in plan.graph.nodes if n not in done}


def compare(plan: Plan, a: SymbolicPlan, b: SymbolicPlan, done: set[str] | None = None) -> Comparison:
    differs = sorted(n for n in a.executor if (a.executor[n] == OPERATOR) != (b.executor.get(n) == OPERATOR))
    invalid = [p.engine for p in (a, b) if not valid_order(plan, p.order, done)]
    return Comparison(not differs and not invalid, differs, invalid)
