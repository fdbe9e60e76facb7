r"""Report of ``visuomotor bench cell``: ``DIR/report.md`` + ``DIR/report.html`` + ``DIR/figures/cell_*.png``.

Built from ``results.json`` alone (:func:`write_cell_report` can rebuild it): the performance targets with the
measured numbers (PASS/FAIL, nothing claimed that the numbers do not meet), the skill × condition table, figures
(success with Wilson 95 % intervals, outcome shares, sim-time distributions, peak force against the limit), the
rendering speed with the overview GIF, the failed trials and, when run, the dynamic servo case-1 rerun.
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
_OUTCOME_COLORS = {"success": "#2f9e44", "silent_failure": "#b00020", "error": "#222222",
                   "unclaimed_success": "#94d82d"}
_PALETTE = ["#1f77b4", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf", "#d62728",
            "#aec7e8", "#ffbb78", "#c5b0d5", "#c49c94", "#f7b6d2", "#dbdb8d", "#9edae5"]


# ==== helpers =====================================================================================================
def _figure(out: Path, name: str, size: tuple[float, float], draw: Callable[[Figure], bool | None],
            caption: str) -> list[Any]:
    fig = Figure(figsize=size, layout="constrained")
    try:
        if draw(fig) is False:
            return []
        rel = save_png(fig, out / "figures" / name)
    except Exception as exc:  # noqa: BLE001 - a broken figure must not cost the report
        warnings.warn(f"cell report: figure {name} failed: {exc!r}", stacklevel=2)
        return [Para(f"Figure `{name}` could not be drawn: {exc!r}", "warn")]
    return [Image(rel, caption)]


def _rate(r: dict[str, Any] | None, ci: bool = True) -> str:
    if not r or r.get("rate") is None:
        return DASH
    s = f"{100 * r['rate']:.0f} % ({r['k']}/{r['n']})"
    if ci and r.get("ci95") and r["ci95"][0] is not None:
        s += f" [{100 * r['ci95'][0]:.0f}–{100 * r['ci95'][1]:.0f}]"
    return s


def _rate_cell(r: dict[str, Any] | None, target: float) -> Cell:
    if not r or r.get("rate") is None:
        return Cell(DASH, "muted")
    return Cell(_rate(r), "good" if r["rate"] >= target else "bad")


def _label(g: dict[str, Any]) -> str:
    return f"{g['skill']}\n{g['condition']}"


def _outcome_text(outcomes: dict[str, int], top: int = 3) -> str:
    bad = [(k, v) for k, v in outcomes.items() if k != "success"]
    if not bad:
        return DASH
    s = ", ".join(f"{k} {v}" for k, v in bad[:top])
    return s + (" …" if len(bad) > top else "")


def _verdict(passed: bool | None) -> Cell:
    if passed is None:
        return Cell("n/a", "muted")
    return Cell("PASS", "good") if passed else Cell("FAIL", "bad")


# ==== sections ====================================================================================================
def _section_header(res: dict[str, Any]) -> list[Any]:
    cfg = res.get("config") or {}
    m = res.get("machine") or {}
    n = sum(g.get("n", 0) for g in res.get("groups") or [])
    errors = sum(g.get("errors", 0) for g in res.get("groups") or [])
    conds = cfg.get("conditions") or {}
    items = [
        f"pack `{cfg.get('pack')}`; skills {', '.join(f'`{s}`' for s in cfg.get('skills') or [])}; "
        f"{cfg.get('seeds')} seeds per condition{' (quick)' if cfg.get('quick') else ''}",
        "conditions: " + "; ".join(f"{s}: {', '.join(c)}" for s, c in conds.items()),
        f"{n} trials ({errors} crashed) on {cfg.get('workers')} worker(s): wall time "
        f"{fmt(res.get('wall_time_s'), '.0f')} s (this run), {fmt(res.get('trial_wall_time_s'), '.0f')} s summed over "
        f"the trials; Python {m.get('python')}, {m.get('cpu_count')} CPUs, "
        f"{m.get('platform')}; visuomotor {cfg.get('version')}",
    ]
    return [
        Heading("Disassembly cell benchmark", 1),
        Para("Every skill runs the nominal condition and one condition per fault it can meet (injected into the "
             "world with probability 1, magnitudes drawn from the seed), each over the same seeds: seed k displaces "
             "the pack on its platform and picks target k of the skill's target pool. **Verified** success is the "
             "referee's ground truth (the part or fastener really is in its bin); **claimed** success is the "
             "skill's own report. A fault is **handled** when the task is verifiably done anyway (a recovery) or "
             "the skill fails with a reason a planner can act on for that fault; a **silent failure** is a claimed "
             "success the referee rejects."),
        Bullets(items),
    ]


def _section_targets(res: dict[str, Any]) -> list[Any]:
    targets = res.get("targets") or []
    if not targets:
        return []
    rows = [[t["target"], t["scope"], t["display"], _verdict(t["passed"])] for t in targets]
    judged = [t for t in targets if t["passed"] is not None]
    met = sum(bool(t["passed"]) for t in judged)
    blocks: list[Any] = [Heading("Targets"),
                         Para(f"{met} of {len(judged)} targets met.", "good" if met == len(judged) else "warn"),
                         Table(["target", "scope", "measured", "result"], rows,
                               "Rates are point estimates over the seeds (PASS when the rate reaches the target); "
                               "the bracket is the Wilson 95 % interval, which shows how much the number of seeds "
                               "can tell.")]
    return blocks


def _section_groups(res: dict[str, Any]) -> list[Any]:
    from visuomotor.bench.cell_records import HANDLED_TARGET, SUCCESS_TARGET

    groups = res.get("groups") or []
    if not groups:
        return [Heading("Results per skill and condition"), Para("No trials were run.", "warn")]
    rows = []
    for g in groups:
        nominal = g["condition"] == "nominal"
        pf = g["peak_force_n"]
        lim = g["limits"]
        rtf = g["physics_rtf"]
        st = g["sim_time_s"]
        rows.append([
            g["skill"], g["condition"], str(g["n"]) + (f" ({g['errors']} crashed)" if g["errors"] else ""),
            _rate_cell(g["verified"], SUCCESS_TARGET) if nominal else Cell(_rate(g["verified"], ci=False)),
            _rate(g["claimed"], ci=False),
            Cell(DASH, "muted") if nominal else _rate_cell(g["handled"], HANDLED_TARGET),
            Cell(str(g["silent_failures"]), "bad" if g["silent_failures"] else "good"),
            _outcome_text(g["outcomes"]),
            f"{fmt(st.get('mean'), '.1f')} / {fmt(st.get('p95'), '.1f')}",
            Cell(f"{fmt(pf.get('max'), '.1f')} / {fmt(pf.get('limit'), '.0f')}"
                 + (f" ({pf['above_limit']} above)" if pf.get("above_limit") else ""),
                 "bad" if pf.get("above_limit") else ""),
            Cell(str(lim["total"]) + (f" in {lim['trials_with_violations']} trials" if lim["total"] else ""),
                 "bad" if lim["total"] else ""),
            fmt(rtf.get("median"), ".1f"),
            str(g.get("trials_with_recovery", 0)),
        ])
    blocks: list[Any] = [
        Heading("Results per skill and condition"),
        Table(["skill", "condition", "n", "verified success [95 % CI]", "claimed", "fault handled [95 % CI]",
               "silent failures", "failure outcomes", "sim time mean / p95 (s)", "peak force max / limit (N)",
               "limit violations (steps)", "physics RTF (median)", "trials with recovery"], rows,
              "Limit violations: physics steps with a torque clipped to τ_max, a joint beyond its range or faster "
              "than its speed limit, summed over every arm of the cell. Physics RTF: simulated time over the wall "
              "time of the physics steps."),
    ]
    hist_rows = []
    for g in groups:
        for oc, k in g["outcomes"].items():
            hist_rows.append([g["skill"], g["condition"], oc, str(k)])
    blocks.append(Table(["skill", "condition", "outcome", "trials"], hist_rows,
                        "Outcome histogram (the failure reason the skill reported, silent failures, crashes)."))
    tgt_rows = [[g["skill"], g["condition"], ", ".join(f"{t} ×{k}" for t, k in g["targets"].items())]
                for g in groups if g["condition"] == "nominal"]
    blocks.append(Table(["skill", "condition", "targets (trials)"], tgt_rows,
                        "Targets of the nominal trials (the fault conditions use the same seeds and targets)."))
    return blocks


def _section_figures(out: Path, res: dict[str, Any]) -> list[Any]:
    from visuomotor.bench.cell_records import HANDLED_TARGET, SUCCESS_TARGET

    groups = res.get("groups") or []
    if not groups:
        return []
    labels = [_label(g) for g in groups]
    x = np.arange(len(groups))
    w = max(6.0, 0.65 * len(groups) + 1.5)
    blocks: list[Any] = [Heading("Figures")]

    def err(r: dict[str, Any] | None) -> tuple[float, float, float]:
        if not r or r.get("rate") is None:
            return (np.nan, 0.0, 0.0)
        lo, hi = r["ci95"]
        return (r["rate"], r["rate"] - lo, hi - r["rate"])

    def draw_success(fig: Figure) -> None:
        ax = fig.subplots()
        v = np.array([err(g["verified"]) for g in groups])
        h = np.array([err(g["handled"]) if g["handled"] else (np.nan, 0, 0) for g in groups])
        ax.bar(x - 0.2, v[:, 0], 0.4, yerr=v[:, 1:].T, capsize=3, color="#2f9e44", label="verified success")
        ax.bar(x + 0.2, h[:, 0], 0.4, yerr=h[:, 1:].T, capsize=3, color="#1f77b4", label="fault handled")
        ax.axhline(SUCCESS_TARGET, color="k", ls="--", lw=0.8, label=f"target {100 * SUCCESS_TARGET:.0f} %")
        if HANDLED_TARGET != SUCCESS_TARGET:
            ax.axhline(HANDLED_TARGET, color="0.4", ls=":", lw=0.8)
        ax.set_xticks(x, labels, fontsize=7, rotation=45, ha="right")
        ax.set_ylim(0, 1.05)
        ax.set_ylabel("rate")
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=7, bbox_to_anchor=(1.01, 1), loc="upper left")

    blocks += _figure(out, "cell_success.png", (w, 3.8), draw_success,
                      "Referee-verified success and fault handled rate per skill × condition, with Wilson 95 % "
                      "intervals.")

    def draw_outcomes(fig: Figure) -> bool | None:
        kinds = list(dict.fromkeys(k for g in groups for k in g["outcomes"]))
        if not kinds:
            return False
        order = [k for k in ("success", "unclaimed_success") if k in kinds] + \
                [k for k in kinds if k not in _OUTCOME_COLORS] + \
                [k for k in ("silent_failure", "error") if k in kinds]
        ax = fig.subplots()
        bottom = np.zeros(len(groups))
        others = iter(_PALETTE)
        for k in order:
            frac = np.array([g["outcomes"].get(k, 0) / max(g["n"], 1) for g in groups])
            ax.bar(x, frac, 0.7, bottom=bottom, label=k, color=_OUTCOME_COLORS.get(k) or next(others, "0.6"))
            bottom += frac
        ax.set_xticks(x, labels, fontsize=7, rotation=45, ha="right")
        ax.set_ylim(0, 1.0)
        ax.set_ylabel("share of trials")
        ax.legend(fontsize=7, bbox_to_anchor=(1.01, 1), loc="upper left")
        return None

    blocks += _figure(out, "cell_outcomes.png", (w + 2, 3.8), draw_outcomes,
                      "Outcome of the trials per skill × condition: success, the failure reason the skill reported, "
                      "silent failures and crashed trials.")
    trials = res.get("trials") or []
    by_group: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for t in trials:
        if isinstance(t.get("summary"), dict):
            by_group.setdefault((t["skill"], t["condition"]), []).append(t["summary"])

    def draw_time(fig: Figure) -> bool | None:
        data = [[s.get("sim_time_s") for s in by_group.get((g["skill"], g["condition"]), [])
                 if s.get("sim_time_s") is not None] for g in groups]
        if not any(data):
            return False
        ax = fig.subplots()
        ax.boxplot([d or [np.nan] for d in data], positions=x, widths=0.5, showfliers=False)
        rng = np.random.default_rng(0)
        for i, g in enumerate(groups):
            ss = [s for s in by_group.get((g["skill"], g["condition"]), []) if s.get("sim_time_s") is not None]
            ok = [bool(s.get("success") and s.get("verdict_success")) for s in ss]
            xs = i + rng.uniform(-0.15, 0.15, len(ss))
            ax.scatter(xs, [s["sim_time_s"] for s in ss], s=10, c=["#2f9e44" if o else "#b00020" for o in ok],
                       zorder=3)
        ax.set_xticks(x, labels, fontsize=7, rotation=45, ha="right")
        ax.set_ylabel("simulated time (s)")
        ax.grid(axis="y", alpha=0.3)
        return None

    blocks += _figure(out, "cell_sim_time.png", (w, 3.8), draw_time,
                      "Simulated duration of each trial (green: verified success, red: failure), boxes over all "
                      "trials of the condition.")

    def draw_force(fig: Figure) -> bool | None:
        if not by_group:
            return False
        ax = fig.subplots()
        rng = np.random.default_rng(1)
        for i, g in enumerate(groups):
            ss = by_group.get((g["skill"], g["condition"]), [])
            pk = [float(s.get("peak_force_n") or 0.0) for s in ss]
            lim = [float(s.get("force_limit_n") or np.nan) for s in ss]
            above = [p > li for p, li in zip(pk, lim)]
            ax.scatter(i + rng.uniform(-0.15, 0.15, len(pk)), pk, s=10,
                       c=["#b00020" if a else "#1f77b4" for a in above], zorder=3)
            if lim:
                ax.hlines(np.nanmin(lim), i - 0.4, i + 0.4, color="#b00020", lw=1.5)
        ax.set_xticks(x, labels, fontsize=7, rotation=45, ha="right")
        ax.set_ylabel("peak wrist force (N)")
        ax.set_ylim(bottom=0)
        ax.grid(axis="y", alpha=0.3)
        return None

    blocks += _figure(out, "cell_peak_force.png", (w, 3.8), draw_force,
                      "Peak compensated wrist force of each trial (dots; red above the limit) against the task force "
                      "limit (red bar).")
    return blocks


def _section_faults() -> list[Any]:
    from visuomotor.disassembly.faults import APPLICABLE, EXPECTED_REASONS, FAULTS

    rows = []
    for f, ranges in FAULTS.items():
        mag = ", ".join(f"{k} {lo:g}–{hi:g}" for k, (lo, hi) in ranges.items())
        rows.append([f, mag, ", ".join(s for s, fs in APPLICABLE.items() if f in fs) or DASH,
                     ", ".join(EXPECTED_REASONS.get(f, ())) or DASH])
    return [Heading("Faults"),
            Table(["fault", "magnitude range", "applies to", "failure reasons that count as handled"], rows,
                  "The faults (visuomotor.disassembly.faults).")]


def _section_render(res: dict[str, Any]) -> list[Any]:
    r = res.get("render")
    if not r:
        return []
    blocks: list[Any] = [Heading("Rendering speed")]
    if r.get("status") != "ok":
        blocks.append(Para(f"The video trial failed: {r.get('error')}", "warn"))
        return blocks
    size = "×".join(map(str, r.get("video_size") or []))
    every = fmt(1 / (r.get("video_fps") or np.nan), ".2g")
    blocks.append(Para(f"One nominal `{r.get('skill')}` trial on `{r.get('target')}` (seed {r.get('seed')}) with the "
                       f"overview camera `{r.get('camera')}` rendered every {every} s of simulated time: {r.get('frames')} frames of {size} px, "
                       f"{fmt(r.get('render_ms_per_frame'), '.1f')} ms per frame (scene update + render + copy), i.e. "
                       f"{fmt(r.get('fps'), '.1f')} frames/s."))
    if r.get("gif"):
        blocks.append(Image(str(r["gif"]), "Overview camera of the video trial (half resolution, played at twice the "
                                           "simulated speed)."))
    return blocks


def _section_failures(res: dict[str, Any], limit: int = 60) -> list[Any]:
    from visuomotor.bench.cell_records import outcome_of

    bad = [t for t in res.get("trials") or [] if outcome_of(t) != "success"]
    if not bad:
        return []
    rows = []
    for t in bad[:limit]:
        s = t.get("summary") or {}
        msg = t.get("error") if t.get("status") != "ok" else s.get("message")
        msg = str(msg or "")
        rows.append([t["id"], str(t.get("target")), outcome_of(t), str(s.get("verdict_reason") or DASH),
                     ", ".join(sorted(s.get("faults") or {})) or DASH, msg[:140] + ("…" if len(msg) > 140 else "")])
    blocks: list[Any] = [Heading("Trials that did not succeed"),
                         Table(["trial", "target", "outcome", "referee", "active faults", "message"], rows,
                               f"{len(bad)} trials" + (f" (first {limit} shown)" if len(bad) > limit else "")
                               + "; every record is in results.json and trials.jsonl.")]
    return blocks


def _section_dynamic(out: Path, res: dict[str, Any]) -> list[Any]:
    dyn = res.get("dynamic_servo")
    if not dyn:
        return []
    if dyn.get("error"):
        return [Heading("Thesis case 1 in MuJoCo dynamics"), Para(f"The rerun failed: {dyn['error']}", "warn")]
    from visuomotor.bench.dynamic_servo import dynamic_case1_blocks

    try:
        return dynamic_case1_blocks(dyn, out)
    except Exception as exc:  # noqa: BLE001
        return [Heading("Thesis case 1 in MuJoCo dynamics"), Para(f"The section could not be built: {exc!r}", "warn")]


def build_cell_report(out: str | Path, res: dict[str, Any]) -> list[Any]:
    out = Path(out)
    blocks: list[Any] = []
    blocks += _section_header(res)
    blocks += _section_targets(res)
    blocks += _section_groups(res)
    blocks += _section_faults()
    blocks += _section_figures(out, res)
    blocks += _section_render(res)
    blocks += _section_failures(res)
    blocks += _section_dynamic(out, res)
    return blocks


def write_cell_report(out: str | Path, res: dict[str, Any]) -> Path:
    """Write ``out/report.md``, ``out/report.html`` and the figures; returns the path of report.html."""
    out = Path(out)
    blocks = build_cell_report(out, res)
    write_text_atomic(out / "report.md", render_markdown(blocks))
    return write_text_atomic(out / "report.html", render_html(blocks, "Disassembly cell benchmark report"))
