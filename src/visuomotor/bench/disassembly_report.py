r"""Report of ``visuomotor bench disassembly``: ``DIR/report.md`` + ``DIR/report.html`` + ``DIR/figures/dis_*.png``.

Built from ``results.json`` alone (:func:`write_disassembly_report` can rebuild it): the targets with the measured
numbers (PASS / MISS), one row per fault rate, operator takeovers by cause, failures by reason, every run (with
the path of its own report), and figures — completion with Wilson 95 % intervals and the automated share, the
multi-arm makespan against the single-arm baseline, takeovers by cause, planning and re-planning times.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any, Callable

import numpy as np
from matplotlib.figure import Figure

from visuomotor.reporting import (
    Bullets,
    Cell,
    Heading,
    Image,
    Para,
    Table,
    save_png,
    fmt,
    render_html,
    render_markdown,
)
from visuomotor.io import write_text_atomic

DASH = "—"
_PALETTE = ["#1f77b4", "#ff7f0e", "#d62728", "#8c564b", "#e377c2", "#bcbd22", "#17becf", "#2ca02c", "#393b79",
            "#aec7e8", "#ffbb78", "#c5b0d5", "#c49c94", "#f7b6d2", "#dbdb8d", "#9edae5"]
_CAUSE_COLORS = {"M step": "#9e9e9e", "no capable arm": "#9c36b5"}


def _figure(out: Path, name: str, size: tuple[float, float], draw: Callable[[Figure], bool | None],
            caption: str) -> list[Any]:
    fig = Figure(figsize=size, layout="constrained")
    try:
        if draw(fig) is False:
            return []
        rel = save_png(fig, out / "figures" / name)
    except Exception as exc:  # noqa: BLE001 - a broken figure must not cost the report
        warnings.warn(f"disassembly bench report: figure {name} failed: {exc!r}", stacklevel=2)
        return [Para(f"Figure `{name}` could not be drawn: {exc!r}", "warn")]
    return [Image(rel, caption)]


def _verdict(passed: bool | None) -> Cell:
    if passed is None:
        return Cell("n/a", "muted")
    return Cell("PASS", "good") if passed else Cell("MISS", "bad")


def _rate_txt(r: dict[str, Any] | None) -> str:
    if not r or r.get("rate") is None:
        return DASH
    s = f"{100 * r['rate']:.0f} % ({r['k']}/{r['n']})"
    if r.get("ci95") and r["ci95"][0] is not None:
        s += f" [{100 * r['ci95'][0]:.0f}–{100 * r['ci95'][1]:.0f}]"
    return s


def _min(x: Any) -> str:
    return DASH if x is None else f"{float(x) / 60:.1f}"


def _rn(rate: Any) -> str:
    return f"{float(rate):g}"


def _sums(res: dict[str, Any], rate: float | None = None) -> list[dict[str, Any]]:
    return [r["summary"] for r in res.get("runs") or [] if r.get("status") == "ok" and isinstance(r.get("summary"),
                                                                                                   dict)
            and (rate is None or float(r["rate"]) == float(rate))]


# ==== sections ====================================================================================================
def _section_header(res: dict[str, Any]) -> list[Any]:
    cfg = res.get("config") or {}
    m = res.get("machine") or {}
    runs = res.get("runs") or []
    errors = sum(1 for r in runs if r.get("status") != "ok")
    return [
        Heading("Disassembly benchmark", 1),
        Para("Each run plans and executes the disassembly of the pack in the simulated cell from closed to sorted "
             "modules (thesis Table 5.1 expanded onto the pack model), with every fault injected at probability R "
             "per automatic attempt (fault spec `all:R`); failed attempts are retried, then the operator takes over "
             "and the remaining tasks are re-planned. Times are simulated seconds; the single-arm baseline is one "
             "arm with every tool doing every task in sequence with the durations the run took."),
        Bullets([
            f"pack `{cfg.get('pack')}`, stacks {', '.join(f'`{s}`' for s in cfg.get('stacks') or []) or 'all'}, "
            f"set-up `{cfg.get('setup')}`; fault rates {', '.join(_rn(r) for r in cfg.get('rates') or [])}; "
            f"{cfg.get('seeds')} seed(s) per rate{' (quick)' if cfg.get('quick') else ''}",
            f"{len(runs)} runs ({errors} crashed) on {cfg.get('workers')} worker(s): wall time "
            f"{fmt(res.get('wall_time_s'), '.0f')} s (this invocation), {fmt(res.get('run_wall_time_s'), '.0f')} s "
            f"summed over the runs; Python {m.get('python')}, {m.get('cpu_count')} CPUs, {m.get('platform')}; "
            f"visuomotor {cfg.get('version')}",
        ]),
    ]


def _section_targets(res: dict[str, Any]) -> list[Any]:
    targets = res.get("targets") or []
    if not targets:
        return []
    judged = [t for t in targets if t["passed"] is not None]
    met = sum(bool(t["passed"]) for t in judged)
    rows = [[t["target"], t["scope"], t["display"], _verdict(t["passed"])] for t in targets]
    return [Heading("Targets"),
            Para(f"{met} of {len(judged)} targets met.", "good" if judged and met == len(judged) else "warn"),
            Table(["target", "scope", "measured", "result"], rows,
                  "Completion: share of runs that took the pack to sorted modules (Wilson 95 % interval in "
                  "brackets). Automated share: tasks done automatically over the At/S-At tasks (those an arm "
                  "attempts first). Ratios: multi-arm makespan over the single-arm baseline, the worst run.")]


def _section_rates(res: dict[str, Any]) -> list[Any]:
    rows_in = res.get("rates") or []
    if not rows_in:
        return [Heading("Results per fault rate"), Para("No runs.", "warn")]
    rows = []
    for g in rows_in:
        sh = g["automated_share"]
        c = g["completed"]
        rows.append([
            _rn(g["rate"]), str(g["n"]) + (f" ({g['errors']} crashed)" if g["errors"] else ""),
            Cell(_rate_txt(c), "" if c["rate"] is None else ("good" if c["rate"] >= 1 else "bad")),
            f"{fmt(sh.get('mean'), '.3f')} ({fmt(sh.get('min'), '.3f')})",
            f"{fmt(g['teleop'].get('mean'), '.1f')} ({g['takeovers_after_failure']})",
            f"{fmt(g['retries'].get('mean'), '.1f')} ({g['retries_total']})",
            f"{_min(g['makespan_s'].get('mean'))} / {_min(g['single_arm_makespan_s'].get('mean'))}",
            f"{fmt(g['makespan_ratio'].get('mean'), '.2f')} ({fmt(g['makespan_ratio'].get('max'), '.2f')})",
            f"{_min(g['planned_makespan_s'].get('mean'))} / {_min(g['planned_single_arm_makespan_s'].get('mean'))} "
            f"({fmt(g['planned_makespan_ratio'].get('mean'), '.2f')})",
            fmt(g["planning_s"].get("max"), ".3f"),
            f"{g['replans']} / {fmt(g['replan_s_max'], '.3f')}",
            Cell(f"{g['precedence_violations']} ({g['precedence_checked']} checked)",
                 "bad" if g["precedence_violations"] else ""),
        ])
    return [Heading("Results per fault rate"),
            Table(["fault rate", "runs", "completed [95 % CI]", "automated share mean (min)",
                   "operator tasks per run (takeovers after a failure, total)", "retries per run (total)",
                   "makespan multi / single arm (min)", "ratio mean (max)", "planned multi / single (min) (ratio)",
                   "planning max (s)", "re-plans / max time (s)", "precedence violations"], rows,
                  "Operator tasks include the planned hand-work (M steps, tasks no arm can do); takeovers after a "
                  "failure are the At/S-At tasks the operator finished after the last failed automatic attempt.")]


def _section_causes(res: dict[str, Any]) -> list[Any]:
    rows_in = res.get("rates") or []
    causes = list(dict.fromkeys(k for g in rows_in for k in g["takeover_causes"]))
    reasons = list(dict.fromkeys(k for g in rows_in for k in g["failures_by_reason"]))
    blocks: list[Any] = [Heading("Takeovers and failures")]
    if causes:
        blocks.append(Table(["cause"] + [f"rate {_rn(g['rate'])}" for g in rows_in],
                            [[c] + [str(g["takeover_causes"].get(c, 0)) for g in rows_in] for c in causes],
                            "Tasks the operator did, summed over the seeds of a rate, by cause: an M step, a task "
                            "no arm can do, or the reason of the last failed automatic attempt."))
    if reasons:
        blocks.append(Table(["failure reason"] + [f"rate {_rn(g['rate'])}" for g in rows_in],
                            [[c] + [str(g["failures_by_reason"].get(c, 0)) for g in rows_in] for c in reasons],
                            "Failed automatic attempts by reason, summed over the seeds of a rate."))
    if len(blocks) == 1:
        blocks.append(Para("No operator takeovers and no failed attempts."))
    return blocks


def _section_runs(res: dict[str, Any]) -> list[Any]:
    rows = []
    for r in res.get("runs") or []:
        s = r.get("summary") or {}
        if r.get("status") != "ok":
            rows.append([r["id"], _rn(r["rate"]), str(r["seed"]), Cell("crashed", "bad"), DASH, DASH, DASH, DASH,
                         DASH, DASH, DASH, fmt(r.get("wall_s"), ".0f"), str(r.get("error") or "")[:120]])
            continue
        ok = bool(s.get("completed"))
        rows.append([
            r["id"], _rn(r["rate"]), str(r["seed"]), Cell("yes" if ok else f"no ({s.get('status')})",
                                                           "good" if ok else "bad"),
            f"{s.get('steps_done')}/{s.get('steps_total')}", f"{s.get('steps_auto')} / {s.get('steps_teleop')}",
            fmt(s.get("automated_share"), ".3f"), str(s.get("retries")),
            f"{_min(s.get('makespan_s'))} / {_min(s.get('single_arm_makespan_s'))}",
            fmt(s.get("makespan_ratio"), ".2f"),
            f"{fmt(s.get('planning_s'), '.3f')} / {fmt(s.get('replan_s_max'), '.3f')}",
            fmt(r.get("wall_s"), ".0f"), f"`{r.get('folder')}/report.html`",
        ])
    return [Heading("Runs"),
            Table(["run", "rate", "seed", "completed", "tasks done", "automatic / operator", "automated share",
                   "retries", "makespan multi / single (min)", "ratio", "planning / max re-plan (s)", "wall (s)",
                   "report"], rows, "Every run has its own report (Gantt chart, plan graph, pack state, attempt "
                                    "log) in its folder.")]


def _section_figures(out: Path, res: dict[str, Any]) -> list[Any]:
    from visuomotor.bench.disassembly_records import MAKESPAN_RATIO_TARGET, PLANNING_S_TARGET, REPLAN_S_TARGET

    rows = res.get("rates") or []
    if not rows:
        return []
    labels = [_rn(g["rate"]) for g in rows]
    x = np.arange(len(rows))
    w = max(6.0, 1.2 * len(rows) + 3)
    blocks: list[Any] = [Heading("Figures")]
    rng = np.random.default_rng(0)

    def dots(ax: Any, i: int, vals: list[float], color: str, dx: float = 0.0) -> None:
        if vals:
            ax.scatter(i + dx + rng.uniform(-0.06, 0.06, len(vals)), vals, s=14, color=color, edgecolors="k",
                       linewidths=0.4, zorder=4)

    def draw_completion(fig: Figure) -> None:
        ax, bx = fig.subplots(1, 2)
        c = [g["completed"] for g in rows]
        v = np.array([np.nan if r["rate"] is None else r["rate"] for r in c])
        lo = np.array([np.nan if r["rate"] is None else r["rate"] - r["ci95"][0] for r in c])
        hi = np.array([np.nan if r["rate"] is None else r["ci95"][1] - r["rate"] for r in c])
        ax.bar(x, v, 0.6, yerr=[lo, hi], capsize=4, color="#2f9e44")
        ax.axhline(1.0, color="k", ls="--", lw=0.8)
        ax.set_xticks(x, labels)
        ax.set_xlabel("fault rate (probability per attempt, every fault)")
        ax.set_ylabel("completed runs")
        ax.set_ylim(0, 1.05)
        ax.set_title("completion (Wilson 95 % interval)", fontsize=9, loc="left")
        m = [g["automated_share"].get("mean") for g in rows]
        bx.bar(x, [np.nan if a is None else a for a in m], 0.6, color="#1f77b4", alpha=0.7, label="mean")
        for i, g in enumerate(rows):
            dots(bx, i, [float(s["automated_share"]) for s in _sums(res, g["rate"])
                         if s.get("automated_share") is not None], "#1f77b4")
        bx.axhline(1.0, color="k", ls="--", lw=0.8, label="target at rate 0")
        bx.set_xticks(x, labels)
        bx.set_xlabel("fault rate")
        bx.set_ylabel("automated share (At/S-At tasks)")
        bx.set_ylim(0, 1.05)
        bx.set_title("automated share (bar: mean, dots: runs)", fontsize=9, loc="left")
        bx.legend(fontsize=7, loc="lower left")

    blocks += _figure(out, "dis_completion.png", (w + 3, 3.6), draw_completion,
                      "Left: share of runs completed per fault rate with the Wilson 95 % interval. Right: the "
                      "automated share of each run (dots) and the mean (bars).")

    def draw_makespan(fig: Figure) -> bool | None:
        ax, bx = fig.subplots(1, 2)
        any_data = False
        for i, g in enumerate(rows):
            ss = _sums(res, g["rate"])
            multi = [float(s["makespan_s"]) / 60 for s in ss if s.get("makespan_s") is not None]
            single = [float(s["single_arm_makespan_s"]) / 60 for s in ss if s.get("single_arm_makespan_s") is not None]
            any_data = any_data or bool(multi)
            ax.bar(i - 0.18, np.mean(multi) if multi else np.nan, 0.36, color="#2f9e44",
                   label="multi-arm" if i == 0 else None)
            ax.bar(i + 0.18, np.mean(single) if single else np.nan, 0.36, color="#adb5bd",
                   label="single-arm baseline" if i == 0 else None)
            dots(ax, i, multi, "#2f9e44", -0.18)
            dots(ax, i, single, "#adb5bd", 0.18)
            real = [float(s["makespan_ratio"]) for s in ss if s.get("makespan_ratio") is not None]
            plan = [float(s["planned_makespan_ratio"]) for s in ss if s.get("planned_makespan_ratio") is not None]
            dots(bx, i, real, "#2f9e44", -0.12)
            dots(bx, i, plan, "#868e96", 0.12)
        if not any_data:
            return False
        ax.set_xticks(x, labels)
        ax.set_xlabel("fault rate")
        ax.set_ylabel("makespan (simulated min)")
        ax.set_title("makespan (bars: mean, dots: runs)", fontsize=9, loc="left")
        ax.legend(fontsize=7)
        ax.grid(axis="y", alpha=0.3)
        bx.axhline(MAKESPAN_RATIO_TARGET, color="#b00020", ls="--", lw=0.9, label=f"target {MAKESPAN_RATIO_TARGET:g}")
        bx.axhline(1.0, color="k", lw=0.6)
        bx.scatter([], [], color="#2f9e44", label="realized")
        bx.scatter([], [], color="#868e96", label="planned")
        bx.set_xticks(x, labels)
        bx.set_xlim(-0.5, len(rows) - 0.5)
        bx.set_ylim(bottom=0)
        bx.set_xlabel("fault rate")
        bx.set_ylabel("multi-arm / single-arm makespan")
        bx.set_title("makespan ratio per run", fontsize=9, loc="left")
        bx.legend(fontsize=7)
        bx.grid(axis="y", alpha=0.3)
        return None

    blocks += _figure(out, "dis_makespan.png", (w + 3, 3.6), draw_makespan,
                      "Left: multi-arm makespan against the single-arm baseline per fault rate. Right: their ratio "
                      "per run, realized and planned, against the 0.7 target.")
    causes = list(dict.fromkeys(k for g in rows for k in g["takeover_causes"]))

    def draw_causes(fig: Figure) -> bool | None:
        if not causes:
            return False
        ax = fig.subplots()
        bottom = np.zeros(len(rows))
        others = iter(_PALETTE)
        for c in causes:
            v = np.array([g["takeover_causes"].get(c, 0) / max(1, g["n"] - g["errors"]) for g in rows])
            ax.bar(x, v, 0.6, bottom=bottom, label=c, color=_CAUSE_COLORS.get(c) or next(others, "0.5"))
            bottom += v
        ax.set_xticks(x, labels)
        ax.set_xlabel("fault rate")
        ax.set_ylabel("operator tasks per run")
        ax.legend(fontsize=7, bbox_to_anchor=(1.01, 1), loc="upper left")
        ax.grid(axis="y", alpha=0.3)
        return None

    blocks += _figure(out, "dis_takeovers.png", (w + 1.5, 3.4), draw_causes,
                      "Tasks the operator did per run (mean over the seeds), by cause.")

    def draw_times(fig: Figure) -> bool | None:
        ax = fig.subplots()
        any_data = False
        for i, g in enumerate(rows):
            ss = _sums(res, g["rate"])
            pl = [float(s["planning_s"]) for s in ss if s.get("planning_s") is not None]
            rp = [float(s["replan_s_max"]) for s in ss if s.get("replan_s_max") is not None]
            any_data = any_data or bool(pl or rp)
            dots(ax, i, pl, "#1f77b4", -0.12)
            dots(ax, i, rp, "#f08c00", 0.12)
        if not any_data:
            return False
        ax.scatter([], [], color="#1f77b4", label="planning (allocation + schedule)")
        ax.scatter([], [], color="#f08c00", label="slowest re-plan of the run")
        ax.axhline(PLANNING_S_TARGET, color="#b00020", ls="--", lw=0.9, label=f"target {PLANNING_S_TARGET:g} s")
        if REPLAN_S_TARGET != PLANNING_S_TARGET:
            ax.axhline(REPLAN_S_TARGET, color="#b00020", ls=":", lw=0.9)
        ax.set_xticks(x, labels)
        ax.set_xlim(-0.5, len(rows) - 0.5)
        ax.set_ylim(bottom=0)
        ax.set_xlabel("fault rate")
        ax.set_ylabel("wall time (s)")
        ax.legend(fontsize=7, bbox_to_anchor=(1.01, 1), loc="upper left")
        ax.grid(axis="y", alpha=0.3)
        return None

    blocks += _figure(out, "dis_planning_time.png", (w + 1.5, 3.4), draw_times,
                      "Planning time and the slowest re-planning (symbolic solve + fallback + comparison) of each run.")
    return blocks


def build_disassembly_report(out: str | Path, res: dict[str, Any]) -> list[Any]:
    out = Path(out)
    blocks: list[Any] = []
    blocks += _section_header(res)
    blocks += _section_targets(res)
    blocks += _section_rates(res)
    blocks += _section_figures(out, res)
    blocks += _section_causes(res)
    blocks += _section_runs(res)
    return blocks


def write_disassembly_report(out: str | Path, res: dict[str, Any]) -> Path:
    """Write ``out/report.md``, ``out/report.html`` and the figures; returns the path of report.html."""
    out = Path(out)
    blocks = build_disassembly_report(out, res)
    write_text_atomic(out / "report.md", render_markdown(blocks))
    return write_text_atomic(out / "report.html", render_html(blocks, "Disassembly benchmark report"))
