r"""Faults a trial can inject, each with a seeded probability and a magnitude range.

=================  ============================================================================================
fault              what it does in the cell
=================  ============================================================================================
``seized_bolt``    the target fastener's breakaway torque becomes ``factor ×`` the tool's maximum torque
                   (corrosion, thread-locker): it cannot be turned
``misaligned_bolt``  the socket reaches the head off its axis by ``offset_m`` (a TCP calibration error or a
                   fastener sitting off its nominal axis, which the camera's view of the head top cannot resolve):
                   the socket lands on the head instead of dropping over it
``stuck_part``     the target part is glued/sealed with ``force_n`` more holding force (sealant, corrosion,
                   a forgotten clip) — more than the task force limit
``suction_leak``   a worn cup or a leaking line: the achieved vacuum is ``fraction`` of the nominal one, decaying
                   further at ``decay_per_s`` while the part is held
``grasp_loss``     the gripper's grasp force drops to ``fraction`` (≤ 1 %) of its setting once the part is
                   lifted (the pneumatic pressure lost, a finger's drive failing)
``pose_error``     perception reports the target displaced by ``offset_m`` (random direction in the horizontal
                   plane) and rotated by ``yaw_deg`` about the vertical
=================  ============================================================================================

``FaultSpec`` gives the probability of each; :func:`sample_faults` draws the active ones and their magnitudes
from a seed, so a benchmark trial is reproducible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: fault name → (default magnitude ranges, description)
FAULTS: dict[str, dict[str, tuple[float, float]]] = {
    "seized_bolt": {"factor": (1.3, 3.0)},
    "misaligned_bolt": {"offset_m": (0.0025, 0.004)},
    "stuck_part": {"force_n": (80.0, 300.0)},
    "suction_leak": {"fraction": (0.15, 0.45), "decay_per_s": (0.0, 0.3)},
    "grasp_loss": {"fraction": (0.0, 0.01)},
    "pose_error": {"offset_m": (0.008, 0.025), "yaw_deg": (-8.0, 8.0)},
}

#: which faults each skill can meet
APPLICABLE: dict[str, tuple[str, ...]] = {
    "unbolt": ("seized_bolt", "misaligned_bolt", "pose_error"),
    "remove_part": ("stuck_part", "suction_leak", "grasp_loss", "pose_error"),
    "sort": ("suction_leak", "pose_error"),
    "cut": ("pose_error",),
}

#: the failure reasons that count as a fault handled correctly (besides a recovery: the referee confirms the task
#: done although the fault was active); a benchmark trial with the fault active and any other ending counts as
#: mishandled, a claimed success the referee rejects as a silent failure
EXPECTED_REASONS: dict[str, tuple[str, ...]] = {
    "seized_bolt": ("bolt_seized",),
    "misaligned_bolt": ("engagement_failed",),
    "stuck_part": ("part_stuck",),
    "suction_leak": ("vacuum_low", "grasp_lost", "grasp_failed"),
    "grasp_loss": ("grasp_lost",),
    "pose_error": ("target_not_found", "servo_not_converged", "engagement_failed", "grasp_failed", "path_deviation"),
}


def fault_handled(active: list[str], success: bool, reason: str | None, verdict_success: bool) -> bool:
    """Whether a trial with the faults ``active`` ended correctly: the task verifiably done (a recovery), or a
    failure whose reason is one a planner can act on for one of the active faults (:data:`EXPECTED_REASONS`).
    A claimed success that the referee rejects is never handled."""
    if success:
        return verdict_success
    return any(reason in EXPECTED_REASONS.get(f, ()) for f in active)


@dataclass
class ActiveFaults:
    """The faults drawn for one run and their magnitudes."""

    faults: dict[str, dict[str, float]] = field(default_factory=dict)

    def __contains__(self, name: str) -> bool:
        return name in self.faults

    def get(self, name: str, key: str, default: float = 0.0) -> float:
        return float(self.faults.get(name, {}).get(key, default))

    def names(self) -> list[str]:
        return sorted(self.faults)

    def as_dict(self) -> dict[str, Any]:
        return {k: dict(v) for k, v in self.faults.items()}


def parse_faults(text: str | None) -> dict[str, float]:
    """``"seized_bolt,pose_error:0.5"`` → ``{"seized_bolt": 1.0, "pose_error": 0.5}``; ``ValueError`` listing the
    valid names for an unknown one."""
    out: dict[str, float] = {}
    if not text:
        return out
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        name, _, p = part.partition(":")
        if name not in FAULTS:
            raise ValueError(f"unknown fault {name!r}; valid faults: {', '.join(FAULTS)}")
        try:
            prob = float(p) if p else 1.0
        except ValueError:
            raise ValueError(f"fault probability must be a number in [0, 1], got {p!r} for {name}") from None
        if not 0.0 <= prob <= 1.0:
            raise ValueError(f"fault probability must be within [0, 1], got {prob} for {name}")
        out[name] = prob
    return out


def sample_faults(probabilities: dict[str, float], rng: np.random.Generator,
                  magnitudes: dict[str, dict[str, tuple[float, float]]] | None = None) -> ActiveFaults:
    """Draw the active faults (each with its probability) and their magnitudes (uniform in their ranges)."""
    active: dict[str, dict[str, float]] = {}
    for name in sorted(probabilities):
        if name not in FAULTS:
            raise ValueError(f"unknown fault {name!r}; valid faults: {', '.join(FAULTS)}")
        p = probabilities[name]
        ranges = {**FAULTS[name], **((magnitudes or {}).get(name, {}))}
        draw = rng.uniform()  # always drawn, so the stream does not depend on the probabilities' values
        values = {k: float(rng.uniform(*r)) for k, r in ranges.items()}
        if name == "pose_error" or name == "misaligned_bolt":
            values["direction_rad"] = float(rng.uniform(0, 2 * math.pi))
        if draw < p:
            active[name] = values
    return ActiveFaults(active)
