"""``visuomotor track``: the edge tracker on a rendered sequence with ground truth.

A scenario (YAML or JSON, :class:`TrackScenario`) names the object (a pack component's geometry, or a plain box), the
camera orbit, the object's own motion on the table (a slide and a turn), image noise, an optional full occlusion
and the error of the orientation prior the initialisation starts from. The run:

* **initialises without clicks** on the first frame, and **re-initialises** on every frame after a loss of track:
  a detection box, a coarse pose from the box and the model (:func:`~visuomotor.vision.model_tracker.coarse_pose_from_box`,
  with the prior orientation off by ``init.rotation_deg``), then :func:`~visuomotor.vision.model_tracker.refine`.
  The detection is the object's projected box with Gaussian corner noise (``detector_noise_px``) when the object
  is in view and not occluded — a stand-in for the trained detector, which knows the pack's parts in the cell,
  not this test object;
* **tracks** every other frame from the previous pose;
* records per frame the pose error against the ground truth, whether the tracker reported a loss, the distance,
  and the tracker's own time (rendering excluded).

Summary: the median translation/rotation error over the tracked frames at 0.3–0.8 m, the share of visible frames
lost, whether (and after how many frames) the track came back after the occlusion, and frames per second of the
tracker (this process, one thread for numpy's BLAS is not enforced) beside an anchor measured in the same run.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from visuomotor.perception.sequences import ObjectScene, module_model, orbit, pose_error
from visuomotor.vision.model_tracker import BoxModel, EdgeTracker, TrackerConfig, init_from_box


class InitSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    rotation_deg: float = Field(8.0, ge=0, le=45)  # error of the orientation prior


class TrackScenario(BaseModel):
    model_config = ConfigDict(extra="forbid")
    object: str = "rear.m21"  # a leaf2011 component id, or "box"
    box_size_m: tuple[float, float, float] = (0.3, 0.22, 0.035)
    frames: int = Field(150, ge=2, le=100_000)
    width: int = Field(640, ge=64, le=4096)
    height: int = Field(480, ge=64, le=4096)
    f_px: float = Field(600.0, gt=10, le=1e5)
    distance_m: tuple[float, float] = (0.5, 0.8)  # a 0.3 m module overflows a 640 × 480 image nearer than ~0.45 m
    elevation_deg: tuple[float, float] = (50.0, 80.0)
    azimuth_deg: tuple[float, float] = (-40.0, 40.0)
    shake_m: float = Field(0.002, ge=0, le=0.1)
    noise_sigma: float = Field(2.0, ge=0, le=50)
    texture: bool = False  # a random-dot print on the object's faces (needed by the klt and hybrid modes)
    object_shift_m: float = Field(0.05, ge=0, le=1)  # the object slides this far along the table's x over the run
    object_turn_deg: float = Field(15.0, ge=0, le=180)  # and turns this much about the vertical
    occlusion: tuple[int, int] | None = (70, 80)  # frames [a, b) fully occluded
    detector_noise_px: float = Field(3.0, ge=0, le=50)
    init: InitSpec = Field(default_factory=InitSpec)
    tracker: TrackerConfig = Field(default_factory=TrackerConfig)
    seed: int = 0

    @model_validator(mode="after")
    def _check(self) -> "TrackScenario":
        if self.occlusion is not None:
            a, b = self.occlusion
            if not 0 < a < b <= self.frames:
                raise ValueError(f"occlusion must be [a, b) with 0 < a < b <= frames ({self.frames}), got "
                                 f"{list(self.occlusion)}")
        if self.distance_m[0] <= 0.05 or self.distance_m[1] <= 0.05:
            raise ValueError(f"distance_m must be > 0.05 m, got {list(self.distance_m)}")
        return self

    def model(self) -> BoxModel:
        if self.object == "box":
            return BoxModel.box(self.box_size_m)
        from visuomotor.disassembly.pack import load_pack

        pack = load_pack("leaf2011")
        if self.object not in pack.components:
            raise ValueError(f"unknown object {self.object!r}: a leaf2011 component id (e.g. rear.m21) or 'box'")
        return module_model(pack, self.object)


def _object_pose(sc: TrackScenario, i: int) -> np.ndarray:
    """The object's pose on the table at frame ``i``: a slide along x and a turn about z, linear over the run."""
    import math

    s = i / max(sc.frames - 1, 1)
    a = math.radians(sc.object_turn_deg) * s
    T = np.eye(4)
    T[:2, :2] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
    T[0, 3] = sc.object_shift_m * s
    return T


def _detect(model: BoxModel, K: np.ndarray, cMo: np.ndarray, w: int, h: int, rng: np.random.Generator,
            sigma: float) -> np.ndarray | None:
    pts = np.concatenate([model.corners(k) for k in range(len(model.c))])
    P = pts @ cMo[:3, :3].T + cMo[:3, 3]
    if (P[:, 2] <= 0).any():
        return None
    uv = P[:, :2] / P[:, 2:3] * np.array([K[0, 0], K[1, 1]]) + K[:2, 2]
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    if lo[0] < 0 or lo[1] < 0 or hi[0] >= w or hi[1] >= h:
        return None  # partly out of view: the detector stand-in reports nothing
    return np.r_[lo, hi] + rng.normal(0.0, sigma, 4)


def run_sequence(sc: TrackScenario, keep_frames: int = 0) -> dict[str, Any]:
    """Run the scenario; returns the per-frame records, the summary and up to ``keep_frames`` overlay images."""
    rng = np.random.default_rng(sc.seed)
    model = sc.model()
    scene = ObjectScene(model, sc.width, sc.height, sc.f_px, occluder=sc.occlusion is not None, texture=sc.texture)
    cMws = orbit(sc.frames, sc.distance_m, sc.elevation_deg, sc.azimuth_deg, sc.shake_m, sc.seed)  # about the origin
    wMos = [_object_pose(sc, i) for i in range(sc.frames)]
    poses = [cMw @ wMo for cMw, wMo in zip(cMws, wMos)]
    tracker = EdgeTracker(model, scene.K, sc.tracker)
    frames, kept = [], []
    tracking = False
    track_s = 0.0
    every = max(1, sc.frames // keep_frames) if keep_frames else 0
    try:
        for i, cMo in enumerate(poses):
            occluded = sc.occlusion is not None and sc.occlusion[0] <= i < sc.occlusion[1]
            img = scene.render(cMo, occluded, wMos[i]).astype(np.float32)
            if sc.noise_sigma:
                img = img + rng.normal(0.0, sc.noise_sigma, img.shape)
            img = np.clip(img, 0, 255).astype(np.uint8)
            t0 = time.perf_counter()
            mode = "track"
            ok = False
            if tracking:
                r = tracker.track(img)
                ok = r.ok
                tracking = ok
            if not tracking:
                mode = "init"
                box = None if occluded else _detect(model, scene.K, cMo, sc.width, sc.height, rng,
                                                    sc.detector_noise_px)
                if box is not None:
                    r = init_from_box(tracker, img, box, cMo[:3, :3], np.radians(sc.init.rotation_deg), rng)
                    ok = tracking = r.ok
                else:
                    r = None
            dt = time.perf_counter() - t0
            if mode == "track":
                track_s += dt
            te, re = pose_error(tracker.cMo, cMo) if tracker.cMo is not None and ok else (None, None)
            frames.append({"frame": i, "mode": mode, "ok": bool(ok), "occluded": occluded,
                           "distance_m": float(np.linalg.norm(cMo[:3, 3])), "t_err_m": te, "r_err_rad": re,
                           "found": None if r is None else r.found, "sites": None if r is None else r.sites,
                           "residual_px": None if r is None else r.residual_px, "wall_s": dt})
            if every and i % every == 0 and len(kept) < keep_frames:
                kept.append(_overlay(img, model, scene.K, tracker.cMo if ok else None))
    finally:
        scene.close()
    a = np.random.default_rng(0).standard_normal((256, 256))
    t = time.perf_counter()
    for _ in range(50):
        a @ a
    anchor_ms = 1e3 * (time.perf_counter() - t) / 50
    return {"scenario": sc.model_dump(), "frames": frames, "summary": summarize(frames, sc, track_s, anchor_ms),
            "overlays": kept}


def summarize(frames: list[dict[str, Any]], sc: TrackScenario, track_s: float, anchor_ms: float) -> dict[str, Any]:
    vis = [f for f in frames if not f["occluded"]]
    band = [f for f in vis if f["ok"] and sc.distance_m[0] - 1e-9 <= f["distance_m"] <= max(sc.distance_m) + 0.05]
    te = [f["t_err_m"] for f in band if f["t_err_m"] is not None]
    re = [f["r_err_rad"] for f in band if f["r_err_rad"] is not None]
    tracked = [f for f in frames if f["mode"] == "track"]
    recovered_after = None
    if sc.occlusion is not None:
        b = sc.occlusion[1]
        back = [f["frame"] for f in frames if f["frame"] >= b and f["ok"]]
        recovered_after = (back[0] - b) if back else None
    return {"frames": len(frames), "visible_frames": len(vis),
            "lost_visible_frames": int(sum(1 for f in vis if not f["ok"])),
            "loss_rate": float(np.mean([not f["ok"] for f in vis])) if vis else None,
            "median_t_err_mm": float(np.median(te) * 1e3) if te else None,
            "median_r_err_deg": float(np.degrees(np.median(re))) if re else None,
            "p95_t_err_mm": float(np.percentile(te, 95) * 1e3) if te else None,
            "p95_r_err_deg": float(np.degrees(np.percentile(re, 95))) if re else None,
            "occluded_lost": bool(all(not f["ok"] for f in frames if f["occluded"])) if sc.occlusion else None,
            "recovered_after_frames": recovered_after,
            "fps_tracking": len(tracked) / track_s if track_s > 0 else None,
            "tracking_ms_median": float(np.median([f["wall_s"] for f in tracked]) * 1e3) if tracked else None,
            "anchor_matmul256_ms": anchor_ms,
            "inits": int(sum(1 for f in frames if f["mode"] == "init" and f["ok"]))}


def _overlay(img: np.ndarray, model: BoxModel, K: np.ndarray, cMo: np.ndarray | None) -> np.ndarray:
    import cv2

    out = img.copy()
    if cMo is None:
        cv2.putText(out, "lost", (10, 30), cv2.FONT_HERSHEY_SIMPLEX, 1.0, (255, 0, 0), 2)
        return out
    from visuomotor.vision.model_tracker import BOX_EDGES

    for k in range(len(model.c)):
        C = model.corners(k)
        P = C @ cMo[:3, :3].T + cMo[:3, 3]
        uv = P[:, :2] / P[:, 2:3] * np.array([K[0, 0], K[1, 1]]) + K[:2, 2]
        for a, b in BOX_EDGES:
            cv2.line(out, tuple(int(v) for v in uv[a]), tuple(int(v) for v in uv[b]), (0, 255, 0), 1)
    return out


def load_scenario(path: str | Path) -> TrackScenario:
    import yaml

    p = Path(path)
    if not p.is_file():
        raise ValueError(f"no scenario file {p}")
    text = p.read_text()
    data = yaml.safe_load(text) if p.suffix.lower() in (".yaml", ".yml") else __import__("json").loads(text)
    return TrackScenario.model_validate(data or {})
