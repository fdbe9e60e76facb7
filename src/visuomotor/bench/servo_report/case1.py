"""Section 3: thesis case 1 (Figs. 2.10–2.12)."""

from __future__ import annotations

from visuomotor.reporting import Block, Cell, Heading, Para, Table, _slug
from visuomotor.bench.servo_report.common import CASE1_CAPTIONS, _Ctx, _error_row, _methods, _mm, _name, _ordered, _status_cell


def _section_case1(ctx: _Ctx) -> list[Block]:
    recs = ctx.suite("case1")
    if not recs:
        return []
    methods = _methods(recs)
    scenarios = _ordered(str(r.get("scenario")) for r in recs)
    cell = {(r.get("scenario"), r.get("method")): r for r in recs}
    rows: list[list[str | Cell]] = []
    for s in scenarios:
        row: list[str | Cell] = [s]
        for m in methods:
            rec = cell.get((s, m))
            row.append(_status_cell(rec, f" · {_mm(rec.get('final_position_error_m'))} mm" if rec else ""))
        rows.append(row)
    blocks: list[Block] = [
        Heading("Thesis case 1: predefined scenarios on the Panda", 2, "case1"),
        Para("Eye-in-hand Panda, Gazebo-like 640×480 camera, 20 % miscalibrated intrinsics, 0.5 px pixel noise. "
             "Each row of plots corresponds to one of thesis Figs. 2.10–2.12."),
        Table(["scenario"] + [_name(m) for m in methods], rows,
              "Status, iterations and final position error per scenario × method."),
    ]
    for s in scenarios:
        ids = [(cell[(s, m)]["id"], m) for m in methods if (s, m) in cell]
        what = CASE1_CAPTIONS.get(s, "feature error per method")
        blocks += _error_row(ctx, ids, f"case1_{_slug(s)}_errors.png", f"{s}: {what} — feature error vs iteration.")
    return blocks
