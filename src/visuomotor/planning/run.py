r"""``visuomotor disassemble``: a pack in the simulated cell from closed to sorted modules.

1. load the pack and the set-up, displace the pack as delivered (seeded);
2. build the plan (:func:`~visuomotor.planning.plan.build_plan`), find each task's candidate executors
   (:mod:`~visuomotor.planning.allocation`), allocate and schedule (:mod:`~visuomotor.planning.schedule`) —
   timed: the *planning time*; solve the same problem symbolically (:mod:`~visuomotor.planning.pddl`) and
   record whether the two agree;
3. execute the behaviour tree (:mod:`~visuomotor.planning.executor`), checkpointing after every task;
4. write ``log.jsonl`` (one line per attempt and per re-planning), ``summary.json``, ``plan.json`` and
   ``report.html`` (:mod:`~visuomotor.planning.report`).

Exit status of the CLI: 0 completed, 1 not completed (an operator aborted, or ticks ran out), 2 bad input.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from pathlib import Path
from typing import Any, Callable

from pydantic import BaseModel, ConfigDict, Field, field_validator

from visuomotor.disassembly.faults import FAULTS, parse_faults
from visuomotor.disassembly.pack import load_pack
from visuomotor.disassembly.setups import load_setup
from visuomotor.disassembly.trial import jittered_setup
from visuomotor.io import write_json_atomic
from visuomotor.planning import pddl
from visuomotor.planning.allocation import OPERATOR, arm_infos, candidates
from visuomotor.planning.executor import Execution, SceneState, execute
from visuomotor.planning.operator import OPERATOR_NAMES, OPERATORS, Operator
from visuomotor.planning.plan import Plan, PlanError, build_plan
from visuomotor.planning.schedule import Slot, allocate, check_precedence, list_schedule, single_arm_schedule
from visuomotor.planning.templates import load_templates

import numpy as np

#: CLI stack names (the thesis' words) → pack stack ids
STACK_ALIASES = {"front-left": "front_lh", "front-right": "front_rh", "rear": "rear"}


class DisassembleConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    pack: str = "leaf2011"
    stacks: list[str] = Field(default_factory=list)  # empty: every stack
    setup: str = "setup1"
    faults: dict[str, float] = Field(default_factory=dict)
    operator: str = "simulated"
    seed: int = Field(0, ge=0, le=2**31 - 1)
    retries: int = Field(2, ge=1, le=10)  # automatic attempts before the operator takes over
    goal: str = "modules"
    engine: str = pddl.ENGINE
    replan: bool = True
    pack_params: dict[str, Any] = Field(default_factory=dict)
    templates: str | None = None

    @field_validator("setup")
    @classmethod
    def _setup(cls, v: str) -> str:
        return resolve_setup(v)

    @field_validator("stacks")
    @classmethod
    def _stacks(cls, v: list[str]) -> list[str]:
        return [STACK_ALIASES.get(s, s) for s in v]


def parse_fault_spec(text: str | None) -> dict[str, float]:
    """As ``visuomotor cell --faults``, plus ``all:P`` (every fault with probability P per attempt)."""
    if not text:
        return {}
    out: dict[str, float] = {}
    rest = []
    for part in text.split(","):
        name, _, p = part.strip().partition(":")
        if name == "all":
            prob = float(p) if p else 1.0
            if not 0.0 <= prob <= 1.0:
                raise ValueError(f"fault probability must be within [0, 1], got {prob} for all")
            out.update({f: prob for f in FAULTS})
        elif part.strip():
            rest.append(part)
    out.update(parse_faults(",".join(rest)))
    return out


def resolve_stacks(pack_stacks: list[str], names: list[str]) -> list[str]:
    out = []
    for n in names:
        s = STACK_ALIASES.get(n, n)
        if s not in pack_stacks:
            raise PlanError(f"unknown stack {n!r}; valid stacks: {', '.join(pack_stacks)} "
                            f"(or {', '.join(k for k, v in STACK_ALIASES.items() if v in pack_stacks)})")
        out.append(s)
    return out


def resolve_setup(name: str) -> str:
    return f"setup{name}" if name.isdigit() else name


def prepare(cfg: DisassembleConfig) -> dict[str, Any]:
    """Pack, set-up, plan, candidates, allocation, schedules and the symbolic cross-check (no execution)."""
    pack = load_pack(cfg.pack, cfg.pack_params)
    setup = jittered_setup(load_setup(resolve_setup(cfg.setup)), np.random.default_rng([cfg.seed, 7]))
    if cfg.operator not in OPERATOR_NAMES:
        raise PlanError(f"unknown operator {cfg.operator!r}; valid operators: {', '.join(OPERATOR_NAMES)}")
    t0 = time.perf_counter()
    plan = build_plan(pack, resolve_stacks(list(pack.stacks), cfg.stacks) or None, cfg.goal,
                      load_templates(cfg.templates))
    build_s = time.perf_counter() - t0
    from visuomotor.disassembly.scene import arm_chain

    # set-up preparation, not planning: the kinematics kernels' compilation (once per machine) and the arms'
    # sampled workspaces (once per set-up and process)
    for arm in setup.arms:
        chain = arm_chain(arm)
        chain.fk(chain.q_home)
    arm_infos(setup)
    t0 = time.perf_counter()
    cand = candidates(plan, pack, setup)
    plan.validate(pack, cand)
    assign = allocate(plan, cand)
    sched = list_schedule(plan, assign)
    planning_s = time.perf_counter() - t0
    single = single_arm_schedule(plan, assign)
    sym = pddl.solve(plan, cand, engine=cfg.engine)
    fb = pddl.topological_fallback(plan, cand)
    cmp = pddl.compare(plan, sym, fb)
    return {"pack": pack, "setup": setup, "plan": plan, "candidates": cand, "assign": assign, "schedule": sched,
            "single": single, "symbolic": sym, "fallback": fb, "comparison": cmp, "build_s": build_s,
            "planning_s": planning_s}


def disassemble(cfg: DisassembleConfig, out: str | Path | None, resume: bool = False,
                operator: Operator | None = None, stop_after: int | None = None,
                progress: Callable[[str], None] | None = None, report: bool = True,
                runner: Callable[..., Any] | None = None) -> dict[str, Any]:
    """Plan and execute (see the module docstring); returns the summary."""
    outp = Path(out) if out is not None else None
    prep = prepare(cfg)
    pack, setup, plan = prep["pack"], prep["setup"], prep["plan"]
    state_path = outp / "state.json" if outp is not None else None
    if outp is not None:
        outp.mkdir(parents=True, exist_ok=True)
    if resume and state_path is not None and state_path.is_file():
        saved = json.loads((outp / "config.json").read_text()) if (outp / "config.json").is_file() else None
        if saved is not None and saved != cfg.model_dump():
            raise PlanError(f"--resume: {outp}/config.json was written by a different configuration; use another "
                            f"--out or the same options")
        state = SceneState.load(state_path)
        _truncate_log(outp / "log.jsonl", state.log_lines)
        if (outp / "plan.json").is_file():  # the planning times are the original run's
            pj = json.loads((outp / "plan.json").read_text())
            prep["planning_s"], prep["build_s"] = pj.get("planning_s", prep["planning_s"]), pj.get("build_s",
                                                                                                      prep["build_s"])
    else:
        state = SceneState(order=prep["schedule"].order(), assign=dict(prep["assign"]),
                           capable={k: [a for a in v if a != OPERATOR] for k, v in prep["candidates"].items()})
        if outp is not None:
            (outp / "log.jsonl").write_text("")
            write_json_atomic(outp / "config.json", cfg.model_dump())
            write_json_atomic(outp / "plan.json", plan_json(plan, prep))
            state.save(state_path)  # type: ignore[arg-type]
    if operator is None and cfg.operator not in OPERATORS:
        raise PlanError(f"the {cfg.operator!r} operator is started by the command line "
                        f"(visuomotor disassemble --operator {cfg.operator}); pass it as operator=")
    op = operator or OPERATORS[cfg.operator]()
    ex = Execution(pack, setup, plan, state, op, cfg.faults, cfg.seed, outp, retries=cfg.retries,
                   replan=cfg.replan, engine=cfg.engine, stop_after=stop_after, progress=progress,
                   runner=runner)
    t0 = time.perf_counter()
    status = execute(ex)
    wall = time.perf_counter() - t0
    summary = summarize(plan, state, prep, ex, status.name, wall)
    if outp is not None:
        write_json_atomic(outp / "summary.json", summary)
        if report:
            from visuomotor.planning.report import write_report

            write_report(outp, plan, state, summary, pack)
    return summary


def _truncate_log(path: Path, n: int) -> None:
    """Drop the log lines of a task that was interrupted before its commit (it is redone)."""
    if not path.is_file():
        return
    lines = path.read_text().splitlines(keepends=True)
    if len(lines) > n:
        path.write_text("".join(lines[:n]))


def plan_json(plan: Plan, prep: dict[str, Any]) -> dict[str, Any]:
    return {"summary": plan.summary(), "planning_s": prep["planning_s"], "build_s": prep["build_s"],
            "tasks": [t.as_dict() for t in plan.tasks.values()],
            "edges": [list(e) for e in plan.graph.edges], "candidates": prep["candidates"],
            "assign": prep["assign"], "schedule": prep["schedule"].as_dict(),
            "single_arm_schedule": prep["single"].as_dict(), "symbolic": prep["symbolic"].as_dict(),
            "symbolic_vs_fallback": prep["comparison"].as_dict()}


def _records(state: SceneState, path: Path | None) -> list[dict[str, Any]]:
    if path is None or not path.is_file():
        return []
    return [json.loads(x) for x in path.read_text().splitlines() if x.strip()]


def summarize(plan: Plan, state: SceneState, prep: dict[str, Any], ex: Execution, status: str,
              wall_s: float) -> dict[str, Any]:
    tasks = plan.tasks
    done = state.done
    auto_tasks = [n for n, t in tasks.items() if t.automatic]
    # At/S-At tasks some arm of the set-up can do (tool and reach), as planned
    robot_tasks = [n for n in auto_tasks if [a for a in prep["candidates"].get(n, []) if a != OPERATOR]]
    done_auto = [n for n in done if done[n]["executor"] == "auto"]
    records = _records(state, ex.out / "log.jsonl" if ex.out is not None else None)
    attempts = [r for r in records if r.get("type") == "attempt"]
    replans = [r for r in records if r.get("type") == "replan"]
    failures = Counter(r["reason"] for r in attempts if r["outcome"] == "failure" and r["executor"] == "auto")
    takeovers = Counter(d["handed_over_after"] or ("M step" if not tasks[n].automatic else "no capable arm")
                        for n, d in done.items() if d["executor"] == "teleop")
    slots = {n: Slot(n, d["executor"], d["start_s"], d["end_s"]) for n, d in done.items()}
    durations = {n: d.get("busy_s", d["end_s"] - d["start_s"]) for n, d in done.items()}
    final_assign = {n: (d["arm"] if d["executor"] == "auto" else OPERATOR) for n, d in done.items()}
    single = single_arm_schedule(plan, final_assign, durations=durations) if len(done) == len(tasks) else None
    makespan = max((d["end_s"] for d in done.values()), default=0.0)
    retries = sum(max(0, d["attempts"] - 1) for n, d in done.items() if d["executor"] == "auto") + sum(
        max(0, d["attempts"] - 1) for n, d in done.items() if d["executor"] == "teleop" and d["attempts"] > 0)
    by_level: dict[str, dict[str, int]] = {}
    for n, t in tasks.items():
        b = by_level.setdefault(t.level, {"tasks": 0, "auto": 0, "teleop": 0})
        b["tasks"] += 1
        if n in done:
            b[done[n]["executor"] if done[n]["executor"] == "auto" else "teleop"] += 1
    rs = [r["replan_s"] for r in replans]
    return {
        "completed": status == "SUCCESS" and len(done) == len(tasks) and not state.aborted,
        "status": status, "aborted": state.aborted,
        "pack": plan.pack, "stacks": plan.stacks, "setup": ex.setup.name, "seed": ex.seed,
        "faults": ex.faults, "operator": ex.operator.name,
        "steps_total": len(tasks), "steps_done": len(done), "steps_auto": len(done_auto),
        "steps_teleop": len(done) - len(done_auto), "auto_capable_tasks": len(auto_tasks),
        "automated_share": len(done_auto) / len(auto_tasks) if auto_tasks else None,
        "robot_capable_tasks": len(robot_tasks),
        "automated_share_of_capable": sum(1 for n in done_auto if n in robot_tasks) / len(robot_tasks)
        if robot_tasks else None,
        "retries": retries, "attempts_auto": sum(1 for r in attempts if r["executor"] == "auto"),
        "failures_by_reason": dict(failures), "takeovers_by_cause": dict(takeovers), "by_level": by_level,
        "makespan_s": makespan,
        "single_arm_makespan_s": single.makespan_s if single is not None else None,
        "makespan_ratio": makespan / single.makespan_s if single is not None and single.makespan_s > 0 else None,
        "planned_makespan_s": prep["schedule"].makespan_s,
        "planned_single_arm_makespan_s": prep["single"].makespan_s,
        "planned_makespan_ratio": prep["schedule"].makespan_s / prep["single"].makespan_s
        if prep["single"].makespan_s > 0 else None,
        "precedence_violations": check_precedence(plan, slots) if len(done) == len(tasks) else None,
        "plan_build_s": prep["build_s"], "planning_s": prep["planning_s"],
        "symbolic": prep["symbolic"].as_dict(), "symbolic_agrees": prep["comparison"].agree,
        "replans": len(replans), "replan_s_max": max(rs) if rs else None,
        "replan_s_median": float(np.median(rs)) if rs else None,
        "replan_disagreements": sum(1 for r in replans if not r["agree"]),
        "step_counts": plan.counts(), "thesis_counts": plan.thesis_counts, "task_counts": plan.task_counts(),
        "bins": {k: len(v) for k, v in state.bins.items()},
        "modules_sorted": {k: sum(1 for x in v if x in ex.pack.components and ex.pack.components[x].type == "module")
                           for k, v in state.bins.items()},
        "wall_s": wall_s,
    }
