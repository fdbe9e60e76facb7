r"""Report of ``visuomotor disassemble``: ``DIR/report.html`` + ``DIR/report.md`` + ``DIR/figures/*.png``.

Built from what a run leaves in its folder — the plan, the scene state, the summary and ``log.jsonl`` — so that
:func:`write_report_from_dir` can rebuild it later from the files alone:

- the headline (completed, tasks automatic / by the operator, automated share, retries, the makespan against the
  single-arm baseline, planning and re-planning times, the symbolic planner against its fallback, precedence
  violations);
- a Gantt chart of every attempt per executor (each arm and the operator) against the planned schedule;
- the plan graph in layers of topological generations, coloured by how each task ended;
- the final pack state: a top view of every target by how it came off, and where the modules went;
- thesis Table 5.1 step by step (planned / not in this pack / beyond the goal, tasks, who did them), the plan's
  step counts per automation level next to the thesis', failures by reason, operator takeovers by cause, and the
  attempt log.

Missing numbers (an interrupted run, an older run folder) print as "—"; nothing here claims more than the files
say.
"""

from __future__ import annotations

import json
import warnings
from collections import Counter
from dataclasses import asdict, is_dataclass
from pathlib import Path
from typing import Any, Callable

import networkx as nx
import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle

from visuomotor.reporting import (
    Bullets,
    Cell,
    Heading,
    Image,
    Para,
    Table,
    fmt,
    render_html,
    render_markdown,
    save_png,
)
from visuomotor.io import write_text_atomic
from visuomotor.planning.allocation import OPERATOR
from visuomotor.planning.plan import Plan, StepInfo, Task

DASH = "—"
LOG_ROWS = 200

#: colours of the Gantt bars (attempt kinds)
BAR_COLORS = {
    "auto_success": "#2f9e44",
    "auto_failure": "#d62728",
    "takeover": "#1f77b4",  # the operator finishing a task after a failed automatic attempt
    "manual": "#9e9e9e",  # an M task, or a task no arm can do
    "assist": "#a5d8ff",  # the operator's part of an S-At task (staging)
    "operator_failure": "#222222",  # the operator aborted
}
BAR_LABELS = {
    "auto_success": "automatic attempt: success",
    "auto_failure": "automatic attempt: failure",
    "takeover": "operator after a failure",
    "manual": "operator (M step / no capable arm)",
    "assist": "operator assist (staging)",
    "operator_failure": "operator aborted",
}
#: how a task ended (graph nodes, top view)
OUTCOMES = ("auto", "takeover", "manual", "no_arm", "not_done")
OUTCOME_COLORS = {"auto": "#2f9e44", "takeover": "#1f77b4", "manual": "#9e9e9e", "no_arm": "#9c36b5",
                  "not_done": "#ffffff"}
OUTCOME_LABELS = {"auto": "done automatically", "takeover": "operator after a failure",
                  "manual": "M step by the operator", "no_arm": "operator: no capable arm",
                  "not_done": "not done (left on the pack)"}
LEVEL_MARKERS = {"M": "s", "S-At": "^", "At": "o"}


# ==================================================================================================================
# inputs
# ==================================================================================================================
def _state_dict(state: Any) -> dict[str, Any]:
    if state is None:
        return {}
    if is_dataclass(state) and not isinstance(state, type):
        return asdict(state)
    return dict(state)


def read_log(out: Path) -> list[dict[str, Any]]:
    """The records of ``out/log.jsonl`` (a torn last line is skipped)."""
    path = Path(out) / "log.jsonl"
    if not path.is_file():
        return []
    recs = []
    for line in path.read_text().splitlines():
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(rec, dict):
            recs.append(rec)
    return recs


def plan_from_json(data: dict[str, Any]) -> Plan:
    """The :class:`Plan` of a ``plan.json`` (tasks, edges, steps): enough for the report, without the pack."""
    g = nx.DiGraph()
    fields = set(Task.__dataclass_fields__)
    for d in data.get("tasks", []):
        kw = {k: v for k, v in d.items() if k in fields}
        kw["tools"] = tuple(kw.get("tools") or ())
        g.add_node(kw["id"], task=Task(**kw))
    for u, v in data.get("edges", []):
        g.add_edge(u, v)
    s = data.get("summary") or {}
    steps = [StepInfo(**{k: v for k, v in st.items() if k in StepInfo.__dataclass_fields__})
             for st in s.get("steps", [])]
    return Plan(pack=str(s.get("pack")), stacks=list(s.get("stacks") or []), goal=str(s.get("goal", "modules")),
                graph=g, steps=steps, thesis_counts=dict(s.get("thesis_counts") or {}))


def outcome_of(task: Task, done: dict[str, Any] | None) -> str:
    """How a task ended: ``auto``, ``takeover`` (the operator after a failed attempt), ``manual`` (an M task),
    ``no_arm`` (an automatic-level task no arm could do) or ``not_done``."""
    if done is None:
        return "not_done"
    if done.get("executor") == "auto":
        return "auto"
    if not task.automatic:
        return "manual"
    return "takeover" if done.get("handed_over_after") else "no_arm"


def bar_kind(rec: dict[str, Any]) -> str:
    """The Gantt colour class of an attempt record."""
    if rec.get("executor") == "auto":
        return "auto_success" if rec.get("outcome") == "success" else "auto_failure"
    if rec.get("outcome") != "success":
        return "operator_failure"
    if "assist" in str(rec.get("name") or ""):
        return "assist"
    return "takeover" if rec.get("handed_over_after") else "manual"


def executors(records: list[dict[str, Any]], state: dict[str, Any] | None = None,
              planned: dict[str, Any] | None = None) -> list[str]:
    """The Gantt rows: every arm the run knew of (assigned, capable, attempted, planned), then the operator."""
    arms: set[str] = set()
    st = state or {}
    arms.update(v for v in (st.get("assign") or {}).values() if v)
    for v in (st.get("capable") or {}).values():
        arms.update(v or [])
    arms.update(r["arm"] for r in records if r.get("type") == "attempt" and r.get("arm"))
    arms.update(d.get("arm") for d in (st.get("done") or {}).values() if d.get("arm"))
    for s in ((planned or {}).get("schedule") or {}).get("slots") or []:
        arms.add(s.get("executor"))
    arms.discard(OPERATOR)
    arms.discard(None)  # type: ignore[arg-type]
    return sorted(arms) + [OPERATOR]


def _pct(x: Any) -> str:
    return DASH if x is None else f"{100 * float(x):.0f} %"


def _min(x: Any) -> str:
    return DASH if x is None else f"{float(x) / 60:.1f} min"


def _ratio(x: Any) -> str:
    return fmt(x, ".2f")


def _figure(out: Path, name: str, size: tuple[float, float], draw: Callable[[Figure], bool | None],
            caption: str) -> list[Any]:
    fig = Figure(figsize=size, layout="constrained")
    try:
        if draw(fig) is False:
            return []
        rel = save_png(fig, out / "figures" / name)
    except Exception as exc:  # noqa: BLE001 - a broken figure must not cost the report
        warnings.warn(f"disassembly report: figure {name} failed: {exc!r}", stacklevel=2)
        return [Para(f"Figure `{name}` could not be drawn: {exc!r}", "warn")]
    return [Image(rel, caption)]


# ==================================================================================================================
# figures
# ==================================================================================================================
def draw_gantt(fig: Figure, records: list[dict[str, Any]], rows: list[str], makespan: float | None,
               planned: dict[str, Any] | None = None) -> bool:
    attempts = [r for r in records if r.get("type") == "attempt" and r.get("start_s") is not None]
    slots = ((planned or {}).get("schedule") or {}).get("slots") or []
    if not attempts and not slots:
        return False
    axes = fig.subplots(2, 1, sharex=True, height_ratios=[1, 1]) if slots else [fig.subplots()]
    ax = axes[0]
    y = {e: i for i, e in enumerate(rows)}
    used: list[str] = []
    for kind in BAR_COLORS:
        for e in rows:
            segs = [(r["start_s"] / 60, max(0.0, r["end_s"] - r["start_s"]) / 60) for r in attempts
                    if bar_kind(r) == kind and (r.get("arm") if r.get("executor") == "auto" else OPERATOR) == e]
            if segs:
                ax.broken_barh(segs, (y[e] - 0.38, 0.76), facecolors=BAR_COLORS[kind], edgecolors="white",
                               linewidth=0.3)
                if kind not in used:
                    used.append(kind)
    ax.set_yticks(range(len(rows)), rows)
    ax.set_ylim(len(rows) - 0.5, -0.5)
    ax.set_title("executed (every attempt)", fontsize=9, loc="left")
    handles: list[Any] = [Patch(color=BAR_COLORS[k], label=BAR_LABELS[k]) for k in used]
    if makespan:
        for a in axes:
            a.axvline(makespan / 60, color="k", lw=1.2)
        handles.append(Line2D([], [], color="k", lw=1.2, label=f"makespan {makespan / 60:.1f} min"))
    if slots:
        bx = axes[1]
        prow = [e for e in rows if any(s.get("executor") == e for s in slots)] or rows
        py = {e: i for i, e in enumerate(prow)}
        for e in prow:
            segs = [(s["start_s"] / 60, (s["end_s"] - s["start_s"]) / 60) for s in slots if s.get("executor") == e]
            if segs:
                bx.broken_barh(segs, (py[e] - 0.38, 0.76), facecolors="#ced4da" if e == OPERATOR else "#8ce99a",
                               edgecolors="white", linewidth=0.3)
        pm = (planned or {}).get("schedule", {}).get("makespan_s")
        if pm:
            for a in axes:
                a.axvline(pm / 60, color="#666666", lw=1.0, ls="--")
            handles.append(Line2D([], [], color="#666666", lw=1.0, ls="--",
                                  label=f"planned makespan {pm / 60:.1f} min"))
        bx.set_yticks(range(len(prow)), prow)
        bx.set_ylim(len(prow) - 0.5, -0.5)
        bx.set_title("planned (expected durations, before execution)", fontsize=9, loc="left")
        bx.set_xlabel("time (min)")
        bx.grid(axis="x", alpha=0.3)
    else:
        ax.set_xlabel("time (min)")
    ax.grid(axis="x", alpha=0.3)
    ax.set_xlim(left=0)
    fig.legend(handles=handles, loc="outside lower center", ncol=min(4, len(handles)), fontsize=7, frameon=False)
    return True


def graph_layout(plan: Plan) -> dict[str, tuple[float, float]]:
    """x = topological generation, y = rank within the generation (by step, then id), centred."""
    pos: dict[str, tuple[float, float]] = {}
    for x, gen in enumerate(nx.topological_generations(plan.graph)):
        nodes = sorted(gen, key=lambda n: (plan.task(n).step, n))
        for i, n in enumerate(nodes):
            pos[n] = (float(x), i - (len(nodes) - 1) / 2)
    return pos


def draw_plan_graph(fig: Figure, plan: Plan, done: dict[str, Any]) -> bool:
    g = plan.graph
    if g.number_of_nodes() == 0:
        return False
    pos = graph_layout(plan)
    ax = fig.subplots()
    n = g.number_of_nodes()
    if g.number_of_edges():
        from matplotlib.collections import LineCollection

        segs = [[pos[u], pos[v]] for u, v in g.edges]
        ax.add_collection(LineCollection(segs, colors="#868e96", linewidths=0.4 if n > 60 else 0.7,
                                         alpha=0.35 if n > 60 else 0.6, zorder=1))
    size = 26 if n > 150 else (40 if n > 60 else 110)
    tasks = plan.tasks
    for level, marker in LEVEL_MARKERS.items():
        for oc in OUTCOMES:
            ns = [k for k, t in tasks.items() if t.level == level and outcome_of(t, done.get(k)) == oc]
            if not ns:
                continue
            xy = np.array([pos[k] for k in ns])
            ax.scatter(xy[:, 0], xy[:, 1], s=size, marker=marker, c=OUTCOME_COLORS[oc],
                       edgecolors="#c92a2a" if oc == "not_done" else "#343a40", linewidths=0.5, zorder=3)
    if n <= 60:  # small plans: the step number next to each node
        for k, (x, yy) in pos.items():
            ax.annotate(str(tasks[k].step), (x, yy), xytext=(4, 3), textcoords="offset points", fontsize=6,
                        color="#495057")
    gens = list(nx.topological_generations(g))
    ax.set_xticks(range(len(gens)),
                  [f"{i}\nsteps " + ",".join(str(s) for s in sorted({tasks[k].step for k in gen}))
                   if len({tasks[k].step for k in gen}) <= 4 else f"{i}\n{len({tasks[k].step for k in gen})} steps"
                   for i, gen in enumerate(gens)], fontsize=6)
    ax.set_xlabel("topological generation (tasks whose predecessors are all in earlier columns)", fontsize=8)
    ax.set_yticks([])
    for s in ("left", "right", "top"):
        ax.spines[s].set_visible(False)
    ax.set_xlim(-0.6, len(gens) - 0.4)
    present = Counter(outcome_of(t, done.get(k)) for k, t in tasks.items())
    handles: list[Any] = [Patch(facecolor=OUTCOME_COLORS[o], edgecolor="#343a40",
                                label=f"{OUTCOME_LABELS[o]} ({present[o]})") for o in OUTCOMES if present[o]]
    lv = Counter(t.level for t in tasks.values())
    handles += [Line2D([], [], marker=m, ls="", color="#495057", markerfacecolor="white", label=f"{lvl} ({lv[lvl]})")
                for lvl, m in LEVEL_MARKERS.items() if lv[lvl]]
    fig.legend(handles=handles, loc="outside right upper", fontsize=7, frameon=False)
    return True


def _outline(pack: Any) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(type, xy-min, xy-max) of every component of the pack (the top view's background)."""
    out = []
    if pack is None:
        return out
    for c in getattr(pack, "components", {}).values():
        try:
            lo, hi = c.aabb()
        except Exception:  # noqa: BLE001 - an outline is decoration
            continue
        out.append((c.type, np.asarray(lo)[:2], np.asarray(hi)[:2]))
    return out


def spread_positions(plan: Plan, tol_m: float = 0.006) -> dict[str, tuple[float, float]]:
    """x-y of every task target; targets on top of each other (a cover over its modules, a bus bar and its bolts
    seen from above) are spread on a small circle so that each stays visible."""
    tasks = plan.tasks
    if not tasks:
        return {}
    xy = {k: (float(t.position_p[0]), float(t.position_p[1])) for k, t in tasks.items()}
    pts = np.array(list(xy.values()))
    span = float(max(np.ptp(pts[:, 0]), np.ptp(pts[:, 1]), 0.05))
    groups: dict[tuple[int, int], list[str]] = {}
    for k, (x, y) in xy.items():
        groups.setdefault((round(x / tol_m), round(y / tol_m)), []).append(k)
    out = dict(xy)
    for ks in groups.values():
        if len(ks) < 2:
            continue
        r = 0.012 * span * (1 + len(ks) / 8)
        for i, k in enumerate(sorted(ks)):
            a = 2 * np.pi * i / len(ks)
            out[k] = (xy[k][0] + r * np.cos(a), xy[k][1] + r * np.sin(a))
    return out


def draw_top_view(fig: Figure, plan: Plan, done: dict[str, Any], pack: Any, modules_sorted: dict[str, int],
                  bins: dict[str, int]) -> bool:
    tasks = plan.tasks
    if not tasks:
        return False
    ax, bx = fig.subplots(1, 2, width_ratios=[3, 1])
    for typ, lo, hi in _outline(pack):
        big = typ in ("lower_case", "upper_case", "tray")
        ax.add_patch(Rectangle(tuple(lo), *(hi - lo), fill=False, lw=0.4 if not big else 0.8,
                               ec="#adb5bd" if not big else "#868e96", zorder=0))
    xy_of = spread_positions(plan)
    present: Counter[str] = Counter()
    for kind, marker, size in (("component", "s", 46), ("fastener", "o", 12)):
        for oc in OUTCOMES:
            ks = [k for k, t in tasks.items() if t.target_kind == kind and outcome_of(t, done.get(k)) == oc]
            if not ks:
                continue
            present[oc] += len(ks)
            xy = np.array([xy_of[k] for k in ks])
            ax.scatter(xy[:, 0], xy[:, 1], s=size, marker=marker, c=OUTCOME_COLORS[oc], alpha=0.85,
                       edgecolors="#c92a2a" if oc == "not_done" else "#343a40", linewidths=0.4,
                       zorder=3 if kind == "fastener" else 2)
    pts = np.array(list(xy_of.values()))
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    lo, hi = lo - np.maximum(0.04, 0.08 * (hi - lo)), hi + np.maximum(0.04, 0.08 * (hi - lo))
    c, span = (lo + hi) / 2, hi - lo
    span = np.maximum(span, [span[1] * 1.5, span[0] / 1.5])  # a landscape window: some context around the targets
    ax.set_xlim(c[0] - span[0] / 2, c[0] + span[0] / 2)
    ax.set_ylim(c[1] - span[1] / 2, c[1] + span[1] / 2)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (m, pack frame)")
    ax.set_ylabel("y (m)")
    ax.set_title("every task target, seen from above (coincident ones spread)", fontsize=9, loc="left")
    handles: list[Any] = [Patch(facecolor=OUTCOME_COLORS[o], edgecolor="#343a40",
                                label=f"{OUTCOME_LABELS[o]} ({present[o]})") for o in OUTCOMES if present[o]]
    handles += [Line2D([], [], marker="s", ls="", color="#495057", markerfacecolor="white", label="component"),
                Line2D([], [], marker="o", ls="", color="#495057", markerfacecolor="white", markersize=4,
                       label="fastener")]
    ax.legend(handles=handles, fontsize=6, loc="upper left", bbox_to_anchor=(0.0, -0.13), ncol=3, frameon=False)
    cats = list(dict.fromkeys(["reuse", "second_life", "recycle", "waste", *modules_sorted, *bins]))
    mods = [int(modules_sorted.get(c, 0)) for c in cats]
    other = [max(0, int(bins.get(c, 0)) - int(modules_sorted.get(c, 0))) for c in cats]
    x = np.arange(len(cats))
    bx.bar(x, mods, color="#f08c00", label="modules")
    bx.bar(x, other, bottom=mods, color="#dee2e6", label="other parts")
    for i, (m, o) in enumerate(zip(mods, other)):
        if m:
            bx.annotate(f"{m} module{'s' if m != 1 else ''}", (i, m + o), xytext=(0, 2), textcoords="offset points",
                        ha="center", va="bottom", fontsize=7)
    bx.set_xticks(x, cats, rotation=30, ha="right", fontsize=7)
    bx.set_ylabel("parts in the bin")
    bx.set_title("where the parts went", fontsize=9, loc="left")
    bx.legend(fontsize=7, frameon=False)
    bx.grid(axis="y", alpha=0.3)
    return True


# ==================================================================================================================
# sections
# ==================================================================================================================
def _header(summary: dict[str, Any], plan: Plan, state: dict[str, Any]) -> list[Any]:
    s = summary
    done = state.get("done") or {}
    ok = bool(s.get("completed"))
    faults = s.get("faults") or {}
    ftxt = ", ".join(f"{k} {v:g}" for k, v in faults.items()) if faults else "none"
    if faults and len(set(faults.values())) == 1 and len(faults) > 3:
        ftxt = f"every fault with probability {next(iter(faults.values())):g} per attempt ({', '.join(faults)})"
    verdict = (Para(f"Completed: all {len(plan.tasks)} tasks done, the pack is down to sorted modules.", "good")
               if ok else Para(f"Not completed: {len(done)} of {len(plan.tasks)} tasks done (status "
                               f"{s.get('status')}{'; ' + str(s.get('aborted')) if s.get('aborted') else ''}).",
                               "warn"))
    return [
        Heading(f"Disassembly of {s.get('pack', plan.pack)}", 1),
        Para("The plan expands thesis Table 5.1 onto the pack model (one task per fastener, part or module, edges "
             "from what blocks what); each task goes to an arm that can do it or to the operator, and a behaviour "
             "tree runs it in the simulated cell: automatic attempts first (At and S-At), retries, the operator "
             "taking over after the last failed attempt, re-planning of the remaining tasks after every failure. "
             "Times are simulated seconds: arms and the operator work in parallel where the precedence graph and "
             "the zone lock allow."),
        Bullets([
            f"pack `{s.get('pack', plan.pack)}`, stacks {', '.join(f'`{x}`' for x in s.get('stacks') or plan.stacks)}; "
            f"set-up `{s.get('setup')}`; seed {s.get('seed')}; operator `{s.get('operator')}`",
            f"faults: {ftxt}",
            f"{plan.graph.number_of_nodes()} tasks, {plan.graph.number_of_edges()} precedence edges; wall time "
            f"{fmt(s.get('wall_s'), '.0f')} s",
        ]),
        verdict,
    ]


def _headline(summary: dict[str, Any]) -> list[Any]:
    s = summary
    sym = s.get("symbolic") or {}
    pv = s.get("precedence_violations")
    agree = s.get("symbolic_agrees")
    rows: list[list[Any]] = [
        ["completed", Cell("yes" if s.get("completed") else "no", "good" if s.get("completed") else "bad")],
        ["tasks: total / done / automatic / operator",
         f"{s.get('steps_total')} / {s.get('steps_done')} / {s.get('steps_auto')} / {s.get('steps_teleop')}"],
        ["automated share (automatic / At+S-At tasks)",
         f"{_pct(s.get('automated_share'))} ({s.get('steps_auto')}/{s.get('auto_capable_tasks')})"],
        ["retries (extra automatic attempts) / automatic attempts", f"{s.get('retries')} / {s.get('attempts_auto')}"],
        ["makespan: multi-arm / single-arm baseline (ratio)",
         f"{_min(s.get('makespan_s'))} / {_min(s.get('single_arm_makespan_s'))} ({_ratio(s.get('makespan_ratio'))})"],
        ["planned makespan: multi-arm / single-arm (ratio)",
         f"{_min(s.get('planned_makespan_s'))} / {_min(s.get('planned_single_arm_makespan_s'))} "
         f"({_ratio(s.get('planned_makespan_ratio'))})"],
        ["planning time (allocation + schedule) / plan build", f"{fmt(s.get('planning_s'), '.3f')} s / "
                                                               f"{fmt(s.get('plan_build_s'), '.3f')} s"],
        ["symbolic planner", f"{sym.get('engine', DASH)}: {sym.get('status', DASH)} in "
                             f"{fmt(sym.get('solve_s'), '.2f')} s, cost {sym.get('cost', DASH)}"],
        ["symbolic plan vs topological fallback",
         Cell(DASH if agree is None else ("agree" if agree else "disagree"), "" if agree is None else
              ("good" if agree else "warn"))],
        ["re-plans: count / max / median time",
         f"{s.get('replans', 0)} / {fmt(s.get('replan_s_max'), '.3f')} s / {fmt(s.get('replan_s_median'), '.3f')} s"
         + (f" ({s['replan_disagreements']} disagreeing with the fallback)" if s.get("replan_disagreements") else "")],
        ["precedence violations", Cell(DASH if pv is None else str(pv), "" if pv is None else
                                       ("good" if pv == 0 else "bad"))],
    ]
    return [Heading("Headline"), Table(["quantity", "value"], rows,
                                       "The single-arm baseline: one arm with every tool doing every task in sequence "
                                       "(the operator's too) with the durations this run took, 30 s per tool change; "
                                       "the planned numbers use the templates' expected durations.")]


def _figures(out: Path, plan: Plan, state: dict[str, Any], summary: dict[str, Any], pack: Any,
             records: list[dict[str, Any]], planned: dict[str, Any] | None) -> list[Any]:
    done = state.get("done") or {}
    rows = executors(records, state, planned)
    n_att = sum(1 for r in records if r.get("type") == "attempt")
    h = 0.42 * len(rows) + 1.0
    blocks: list[Any] = [Heading("Timeline")]
    blocks += _figure(out, "gantt.png", (11, 2 * h + 1.2 if planned else h + 1.2),
                      lambda f: draw_gantt(f, records, rows, summary.get("makespan_s"), planned),
                      f"Gantt chart: {n_att} attempts on the executors {', '.join(rows)} (top), against the schedule "
                      "planned before execution (bottom). Green: automatic success, red: automatic failure, blue: "
                      "the operator finishing a task after a failed attempt, grey: M steps and tasks no arm can do.")
    blocks.append(Heading("Plan"))
    gens = list(nx.topological_generations(plan.graph)) if plan.graph.number_of_nodes() else []
    width = max(len(g) for g in gens) if gens else 1
    blocks += _figure(out, "plan_graph.png", (max(7.0, 0.9 * len(gens) + 3.5), max(3.2, 0.16 * width + 1.6)),
                      lambda f: draw_plan_graph(f, plan, done),
                      "The precedence graph in layers (a column: tasks whose predecessors are all to the left), "
                      "coloured by how each task ended; marker: automation level (square M, triangle S-At, circle "
                      "At).")
    blocks.append(Heading("Final pack state"))
    blocks += _figure(out, "pack_state.png", (11, 5.2),
                      lambda f: draw_top_view(f, plan, done, pack, summary.get("modules_sorted") or {},
                                              summary.get("bins") or {}),
                      "Left: the target of every task in the pack frame (components as squares, fasteners as dots), "
                      "by how it came off; grey outlines: the pack's parts. Right: parts per bin category, the "
                      "modules by the sorting decision.")
    return blocks


def _steps(plan: Plan, state: dict[str, Any], summary: dict[str, Any]) -> list[Any]:
    done = state.get("done") or {}
    rows = []
    for s in plan.steps:
        n_auto = sum(1 for t in s.tasks if (done.get(t) or {}).get("executor") == "auto")
        n_op = sum(1 for t in s.tasks if t in done and done[t].get("executor") != "auto")
        left = len(s.tasks) - n_auto - n_op
        status = s.status
        kind = "muted" if s.status != "planned" else ""
        if s.status == "planned" and s.tasks:
            status = "planned, done" if left == 0 else f"planned, {left} left"
            kind = "good" if left == 0 else "bad"
        rows.append([str(s.step), s.name, s.level, Cell(status, kind), str(len(s.tasks)) if s.tasks else DASH,
                     str(n_auto) if s.tasks else DASH, str(n_op) if s.tasks else DASH])
    counts = summary.get("step_counts") or plan.counts()
    thesis = summary.get("thesis_counts") or plan.thesis_counts
    tcounts = summary.get("task_counts") or plan.task_counts()
    by_level = summary.get("by_level") or {}
    lrows = []
    for lv in ("M", "S-At", "At"):
        b = by_level.get(lv) or {}
        lrows.append([lv, str(counts.get(lv, 0)), str(thesis.get(lv, DASH)), str(tcounts.get(lv, 0)),
                      str(b.get("auto", DASH)), str(b.get("teleop", DASH))])
    lrows.append(["all", str(sum(counts.values())), str(sum(thesis.values())) if thesis else DASH,
                  str(sum(tcounts.values())), str(sum((by_level.get(lv) or {}).get("auto", 0) for lv in by_level)),
                  str(sum((by_level.get(lv) or {}).get("teleop", 0) for lv in by_level))])
    return [
        Heading("Table 5.1 step by step"),
        Table(["step", "name", "level", "status", "tasks", "automatic", "operator"], rows,
              "Every row of thesis Table 5.1: planned (with how its tasks ended), not in this pack (the pack has "
              "nothing the step's selectors match) or beyond the goal (module-level steps)."),
        Table(["level", "planned steps (this plan)", "steps (thesis Table 5.1)", "tasks", "done automatically",
               "done by the operator"], lrows,
              "Steps per automation level: this pack's plan next to the thesis' count."),
    ]


def _failures(records: list[dict[str, Any]], summary: dict[str, Any], plan: Plan,
              state: dict[str, Any]) -> list[Any]:
    from visuomotor.disassembly.outcome import REASONS

    att = [r for r in records if r.get("type") == "attempt"]
    fails = [r for r in att if r.get("executor") == "auto" and r.get("outcome") == "failure"]
    blocks: list[Any] = [Heading("Failures and takeovers")]
    reasons = Counter(str(r.get("reason")) for r in fails) or Counter(summary.get("failures_by_reason") or {})
    if reasons:
        rows = []
        for reason, k in reasons.most_common():
            rs = [r for r in fails if str(r.get("reason")) == reason]
            arms = Counter(str(r.get("arm")) for r in rs)
            tasks = list(dict.fromkeys(str(r.get("task")) for r in rs))
            faults = Counter(f for r in rs for f in r.get("faults") or [])
            rows.append([reason, str(k), ", ".join(f"{a} {n}" for a, n in arms.most_common()),
                         ", ".join(f"{f} {n}" for f, n in faults.most_common()) or DASH,
                         ", ".join(tasks[:3]) + (f" (+{len(tasks) - 3})" if len(tasks) > 3 else ""),
                         REASONS.get(reason.split(":")[0], "")])
        blocks.append(Table(["reason", "failed attempts", "arms", "active faults", "tasks", "meaning"], rows,
                            "Failed automatic attempts by the reason the skill (or the guard: force limit, the "
                            "referee's verdict) gave."))
    else:
        blocks.append(Para("No automatic attempt failed."))
    done = state.get("done") or {}
    causes: dict[str, list[str]] = {}
    tasks = plan.tasks
    for n, d in done.items():
        if d.get("executor") == "auto":
            continue
        t = tasks.get(n)
        cause = d.get("handed_over_after") or ("M step" if t is None or not t.automatic else "no capable arm")
        causes.setdefault(str(cause), []).append(n)
    if not causes and summary.get("takeovers_by_cause"):
        causes = {k: [""] * int(v) for k, v in summary["takeovers_by_cause"].items()}
    op_time = Counter()
    for r in att:
        if r.get("executor") != "auto" and r.get("start_s") is not None:
            op_time[str(r.get("task"))] += float(r["end_s"]) - float(r["start_s"])
    if causes:
        rows = [[c, str(len(ns)), _min(sum(op_time.get(n, 0.0) for n in ns)),
                 ", ".join(x for x in ns[:3] if x) + (f" (+{len(ns) - 3})" if len(ns) > 3 else "")]
                for c, ns in sorted(causes.items(), key=lambda kv: -len(kv[1]))]
        blocks.append(Table(["cause", "tasks", "operator time", "tasks"], rows,
                            "Tasks the operator did, by why: an M step, an At/S-At task no arm can do (no tool, out "
                            "of reach), or the reason of the last failed automatic attempt."))
    return blocks


def _log(records: list[dict[str, Any]]) -> list[Any]:
    if not records:
        return [Heading("Attempt log"), Para("log.jsonl is empty or missing.", "warn")]
    rows = []
    for i, r in enumerate(records[:LOG_ROWS], 1):
        if r.get("type") == "replan":
            rows.append([str(i), "replan", str(r.get("after")), DASH, DASH, str(r.get("used") or r.get("engine")),
                         DASH, DASH, DASH, Cell(str(r.get("status")), "" if r.get("status") == "solved" else "warn"),
                         str(r.get("reason") or DASH),
                         f"{r.get('tasks')} tasks in {fmt(r.get('replan_s'), '.3f')} s; "
                         f"{'agrees' if r.get('agree') else 'DISAGREES'} with the fallback"])
            continue
        ok = r.get("outcome") == "success"
        note = ", ".join(r.get("faults") or []) or str(r.get("note") or "")
        if r.get("handed_over_after"):
            note = f"after {r['handed_over_after']}" + (f"; {note}" if note else "")
        rows.append([str(i), "attempt", str(r.get("task")), str(r.get("step")), str(r.get("level")),
                     str(r.get("arm") or OPERATOR), str(r.get("attempt")), fmt(r.get("start_s"), ".0f"),
                     fmt(r.get("end_s"), ".0f"), Cell(str(r.get("outcome")), "good" if ok else "bad"),
                     str(r.get("reason") or DASH), note or DASH])
    cap = f"{len(records)} records" + (f" (first {LOG_ROWS} shown)" if len(records) > LOG_ROWS else "") + \
        "; every record is in log.jsonl."
    return [Heading("Attempt log"),
            Table(["#", "type", "task", "step", "level", "executor", "attempt", "start (s)", "end (s)", "outcome",
                   "reason", "faults / notes"], rows, cap)]


# ==================================================================================================================
# entry points
# ==================================================================================================================
def build_report(out: Path, plan: Plan, state: Any, summary: dict[str, Any], pack: Any) -> list[Any]:
    out = Path(out)
    st = _state_dict(state)
    records = read_log(out)
    planned = None
    if (out / "plan.json").is_file():
        try:
            planned = json.loads((out / "plan.json").read_text())
        except (OSError, json.JSONDecodeError):
            planned = None
    blocks: list[Any] = []
    blocks += _header(summary, plan, st)
    blocks += _headline(summary)
    blocks += _figures(out, plan, st, summary, pack, records, planned)
    blocks += _steps(plan, st, summary)
    blocks += _failures(records, summary, plan, st)
    blocks += _log(records)
    return blocks


def write_report(out: str | Path, plan: Plan, state: Any, summary: dict[str, Any], pack: Any = None) -> Path:
    """Write ``out/report.md``, ``out/report.html`` and ``out/figures/*.png``; returns the path of report.html."""
    out = Path(out)
    blocks = build_report(out, plan, state, summary, pack)
    write_text_atomic(out / "report.md", render_markdown(blocks))
    return write_text_atomic(out / "report.html",
                             render_html(blocks, f"Disassembly of {summary.get('pack', plan.pack)}"))


def write_report_from_dir(out: str | Path, pack: Any = None) -> Path:
    """Rebuild the report of a run folder from its plan.json, state.json, summary.json and log.jsonl (the pack,
    for the outlines of the top view, is loaded by name when it is not given and can be)."""
    out = Path(out)
    plan = plan_from_json(json.loads((out / "plan.json").read_text()))
    state = json.loads((out / "state.json").read_text()) if (out / "state.json").is_file() else {}
    summary = json.loads((out / "summary.json").read_text()) if (out / "summary.json").is_file() else {}
    if pack is None:
        try:
            from visuomotor.disassembly.pack import load_pack

            cfg = json.loads((out / "config.json").read_text()) if (out / "config.json").is_file() else {}
            pack = load_pack(cfg.get("pack") or plan.pack, cfg.get("pack_params") or None)
        except Exception:  # noqa: BLE001 - the outlines are decoration
            pack = None
    return write_report(out, plan, state, summary, pack)
