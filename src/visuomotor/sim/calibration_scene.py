r"""Rendered calibration sets (thesis §7.1, Figs. 7.1–7.2): a chessboard on the table seen by the eye-in-hand
camera from poses covering the half-sphere above it.

The board is built from its squares (geoms), lying on the table with its printed face up; the board frame has
its origin at the first inner corner, x along the ``cols`` inner corners, y along the ``rows``, z into the table
(so a camera looking down sees it with ``cMt ≈ I``), matching :func:`visuomotor.vision.calibration.board_points`.
Each view is reached by IK from the home pose; unreachable views are skipped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from visuomotor.camera import PinholeCamera
from visuomotor.kinematics.ik import solve_ik
from visuomotor.robots.serial import SerialChain
from visuomotor.sim.mujoco_scene import _pos, _quat, camera_mjcf, chain_mjcf, make_renderer
from visuomotor.spatial import homogeneous, inverse, rotation_from_thetau

FloatArray = NDArray[np.float64]


def board_mjcf(pattern: tuple[int, int], square: float) -> str:
    cols, rows = pattern
    out = [f'<geom type="box" size="{(cols + 3) * square / 2:.9g} {(rows + 3) * square / 2:.9g} 0.002" '
           f'pos="{(cols - 1) * square / 2:.9g} {(rows - 1) * square / 2:.9g} 0.002" rgba="1 1 1 1" contype="0" conaffinity="0"/>']
    for i in range(cols + 1):
        for j in range(rows + 1):
            if (i + j) % 2 == 0:
                x, y = (i - 0.5) * square, (j - 0.5) * square
                out.append(f'<geom type="box" size="{square / 2:.9g} {square / 2:.9g} 0.0002" pos="{x:.9g} {y:.9g} -0.0002" '
                           'rgba="0 0 0 1" contype="0" conaffinity="0"/>')
    return "\n".join(out)


@dataclass
class CalibrationViews:
    images: list[NDArray[np.uint8]]
    wMe: list[FloatArray]  # flange poses (robot base = world)
    cMt_true: list[FloatArray]  # true board poses in the camera frame
    wMt: FloatArray  # board pose in the world


def render_calibration_views(
    robot: SerialChain, camera: PinholeCamera, eMc: FloatArray, n_views: int = 20, pattern: tuple[int, int] = (9, 6),
    square: float = 0.03, distance: tuple[float, float] = (0.35, 0.6), max_tilt_deg: float = 40.0, seed: int = 0,
) -> CalibrationViews:
    """Render ``n_views`` reachable views of a chessboard lying in front of the robot."""
    import mujoco

    cols, rows = pattern
    centre = np.array([0.5, 0.0, 0.0])
    wMt = homogeneous(np.diag([1.0, -1.0, -1.0]), centre - np.array([(cols - 1) * square / 2, -(rows - 1) * square / 2, 0]))
    # calibration is offline: MuJoCo's default multisampling gives anti-aliased edges for sub-pixel corners
    xml = f"""<mujoco><visual><quality shadowsize="0"/><global offwidth="{camera.width}" offheight="{camera.height}"/>
    <headlight ambient="0.6 0.6 0.6" diffuse="0.4 0.4 0.4"/></visual><worldbody>
    <light pos="0.5 0 2" dir="0 0 -1"/>
    {chain_mjcf(robot, "cam_", np.eye(4), camera_mjcf(camera, "eye", eMc))}
    <body name="board" pos="{_pos(wMt[:3, 3])}" quat="{_quat(wMt[:3, :3])}">{board_mjcf(pattern, square)}</body>
    </worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)

    class _S:  # minimal scene interface for make_renderer
        pass

    s = _S()
    s.model, s.camera = model, camera  # type: ignore[attr-defined]
    renderer = make_renderer(s)  # type: ignore[arg-type]
    rng = np.random.default_rng(seed)
    board_centre = wMt @ np.array([(cols - 1) * square / 2, (rows - 1) * square / 2, 0.0, 1.0])
    views = CalibrationViews([], [], [], wMt)
    q = robot.q_home.copy()
    attempts = 0
    while len(views.images) < n_views and attempts < 20 * n_views:
        attempts += 1
        r = rng.uniform(*distance)
        tilt = np.deg2rad(rng.uniform(0.0, max_tilt_deg))
        az = rng.uniform(0.0, 2 * np.pi)
        p = board_centre[:3] + r * np.array([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), np.cos(tilt)])
        z = (board_centre[:3] - p) / np.linalg.norm(board_centre[:3] - p)
        x = np.cross([0.0, 1.0, 0.0], z)
        x /= np.linalg.norm(x)
        R = np.column_stack([x, np.cross(z, x), z]) @ rotation_from_thetau([0, 0, rng.uniform(-0.6, 0.6)])
        wMc = homogeneous(R, p)
        ik = solve_ik(robot, wMc @ inverse(eMc), q, limit_margin=0.05)
        if not ik.success:
            continue
        data.qpos[: robot.n] = ik.q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
        renderer.update_scene(data, camera="eye")
        img = renderer.render().copy()
        wMe = robot.fk(ik.q)
        views.images.append(img)
        views.wMe.append(wMe)
        views.cMt_true.append(inverse(wMe @ eMc) @ wMt)
    return views
