r"""The disassembly plan: Table 5.1's steps expanded onto a pack into a precedence graph of tasks.

:func:`build_plan` instantiates every step template (:mod:`visuomotor.planning.templates`) on a
:class:`~visuomotor.disassembly.pack.PackModel`: each action's selector yields one **task** per target (a
fastener to unbolt, a component to remove, a module to sort). Edges come from the pack, not from the table's row
order:

- a target's blockers (its fasteners, the parts over it, the parts in the tool's way —
  :meth:`PackModel.blockers`) precede it;
- a step marked ``after_children`` (the emptied stack frame) follows every task on a part it carries.

So "remove end-plate bolts" becomes the bolts the pack model says hold the end plate, and a second pack gets its
own plan. The graph is a networkx ``DiGraph`` whose nodes carry the :class:`Task` (automation level, skill,
tool, force limit, expected and manual durations, zone, position); :meth:`Plan.validate` checks that it is
acyclic, that every target exists and (with an allocation) that every task has an executor.

The scope is the pack (every stack) or the stacks named: a stack's parts and everything outside the stacks that
a template selects, plus every prerequisite of those (an out-of-scope part in the way is planned too).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import networkx as nx
import numpy as np

from visuomotor.disassembly.pack import PackModel
from visuomotor.planning.templates import LEVELS, ActionTemplate, StepTemplate, TemplateSet, load_templates

#: the tool a skill needs ("hands": the operator)
SKILL_TOOLS = {"unbolt": ("nutrunner",), "sort": ("suction",), "cut": ("cutter",), "manual": ("hands",)}
#: zone size (m): two arms never work in the same square of the pack's floor plan at the same time
ZONE_M = 0.3


class PlanError(ValueError):
    """A plan that cannot be built or is invalid (cycle, unknown target, no executor); the message says which."""


@dataclass
class Task:
    """One action on one target (see the module docstring)."""

    id: str
    step: int
    step_name: str
    level: str
    skill: str  # unbolt | remove_part | sort | cut | manual
    target: str
    target_kind: str  # fastener | component
    target_type: str  # component type (of the held part for a fastener)
    tools: tuple[str, ...]  # tool kinds that can do it (any of them)
    force_limit_n: float
    expected_s: float
    manual_s: float
    assist: str | None
    stack: str | None
    position_p: list[float]  # target position in the pack frame (m)
    zone: str

    @property
    def automatic(self) -> bool:
        """At and S-At tasks with a skill run automatically first; M tasks go to the operator."""
        return self.level != "M" and self.skill != "manual"

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["tools"] = list(self.tools)
        return d


@dataclass
class StepInfo:
    step: int
    name: str
    group: str
    level: str
    status: str  # planned | not in this pack | beyond the goal
    tasks: list[str] = field(default_factory=list)


@dataclass
class Plan:
    pack: str
    stacks: list[str]
    goal: str
    graph: nx.DiGraph
    steps: list[StepInfo]
    thesis_counts: dict[str, int]

    @property
    def tasks(self) -> dict[str, Task]:
        return {n: self.graph.nodes[n]["task"] for n in self.graph.nodes}

    def task(self, tid: str) -> Task:
        return self.graph.nodes[tid]["task"]

    def counts(self) -> dict[str, int]:
        """Planned steps per automation level (the thesis' Table 5.1 has M 10, S-At 13, At 5)."""
        out = {lv: 0 for lv in LEVELS}
        for s in self.steps:
            if s.status == "planned":
                out[s.level] += 1
        return out

    def task_counts(self) -> dict[str, int]:
        out = {lv: 0 for lv in LEVELS}
        for t in self.tasks.values():
            out[t.level] += 1
        return out

    def validate(self, pack: PackModel, executors: dict[str, list[str]] | None = None) -> None:
        """Raise :class:`PlanError` unless the graph is acyclic, every target is in ``pack`` and (given the
        allocation's candidate ``executors`` per task) every task has one."""
        if not nx.is_directed_acyclic_graph(self.graph):
            cycle = nx.find_cycle(self.graph)
            raise PlanError("the precedence graph has a cycle: " + " → ".join(u for u, _ in cycle))
        for t in self.tasks.values():
            try:
                pack.get(t.target)
            except KeyError:
                raise PlanError(f"task {t.id}: target {t.target!r} is not in pack {pack.name}") from None
        if executors is not None:
            missing = [tid for tid in self.graph.nodes if not executors.get(tid)]
            if missing:
                raise PlanError(f"no executor for {len(missing)} task(s), e.g. {', '.join(missing[:3])}")

    def summary(self) -> dict[str, Any]:
        return {"pack": self.pack, "stacks": self.stacks, "goal": self.goal, "tasks": self.graph.number_of_nodes(),
                "edges": self.graph.number_of_edges(), "step_counts": self.counts(),
                "task_counts": self.task_counts(), "thesis_counts": self.thesis_counts,
                "steps": [asdict(s) for s in self.steps]}


# ------------------------------------------------------------------------------------------------------------
# building
# ------------------------------------------------------------------------------------------------------------
def _stack_of(pack: PackModel, item: str) -> str | None:
    if item in pack.fasteners:
        return pack.components[pack.fasteners[item].holds].stack
    return pack.components[item].stack


def _stack_ok(sel: str | None, stack: str | None) -> bool:
    return sel is None or (sel == "any") == (stack is not None)


def select(pack: PackModel, action: ActionTemplate) -> list[str]:
    """The targets an action selects in the pack (pack order)."""
    if action.fasteners is not None:
        fs = action.fasteners
        return [f.id for f in pack.fasteners.values()
                if pack.components[f.holds].type in fs.of and (fs.kind is None or f.kind in fs.kind)
                and _stack_ok(fs.stack, _stack_of(pack, f.id))]
    cs = action.components
    assert cs is not None
    return [c.id for c in pack.components.values() if c.type in cs.type and _stack_ok(cs.stack, c.stack)]


def _position(pack: PackModel, item: str) -> np.ndarray:
    if item in pack.fasteners:
        return np.asarray(pack.fasteners[item].head_pos, dtype=float)
    return np.asarray(pack.components[item].center, dtype=float)


def _zone(p: np.ndarray) -> str:
    return f"z{int(np.floor(p[0] / ZONE_M))}_{int(np.floor(p[1] / ZONE_M))}"


def _tools(pack: PackModel, skill: str, target: str) -> tuple[str, ...]:
    if skill == "remove_part":
        g = pack.components[target].grasp
        return (g,) if g in ("suction", "gripper") else ()  # grasp "none": no robot tool holds it
    return SKILL_TOOLS[skill]


def build_plan(pack: PackModel, stacks: list[str] | None = None, goal: str = "modules",
               templates: TemplateSet | None = None) -> Plan:
    """The plan of ``pack`` (see the module docstring); ``stacks``: the stack ids in scope (default all)."""
    templates = templates or load_templates()
    if goal not in ("modules", "cells"):
        raise PlanError(f"goal must be 'modules' or 'cells', got {goal!r}")
    if stacks:
        unknown = [s for s in stacks if s not in pack.stacks]
        if unknown:
            raise PlanError(f"unknown stack {unknown[0]!r} in pack {pack.name}; valid stacks: "
                            f"{', '.join(pack.stacks)}")
    scope = list(stacks) if stacks else list(pack.stacks)
    # every template match over the whole pack: item → (template, action); the first template to select wins
    match: dict[str, tuple[StepTemplate, ActionTemplate]] = {}
    steps: list[StepInfo] = []
    for st in sorted(templates.steps, key=lambda s: s.step):
        info = StepInfo(st.step, st.name, st.group, st.level, "planned")
        steps.append(info)
        if st.goal == "cells" and goal == "modules":
            info.status = "beyond the goal"
            continue
        for act in st.actions:
            for item in select(pack, act):
                match.setdefault(item, (st, act))
    # the scope: matched items of the stacks in scope and outside every stack, and their prerequisites
    wanted = [i for i in match if _stack_of(pack, i) is None or _stack_of(pack, i) in scope]
    items: list[str] = []
    seen: set[str] = set()
    for i in wanted:
        for x in pack.prerequisites(i) + [i]:
            if x in seen:
                continue
            if x not in match:
                needs = i if x != i else "the plan"
                raise PlanError(f"{x!r} must come off before {needs!r} but no step template removes it "
                                f"(a {pack.get(x).__class__.__name__.lower()} of type "
                                f"{getattr(pack.get(x), 'type', getattr(pack.get(x), 'kind', '?'))})")
            seen.add(x)
            items.append(x)
    g = nx.DiGraph()
    tid_of: dict[str, str] = {}
    by_step = {s.step: s for s in steps}
    for item in items:
        st, act = match[item]
        p = _position(pack, item)
        tid = f"{st.step:02d}.{act.skill}.{item}"
        kind = "fastener" if item in pack.fasteners else "component"
        ttype = pack.components[pack.fasteners[item].holds].type if kind == "fastener" else pack.components[item].type
        task = Task(id=tid, step=st.step, step_name=st.name, level=st.level, skill=act.skill, target=item,
                    target_kind=kind, target_type=ttype, tools=_tools(pack, act.skill, item),
                    force_limit_n=act.force_limit_n, expected_s=act.expected_s, manual_s=act.manual_s,
                    assist=act.assist, stack=_stack_of(pack, item), position_p=[float(v) for v in p], zone=_zone(p))
        g.add_node(tid, task=task)
        tid_of[item] = tid
        by_step[st.step].tasks.append(tid)
    for item, tid in tid_of.items():
        for b in pack.blockers(item):
            if b in tid_of:
                g.add_edge(tid_of[b], tid)
    for item, tid in tid_of.items():
        st, _ = match[item]
        if st.after_children and item in pack.components:
            for child_item, ctid in tid_of.items():
                if child_item in pack.components and pack.components[child_item].parent == item:
                    g.add_edge(ctid, tid)
                    for f in pack.components[child_item].fasteners:
                        if f in tid_of:
                            g.add_edge(tid_of[f], tid)
    for s in steps:
        if s.status == "planned" and not s.tasks:
            s.status = "not in this pack"
    plan = Plan(pack=pack.name, stacks=scope, goal=goal, graph=g, steps=steps,
                thesis_counts=dict(templates.thesis_counts))
    plan.validate(pack)
    return plan
