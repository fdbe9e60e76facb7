r"""Sequencing and allocation: a list schedule of the plan over the arms and the operator.

Every executor (an arm, or ``operator``) does one task at a time; a task starts when its predecessors have
finished, its executor is free and its **zone** is free — the zone lock keeps two executors out of the same
0.3 m square of the pack at once. Among the tasks that are ready, the one that can start earliest goes first
(ties: the longest remaining critical path, then the plan order). Each task takes the executor's expected time
(``expected_s`` for an arm, ``manual_s`` for the operator).

:func:`single_arm_schedule` is the baseline of the multi-arm makespan — one arm doing everything in sequence:
every task, the robot's and the operator's, one after another, and ``tool_change_s`` whenever the arm's next
task needs another tool (it keeps its tool while a ready task allows).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import networkx as nx

from visuomotor.planning.allocation import OPERATOR
from visuomotor.planning.plan import Plan

TOOL_CHANGE_S = 30.0


@dataclass
class Slot:
    task: str
    executor: str
    start_s: float
    end_s: float
    tool: str | None = None


@dataclass
class Schedule:
    slots: dict[str, Slot] = field(default_factory=dict)
    tool_changes: int = 0

    @property
    def makespan_s(self) -> float:
        return max((s.end_s for s in self.slots.values()), default=0.0)

    def order(self) -> list[str]:
        return [s.task for s in sorted(self.slots.values(), key=lambda s: (s.start_s, s.end_s, s.task))]

    def as_dict(self) -> dict[str, Any]:
        return {"makespan_s": self.makespan_s, "tool_changes": self.tool_changes,
                "slots": [vars(s) for s in sorted(self.slots.values(), key=lambda s: (s.start_s, s.task))]}


def duration(plan: Plan, tid: str, executor: str) -> float:
    t = plan.task(tid)
    return t.manual_s if executor == OPERATOR else t.expected_s


def critical_path(plan: Plan, assign: dict[str, str]) -> dict[str, float]:
    """Longest expected time from the start of each task to the end of the plan."""
    g = plan.graph
    out: dict[str, float] = {}
    for n in reversed(list(nx.topological_sort(g))):
        out[n] = duration(plan, n, assign[n]) + max((out[s] for s in g.successors(n)), default=0.0)
    return out


def list_schedule(plan: Plan, assign: dict[str, str], done: dict[str, float] | None = None,
                  free_at: dict[str, float] | None = None, durations: dict[str, float] | None = None,
                  tool_of: dict[str, str] | None = None, tool_change_s: float = 0.0) -> Schedule:
    """Schedule the tasks not in ``done`` (task → end time) with executors ``assign``; ``free_at``: when each
    executor becomes free; ``durations`` overrides the expected times; ``tool_of`` with ``tool_change_s`` charges a
    tool change when an executor's next task needs another tool."""
    g = plan.graph
    done = dict(done or {})
    free = dict(free_at or {})
    zone_free: dict[str, float] = {}
    holding: dict[str, str | None] = {}
    cp = critical_path(plan, assign)
    index = {n: i for i, n in enumerate(g.nodes)}
    sched = Schedule()
    left = [n for n in g.nodes if n not in done]
    indeg = {n: sum(1 for p in g.predecessors(n) if p not in done) for n in left}
    ready = {n for n in left if indeg[n] == 0}
    end: dict[str, float] = dict(done)
    while ready:
        best, best_key = None, None
        for n in ready:
            ex = assign[n]
            t0 = max([free.get(ex, 0.0), zone_free.get(plan.task(n).zone, 0.0)]
                     + [end[p] for p in g.predecessors(n)])
            change = 0.0
            if tool_of is not None and holding.get(ex) not in (None, tool_of.get(n)) and tool_of.get(n) is not None:
                change = tool_change_s
            key = (t0 + change, -cp[n], index[n])
            if best_key is None or key < best_key:
                best, best_key = n, key
        assert best is not None and best_key is not None
        n, ex = best, assign[best]
        start = best_key[0]
        if tool_of is not None and tool_of.get(n) is not None:
            if holding.get(ex) not in (None, tool_of[n]):
                sched.tool_changes += 1
            holding[ex] = tool_of[n]
        d = durations[n] if durations and n in durations else duration(plan, n, ex)
        sched.slots[n] = Slot(n, ex, start, start + d, tool_of.get(n) if tool_of else None)
        end[n] = start + d
        free[ex] = start + d
        zone_free[plan.task(n).zone] = start + d
        ready.remove(n)
        for s in g.successors(n):
            if s in indeg:
                indeg[s] -= 1
                if indeg[s] == 0:
                    ready.add(s)
    if len(sched.slots) != len(left):
        raise ValueError("the plan graph has a cycle (not every task became ready)")
    return sched


def allocate(plan: Plan, candidates: dict[str, list[str]]) -> dict[str, str]:
    """Executor per task: the candidate arm that finishes the plan soonest, greedily in critical-path order
    (a task with one candidate gets it); the operator only where no arm can do the task."""
    assign = {n: c[0] for n, c in candidates.items()}
    multi = [n for n, c in candidates.items() if len(c) > 2]  # several arms besides the operator
    if not multi:
        return assign
    load: dict[str, float] = {}
    for n, ex in assign.items():
        load[ex] = load.get(ex, 0.0) + duration(plan, n, ex)
    cp = critical_path(plan, assign)
    for n in sorted(multi, key=lambda n: -cp[n]):
        arms = [a for a in candidates[n] if a != OPERATOR]
        cur = assign[n]
        load[cur] -= duration(plan, n, cur)
        best = min(arms, key=lambda a: (load.get(a, 0.0) + duration(plan, n, a), arms.index(a)))
        assign[n] = best
        load[best] = load.get(best, 0.0) + duration(plan, n, best)
    return assign


def single_arm_schedule(plan: Plan, assign: dict[str, str], tool_change_s: float = TOOL_CHANGE_S,
                        durations: dict[str, float] | None = None) -> Schedule:
    """The baseline: one arm with every tool does every task of ``assign`` in sequence (the operator's too, one
    agent at a time)."""
    one = {n: "one_arm" for n in assign}
    durations = durations or {n: duration(plan, n, ex) for n, ex in assign.items()}  # as its executor would
    tools = {n: plan.task(n).tools[0] for n, ex in assign.items() if ex != OPERATOR and plan.task(n).tools}
    return list_schedule(plan, one, durations=durations, tool_of=tools, tool_change_s=tool_change_s)


def check_precedence(plan: Plan, slots: dict[str, Slot]) -> int:
    """Number of edges whose successor started before its predecessor ended (0 for a valid execution)."""
    bad = 0
    for u, v in plan.graph.edges:
        if u in slots and v in slots and slots[v].start_s < slots[u].end_s - 1e-9:
            bad += 1
        elif v in slots and u not in slots:
            bad += 1
    return bad


def fmt_s(x: float) -> str:
    return "—" if not math.isfinite(x) else f"{x / 60:.1f} min"
