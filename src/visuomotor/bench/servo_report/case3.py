"""Section 5: thesis case 3 (manipulability in the null space)."""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure

from visuomotor.reporting import Block, Bullets, Cell, Heading, Para, Table, _num, fmt
from visuomotor.bench.servo_report.common import THESIS_CASE3_MIN, _Ctx, _color, _methods, _name, _status_cell, _style
from visuomotor.bench.servo_report.case2 import _ranking


def _section_case3(ctx: _Ctx) -> list[Block]:
    recs = ctx.suite("case3")
    if not recs:
        return []
    methods = _methods(recs)

    def ns_of(r: dict[str, Any]) -> bool | None:
        if isinstance(r.get("null_space"), bool):
            return bool(r["null_space"])
        s = str(r.get("scenario"))
        return True if s.endswith("_on") else False if s.endswith("_off") else None

    cell = {(ns_of(r), r.get("method")): r for r in recs}
    rows: list[list[str | Cell]] = []
    for m in methods:
        on, off = cell.get((True, m)), cell.get((False, m))
        w_on, w_off = (_num((rec or {}).get("manipulability_min")) for rec in (on, off))
        d = None if w_on is None or w_off is None else w_on - w_off
        rows.append([_name(m), fmt(w_on, ".4f"), fmt((on or {}).get("manipulability_mean"), ".4f"),
                     fmt(w_off, ".4f"), fmt((off or {}).get("manipulability_mean"), ".4f"), fmt(d, "+.4f"),
                     fmt(THESIS_CASE3_MIN.get(m), ".4f"), _status_cell(on), _status_cell(off)])
    ours_min = {m: _num((cell.get((True, m)) or {}).get("manipulability_min")) for m in methods}
    blocks: list[Block] = [
        Heading("Thesis case 3: moving target and null-space manipulability task", 2, "case3"),
        Para("The target is held by a second Panda moving sinusoidally; the servoing Panda tracks it with the "
             "secondary null-space task (manipulability gradient) on and off."),
        Table(["method", "on: min", "on: mean", "off: min", "off: mean", "Δ min (on − off)", "thesis min",
               "status (on)", "status (off)"], rows, "Manipulability per method × null-space task."),
        Bullets([_ranking("Minimum manipulability with the null-space task", ours_min, THESIS_CASE3_MIN, True)]),
    ]
    items = {key: (r, tr) for key, r in cell.items() if (tr := ctx.trace(r["id"])) is not None
             and tr.get("manipulability") is not None}
    if not items:
        return blocks

    def draw(fig: Figure) -> None:
        axes = fig.subplots(1, 2, sharey=True)
        for ax, ns in zip(axes, (True, False)):
            for m in methods:
                if (ns, m) not in items:
                    continue
                w = np.asarray(items[(ns, m)][1]["manipulability"], dtype=float)
                ax.plot(np.arange(w.size), w, lw=1.6, ls=_style(m), color=_color(m), label=_name(m))
                if ns and m in THESIS_CASE3_MIN:
                    ax.axhline(THESIS_CASE3_MIN[m], color=_color(m), ls=(0, (1, 3)), lw=1.2, alpha=0.9)
            ax.set(xlabel="iteration", title=f"null-space task {'on' if ns else 'off'}")
            ax.grid(alpha=0.3)
        axes[0].set_ylabel("manipulability √det(JJᵀ)")
        axes[0].legend(fontsize=8, title="dotted: thesis minima", title_fontsize=7)

    return blocks + ctx.figure("case3_manipulability.png", (11.0, 4.0), draw,
                               "Manipulability vs iteration per method with the null-space task on (left) and off "
                               "(right); dotted lines are the thesis minima.")
