r"""Ground-truth verdicts: what really happened in a run, independent of what the skill claims.

The skill decides success from its own sensors; the referee reads the simulator's state. A benchmark compares
the two: a *silent failure* is a claimed success the referee rejects, the one outcome a planner cannot recover
from. Criteria (thesis Table 5.4 and §5.5):

* ``unbolt`` — the fastener is out of its thread and lies inside its bin;
* ``remove_part`` — the part lies inside its bin;
* ``sort`` — the module lies inside the bin its test-bed measurement decided (a measurement near a threshold
  may decide differently from the true state: that is reported as classification accuracy, not as a failure of
  the skill);
* ``cut`` — the cutter stayed in contact along the whole path and within ±tolerance of it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from visuomotor.disassembly.outcome import Outcome


@dataclass
class Verdict:
    success: bool
    reason: str | None = None
    details: dict[str, Any] = field(default_factory=dict)


def in_bin(cell: Any, category: str, p: np.ndarray) -> bool:
    """Whether a point of the cell lies inside the walls and below the rim of a bin of ``category``."""
    for b in cell.setup.bins_of(category):
        T = b.pose.matrix()
        q = T[:3, :3].T @ (p - T[:3, 3])
        sx, sy, sz = b.size_m
        if abs(q[0]) <= sx / 2 and abs(q[1]) <= sy / 2 and -0.01 <= q[2] <= sz:
            return True
    return False


def judge(cell: Any, outcome: Outcome) -> Verdict:
    skill, target = outcome.skill, outcome.target
    if skill == "unbolt":
        th = cell.threads.get(target)
        f = cell.pack.fasteners[target]
        released = th is not None and th.state == "released"
        p = cell.body_pose(target)[:3, 3] if target in cell.info.active_fasteners else None
        inside = p is not None and in_bin(cell, f.bin, p)
        if not released:
            return Verdict(False, "not_released", {"thread_state": th.state if th else None})
        return Verdict(inside, None if inside else "dropped_outside_bin",
                       {"position": None if p is None else p.tolist(), "bin": f.bin})
    if skill in ("remove_part", "sort"):
        c = cell.pack.components[target]
        p = cell.body_pose(target)[:3, 3]
        bin_id = outcome.measurements.get("decision", c.bin) if skill == "sort" else c.bin
        inside = in_bin(cell, bin_id, p)
        details: dict[str, Any] = {"position": p.tolist(), "bin": bin_id}
        if skill == "sort" and "true_decision" in outcome.measurements:
            details["classification_correct"] = outcome.measurements["true_decision"] == bin_id
        return Verdict(inside, None if inside else "dropped_outside_bin", details)
    if skill == "cut":
        return _judge_cut(cell, outcome)
    raise ValueError(f"no referee for skill {skill!r}")


def _judge_cut(cell: Any, outcome: Outcome) -> Verdict:
    """The blade's logged contacts (cutter runtime, ground truth) against the true path: the cut is what the blade
    pressed at least the cutting force on, in the frame of the part it touched; coverage in 1 mm bins."""
    from visuomotor.disassembly.skills.cut import coverage, path_deviation
    from visuomotor.spatial import inverse

    path_o = outcome.measurements.get("cut_path_o")
    arm = cell.arms.get(outcome.arm) if outcome.arm else None
    if path_o is None or arm is None or not hasattr(arm.tool, "log"):
        return Verdict(False, "cut_incomplete", {"note": "no cut was started"})
    c = cell.pack.components[outcome.target]
    body = c.id if c.id in cell.info.active_components else c.parent
    import mujoco

    b_id = mujoco.mj_name2id(cell.model, mujoco.mjtObj.mjOBJ_BODY, body)
    # the path in the body's frame: body frame = its component frame (pMo of the body's component)
    bMo = inverse(cell.pack.components[body].pMo()) @ c.pMo()
    P = np.asarray(path_o, dtype=float)
    p0, p1 = (bMo[:3, :3] @ P.T).T + bMo[:3, 3]
    spec = arm.tool.spec
    pts = np.array([q for (_, b, q, fn) in arm.tool.log if b == b_id and fn >= spec.cutting_force_n])
    other = sum(1 for (_, b, _, fn) in arm.tool.log if b != b_id and fn >= spec.cutting_force_n)
    L = float(np.linalg.norm(p1 - p0))
    if pts.size == 0:
        return Verdict(False, "cut_incomplete", {"coverage": 0.0, "cuts_on_other_parts": other})
    s, d = path_deviation(pts, p0, p1)
    cov = coverage(s, L, 0.001)
    dev = float(d.max())
    tol = spec.tolerance_m
    details = {"coverage": cov, "max_deviation_m": dev, "tolerance_m": tol, "samples": int(pts.shape[0]),
               "cuts_on_other_parts": other}
    if cov < 0.98:
        return Verdict(False, "cut_incomplete", details)
    ok = dev <= tol and other == 0
    return Verdict(ok, None if ok else "path_deviation", details)
