r"""Synthetic detection data: MuJoCo renders of the pack in the cell at random disassembly stages, with domain
randomization and ground truth from the simulator, written as COCO.

A dataset is a set of *scenes*; each scene is one pack state rendered from ``views_per_scene`` cameras.

* **Stage.** A random admissible state: a few components are chosen and removed together with everything that
  must go before them (:meth:`~visuomotor.disassembly.pack.PackModel.prerequisites`), so covers come off before
  the modules under them show, bus bars before their modules go, and so on. One scene in ten is the closed pack.
* **Cameras.** Overview views from a random point of a sphere cap around the pack (distance, azimuth, elevation,
  zoom and look-at point drawn per view), and eye-in-hand views from an arm's wrist camera with the arm posed by
  inverse kinematics over a random point of the pack (0.25–0.7 m above it, tilted). The other arms stand at
  random poses over the pack too, so they occlude parts as they do in the cell.
* **Randomization** (``normal`` or ``strong``): light intensity, colour and position; the headlight; the colours of
  the pack's parts (brightness and tint jitter, sometimes a random colour for a whole part); distractor objects
  (boxes, cylinders, spheres on and around the pack); Gaussian and motion blur; sensor noise; JPEG quality.
* **Ground truth** from the simulator: MuJoCo's segmentation rendering gives each pixel its geom, hence its pack
  item and instance (:mod:`visuomotor.perception.classes`); an instance's mask is the union of its items' pixels,
  its box the mask's extent, its 6-D pose ``cMo`` the pose of its pose item in the OpenCV camera frame; each
  image carries its intrinsics ``K`` and the camera pose ``wMc``. Instances with fewer than ``min_area_px``
  visible pixels are not annotated.

Output (``DIR``): ``images/*.jpg``; ``annotations/train.json`` and ``annotations/val.json`` (COCO: ``images``,
``annotations`` with ``bbox`` xywh, ``area``, ``iscrowd``, ``segmentation`` as RLE, plus ``pose_cMo`` and
``item``; ``categories``); ``dataset.json`` (the configuration, classes, counts). Scenes are split between train
and val as wholes (no near-duplicate views across the split). Each scene is checkpointed in ``parts/``; a rerun
with the same configuration reuses finished scenes. Deterministic for a seed, whatever the number of workers.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, field_validator

from visuomotor.io import write_json_atomic
from visuomotor.perception.classes import CATEGORY_ID, CLASSES, Instance, instances

os.environ.setdefault("MUJOCO_GL", "egl")

from visuomotor.sim.mujoco_scene import MJ_FROM_CV  # noqa: E402

FloatArray = NDArray[np.float64]
GENERATOR_VERSION = 1


class Randomization(BaseModel):
    """Ranges of the domain randomization (``normal`` and ``strong`` presets: :func:`preset`)."""

    model_config = ConfigDict(extra="forbid")
    light_intensity: tuple[float, float] = (0.45, 0.9)
    light_tint: float = Field(0.08, ge=0, le=1)  # per-channel colour deviation of the light
    headlight: tuple[float, float] = (0.2, 0.45)
    colour_jitter: float = Field(0.08, ge=0, le=1)  # brightness/tint deviation of a part's colour
    random_colour_prob: float = Field(0.0, ge=0, le=1)  # a whole part gets a random colour
    distractors: tuple[int, int] = (0, 6)
    blur_sigma_px: tuple[float, float] = (0.0, 0.8)
    motion_blur_prob: float = Field(0.1, ge=0, le=1)
    noise_sigma: tuple[float, float] = (0.0, 4.0)  # grey levels
    jpeg_quality: tuple[int, int] = (80, 95)
    zoom: tuple[float, float] = (0.8, 1.3)  # focal length factor of the overview camera
    distance_m: tuple[float, float] = (1.2, 2.8)  # overview camera to its look-at point
    elevation_deg: tuple[float, float] = (30.0, 80.0)
    eye_in_hand_fraction: float = Field(0.4, ge=0, le=1)
    eye_height_m: tuple[float, float] = (0.25, 0.7)
    eye_tilt_deg: float = Field(20.0, ge=0, le=60)


def preset(name: str) -> Randomization:
    """``normal``, or ``strong`` (wider ranges everywhere: the sim-to-sim generalisation check)."""
    if name == "normal":
        return Randomization()
    if name == "strong":
        return Randomization(light_intensity=(0.25, 1.1), light_tint=0.25, headlight=(0.1, 0.6), colour_jitter=0.25,
                             random_colour_prob=0.25, distractors=(3, 14), blur_sigma_px=(0.0, 1.8),
                             motion_blur_prob=0.3, noise_sigma=(0.0, 10.0), jpeg_quality=(55, 95), zoom=(0.7, 1.6),
                             distance_m=(1.0, 3.2), elevation_deg=(20.0, 85.0), eye_tilt_deg=35.0)
    raise ValueError(f"unknown randomization {name!r}; presets: normal, strong")


class DatasetConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    pack: str = "leaf2011"
    setup: str = "setup1"
    images: int = Field(200, ge=1, le=1_000_000)
    seed: int = 0
    split: float = Field(0.7, gt=0.0, lt=1.0)  # fraction of the scenes in train; the rest is val
    views_per_scene: int = Field(8, ge=1, le=100)
    width: int = Field(640, ge=64, le=4096)
    height: int = Field(480, ge=64, le=4096)
    randomization: Literal["normal", "strong"] = "normal"
    min_area_px: int = Field(40, ge=1, le=100_000)

    @field_validator("pack")
    @classmethod
    def _pack(cls, v: str) -> str:
        from visuomotor.disassembly.pack import available_packs

        if v not in available_packs():
            raise ValueError(f"unknown pack {v!r}; packs: {', '.join(available_packs())}")
        return v

    def n_scenes(self) -> int:
        return math.ceil(self.images / self.views_per_scene)

    def key(self) -> str:
        """Hash of everything that changes the images (checkpoints of another configuration are not reused)."""
        d = self.model_dump()
        d.pop("images")  # scene k is the same whatever the dataset's size; the split is recomputed
        d.pop("split")
        d["version"] = GENERATOR_VERSION
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


class DatasetError(ValueError):
    """Bad dataset input (an empty or missing dataset, an unknown class, images of the wrong size)."""


# ==================================================================================================================
# one scene
# ==================================================================================================================
def random_stage(pack: Any, rng: np.random.Generator) -> set[str]:
    """A random admissible set of removed items: 0–5 components drawn, each removed with its prerequisites."""
    if rng.uniform() < 0.1:
        return set()
    skip = {"lower_case", "cell"}
    pool = sorted(c.id for c in pack.components.values() if c.type not in skip)
    removed: set[str] = set()
    for cid in rng.choice(pool, size=int(rng.integers(1, 6)), replace=False):
        removed |= {str(cid), *pack.prerequisites(str(cid))}
    # a component gone takes its fasteners and children along
    for f in pack.fasteners.values():
        if f.holds in removed:
            removed.add(f.id)
    changed = True
    while changed:
        changed = False
        for c in pack.components.values():
            if c.parent in removed and c.id not in removed:
                removed.add(c.id)
                changed = True
    return removed


def _distractors_xml(rng: np.random.Generator, lo: FloatArray, hi: FloatArray, n: int) -> str:
    out = []
    for k in range(n):
        kind = rng.choice(["box", "cylinder", "sphere"])
        s = rng.uniform(0.01, 0.08, 3)
        size = {"box": f"{s[0]:.4g} {s[1]:.4g} {s[2]:.4g}", "cylinder": f"{s[0]:.4g} {s[1]:.4g}",
                "sphere": f"{s[0]:.4g}"}[kind]
        p = np.array([rng.uniform(lo[0] - 0.3, hi[0] + 0.3), rng.uniform(lo[1] - 0.3, hi[1] + 0.3),
                      rng.uniform(lo[2], hi[2] + 0.25)])
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        rgba = rng.uniform(0.05, 0.95, 3)
        out.append(f'<geom name="distractor:{k}" type="{kind}" size="{size}" pos="{p[0]:.4g} {p[1]:.4g} {p[2]:.4g}" '
                   f'quat="{q[0]:.4g} {q[1]:.4g} {q[2]:.4g} {q[3]:.4g}" rgba="{rgba[0]:.3g} {rgba[1]:.3g} '
                   f'{rgba[2]:.3g} 1" contype="0" conaffinity="0" group="1"/>')
    return "".join(out)


def camera_K(model: Any, cam: int, width: int, height: int) -> FloatArray:
    """Intrinsics (OpenCV, pixel centres at integers) of MuJoCo camera ``cam`` rendered at ``width × height``."""
    sw, sh = (float(v) for v in model.cam_sensorsize[cam])
    if sw > 0 and sh > 0:
        fx_l, fy_l, px_l, py_l = (float(v) for v in model.cam_intrinsic[cam])
        fx, fy = fx_l / sw * width, fy_l / sh * height
        cx = width / 2 - 0.5 - px_l / sw * width
        cy = height / 2 - 0.5 - py_l / sh * height
    else:
        fy = (height / 2) / math.tan(math.radians(float(model.cam_fovy[cam])) / 2)
        fx, cx, cy = fy, (width - 1) / 2, (height - 1) / 2
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


class _Scene:
    """A compiled cell in one pack state, with the maps from geoms to pack items."""

    def __init__(self, cfg: DatasetConfig, rnd: Randomization, rng: np.random.Generator) -> None:
        import mujoco

        from visuomotor.disassembly.pack import load_pack
        from visuomotor.disassembly.scene import CellState, build_scene
        from visuomotor.disassembly.setups import load_setup

        self.pack = load_pack(cfg.pack)
        self.setup = load_setup(cfg.setup)
        self.removed = random_stage(self.pack, rng)
        info = build_scene(self.pack, self.setup, CellState(removed=self.removed),
                           video_size=(cfg.width, cfg.height))
        self.info = info
        self.wMp = info.wMp
        lo_p, hi_p = self.pack.aabb
        corners = np.array([[x, y, z] for x in (lo_p[0], hi_p[0]) for y in (lo_p[1], hi_p[1])
                            for z in (lo_p[2], hi_p[2])])
        cw = (self.wMp[:3, :3] @ corners.T).T + self.wMp[:3, 3]
        self.lo, self.hi = cw.min(axis=0), cw.max(axis=0)
        n_d = int(rng.integers(rnd.distractors[0], rnd.distractors[1] + 1))
        xml = info.xml.replace("</worldbody>", _distractors_xml(rng, self.lo, self.hi, n_d) + "</worldbody>", 1)
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.model.vis.global_.offwidth = max(int(m.vis.global_.offwidth), cfg.width)
        self.model.vis.global_.offheight = max(int(m.vis.global_.offheight), cfg.height)
        # geom → pack item (static geoms are named "<component>#k" or "<fastener>:<part>")
        self.items: list[str] = sorted(set(self.pack.components) | set(self.pack.fasteners))
        index = {it: k for k, it in enumerate(self.items)}
        self.geom_item = np.full(m.ngeom + 1, -1, dtype=np.int64)  # last entry: "no geom" (background)
        for g in range(m.ngeom):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
            base = name.split("#", 1)[0] if "#" in name else name.split(":", 1)[0]
            if base in index:
                self.geom_item[g] = index[base]
        self.instances: list[Instance] = instances(self.pack)
        self.member_idx = [np.array([index[x] for x in inst.members if x in index], dtype=np.int64)
                           for inst in self.instances]
        self.rng = rng
        self.rnd = rnd
        self._randomize_looks()

    # ------------------------------------------------------------------------------------------- looks
    def _randomize_looks(self) -> None:
        m, rng, rnd = self.model, self.rng, self.rnd
        part_geoms: dict[int, list[int]] = {}
        for g in range(m.ngeom):
            if self.geom_item[g] >= 0:
                part_geoms.setdefault(int(self.geom_item[g]), []).append(g)
        for geoms in part_geoms.values():
            if rng.uniform() < rnd.random_colour_prob:
                rgb = rng.uniform(0.05, 0.95, 3)
                for g in geoms:
                    if m.geom_rgba[g, 3] > 0:
                        m.geom_rgba[g, :3] = rgb
                continue
            gain = rng.uniform(1 - rnd.colour_jitter, 1 + rnd.colour_jitter)
            tint = rng.normal(0.0, rnd.colour_jitter / 2, 3)
            for g in geoms:
                m.geom_rgba[g, :3] = np.clip(m.geom_rgba[g, :3] * gain + tint, 0.0, 1.0)
        for g in range(m.ngeom):  # floor, platform, bins, fixtures, arms: a milder jitter
            if self.geom_item[g] < 0 and m.geom_rgba[g, 3] > 0:
                m.geom_rgba[g, :3] = np.clip(m.geom_rgba[g, :3] * rng.uniform(0.85, 1.15), 0.0, 1.0)
        for k in range(m.nlight):
            m.light_diffuse[k] = np.clip(rng.uniform(*rnd.light_intensity) * (1 + rng.normal(0, rnd.light_tint, 3)),
                                         0.0, 1.5)
            m.light_pos[k] += rng.normal(0.0, 0.5, 3)
        h = rng.uniform(*rnd.headlight)
        m.vis.headlight.diffuse[:] = h
        m.vis.headlight.ambient[:] = 0.5 * h

    # -------------------------------------------------------------------------------------------- arms
    def pose_arm(self, arm_id: str, wMt: FloatArray) -> bool:
        """Put ``arm_id`` at the TCP pose ``wMt`` by inverse kinematics (``False``, arm at home, if unreachable)."""
        from visuomotor.kinematics.ik import solve_ik
        from visuomotor.spatial import inverse

        robot = self.info.robots[arm_id]
        home = self.home(arm_id)
        res = solve_ik(robot, wMt @ inverse(self.info.fMt[arm_id]), home, max_iterations=200, tol_position=2e-3,
                       tol_orientation=2e-2, limit_margin=0.05)
        self.set_q(arm_id, res.q if res.success else home)
        return bool(res.success)

    def home(self, arm_id: str) -> FloatArray:
        spec = next(a for a in self.setup.arms if a.id == arm_id)
        return np.asarray(spec.q_home if spec.q_home is not None else self.info.robots[arm_id].q_home, dtype=float)

    def set_q(self, arm_id: str, q: FloatArray) -> None:
        import mujoco

        for i, qi in enumerate(q):
            j = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, f"{arm_id}/q{i + 1}")
            self.data.qpos[self.model.jnt_qposadr[j]] = qi

    def random_point(self) -> FloatArray:
        lo, hi = self.lo, self.hi
        return np.array([self.rng.uniform(lo[0], hi[0]), self.rng.uniform(lo[1], hi[1]), hi[2]])

    def tcp_over(self, p: FloatArray, height: float, tilt_deg: float) -> FloatArray:
        """A TCP pose ``height`` above ``p`` pointing down, tilted by up to ``tilt_deg``, turned at random."""
        from visuomotor.spatial import rotation_from_thetau

        rng = self.rng
        yaw = rng.uniform(-math.pi, math.pi)
        c, s = math.cos(yaw), math.sin(yaw)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.diag([1.0, -1.0, -1.0])
        axis = rng.normal(size=3)
        axis[2] = 0.0
        axis /= max(np.linalg.norm(axis), 1e-9)
        R = rotation_from_thetau(axis * math.radians(rng.uniform(0.0, tilt_deg))) @ R
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = p - height * R[:, 2]
        return T

    # ------------------------------------------------------------------------------------------ camera
    def camera_for_view(self, eye_in_hand: bool) -> tuple[str, int]:
        """Pose the arms (and the overview camera) for one view; returns (view kind, MuJoCo camera id)."""
        import mujoco

        m, rng, rnd = self.model, self.rng, self.rnd
        arms = list(self.info.robots)
        eyes = [a for a in arms if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, f"{a}/eye") >= 0]
        for a in arms:  # every arm at a random pose over the pack (occluders), or at home
            if rng.uniform() < 0.7:
                self.pose_arm(a, self.tcp_over(self.random_point(), rng.uniform(0.1, 0.5), 30.0))
            else:
                self.set_q(a, self.home(a))
        if eye_in_hand and eyes:
            a = eyes[int(rng.integers(len(eyes)))]
            for _ in range(6):
                if self.pose_arm(a, self.tcp_over(self.random_point(), rng.uniform(*rnd.eye_height_m),
                                                  rnd.eye_tilt_deg)):
                    break
            return "eye_in_hand", mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, f"{a}/eye")
        cid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, f"cam:{self.setup.cameras[0].id}")
        if not hasattr(self, "_intr0"):
            self._intr0 = m.cam_intrinsic[cid].copy()
        centre = 0.5 * (self.lo + self.hi)
        target = centre + rng.uniform(-0.35, 0.35, 3) * np.array([1.0, 1.0, 0.3])
        az = rng.uniform(-math.pi, math.pi)
        el = math.radians(rng.uniform(*rnd.elevation_deg))
        d = rng.uniform(*rnd.distance_m)
        eye = target + d * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        from visuomotor.disassembly.setups import look_at
        from visuomotor.spatial import quaternion_wxyz

        wMc = look_at(eye, target, np.array([0.0, 0.0, 1.0]))
        m.cam_pos[cid] = wMc[:3, 3]
        m.cam_quat[cid] = quaternion_wxyz(wMc[:3, :3] @ MJ_FROM_CV)
        z = rng.uniform(*rnd.zoom)
        m.cam_intrinsic[cid][:2] = self._intr0[:2] * z
        return "overview", cid

    def wMc(self, cam: int) -> FloatArray:
        T = np.eye(4)
        T[:3, :3] = self.data.cam_xmat[cam].reshape(3, 3) @ MJ_FROM_CV
        T[:3, 3] = self.data.cam_xpos[cam]
        return T

    def item_pose(self, item: str) -> FloatArray:
        pack = self.pack
        pM = pack.components[item].pMo() if item in pack.components else pack.fasteners[item].pMf()
        return self.wMp @ pM


def _postprocess(rgb: NDArray[np.uint8], rnd: Randomization, rng: np.random.Generator) -> tuple[NDArray[np.uint8], int]:
    import cv2

    img = rgb.astype(np.float32)
    s = rng.uniform(*rnd.blur_sigma_px)
    if s > 0.05:
        img = cv2.GaussianBlur(img, (0, 0), s)
    if rng.uniform() < rnd.motion_blur_prob:
        n = int(rng.integers(3, 10))
        k = np.zeros((n, n), np.float32)
        a = rng.uniform(0, math.pi)
        c = (n - 1) / 2
        for t in np.linspace(-c, c, 2 * n):
            k[int(round(c + t * math.sin(a))), int(round(c + t * math.cos(a)))] = 1.0
        img = cv2.filter2D(img, -1, k / k.sum())
    img = img + rng.normal(0.0, rng.uniform(*rnd.noise_sigma), img.shape)
    return np.clip(img, 0, 255).astype(np.uint8), int(rng.integers(rnd.jpeg_quality[0], rnd.jpeg_quality[1] + 1))


def rle_encode(mask: NDArray[np.bool_]) -> dict[str, Any]:
    """COCO run-length encoding of a binary mask (``counts`` as a string)."""
    from pycocotools import mask as mask_util

    r = mask_util.encode(np.asfortranarray(mask.astype(np.uint8)))
    return {"size": [int(r["size"][0]), int(r["size"][1])], "counts": r["counts"].decode("ascii")}


def render_scene(cfg_json: str, scene: int, out: str) -> dict[str, Any]:
    """Render scene ``scene`` of the dataset (in a worker): writes its images and its checkpoint
    ``parts/scene_XXXXX.json``; returns that record."""
    import cv2
    import mujoco

    cfg = DatasetConfig.model_validate_json(cfg_json)
    rnd = preset(cfg.randomization)
    rng = np.random.default_rng([cfg.seed, scene])
    t0 = time.perf_counter()
    sc = _Scene(cfg, rnd, rng)
    n_views = min(cfg.views_per_scene, cfg.images - scene * cfg.views_per_scene)
    renderer = mujoco.Renderer(sc.model, cfg.height, cfg.width)
    images, anns = [], []
    out_p = Path(out)
    (out_p / "images").mkdir(parents=True, exist_ok=True)
    try:
        for v in range(n_views):
            kind, cam = sc.camera_for_view(rng.uniform() < rnd.eye_in_hand_fraction)
            mujoco.mj_forward(sc.model, sc.data)
            renderer.update_scene(sc.data, camera=cam)
            rgb = renderer.render().copy()
            renderer.enable_segmentation_rendering()
            renderer.update_scene(sc.data, camera=cam)
            seg = renderer.render()
            renderer.disable_segmentation_rendering()
            geom = np.where(seg[:, :, 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[:, :, 0], -1)
            pix_item = sc.geom_item[geom]  # -1 (background) indexes the table's last entry, which is -1
            present = np.unique(pix_item)
            present = set(present[present >= 0].tolist())
            K = camera_K(sc.model, cam, cfg.width, cfg.height)
            wMc = sc.wMc(cam)
            cMw = np.linalg.inv(wMc)
            lut = np.zeros(len(sc.items) + 1, dtype=bool)
            for inst, idx in zip(sc.instances, sc.member_idx):
                if not present.intersection(idx.tolist()):
                    continue
                if idx.size == 1:
                    mask = pix_item == idx[0]
                else:
                    lut[:] = False
                    lut[idx] = True
                    mask = lut[pix_item]
                area = int(mask.sum())
                if area < cfg.min_area_px:
                    continue
                ys, xs = np.nonzero(mask)
                x0, y0, x1, y1 = int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1
                if x1 - x0 < 3 or y1 - y0 < 3:
                    continue
                anns.append({"image": v, "category_id": CATEGORY_ID[inst.cls], "bbox": [x0, y0, x1 - x0, y1 - y0],
                             "area": area, "iscrowd": 0, "segmentation": rle_encode(mask), "item": inst.id,
                             "pose_cMo": (cMw @ sc.item_pose(inst.pose_item)).round(6).tolist()})
            img, quality = _postprocess(rgb, rnd, rng)
            name = f"{scene:05d}_{v:02d}.jpg"
            ok, buf = cv2.imencode(".jpg", img[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, quality])
            if not ok:
                raise RuntimeError(f"JPEG encoding failed for {name}")
            tmp = out_p / "images" / (name + ".tmp")
            tmp.write_bytes(buf.tobytes())
            tmp.replace(out_p / "images" / name)
            images.append({"view": v, "file_name": f"images/{name}", "width": cfg.width, "height": cfg.height,
                           "camera": kind, "K": K.round(6).tolist(), "wMc": wMc.round(6).tolist(),
                           "scene": scene, "removed": len(sc.removed)})
    finally:
        renderer.close()
    rec = {"scene": scene, "key": cfg.key(), "images": images, "annotations": anns,
           "wall_s": time.perf_counter() - t0}
    write_json_atomic(out_p / "parts" / f"scene_{scene:05d}.json", rec)
    return rec


# ==================================================================================================================
# the whole dataset
# ==================================================================================================================
def split_of(cfg: DatasetConfig) -> dict[int, str]:
    """Scene → ``train`` / ``val``: a seeded permutation, the first ``round(split · n)`` scenes train (at least one
    scene in each split when there are two or more)."""
    n = cfg.n_scenes()
    order = np.random.default_rng([cfg.seed, 7919]).permutation(n)
    n_train = int(round(cfg.split * n))
    if n >= 2:
        n_train = min(max(n_train, 1), n - 1)
    return {int(s): ("train" if k < n_train else "val") for k, s in enumerate(order)}


def categories() -> list[dict[str, Any]]:
    return [{"id": CATEGORY_ID[c], "name": c, "supercategory": "battery_pack"} for c in CLASSES]


def assemble(cfg: DatasetConfig, parts: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """COCO dictionaries per split from the scene records (ids in scene order: deterministic)."""
    splits = split_of(cfg)
    coco = {s: {"info": {"description": f"visuomotor synthetic {cfg.pack} ({s})", "version": GENERATOR_VERSION},
                "images": [], "annotations": [], "categories": categories()} for s in ("train", "val")}
    ann_id = 0
    for rec in sorted(parts, key=lambda r: r["scene"]):
        split = splits[rec["scene"]]
        ids = {}
        for im in rec["images"]:
            image_id = rec["scene"] * cfg.views_per_scene + im["view"] + 1
            ids[im["view"]] = image_id
            coco[split]["images"].append({"id": image_id, **{k: v for k, v in im.items() if k != "view"}})
        for a in rec["annotations"]:
            ann_id += 1
            coco[split]["annotations"].append({"id": ann_id, "image_id": ids[a["image"]],
                                               **{k: v for k, v in a.items() if k != "image"}})
    return coco


def counts(coco: dict[str, Any]) -> dict[str, int]:
    n = {c: 0 for c in CLASSES}
    names = {c["id"]: c["name"] for c in coco["categories"]}
    for a in coco["annotations"]:
        n[names[a["category_id"]]] += 1
    return n


def generate(cfg: DatasetConfig, out: str | Path, workers: int = 1, backend: str = "processes",
             progress: bool | None = None, log: Any = None) -> dict[str, Any]:
    """Render the dataset of ``cfg`` into ``out`` (resuming finished scenes); returns the ``dataset.json`` record."""
    from visuomotor.jobs import execute_jobs

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    say = log or (lambda m: print(m, flush=True))
    tty = sys.stderr.isatty() if progress is None else progress
    key = cfg.key()
    parts: dict[int, dict[str, Any]] = {}
    n = cfg.n_scenes()
    for s in range(n):
        p = out / "parts" / f"scene_{s:05d}.json"
        if p.is_file():
            try:
                rec = json.loads(p.read_text())
            except json.JSONDecodeError:
                continue
            want = min(cfg.views_per_scene, cfg.images - s * cfg.views_per_scene)
            if rec.get("key") == key and len(rec.get("images", [])) == want and all(
                    (out / im["file_name"]).is_file() for im in rec["images"]):
                parts[s] = rec
    todo = [s for s in range(n) if s not in parts]
    if parts:
        say(f"resuming: {len(parts)} of {n} scenes already rendered in {out / 'parts'}")
    t0 = time.perf_counter()
    cfg_json = cfg.model_dump_json()
    step = max(1, len(todo) // 10)

    def done(name: str, rec: dict[str, Any]) -> None:
        parts[rec["scene"]] = rec
        k = len(parts) - (n - len(todo))
        if not tty and (k % step == 0 or k == len(todo)):
            say(f"  {k}/{len(todo)} scenes rendered ({time.perf_counter() - t0:.0f} s)")

    if todo:
        mode = "sequential" if workers <= 1 and backend != "ray" else backend
        execute_jobs(render_scene, {f"scene{s}": (cfg_json, s, str(out)) for s in todo}, mode, max(1, workers),  # type: ignore[arg-type]
                     progress=tty, desc="scenes", unit="scene", on_result=done)
    coco = assemble(cfg, list(parts.values()))
    (out / "annotations").mkdir(exist_ok=True)
    for split, d in coco.items():
        write_json_atomic(out / "annotations" / f"{split}.json", d)
    summary = {"config": cfg.model_dump(), "key": key, "classes": list(CLASSES), "scenes": n,
               "images": {s: len(d["images"]) for s, d in coco.items()},
               "instances": {s: counts(d) for s, d in coco.items()},
               "wall_s": time.perf_counter() - t0, "rendered_scenes": len(todo), "workers": workers,
               "backend": backend}
    write_json_atomic(out / "dataset.json", summary)
    return summary


def load_coco(path: str | Path) -> dict[str, Any]:
    """A COCO annotation file, checked: ``DatasetError`` when missing, empty or with unknown classes."""
    p = Path(path)
    if not p.is_file():
        raise DatasetError(f"no annotation file {p}")
    try:
        d = json.loads(p.read_text())
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{p} is not JSON: {exc}") from None
    if not d.get("images"):
        raise DatasetError(f"{p} holds no images (an empty dataset)")
    known = {c["id"]: c["name"] for c in d.get("categories", [])}
    for c in known.values():
        if c not in CATEGORY_ID:
            raise DatasetError(f"{p}: unknown class {c!r}; classes: {', '.join(CLASSES)}")
    for a in d.get("annotations", []):
        if a["category_id"] not in known:
            raise DatasetError(f"{p}: annotation {a.get('id')} has an unknown category id {a['category_id']}")
    return d
