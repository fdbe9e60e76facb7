"""What ``visuomotor bench disassembly`` and its report share: the planning targets."""

MAKESPAN_RATIO_TARGET = 0.7  # multi-arm makespan ≤ 0.7 × single-arm
PLANNING_S_TARGET = 1.0  # seconds to plan a pack (sequence and allocation)
REPLAN_S_TARGET = 1.0  # seconds to re-plan after a failure
