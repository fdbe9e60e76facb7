r"""π-rotated-goal safeguard for targets symmetric under a half turn about their normal (square tags).

A square tag looks the same after a rotation of π about its normal, so the goal ``c*Mo`` has a twin
``c*Mo · Rz(π)`` with the corners relabelled. ViSP's Franka/UR AprilTag examples (and the author's code)
keep, at the first detection, the twin that needs the smaller rotation θ of ``c*Mc``. Opt-in: with the guard
off the classic 180°-roll failures stay visible.
"""

from __future__ import annotations

import numpy as np

from visuomotor.servo.base import FloatArray
from visuomotor.spatial import homogeneous, inverse, thetau_from_rotation

RZ_PI = homogeneous(np.diag([-1.0, -1.0, 1.0]))


def half_turn_permutation(points_o: FloatArray, tol: float = 1e-9) -> np.ndarray | None:
    """Permutation ``p`` with ``Rz(π)·points_o[i] = points_o[p[i]]``, or ``None`` if the model is not symmetric."""
    rotated = points_o @ RZ_PI[:3, :3].T
    dist = np.linalg.norm(rotated[:, None, :] - points_o[None, :, :], axis=2)
    perm = np.argmin(dist, axis=1)
    if np.max(dist[np.arange(len(perm)), perm]) > tol or len(set(perm.tolist())) != len(perm):
        return None
    return perm


def choose_goal(
    cMo: FloatArray, cdMo: FloatArray, points_o: FloatArray
) -> tuple[FloatArray, np.ndarray, bool]:
    """Pick between the goal and its π-rotated twin.

    Returns ``(cdMo_chosen, permutation, flipped)``: desired features of point ``i`` must be taken from point
    ``permutation[i]`` of the original goal (identity when not flipped or not symmetric).
    """
    perm = half_turn_permutation(points_o, tol=1e-6 * max(1.0, float(np.abs(points_o).max())))
    identity = np.arange(points_o.shape[0])
    if perm is None:
        return cdMo, identity, False
    twin = cdMo @ RZ_PI
    theta = np.linalg.norm(thetau_from_rotation((cdMo @ inverse(cMo))[:3, :3]))
    theta_twin = np.linalg.norm(thetau_from_rotation((twin @ inverse(cMo))[:3, :3]))
    if theta_twin < theta:
        return twin, perm, True
    return cdMo, identity, False
