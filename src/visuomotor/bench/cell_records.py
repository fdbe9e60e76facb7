"""What ``visuomotor bench cell`` and its report share: the performance targets and the outcome category of a
trial record."""

from __future__ import annotations

from typing import Any

SUCCESS_TARGET = 0.95  # nominal referee-verified success rate per skill
HANDLED_TARGET = 0.95  # fault handled rate per skill × fault
RTF_TARGET = 10.0  # physics real-time factor (median over trials)
RENDER_FPS_TARGET = 30.0  # overview camera frames per second


def outcome_of(rec: dict[str, Any]) -> str:
    """One category per trial: ``success`` (claimed and verified), ``silent_failure`` (claimed, rejected by the
    referee), ``unclaimed_success`` (the skill reported a failure but the task is done), the failure reason, or
    ``error`` (the trial crashed)."""
    s = rec.get("summary")
    if rec.get("status") != "ok" or not isinstance(s, dict):
        return "error"
    if s.get("success"):
        return "success" if s.get("verdict_success") else "silent_failure"
    return str(s.get("reason") or "unknown")
