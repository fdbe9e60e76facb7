r"""The seam between perception and skills: "where is target X?" and "what does this camera see of it?".

A skill never imports a detector. It asks a :class:`Perception` two things:

* :meth:`Perception.locate` — a coarse pose of a pack item in the cell frame with its uncertainty (the role of the
  thesis' detector and model-based tracker, §5.2–5.3, seen from the overview cameras);
* :meth:`Perception.observe` — the pixels of the item's keypoints in one camera (the eye-in-hand camera close to
  the target, where visual servoing and local pose estimation take over).

:class:`SimulatedPerception` implements both from the simulator's ground truth: ``locate`` adds Gaussian errors
of the stated standard deviations and the ``pose_error`` fault's bias (a wrong registration, *not* reflected in the
reported uncertainty — that is what makes it a fault); ``observe`` projects the true keypoints with the true
camera and adds pixel noise, reporting nothing when a keypoint is behind the camera or outside the image.
Occlusion is not modelled (a rendered detector is the perception issue's job).

Keypoints: the six top corners of a hexagon head (fastener frame: origin at the head-top centre, z out of the
hole, x at a corner) and the four corners of a component's top face (in the face's frame, at z = 0).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from visuomotor.disassembly.faults import ActiveFaults
from visuomotor.disassembly.scene import component_keypoints, fastener_keypoints
from visuomotor.spatial import inverse

FloatArray = NDArray[np.float64]


@dataclass
class PoseEstimate:
    """A located item: ``wMo`` (cell frame), 1-σ position and orientation uncertainty, and who produced it."""

    wMo: FloatArray
    position_std_m: float
    orientation_std_rad: float
    source: str


@dataclass
class Observation:
    """Keypoints of an item seen by a camera: ``pixels`` (N, 2) and the matching ``model_points`` (N, 3) in the
    keypoints' planar frame ``k``, whose pose in the item frame is ``oMk``."""

    pixels: FloatArray
    model_points: FloatArray
    camera: str
    t: float
    oMk: FloatArray


class Perception(ABC):
    """The two questions a skill asks (see the module docstring)."""

    @abstractmethod
    def locate(self, cell: Any, item_id: str) -> PoseEstimate | None:
        """Coarse pose of ``item_id`` in the cell, or ``None`` if it is not seen."""

    @abstractmethod
    def observe(self, cell: Any, item_id: str, camera: str) -> Observation | None:
        """Keypoints of ``item_id`` in ``camera``'s image, or ``None`` if they are not all visible."""


def true_pose(cell: Any, item_id: str) -> FloatArray:
    """Ground-truth pose of a pack item in the cell (a dynamic body's pose, or its static pose in the pack)."""
    pack = cell.pack
    dynamic = set(cell.info.active_components) | set(cell.info.active_fasteners)
    if item_id in cell.info.active_fasteners:
        return cell.body_pose(cell.fastener_body(item_id))
    if item_id in dynamic:
        return cell.body_pose(item_id)
    if item_id in pack.fasteners:
        return cell.wMp() @ pack.fasteners[item_id].pMf()
    c = pack.components[item_id]
    if c.parent in dynamic:  # a part travelling with a moving parent (a module's cover, the module on a fixture)
        parent = pack.components[c.parent]
        return cell.body_pose(c.parent) @ inverse(parent.pMo()) @ c.pMo()
    return cell.wMp() @ c.pMo()


def keypoints(cell: Any, item_id: str, wMo: FloatArray | None = None) -> tuple[FloatArray, FloatArray]:
    """``(P_k, oMk)``: an item's keypoints in their planar frame ``k`` and that frame's pose in the item frame. For
    a component the top face is chosen with the item oriented as ``wMo`` (a skill passes its estimate; default:
    the true pose)."""
    pack = cell.pack
    if item_id in pack.fasteners:
        return fastener_keypoints(pack.fasteners[item_id])
    R = (true_pose(cell, item_id) if wMo is None else wMo)[:3, :3]
    return component_keypoints(pack.components[item_id], R)


@dataclass
class CameraModel:
    px: float
    py: float
    u0: float
    v0: float
    width: int
    height: int

    def project(self, cMo: FloatArray, P: FloatArray) -> tuple[FloatArray, FloatArray]:
        Pc = P @ cMo[:3, :3].T + cMo[:3, 3]
        Z = Pc[:, 2]
        uv = np.column_stack([self.px * Pc[:, 0] / Z + self.u0, self.py * Pc[:, 1] / Z + self.v0])
        return uv, Z

    def to_normalized(self, uv: FloatArray) -> FloatArray:
        return np.column_stack([(uv[:, 0] - self.u0) / self.px, (uv[:, 1] - self.v0) / self.py])

    def inside(self, uv: FloatArray, margin: float = 2.0) -> bool:
        return bool(np.all((uv[:, 0] >= margin) & (uv[:, 0] <= self.width - 1 - margin)
                           & (uv[:, 1] >= margin) & (uv[:, 1] <= self.height - 1 - margin)))


def camera_model(cell: Any, camera: str) -> CameraModel:
    """Intrinsics of an eye-in-hand (``"{arm}/eye"``) or overview (``"cam:{id}"``) camera of the set-up."""
    setup = cell.setup
    if camera.endswith("/eye"):
        spec = setup.arm(camera[:-4]).camera
    else:
        spec = next((c for c in setup.cameras if f"cam:{c.id}" == camera), None)
    if spec is None:
        raise KeyError(f"set-up {setup.name} has no camera {camera!r}")
    return CameraModel(spec.px, spec.py, spec.u0, spec.v0, spec.width, spec.height)


class SimulatedPerception(Perception):
    """Ground truth + noise + faults (see the module docstring)."""

    def __init__(self, rng: np.random.Generator, faults: ActiveFaults | None = None, position_std_m: float = 0.002,
                 orientation_std_deg: float = 0.5, pixel_std: float | None = None, bias_items: set[str] | None = None):
        self.rng = rng
        self.faults = faults or ActiveFaults()
        self.position_std_m = position_std_m
        self.orientation_std_rad = math.radians(orientation_std_deg)
        self.pixel_std = pixel_std
        self.bias_items = bias_items  # items the pose_error fault applies to (None: every item)

    def locate(self, cell: Any, item_id: str) -> PoseEstimate | None:
        wMo = true_pose(cell, item_id).copy()
        wMo[:3, 3] += self.rng.normal(0.0, self.position_std_m, 3)
        yaw = float(self.rng.normal(0.0, self.orientation_std_rad))
        if "pose_error" in self.faults and (self.bias_items is None or item_id in self.bias_items):
            off = self.faults.get("pose_error", "offset_m")
            a = self.faults.get("pose_error", "direction_rad")
            wMo[:3, 3] += off * np.array([math.cos(a), math.sin(a), 0.0])
            yaw += math.radians(self.faults.get("pose_error", "yaw_deg"))
        c, s = math.cos(yaw), math.sin(yaw)
        Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        wMo[:3, :3] = Rz @ wMo[:3, :3]
        return PoseEstimate(wMo, self.position_std_m, self.orientation_std_rad, "simulated overview detector")

    def observe(self, cell: Any, item_id: str, camera: str) -> Observation | None:
        cam = camera_model(cell, camera)
        P, oMk = keypoints(cell, item_id)
        cMk = inverse(cell.camera_pose(camera)) @ true_pose(cell, item_id) @ oMk
        uv, Z = cam.project(cMk, P)
        if np.any(Z < 0.02) or not cam.inside(uv):
            return None
        std = self.pixel_std
        if std is None:
            std = cell.setup.arm(camera[:-4]).camera.pixel_noise if camera.endswith("/eye") else 0.5
        if std > 0:
            uv = uv + self.rng.normal(0.0, std, uv.shape)
        return Observation(uv, P, camera, cell.t, oMk)
