r"""Symbolic (re-)planning: the remaining tasks as a PDDL problem, solved offline by Fast Downward.

The model (through unified-planning):

- types ``Task`` and ``Agent`` (the arms and the operator); fluents ``done(t)``, ``pred(p, t)`` (static
  precedence), ``capable(a, t)`` (an arm can do a task: tool, reach, what failures have taught);
- ``robot_do(a, t)``: ``capable(a, t) ∧ ¬done(t) ∧ ∀p (¬pred(p, t) ∨ done(p))`` → ``done(t)``, cost 1;
- ``operator_do(t)``: ``manual(t) ∧ ¬done(t) ∧ ∀p (¬pred(p, t) ∨ done(p))`` → ``done(t)``, cost
  ``OPERATOR_COST``; ``manual(t)`` holds where no arm is capable (an M task, no tool, out of reach, or what a
  failure has ruled out) — automatic first is the executor's rule, the planner keeps to it;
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


def problem(plan: Plan, capable: dict[str, list[str]], done: set[str] | None = None) -> tuple[Any, dict[str, str],
                                                                                                dict[str, str]]:
    """The unified-planning problem of the remaining tasks; returns (problem, object → task, object → agent)."""
    from unified_planning.shortcuts import (
        BoolType,
        Fluent,
        Forall,
        InstantaneousAction,
        Int,
        Not,
        Object,
        Or,
        Problem,
        UserType,
        Variable,
    )
    from unified_planning.model.metrics import MinimizeActionCosts

    g = _remaining(plan, done or set())
    Task, Agent = UserType("Task"), UserType("Agent")
    done_f = Fluent("done", BoolType(), t=Task)
    pred = Fluent("pred", BoolType(), p=Task, t=Task)
    cap = Fluent("capable", BoolType(), a=Agent, t=Task)
    manual = Fluent("manual", BoolType(), t=Task)
    p = Variable("p", Task)
    robot = InstantaneousAction("robot_do", a=Agent, t=Task)
    a, t = robot.parameters
    robot.add_precondition(cap(a, t))
    robot.add_precondition(Not(done_f(t)))
    robot.add_precondition(Forall(Or(Not(pred(p, t)), done_f(p)), p))
    robot.add_effect(done_f(t), True)
    oper = InstantaneousAction("operator_do", t=Task)
    (t2,) = oper.parameters
    oper.add_precondition(manual(t2))
    oper.add_precondition(Not(done_f(t2)))
    oper.add_precondition(Forall(Or(Not(pred(p, t2)), done_f(p)), p))
    oper.add_effect(done_f(t2), True)
    pb = Problem("disassembly")
    for f in (done_f, pred, cap, manual):
        pb.add_fluent(f, default_initial_value=False)
    pb.add_action(robot)
    pb.add_action(oper)
    tasks = {n: Object(_name(n), Task) for n in g.nodes}
    arms = sorted({e for n in g.nodes for e in capable.get(n, []) if e != OPERATOR})
    agents = {e: Object(_name(e), Agent) for e in arms}
    pb.add_objects(list(tasks.values()) + list(agents.values()))
    if not agents:  # the type needs an object
        pb.add_object(Object("x_no_arm", Agent))
    for u, v in g.edges:
        pb.set_initial_value(pred(tasks[u], tasks[v]), True)
    for n in g.nodes:
        arms_n = [e for e in capable.get(n, []) if e != OPERATOR]
        for e in arms_n:
            pb.set_initial_value(cap(agents[e], tasks[n]), True)
        if not arms_n:
            pb.set_initial_value(manual(tasks[n]), True)
        pb.add_goal(done_f(tasks[n]))
    pb.add_quality_metric(MinimizeActionCosts({robot: Int(1), oper: Int(OPERATOR_COST)}))
    return pb, {o.name: n for n, o in tasks.items()}, {o.name: e for e, o in agents.items()}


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
    pb, obj_task, obj_agent = problem(plan, capable, done)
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
        args = [str(x) for x in ai.actual_parameters]
        if ai.action.name == "robot_do":
            n, e = obj_task[args[1]], obj_agent[args[0]]
        else:
            n, e = obj_task[args[0]], OPERATOR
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
