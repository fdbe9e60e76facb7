"""Markdown + HTML report of ``visuomotor bench teleop`` (Table 5.4 analogue), with the thesis beside ours.
Every sentence that states a finding is computed from the results."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from visuomotor.reporting import Bullets, Cell, Heading, Image, Para, Table, save_png, fmt, render_html, render_markdown
from visuomotor.io import write_text_atomic

DASH = "—"
MAP_NAME = {"cartesian": "haptic stylus → Cartesian (eq. 5.2)", "joint_mirror": "leader arm → joint mirror (5.6–5.8)"}
COLORS = {"cartesian": "#1f77b4", "joint_mirror": "#ff7f0e"}
PHASE_COLORS = {"coarse": "#9ecae1", "fine": "#3182bd", "action": "#e6550d", "place": "#31a354"}


def _rate(r: dict[str, Any] | None) -> str:
    if not r or r.get("rate") is None:
        return DASH
    lo, hi = r["ci95"]
    return f"{100 * r['rate']:.0f} % ({r['k']}/{r['n']}; CI {100 * lo:.0f}–{100 * hi:.0f})"


def _figure(out: Path, res: dict[str, Any]) -> list[Any]:
    rows = [r for r in res["rows"] if r["built"] and "success" in r]
    if not rows:
        return []
    try:
        fig = Figure(figsize=(10, 3.8), layout="constrained")
        ax1, ax2 = fig.subplots(1, 2)
        tasks = list(dict.fromkeys(r["task"] for r in rows))
        x = np.arange(len(tasks))
        for k, m in enumerate(("cartesian", "joint_mirror")):
            rr = {r["task"]: r for r in rows if r["mapping"] == m}
            ours = [100 * (rr[t]["success"]["rate"] or 0) if t in rr else np.nan for t in tasks]
            thesis = [rr[t]["thesis"][0] if t in rr else np.nan for t in tasks]
            ax1.bar(x + (k - 0.5) * 0.38, ours, 0.36, color=COLORS[m], label=f"ours, {m}")
            ax1.scatter(x + (k - 0.5) * 0.38, thesis, marker="_", s=300, color="k", zorder=3,
                        label="thesis Table 5.4" if k == 0 else None)
            bottom = np.zeros(len(tasks))
            for p, c in PHASE_COLORS.items():
                v = np.array([(rr[t]["time_mean_s"] or 0) * (rr[t]["phase_share"][p] or 0) if t in rr and
                              rr[t]["time_mean_s"] else 0.0 for t in tasks])
                ax2.bar(x + (k - 0.5) * 0.38, v, 0.36, bottom=bottom, color=c, edgecolor=COLORS[m],
                        label=p if k == 0 else None)
                bottom += v
        ax1.set_xticks(x, tasks, rotation=15, fontsize=8)
        ax1.set_ylabel("success (%)")
        ax1.set_ylim(0, 105)
        ax1.legend(fontsize=7)
        ax1.set_title("first-attempt success (bars: ours; ticks: thesis)", fontsize=9)
        ax2.set_xticks(x, tasks, rotation=15, fontsize=8)
        ax2.set_ylabel("mean completion time of successes (s)")
        ax2.legend(fontsize=7, title="phase (left bar: Cartesian)", title_fontsize=7)
        rel = save_png(fig, out / "figures" / "table54.png")
    except Exception as exc:  # noqa: BLE001 - a broken figure must not cost the report
        warnings.warn(f"teleop report: figure failed: {exc!r}", stacklevel=2)
        return [Para(f"The figure could not be drawn: {exc!r}", "warn")]
    return [Image(rel, "Success rate and completion time by phase, per task and mapping.")]


def blocks(out: Path, res: dict[str, Any]) -> list[Any]:
    b: list[Any] = [Heading("Teleoperation benchmark (thesis Table 5.4 analogue)", 1)]
    b.append(Para("The operator in every trial is the **simulated operator** (visuomotor.teleop.operator: Fitts' law "
                  "submovements, visual noise, tremor, clutching, Weber's-law force perception), not a person. Its "
                  "parameters are textbook human-motor values, not fitted to the thesis. A trial counts as a success "
                  "only if it works on the first attempt and the simulator's referee confirms the result.", "note"))
    b.append(Para(f"Seeds per task and mapping: {res['seeds']}{' (quick)' if res['quick'] else ''}; "
                  f"crashed items: {res['crashed_items']}; wall time {res['wall_s']:.0f} s on "
                  f"{res['workers']} worker(s)."))
    b.append(Heading("Targets"))
    b.append(Table(["target", "measured", "verdict"],
                   [[t["target"], t["value"] or DASH,
                     Cell("n/a", "muted") if t["passed"] is None else Cell("PASS", "good") if t["passed"]
                     else Cell("MISS", "bad")] for t in res["targets"]]))
    b.append(Heading("Per task and mapping, beside the thesis"))
    rows = []
    for r in res["rows"]:
        th = r["thesis"]
        if not r["built"]:
            rows.append([r["task"], r["mapping"], Cell("not built", "muted"), DASH, DASH, DASH,
                         f"{th[0]} %, {th[1]} ± {th[2]} s", DASH])
            continue
        if "success" not in r:
            continue
        t = DASH if r["time_mean_s"] is None else f"{r['time_mean_s']:.0f} ± {fmt(r['time_sd_s'], '.0f')} s"
        fine = r["phase_share"].get("fine")
        causes = ", ".join(f"{k} {v}" for k, v in sorted(r["failure_causes"].items())) or DASH
        rows.append([r["task"], r["mapping"], _rate(r["success"]), t, DASH if fine is None else f"{100 * fine:.0f} %",
                     f"{r['peak_force_n']:.1f} N ({r['trials_over_40n']} over 40 N)", f"{th[0]} %, {th[1]} ± {th[2]} s",
                     causes])
    b.append(Table(["task", "mapping", "success (ours)", "time (ours)", "fine share", "peak force", "thesis",
                    "failure causes"], rows))
    smds = [(r["task"], r["smd_cartesian_vs_joint"]) for r in res["rows"]
            if r["mapping"] == "cartesian" and r.get("smd_cartesian_vs_joint") is not None]
    if smds:
        b.append(Bullets([f"{t}: SMD of the completion time (Cartesian − joint mirror) = {d:+.2f}"
                          f"{' (|SMD| ≥ 0.8: a large effect)' if abs(d) >= 0.8 else ''}" for t, d in smds]
                         + ["thesis: SMD 1.09 (unbolting) and 1.24 (bolt removal), in favour of the identical cobots"]))
    else:
        b.append(Para("No task has at least two successful trials on both mappings, so no standardised mean "
                      "difference can be computed (thesis: 1.09 for unbolting and 1.24 for bolt removal, both "
                      "in favour of the identical cobots)."))
    b += _figure(out, res)
    b.append(Heading("Mappings"))
    b.append(Bullets([f"{k}: {v}" for k, v in MAP_NAME.items()]))
    return b


def write_report(out: Path, res: dict[str, Any]) -> Path:
    bl = blocks(out, res)
    write_text_atomic(out / "report.md", render_markdown(bl))
    return write_text_atomic(out / "report.html", render_html(bl, "visuomotor — teleoperation benchmark"))
