r"""The local look: the eye-in-hand camera brought over a part, its top-face corners observed and the part's pose
estimated from them (PnP), so that a registration error of the overview perception is absorbed before contact.

* :func:`look_height` — the camera height at which the whole top face fills at most ``fill`` of the image's
  narrow side (and at least ``min_m``), ``None`` when that is above ``max_m`` (a large part: the overview
  estimate has to do);
* :func:`local_pose` — move there (tool pointing down, the optical axis meeting the face centre), observe,
  estimate ``wMo`` from the believed camera pose (arm kinematics × hand-eye calibration ``tMc``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from visuomotor.disassembly.motion import ik_tcp
from visuomotor.disassembly.perception import camera_model, keypoints
from visuomotor.disassembly.skills.base import Context, SkillFailure
from visuomotor.disassembly.skills.common import DOWN, transit
from visuomotor.spatial import inverse, thetau_from_rotation
from visuomotor.vision import PoseEstimationError, estimate_pose


def look_height(ctx: Context, c: Any, min_m: float, max_m: float, fill: float = 0.7,
                wRo: np.ndarray | None = None) -> float | None:
    """See the module docstring; ``c`` is the part's pack component, ``wRo`` its (believed) orientation in the
    cell (default: as in the pack). The face's long side is seen along the image's long side (:func:`local_pose`
    turns the camera so)."""
    arm = ctx.arm
    if arm.camera is None:
        return None
    cam = ctx.cell.setup.arm(arm.id).camera
    R = c.pMo()[:3, :3] if wRo is None else wRo
    _, _, long_m, short_m = top_face_o(c, R)
    wide, narrow = sorted((cam.width / cam.px, cam.height / cam.py), reverse=True)
    h = max(long_m / (fill * wide), short_m / (fill * narrow))
    h = max(h, min_m)
    return h if h <= max_m else None


def top_face_o(c: Any, wRo: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
    """The face of a component's first box that faces up when the component is oriented ``wRo``: its centre and
    long-side direction in the component frame, its long and short side (m)."""
    b = c.boxes[0]  # the component frame is this box's frame
    up = wRo.T @ np.array([0.0, 0.0, 1.0])
    k = int(np.argmax(np.abs(up)))
    i, j = sorted((a for a in range(3) if a != k), key=lambda a: -b.size[a])
    centre = np.zeros(3)
    centre[k] = np.sign(up[k]) * 0.5 * b.size[k]
    return centre, np.eye(3)[i], float(b.size[i]), float(b.size[j])


def local_pose(ctx: Context, cid: str, wMo: np.ndarray, guard: Any, height: float, level: bool = True,
               max_height_m: float | None = None) -> np.ndarray:
    """See the module docstring. With ``level`` the part's tilt is taken from ``wMo`` (it rests on a level
    support) and the view corrects its heading and position only. If the part is not wholly in view (a large
    error of ``wMo``), one more look from 35 % higher (up to ``max_height_m``) — a recovery. Raises
    ``target_not_found`` when the part is still not in view or no pose results."""
    cell, arm = ctx.cell, ctx.arm
    comp = cell.pack.components[cid]
    tMc = cell.setup.arm(arm.id).camera.tMc()
    cam = cell.setup.arm(arm.id).camera
    centre_o, long_o, _, _ = top_face_o(comp, wMo[:3, :3])
    p_top = wMo[:3, :3] @ centre_o + wMo[:3, 3]
    # the face's long side along the image's long side
    d = wMo[:3, :3] @ long_o
    long_w = float(np.arctan2(d[1], d[0]))
    axis_t = tMc[:3, 0] if cam.width / cam.px >= cam.height / cam.py else tMc[:3, 1]  # image long axis, tool frame
    v = DOWN @ axis_t
    base_yaw = long_w - float(np.arctan2(v[1], v[0]))
    heights = [height]
    if max_height_m is not None and 1.35 * height <= max_height_m:
        heights.append(1.35 * height)
    obs = None
    for n, h in enumerate(heights):
        T = None
        for yaw in (base_yaw, base_yaw + np.pi):
            c, s = np.cos(yaw), np.sin(yaw)
            cand = np.eye(4)
            cand[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ DOWN
            # tool pointing down, placed so that the camera's optical axis meets the part's top face `h` m
            # below the camera: t = p − R (ᵗp_c + D ᵗz_c)
            z_c = cand[:3, :3] @ tMc[:3, 2]
            D = h / max(-z_c[2], 0.3)
            cand[:3, 3] = p_top - cand[:3, :3] @ (tMc[:3, 3] + D * tMc[:3, 2])
            if ik_tcp(arm, cand, ctx.rng) is not None:
                T = cand
                break
        if T is None:
            if n == 0:
                raise SkillFailure("unreachable", f"no IK solution for the camera pose over {cid}")
            break
        transit(ctx, T, guard)
        cell.settle(0.3)
        obs = ctx.perception.observe(cell, cid, arm.camera)
        if obs is not None:
            if n > 0:
                ctx.recovered("look_from_higher")
            break
    if obs is None:
        raise SkillFailure("target_not_found", f"{cid} is not in the eye-in-hand view where it was expected")
    model = camera_model(cell, arm.camera)
    P, oMk = keypoints(cell, cid, wMo)
    try:
        cMk = estimate_pose(model.to_normalized(obs.pixels), P)
    except (PoseEstimationError, np.linalg.LinAlgError) as exc:
        raise SkillFailure("target_not_found", f"no pose from the view of {cid}: {exc}") from None
    # the believed camera pose (kinematics + hand-eye calibration); a rectangle's view is ambiguous by a half
    # turn: keep the solution nearer to the overview estimate
    wMo_local = arm.mj.wMt() @ tMc @ cMk @ inverse(oMk)
    flip = np.diag([-1.0, -1.0, 1.0, 1.0])
    wMo_alt = arm.mj.wMt() @ tMc @ cMk @ flip @ inverse(oMk)
    if rotation_angle(wMo_alt, wMo) < rotation_angle(wMo_local, wMo):
        wMo_local = wMo_alt
    if level:
        # a planar target seen nearly face-on has a tilt ambiguity of several degrees (the two PnP minima); the
        # part rests on a level support, so keep the estimate's tilt, take the view's heading and face centre
        R_d = wMo_local[:3, :3] @ wMo[:3, :3].T
        a = float(np.arctan2(R_d[1, 0] - R_d[0, 1], R_d[0, 0] + R_d[1, 1]))
        c, s_ = np.cos(a), np.sin(a)
        R = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]]) @ wMo[:3, :3]
        p_face = (wMo_local @ oMk)[:3, 3]
        fixed = np.eye(4)
        fixed[:3, :3] = R
        fixed[:3, 3] = p_face - R @ oMk[:3, 3]
        ctx.measure(look_tilt_discarded_deg=float(np.degrees(rotation_angle(fixed, wMo_local))))
        wMo_local = fixed
    ctx.measure(look_correction_m=float(np.linalg.norm(wMo_local[:3, 3] - wMo[:3, 3])))
    return wMo_local


def rotation_angle(A: np.ndarray, B: np.ndarray) -> float:
    """Angle (rad) of the rotation between two poses."""
    return float(np.linalg.norm(thetau_from_rotation(A[:3, :3].T @ B[:3, :3])))

