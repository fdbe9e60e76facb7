r"""What a skill returns: a structured outcome a planner can act on.

Every skill ends with an :class:`Outcome`: ``success``, and otherwise a ``reason`` from the fixed vocabulary
:data:`REASONS` (a planner decides retries and hand-overs to an operator from it), plus measurements, the phases
it went through, the recoveries it made and a time series (``trace``). A skill never calls the operator and never
claims a success it has not checked with its own sensors.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

#: failure reasons → what they mean (the planner's vocabulary)
REASONS: dict[str, str] = {
    "blocked": "other parts must be removed first (see measurements.blocked_by)",
    "no_tool": "no arm of the set-up carries the tool this skill needs",
    "tool_mismatch": "the tool cannot handle this target (socket size, part too large for the gripper)",
    "payload_exceeded": "the part is heavier than the arm's payload or the gripper's holding capacity allows",
    "unreachable": "no joint configuration within limits reaches the approach pose",
    "target_not_found": "perception does not see the target where it was expected",
    "servo_not_converged": "visual servoing did not bring the features to the goal in time",
    "contact_not_found": "the guarded approach travelled its full distance without touching",
    "engagement_failed": "the socket did not seat on the fastener, search motion included",
    "bolt_seized": "the fastener did not turn at the tool's maximum torque",
    "not_released": "the fastener turned but did not come free within the expected turns",
    "force_limit": "the wrist force reached the task force limit",
    "collision": "an arm link touched the cell (the arm's joint-torque collision detection tripped)",
    "part_stuck": "the part did not come free while lifting within the force limit",
    "vacuum_low": "the suction cups did not reach the vacuum the payload needs",
    "grasp_failed": "the gripper or cups closed on nothing",
    "grasp_lost": "the part slipped out of the gripper or off the cups during transport",
    "dropped_outside_bin": "the bin's load cell did not register the part after the release",
    "path_deviation": "the cut left the ±tolerance band around the path",
    "cut_incomplete": "the cutter lost contact before the end of the path",
    "measurement_failed": "the test bed did not register the module",
    "timeout": "the skill exceeded its time budget",
}


class SkillError(ValueError):
    """Invalid skill input (unknown target, wrong target type); the message lists the valid choices."""


@dataclass
class Phase:
    name: str
    t_start: float
    t_end: float
    status: str = "ok"  # ok | failed | recovered


@dataclass
class Outcome:
    """The result of one skill execution (see the module docstring)."""

    skill: str
    target: str
    arm: str | None
    success: bool
    reason: str | None = None
    message: str = ""
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    peak_force_n: float = 0.0  # compensated wrist force, noise-free, max over the run
    force_limit_n: float = 40.0
    final_position_error_m: float | None = None
    final_orientation_error_deg: float | None = None
    recoveries: list[str] = field(default_factory=list)
    phases: list[Phase] = field(default_factory=list)
    measurements: dict[str, Any] = field(default_factory=dict)
    limits: dict[str, Any] = field(default_factory=dict)
    trace: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.reason is not None and self.reason not in REASONS:
            raise ValueError(f"reason must be one of {sorted(REASONS)}, got {self.reason!r}")
        if self.success and self.reason is not None:
            raise ValueError("a successful outcome has no failure reason")

    def summary(self) -> dict[str, Any]:
        """The JSON ``summary`` of ``run.json``."""
        d = {k: v for k, v in asdict(self).items() if k not in ("trace", "phases")}
        d["phases"] = [asdict(p) for p in self.phases]
        d["real_time_factor"] = self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else None
        return d

    def trace_arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v) for k, v in self.trace.items()}
