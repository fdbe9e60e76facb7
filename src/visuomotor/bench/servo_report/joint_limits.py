"""Section 8: joint limits (violations and clamped steps per method)."""

from __future__ import annotations

from visuomotor.reporting import Block, Cell, Heading, Para, Table, _num, fmt
from visuomotor.bench.servo_report.common import _Ctx


def _section_joint_limits(ctx: _Ctx) -> list[Block]:
    robot = [r for r in ctx.records
             if r.get("suite") in ("case1", "case2", "case3") or _num(r.get("manipulability_mean")) is not None]
    if not robot:
        return []
    bad = [r for r in robot if (_num(r.get("joint_limit_violations")) or 0) > 0]
    total = int(sum(_num(r.get("joint_limit_violations")) or 0 for r in robot))
    blocks: list[Block] = [Heading("Joint-limit violations", 2, "joint-limits")]
    if total == 0:
        blocks.append(Para(f"0 steps with a joint beyond a position or velocity limit across the {len(robot)} robot "
                           "runs (expected 0).", "good"))
        return blocks
    blocks.append(Para(f"{total} steps with a joint beyond a position or velocity limit across {len(bad)} of the "
                       f"{len(robot)} robot runs — expected 0.", "warn"))
    blocks.append(Table(["run", "violating steps", "status"],
                        [[str(r.get("id")), Cell(fmt(r.get("joint_limit_violations"), ".0f"), "bad"),
                          str(r.get("status"))] for r in bad], "Robot runs with joint-limit violations."))
    return blocks
