r"""Stall detection: a robot run that no longer gets closer to its goal, and why.

Over the last ``W + 1`` records of a run (``W`` = ``stop.stall_window`` iterations) the run has **stalled** when
the mean error of its last 10 records is above 99 % of the mean of its first 10 (``Σe²`` fell by less than 1 %)
and still far from the goal — above ``FAR`` times the stop threshold ``stop.error_sq_below`` (100: ten times its
RMS) — and then

* ``joint_limit_stall`` — the position limits clamped at least one joint's command in ≥ 90 % of the window's
  steps: the law asks for motion the arm cannot make;
* ``singular`` — the manipulability ``w = Π σᵢ(J)`` stayed below ``singular_below`` in ≥ 90 % of them.

A stall for another reason (a local minimum of the law) is not ended early: it runs out ``max_iterations``. So
is a run held at a limit close to its goal: thesis case 1's far-roll start sits clamped at about ten times the
threshold for 600 iterations, jittering with the pixel noise, and converges.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: the share of the window's steps that must be clamped (or near-singular)
STALL_SHARE = 0.9
#: records averaged at each end of the window
ENDS = 10
#: a stalled run's error is above this multiple of the stop threshold
FAR = 100.0


def stall_status(error_sq: NDArray[np.float64], clamped: NDArray[np.bool_], manipulability: NDArray[np.float64],
                 singular_below: float, error_sq_below: float) -> str | None:
    """``"joint_limit_stall"``, ``"singular"`` or ``None`` for a window of records (``error_sq`` of ``W + 1``
    records, ``clamped`` and ``manipulability`` of the ``W`` steps between them; ``error_sq_below``, the stop
    threshold). NaN errors (features not seen) are ignored; a window without seen features at either end is not
    judged."""
    if error_sq.size < 2 * ENDS or clamped.size == 0:
        return None
    with np.errstate(invalid="ignore"):
        first, last = error_sq[:ENDS], error_sq[-ENDS:]
        if not (np.isfinite(first).any() and np.isfinite(last).any()):
            return None
        if np.nanmean(last) < 0.99 * np.nanmean(first) or np.nanmean(last) <= FAR * error_sq_below:
            return None
    if np.mean(clamped) >= STALL_SHARE:
        return "joint_limit_stall"
    if np.mean(manipulability < singular_below) >= STALL_SHARE:
        return "singular"
    return None
