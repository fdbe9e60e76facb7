r"""Eye-in-hand visual servoing of a cell arm onto a pack item — the chapter-2 laws on the dynamic arm.

The goal is a TCP pose relative to the item, ``oMt*``. With the *believed* camera-to-TCP calibration ``tMc`` the
desired camera pose is ``oMc* = oMt* · tMc``, so the desired features are the item's keypoints projected from
``cMo* = (oMc*)⁻¹``. Each camera frame (``fps`` of the camera, with ``latency_frames`` of delay) the current
keypoints give ``s`` and a pose estimate ``cMo`` (homography + Gauss–Newton on the planar keypoints); the law
(HDVS by default, :mod:`visuomotor.servo`) gives the camera twist ``v_c``, which moves the TCP *reference* of the
Cartesian impedance controller: ``wMc_r ← wMc_r · exp(v_c dt)``, ``wMt_r = wMc_r · tMc⁻¹``. The arm's compliance
and dynamics sit between the reference and the camera, as on a real torque-controlled arm.

The pose of a small target (a 13 mm hexagon seen from 13 cm) is noisy in tilt — 0.3 px of keypoint noise is
about a degree — and the pose-based laws (PBVS, HVS, HDVS) turn that noise into rotation commands. The pose
estimate is therefore low-pass filtered (``pose_filter``: each frame moves it that fraction of the way to the new
estimate) and the adaptive gain is capped lower than the chapter-2 benchmark's (``gain`` = λ(0), λ(∞), λ'(0)).

Symmetric keypoint sets (a hexagon head, a rectangle) admit several equivalent goals; the one closest to the
first view is kept (the socket or the cups do not care which of the equivalent poses they reach).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from visuomotor.disassembly.motion import set_cartesian
from visuomotor.disassembly.perception import camera_model, keypoints
from visuomotor.servo import AdaptiveGain, FeaturesUnavailable, Measurement, Servo, make_law
from visuomotor.spatial import exp_map, inverse
from visuomotor.vision import PoseEstimationError, estimate_pose

FloatArray = NDArray[np.float64]


@dataclass
class ServoResult:
    converged: bool
    iterations: int
    final_error: float  # Σ (s − s*)², normalized coordinates
    lost_frames: int
    duration_s: float
    errors: list[float]  # Σ (s − s*)² per camera frame


def _blend(A: FloatArray, B: FloatArray, alpha: float) -> FloatArray:
    """``A`` moved a fraction ``alpha`` towards ``B`` (translation linearly, rotation along the geodesic)."""
    from visuomotor.spatial import rotation_from_thetau, thetau_from_rotation

    T = np.eye(4)
    T[:3, 3] = (1 - alpha) * A[:3, 3] + alpha * B[:3, 3]
    T[:3, :3] = A[:3, :3] @ rotation_from_thetau(alpha * thetau_from_rotation(A[:3, :3].T @ B[:3, :3]))
    return T


def _symmetry(n: int) -> int:
    """Cyclic symmetry order of an ``n``-corner regular keypoint set (hexagon 6; a rectangle only 2)."""
    return 6 if n == 6 else 2 if n == 4 else 1


def visual_align(ctx: Any, item: str, oMt_goal: FloatArray, tMc_believed: FloatArray, *, method: str = "hdvs",
                 max_time: float = 8.0, tol: float = 2e-5, latency_frames: int = 1, max_linear: float = 0.08,
                 max_angular: float = 0.5, hold_frames: int = 3, gain: tuple[float, float, float] = (1.5, 0.4, 30.0),
                 pose_filter: float = 0.3, wMo_hint: FloatArray | None = None) -> ServoResult:
    """Servo ``ctx.arm``'s eye-in-hand camera until the TCP reaches ``oMt_goal`` in ``item``'s frame (see the
    module docstring). Raises nothing: the caller decides what a non-converged result means."""
    cell, arm = ctx.cell, ctx.arm
    cam = arm.camera
    model = camera_model(cell, cam)
    P, oMk = keypoints(cell, item, wMo_hint)
    kMo = inverse(oMk)
    n = P.shape[0]
    order = _symmetry(n)
    rot = 2 * math.pi / order
    goals = []
    for k in range(order):
        c, s = math.cos(k * rot), math.sin(k * rot)
        Rz = np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
        kMc = Rz @ kMo @ oMt_goal @ tMc_believed  # the symmetry turns about the keypoints' normal
        cdMo = inverse(kMc)
        Pc = P @ cdMo[:3, :3].T + cdMo[:3, 3]
        goals.append((cdMo, Pc[:, :2] / Pc[:, 2:3], Pc[:, 2]))
    servo = Servo(make_law(method), AdaptiveGain(*gain), "inf_of_Lpinv_e", None,
                  max_linear=max_linear, max_angular=max_angular)
    servo.reset()
    period = 1.0 / cell.setup.arm(arm.id).camera.fps
    steps = max(1, int(round(period / cell.dt)))
    frames: deque[Any] = deque(maxlen=latency_frames + 1)
    wMt_ref = arm.mj.wMt() if arm.mode != "cartesian" else arm.wMt_ref.copy()
    t0 = cell.t
    goal = None
    cMo_prev = None
    lost = it = good = 0
    err = float("inf")
    errors: list[float] = []
    while cell.t - t0 < max_time:
        frames.append(ctx.perception.observe(cell, item, cam))
        obs = frames[0] if len(frames) > latency_frames else None
        v = np.zeros(6)
        if obs is not None:
            s = model.to_normalized(obs.pixels)
            if goal is None:
                goal = min(goals, key=lambda g: float(np.sum((s - g[1]) ** 2)))
            cdMo, s_star, Z_star = goal
            err = float(np.sum((s - s_star) ** 2))
            errors.append(err)
            good = good + 1 if err < tol else 0
            if good >= hold_frames:
                break
            try:
                cMo = estimate_pose(s, P, previous=cMo_prev)
                if cMo_prev is not None and pose_filter < 1.0:
                    cMo = _blend(cMo_prev, cMo, pose_filter)
                cMo_prev = cMo
                Z = P @ cMo[2, :3] + cMo[2, 3]
                v = servo.compute(Measurement(s, s_star, Z, Z_star, cMo, cdMo, P), cell.t - t0).twist
                it += 1
            except (FeaturesUnavailable, PoseEstimationError, np.linalg.LinAlgError):
                lost += 1
        elif len(frames) > latency_frames:
            lost += 1
            if lost > 25:
                break
        # move the reference with the camera twist during one camera period
        wMc_ref = wMt_ref @ tMc_believed
        step_T = exp_map(v, cell.dt)
        R_wc = wMc_ref[:3, :3]
        w_w = R_wc @ v[3:]
        twist_w = np.concatenate([R_wc @ v[:3] + np.cross(w_w, wMt_ref[:3, 3] - wMc_ref[:3, 3]), w_w])
        for _ in range(steps):
            wMc_ref = wMc_ref @ step_T
            wMt_ref = wMc_ref @ inverse(tMc_believed)
            set_cartesian(arm, wMt_ref, twist_w)
            cell.step()
    set_cartesian(arm, wMt_ref)
    return ServoResult(converged=good >= hold_frames, iterations=it, final_error=err, lost_frames=lost,
                       duration_s=cell.t - t0, errors=errors)
