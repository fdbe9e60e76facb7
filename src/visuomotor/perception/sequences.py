"""Rendered test sequences for the tracker: an object (boxes) on a table seen by a moving camera, with ground truth.

:class:`ObjectScene` compiles a small MuJoCo world — a grey table, a light, the object's boxes (a pack component's
geometry or a plain box) and a camera whose pose and intrinsics are set per frame — and renders a frame for a given
``cMo`` (the object may move on the table too). :func:`orbit` is a camera trajectory around the object (distance,
elevation and azimuth varying smoothly, with an optional shake), the sequences of ``visuomotor track``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from visuomotor.vision.model_tracker import BoxModel
from visuomotor.spatial import inverse, quaternion_wxyz

os.environ.setdefault("MUJOCO_GL", "egl")

from visuomotor.sim.mujoco_scene import MJ_FROM_CV, _quat  # noqa: E402

FloatArray = NDArray[np.float64]


@dataclass
class ObjectScene:
    """The object ``model`` on a table (a mocap body, at the world origin unless moved), rendered at
    ``width × height`` with focal length ``f_px`` (square pixels, centred principal point)."""

    model: BoxModel
    width: int = 640
    height: int = 480
    f_px: float = 600.0
    rgba: tuple[float, float, float, float] = (0.75, 0.55, 0.2, 1.0)
    occluder: bool = False  # a dark panel that :meth:`render` can put between the camera and the object
    texture: bool = False  # the object's faces carry a random-dot print (features for KLT)

    def __post_init__(self) -> None:
        import mujoco

        geoms = []
        for k in range(len(self.model.c)):
            c, R, s = self.model.c[k], self.model.R[k], self.model.size[k]
            shade = 1.0 - 0.12 * k  # neighbouring boxes of one part differ a little
            col = f"{self.rgba[0] * shade:.3g} {self.rgba[1] * shade:.3g} {self.rgba[2] * shade:.3g} 1"
            mat = ' material="print"' if self.texture else ""
            geoms.append(f'<geom type="box" size="{s[0] / 2:.6g} {s[1] / 2:.6g} {s[2] / 2:.6g}" '
                         f'pos="{c[0]:.6g} {c[1]:.6g} {c[2]:.6g}" quat="{_quat(R)}" rgba="{col}"{mat}/>')
        zmin = min(float((self.model.corners(k) @ np.array([0, 0, 1.0])).min()) for k in range(len(self.model.c)))
        fovy = math.degrees(2 * math.atan(self.height / 2 / self.f_px))
        asset = ('<asset><texture name="print" type="2d" builtin="flat" rgb1="1 1 1" mark="random" random="0.08" '
                 'markrgb="0.15 0.15 0.15" width="64" height="64"/><material name="print" texture="print" '
                 'texrepeat="4 4" texuniform="true"/></asset>') if self.texture else ""
        xml = f"""<mujoco>{asset}<visual><global offwidth="{self.width}" offheight="{self.height}"/>
<quality shadowsize="0" offsamples="0"/><map znear="0.005"/><headlight ambient="0.35 0.35 0.35" diffuse="0.45 0.45 0.45"/></visual>
<worldbody><light pos="0.4 -0.3 2" dir="-0.2 0.15 -1" diffuse="0.6 0.6 0.6"/>
<geom type="plane" size="3 3 0.1" pos="0 0 {zmin - 1e-4:.6g}" rgba="0.35 0.37 0.4 1"/>
<body name="object" mocap="true">{''.join(geoms)}</body>
{'<body name="occluder" mocap="true" pos="0 0 -10"><geom type="box" size="0.5 0.5 0.002" rgba="0.15 0.15 0.17 1" contype="0" conaffinity="0"/></body>' if self.occluder else ''}
<camera name="cam" pos="0 0 1" fovy="{fovy:.9g}"/></worldbody></mujoco>"""
        self.mjm = mujoco.MjModel.from_xml_string(xml)
        self.mjd = mujoco.MjData(self.mjm)
        self.renderer = mujoco.Renderer(self.mjm, self.height, self.width)
        self.K = np.array([[self.f_px, 0, (self.width - 1) / 2], [0, self.f_px, (self.height - 1) / 2], [0, 0, 1.0]])

    def render(self, cMo: FloatArray, occluded: bool = False, wMo: FloatArray | None = None) -> NDArray[np.uint8]:
        """RGB frame (H, W, 3) of the object at ``wMo`` (default: the world origin) seen with pose ``cMo``: the
        camera sits at ``wMc = wMo · cMo⁻¹``. With ``occluded`` the occluder hangs 10 cm in front of the camera,
        square to its axis, hiding the whole view."""
        import mujoco

        wMo = np.eye(4) if wMo is None else np.asarray(wMo, float)
        wMc = wMo @ inverse(np.asarray(cMo, float))
        self.mjd.mocap_pos[0], self.mjd.mocap_quat[0] = wMo[:3, 3], quaternion_wxyz(wMo)
        if self.occluder:
            self.mjd.mocap_pos[1] = wMc[:3, 3] + 0.1 * wMc[:3, 2] if occluded else np.array([0.0, 0.0, -10.0])
            self.mjd.mocap_quat[1] = quaternion_wxyz(wMc)
        self.mjm.cam_pos[0] = wMc[:3, 3]
        self.mjm.cam_quat[0] = quaternion_wxyz(wMc[:3, :3] @ MJ_FROM_CV)
        mujoco.mj_forward(self.mjm, self.mjd)
        self.renderer.update_scene(self.mjd, camera=0)
        return self.renderer.render().copy()

    def close(self) -> None:
        self.renderer.close()


def look_at_object(eye: FloatArray, target: FloatArray = np.zeros(3)) -> FloatArray:
    """``cMo`` of a camera at ``eye`` (object frame) looking at ``target``, the object's +z up in the image."""
    from visuomotor.disassembly.setups import look_at

    return inverse(look_at(eye, target, np.array([0.0, 0.0, 1.0])))


def orbit(n: int, distance_m: tuple[float, float] = (0.35, 0.75), elevation_deg: tuple[float, float] = (50, 80),
          azimuth_deg: tuple[float, float] = (-40, 40), shake_m: float = 0.0, seed: int = 0) -> list[FloatArray]:
    """``n`` camera poses ``cMo`` along a smooth orbit (each parameter a half-cosine between its two values over
    the sequence), plus a Gaussian shake of the camera position (``shake_m``, per frame) to make the motion
    uneven."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        s = 0.5 - 0.5 * math.cos(math.pi * i / max(n - 1, 1))
        d = distance_m[0] + s * (distance_m[1] - distance_m[0])
        el = math.radians(elevation_deg[0] + s * (elevation_deg[1] - elevation_deg[0]))
        az = math.radians(azimuth_deg[0] + s * (azimuth_deg[1] - azimuth_deg[0]))
        eye = d * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        eye = eye + rng.normal(0.0, shake_m, 3)
        out.append(look_at_object(eye))
    return out


def pose_error(cMo_est: FloatArray, cMo_true: FloatArray) -> tuple[float, float]:
    """Translation (m) and rotation (rad) error of an estimated object pose."""
    from visuomotor.spatial import thetau_from_rotation

    E = inverse(cMo_true) @ cMo_est
    return float(np.linalg.norm(E[:3, 3])), float(np.linalg.norm(thetau_from_rotation(E[:3, :3])))


def perturb(cMo: FloatArray, t_m: float, r_rad: float, rng: np.random.Generator) -> FloatArray:
    """``cMo`` moved by ``t_m`` along a random direction and turned by ``r_rad`` about a random axis (object
    frame)."""
    from visuomotor.spatial import rotation_from_thetau

    d = rng.normal(size=3)
    a = rng.normal(size=3)
    D = np.eye(4)
    D[:3, :3] = rotation_from_thetau(a / np.linalg.norm(a) * r_rad)
    D[:3, 3] = d / np.linalg.norm(d) * t_m
    return cMo @ D


def module_model(pack: Any = None, cid: str = "rear.m21") -> BoxModel:
    """The box model of a Leaf module (default) or of any pack component."""
    if pack is None:
        from visuomotor.disassembly.pack import load_pack

        pack = load_pack("leaf2011")
    return BoxModel.of_component(pack, cid)
