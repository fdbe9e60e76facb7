r"""MuJoCo scenes written by our code from the robots' kinematic parameters (primitive geometry, no assets).

Thesis setup 1: a camera arm with an eye-in-hand camera and a marker arm carrying an AprilTag 36h11 on its
flange. Everything is generated:

* each arm is a chain of bodies, one per joint, with ``pos/quat = Rx(α)·Tx(a)·Tz(d)·Rz(offset)`` (Craig's
  modified DH; standard-DH chains are converted as in :mod:`visuomotor.robots.serial`) and a hinge about z, so the
  MuJoCo forward kinematics equals :meth:`SerialChain.fk` (tested); links are capsules between joint origins;
* the tag is built from its 8×8 cells as thin boxes on a white plate (no texture-coordinate ambiguity), on the
  tag's −z face, the face a camera with ``cMo = (0, 0, Z; 0)`` sees;
* the camera has our pinhole intrinsics (``focalpixel``/``principalpixel``); MuJoCo cameras look along their −z
  with y up, ours along +z with y down, hence the fixed rotation ``diag(1, −1, −1)``.

Fast rendering settings (no shadows, no multisampling) are the default: ~5 ms per 640×480 frame in software
rendering, against ~44 ms with MuJoCo's defaults; ``pretty=True`` keeps the defaults for videos.
Offscreen rendering needs ``MUJOCO_GL=egl`` (or osmesa); :func:`make_renderer` explains the failure otherwise.
"""

from __future__ import annotations

import os

# MuJoCo picks its OpenGL backend when it is first imported: default to headless EGL (Mesa) unless the user chose
os.environ.setdefault("MUJOCO_GL", "egl")
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from collections.abc import Sequence

from visuomotor.camera import PinholeCamera
from visuomotor.robots.dynamics import LinkInertia
from visuomotor.robots.serial import SerialChain
from visuomotor.spatial import homogeneous, inverse, quaternion_wxyz, rotation_from_thetau

FloatArray = NDArray[np.float64]
MJ_FROM_CV = np.diag([1.0, -1.0, -1.0])  # our camera axes expressed in MuJoCo's camera axes
FLOOR_Z = -1.2  # the floor plane, below the robots' pedestals
from visuomotor.sim.target import TAG_ON_FLANGE  # noqa: E402  (default tag mounting on the marker flange)


def _quat(R: FloatArray) -> str:
    return " ".join(f"{v:.12g}" for v in quaternion_wxyz(R))


def _pos(t: FloatArray) -> str:
    return " ".join(f"{v:.12g}" for v in t)


def mdh_parameters(robot: SerialChain) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """``(a, α, d, θ_offset, flange)`` of the equivalent modified-DH chain."""
    if robot.convention == "mdh":
        return robot.a, robot.alpha, robot.d, robot.theta_offset, np.asarray(robot.flange)
    a_m = np.concatenate(([0.0], robot.a[:-1]))
    alpha_m = np.concatenate(([0.0], robot.alpha[:-1]))
    ca, sa = np.cos(robot.alpha[-1]), np.sin(robot.alpha[-1])
    tail = np.array([[1.0, 0.0, 0.0, robot.a[-1]], [0.0, ca, -sa, 0.0], [0.0, sa, ca, 0.0], [0.0, 0.0, 0.0, 1.0]])
    return a_m, alpha_m, robot.d, robot.theta_offset, tail @ np.asarray(robot.flange)


def chain_mjcf(robot: SerialChain, prefix: str, base: FloatArray, flange_children: str = "", rgba: str = "0.8 0.8 0.85 1",
               *, inertias: Sequence[LinkInertia] | None = None, armature: float = 0.0, damping: float = 0.0,
               contype: int = 0, conaffinity: int = 0, link_radius: float = 0.035, collide_from: int = 2) -> str:
    """Nested ``<body>`` XML of ``robot`` mounted at ``base`` (world pose); ``flange_children`` goes in the flange.

    Without ``inertias`` every link gets a 1 kg placeholder (kinematic use). For dynamics pass one
    :class:`~visuomotor.robots.dynamics.LinkInertia` per joint (joint-frame CoM and inertia), a reflected rotor
    ``armature`` (kg·m²) and viscous joint ``damping`` (N·m·s/rad); ``contype``/``conaffinity`` make the link
    capsules of links ``collide_from`` … n collide (link 1, the column on the mounting, never does). Joint ranges are written in radians: the model needs ``<compiler angle="radian"/>``.
    """
    a, alpha, d, off, flange = mdh_parameters(robot)
    n = robot.n
    # a pedestal from the floor (z = FLOOR_Z in the world) up to the base, for upright mountings
    height = float(base[2, 3] - FLOOR_Z)
    pedestal = ""
    if height > 0.05 and base[2, 2] > 0.99:
        pedestal = (f'<geom type="cylinder" size="0.09 {height / 2:.6g}" pos="0 0 {-height / 2:.6g}" '
                    'rgba="0.25 0.25 0.28 1" contype="0" conaffinity="0"/>')
    xml = [f'<body name="{prefix}base" pos="{_pos(base[:3, 3])}" quat="{_quat(base[:3, :3])}">',
           '<geom type="cylinder" size="0.06 0.03" rgba="0.3 0.3 0.3 1"/>', pedestal]
    for i in range(n):
        ca, sa = np.cos(alpha[i]), np.sin(alpha[i])
        T = np.array([[1.0, 0, 0, a[i]], [0, ca, -sa, -sa * d[i]], [0, sa, ca, ca * d[i]], [0, 0, 0, 1]])
        T = T @ homogeneous(rotation_from_thetau([0.0, 0.0, off[i]]))
        lo, hi = robot.q_min[i], robot.q_max[i]
        xml.append(f'<body name="{prefix}link{i + 1}" pos="{_pos(T[:3, 3])}" quat="{_quat(T[:3, :3])}">')
        dyn = f' armature="{armature:.6g}" damping="{damping:.6g}"' if (armature or damping) else ""
        xml.append(f'<joint name="{prefix}q{i + 1}" type="hinge" axis="0 0 1" range="{lo:.9g} {hi:.9g}" limited="true"{dyn}/>')
        if inertias is None:
            xml.append('<inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>')  # kinematic use only
        else:
            li = inertias[i]
            I = li.inertia
            xml.append(f'<inertial pos="{_pos(li.com)}" mass="{max(li.mass, 1e-3):.9g}" fullinertia="{I[0, 0]:.9g} '
                       f'{I[1, 1]:.9g} {I[2, 2]:.9g} {I[0, 1]:.9g} {I[0, 2]:.9g} {I[1, 2]:.9g}"/>')
        # a capsule from the parent's origin (expressed here) to this joint frame
        p_parent = inverse(T)[:3, 3]
        if np.linalg.norm(p_parent) > 1e-6:
            xml.append(f'<geom name="{prefix}link{i + 1}_geom" type="capsule" fromto="{_pos(p_parent)} 0 0 0" '
                       f'size="{link_radius:.6g}" rgba="{rgba}" contype="{contype if i + 1 >= collide_from else 0}" '
                       f'conaffinity="{conaffinity if i + 1 >= collide_from else 0}" group="1" mass="0"/>')
    xml.append(f'<body name="{prefix}flange" pos="{_pos(flange[:3, 3])}" quat="{_quat(flange[:3, :3])}">')
    xml.append(flange_children)
    xml.append("</body>")
    xml.append("</body>" * n)
    xml.append("</body>")
    return "\n".join(xml)


def tag_mjcf(tag_id: int, tag_size: float, name: str = "tag", margin_cells: float = 1.0) -> str:
    """Geoms of an AprilTag 36h11 in the current body frame: black cells on a white plate, printed face at −z."""
    from visuomotor.vision.apriltag import marker_bits

    bits = marker_bits(tag_id)
    cell = tag_size / 8.0
    plate = 0.5 * tag_size + margin_cells * cell
    out = [f'<geom name="{name}_plate" type="box" size="{plate:.9g} {plate:.9g} 0.002" pos="0 0 0.002" '
           f'rgba="1 1 1 1" contype="0" conaffinity="0"/>']
    for r in range(8):
        for c in range(8):
            if bits[r, c] == 0:  # black cell: columns along +x, rows along +y
                x = -0.5 * tag_size + (c + 0.5) * cell
                y = -0.5 * tag_size + (r + 0.5) * cell
                out.append(f'<geom type="box" size="{0.5 * cell:.9g} {0.5 * cell:.9g} 0.0002" pos="{x:.9g} {y:.9g} -0.0002" '
                           'rgba="0 0 0 1" contype="0" conaffinity="0"/>')
    return "\n".join(out)


def camera_mjcf(camera: PinholeCamera, name: str = "eye", pose: FloatArray | None = None) -> str:
    """A MuJoCo camera with our intrinsics at ``pose`` (parent frame ← our camera frame)."""
    T = np.eye(4) if pose is None else pose
    R_mj = T[:3, :3] @ MJ_FROM_CV
    # our pixel coordinates put pixel centres at integers (OpenCV); MuJoCo's image plane runs [0, width) with the
    # centre of pixel i at i + 0.5, hence the half-pixel shift
    dx = camera.u0 + 0.5 - camera.width / 2.0
    dy = camera.v0 + 0.5 - camera.height / 2.0
    return (f'<camera name="{name}" pos="{_pos(T[:3, 3])}" quat="{_quat(R_mj)}" resolution="{camera.width} {camera.height}" '
            f'sensorsize="{camera.width * 1e-5:.9g} {camera.height * 1e-5:.9g}" focalpixel="{camera.px:.9g} {camera.py:.9g}" '
            f'principalpixel="{-dx:.9g} {-dy:.9g}"/>')


@dataclass
class TwoArmScene:
    """Camera arm + marker arm scene (setup 1). ``model``/``data`` are MuJoCo objects."""

    model: Any
    data: Any
    camera_robot: SerialChain
    marker_robot: SerialChain
    camera: PinholeCamera

    def set_joints(self, q_camera: FloatArray, q_marker: FloatArray) -> None:
        import mujoco

        n1 = self.camera_robot.n
        self.data.qpos[:n1] = q_camera
        self.data.qpos[n1:n1 + self.marker_robot.n] = q_marker
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)  # camera poses (mj_kinematics leaves them out)

    def body_pose(self, name: str) -> FloatArray:
        import mujoco

        bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)
        return homogeneous(self.data.xmat[bid].reshape(3, 3), self.data.xpos[bid])


@dataclass
class SceneRandomization:
    """Rendering domain randomization (like the thesis' Gazebo DR): lights, floor texture, distractor objects.

    Every draw comes from ``seed``; the tag itself keeps its black/white cells (only the background changes).
    """

    seed: int = 0
    lights: int = 2  # number of lights with random position, direction and intensity
    intensity: tuple[float, float] = (0.2, 0.9)
    distractors: int = 6  # random boxes/spheres/cylinders around the tag
    distractor_radius: tuple[float, float] = (0.3, 1.0)  # distance from the tag (m)

    def __post_init__(self) -> None:
        if not 0 <= self.lights <= 8 or not 0 <= self.distractors <= 100:
            raise ValueError(f"randomization needs 0–8 lights and 0–100 distractors, got {self.lights}, {self.distractors}")


def _randomized_world(dr: SceneRandomization, centre: FloatArray) -> tuple[str, str, str]:
    """``(lights XML, distractors XML, floor rgba)`` drawn from ``dr``."""
    rng = np.random.default_rng(dr.seed)
    lights = []
    for _ in range(dr.lights):
        pos = centre + rng.uniform([-1.5, -1.5, 0.5], [1.5, 1.5, 2.5])
        d = centre - pos
        k = rng.uniform(*dr.intensity)
        lights.append(f'<light pos="{_pos(pos)}" dir="{_pos(d / np.linalg.norm(d))}" diffuse="{k:.3g} {k:.3g} {k:.3g}"/>')
    objs = []
    kinds = ("box", "sphere", "cylinder")
    for i in range(dr.distractors):
        r = rng.uniform(*dr.distractor_radius)
        a = rng.uniform(0, 2 * np.pi)
        pos = centre + np.array([r * np.cos(a), r * np.sin(a), rng.uniform(-0.3, 0.3)])
        size = rng.uniform(0.02, 0.08, 3)
        rgba = rng.uniform(0, 1, 3)
        kind = kinds[int(rng.integers(3))]
        objs.append(f'<geom name="distractor{i}" type="{kind}" pos="{_pos(pos)}" size="{_pos(size)}" '
                    f'rgba="{_pos(rgba)} 1" contype="0" conaffinity="0"/>')
    floor = 'material="dr_floor"'
    return "\n".join(lights), "\n".join(objs), floor


def _randomized_assets(dr: SceneRandomization) -> str:
    """A random checker/gradient texture for the floor (MuJoCo builtin textures, generated, no files)."""
    rng = np.random.default_rng(dr.seed + 7919)
    kind = ("checker", "gradient")[int(rng.integers(2))]
    c1, c2 = rng.uniform(0, 1, 3), rng.uniform(0, 1, 3)
    return (f'<asset><texture name="dr_floor_tex" type="2d" builtin="{kind}" width="256" height="256" '
            f'rgb1="{_pos(c1)}" rgb2="{_pos(c2)}"/><material name="dr_floor" texture="dr_floor_tex" '
            f'texrepeat="{rng.integers(2, 12)} {rng.integers(2, 12)}"/></asset>')


def _import_mujoco():  # type: ignore[no-untyped-def]
    """Import MuJoCo with a clear message when its OpenGL backend setting is unusable."""
    try:
        import mujoco
    except Exception as exc:  # noqa: BLE001 - ImportError, RuntimeError, or PyOpenGL errors for a missing backend
        raise RuntimeError(
            f"MuJoCo could not be loaded with MUJOCO_GL={os.environ.get('MUJOCO_GL', '(unset)')}: {exc}. Use "
            "MUJOCO_GL=egl (Mesa/EGL, the default here) or osmesa."
        ) from None
    return mujoco


def build_two_arm_scene(
    camera_robot: SerialChain, marker_robot: SerialChain, camera: PinholeCamera, eMc: FloatArray,
    marker_base: FloatArray, fMo: FloatArray | None = None, tag_size: float = 0.12, tag_id: int = 0,
    pretty: bool = False, randomization: SceneRandomization | None = None,
    object_size: tuple[float, float, float] | None = None,
) -> TwoArmScene:
    """The scene with the camera robot at the world origin and the marker robot at ``marker_base`` (world pose).
    The marker arm holds the tag, or with ``object_size`` (length, width, depth) a plain box whose front face lies
    in the target's z = 0 plane (the body extends to +z, away from a camera that looks at it)."""
    mujoco = _import_mujoco()

    fMo = TAG_ON_FLANGE if fMo is None else fMo
    cam_xml = camera_mjcf(camera, "eye", eMc)
    if object_size is None:
        body = tag_mjcf(tag_id, tag_size)
    else:
        L, W, D = object_size
        body = (f'<geom name="object" type="box" size="{L / 2:.6g} {W / 2:.6g} {D / 2:.6g}" pos="0 0 {D / 2:.6g}" '
                'rgba="0.2 0.45 0.75 1" contype="0" conaffinity="0"/>')
    tag_xml = f'<body name="tag" pos="{_pos(fMo[:3, 3])}" quat="{_quat(fMo[:3, :3])}">{body}</body>'
    quality = "" if pretty else '<quality shadowsize="0" offsamples="0"/>'
    lights = '<light pos="0.5 0 2.5" dir="0 0 -1" diffuse="0.6 0.6 0.6"/>'
    distractors, floor, assets = "", 'rgba="0.55 0.55 0.5 1"', ""
    if randomization is not None:
        assets = _randomized_assets(randomization)
        wMo = marker_base @ marker_robot.fk(marker_robot.q_home) @ fMo
        lights, distractors, floor = _randomized_world(randomization, wMo[:3, 3])
    xml = f"""<mujoco model="visuomotor_two_arms">
  <compiler angle="radian"/>
  {assets}
  <visual>{quality}<global offwidth="{camera.width}" offheight="{camera.height}"/>
    <headlight ambient="0.5 0.5 0.5" diffuse="0.5 0.5 0.5"/></visual>
  <worldbody>
    {lights}
    <geom type="plane" size="4 4 0.1" pos="0 0 {FLOOR_Z}" {floor}/>
    {distractors}
    {chain_mjcf(camera_robot, "cam_", np.eye(4), cam_xml)}
    {chain_mjcf(marker_robot, "mrk_", marker_base, tag_xml, rgba="0.85 0.8 0.75 1")}
  </worldbody>
</mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    return TwoArmScene(model, mujoco.MjData(model), camera_robot, marker_robot, camera)


def make_renderer(scene: TwoArmScene) -> Any:
    """An offscreen renderer at the camera resolution; a clear error when no OpenGL backend is available."""
    mujoco = _import_mujoco()
    try:
        return mujoco.Renderer(scene.model, scene.camera.height, scene.camera.width)
    except Exception as exc:  # noqa: BLE001 - MuJoCo raises various errors without a GL context
        backend = os.environ.get("MUJOCO_GL", "(unset)")
        raise RuntimeError(
            f"MuJoCo offscreen rendering failed with MUJOCO_GL={backend}: {exc}. Set MUJOCO_GL=egl (Mesa/EGL) or "
            "MUJOCO_GL=osmesa, and install libegl1/libosmesa6 if missing."
        ) from None


def render(scene: TwoArmScene, renderer: Any, camera: str = "eye") -> NDArray[np.uint8]:
    renderer.update_scene(scene.data, camera=camera)
    return renderer.render()
