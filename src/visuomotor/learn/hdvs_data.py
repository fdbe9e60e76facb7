r"""Training data for the learned HDVS law (thesis §2.3.3): feature errors → analytic HDVS camera velocities.

The thesis gathered 76,000 feature-error sets by moving a camera by hand so that the four tag corners covered
the 640×480 image, computed the HDVS velocities of eqs. 2.17 + 2.20 with an accurate calibration, added
zero-mean Gaussian noise (σ = 1, unit unstated: we use pixels, deviation A18) to the inputs and split 70/30.

Here the camera poses are sampled instead: the tag centre is placed uniformly over the image (with a margin so
that every corner stays visible), the depth uniformly in ``depth_range``, the roll about the optical axis in
``±roll_max`` and the tilts in ``±tilt_max``; samples whose corners leave the image are rejected. For each pose
``s`` (normalized, true calibrated camera), ``e = s − s*`` and the HDVS *direction* ``d`` (``v_c = −λ d``, i.e. the
camera velocity per unit gain, m/s and rad/s) are computed with the exact pose. The gain stays outside the
network, so a model serves any gain schedule. Inputs of the training split get pixel noise; the test split is
clean (it measures how well the network reproduces the analytic law). A noisy copy of the test inputs
(``X_test_noisy``, ``test_noise_px``, 1 px by default) comes with ``y_test_analytic_noisy``: the analytic HDVS
computed from those noisy points with a pose estimated from them, as a controller would run it. Its error against ``y_test`` is the
analytic law's own noise floor, the yardstick for a network fed noisy features.

:func:`camera_premise` gives the premise coordinates the HDVS networks partition on (beyond the thesis, which
partitions on the raw errors): ``z = L(s*, Z*)⁺ e``, the first-order camera displacement that produces ``e``.

The mapping depends on the desired configuration ``s*`` (thesis §6.2.1): it is stored with the data and the model,
and :class:`~visuomotor.learn.hdvs_nn.HDVSNN` refuses to run with another one.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from visuomotor.camera import PinholeCamera
from visuomotor.camera.pinhole import project_points
from visuomotor.features.point import point_interaction
from visuomotor.servo import HDVS, Measurement
from visuomotor.spatial import pose_from_vector, rotation_from_thetau, homogeneous
from visuomotor.vision.planar_pose import PoseEstimationError, estimate_pose

FloatArray = NDArray[np.float64]


@dataclass
class HDVSDataConfig:
    """What the generator samples (SI units; angles in radians)."""

    n_samples: int = 76_000
    train_fraction: float = 0.7
    noise_px: float = 1.0
    test_noise_px: float = 1.0  # noise of the noisy test copy (X_test_noisy), independent of the training noise
    seed: int = 0
    tag_size: float = 0.12
    camera: dict[str, float] = field(default_factory=lambda: {"px": 554.256, "py": 554.256, "u0": 320.0, "v0": 240.0,
                                                              "width": 640, "height": 480})
    desired_cdMo: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.4, 0.0, 0.0, 0.0])
    depth_range: tuple[float, float] = (0.25, 0.8)
    roll_max: float = float(np.deg2rad(135.0))
    tilt_max: float = float(np.deg2rad(30.0))
    margin_px: float = 5.0

    def __post_init__(self) -> None:
        if not 10 <= self.n_samples <= 10_000_000:
            raise ValueError(f"n_samples must be within [10, 1e7], got {self.n_samples}")
        if not 0.05 <= self.train_fraction <= 0.95:
            raise ValueError(f"train_fraction must be within [0.05, 0.95], got {self.train_fraction}")
        if not 0.0 <= self.noise_px <= 20.0:
            raise ValueError(f"noise_px must be within [0, 20] px, got {self.noise_px}")
        if not 0.0 <= self.test_noise_px <= 20.0:
            raise ValueError(f"test_noise_px must be within [0, 20] px, got {self.test_noise_px}")
        lo, hi = self.depth_range
        if not 0.05 <= lo < hi <= 20.0:
            raise ValueError(f"depth_range must satisfy 0.05 ≤ lo < hi ≤ 20 m, got {self.depth_range}")
        if not 0.0 <= self.roll_max < np.pi:
            raise ValueError(f"roll_max must be within [0, π) rad (θu is discontinuous at π), got {self.roll_max}")
        if not 0.0 <= self.tilt_max <= np.pi / 2:
            raise ValueError(f"tilt_max must be within [0, π/2] rad, got {self.tilt_max}")
        if not 0.0 <= self.margin_px <= 200.0:
            raise ValueError(f"margin_px must be within [0, 200] px, got {self.margin_px}")
        if not 0.01 <= self.tag_size <= 2.0:
            raise ValueError(f"tag_size must be within [0.01, 2] m, got {self.tag_size}")


def camera_premise(s_star: Any, Z_star: Any) -> FloatArray:
    r"""``(6, 2N)`` matrix ``L(s*, Z*)⁺``: premise coordinates ``z = L⁺ e`` for networks of feature errors.

    To first order ``e ≈ L(s*, Z*) δ`` for a small camera displacement ``δ = (t, θu)`` from the goal (ṡ = L v_c),
    so ``z`` is that displacement in metres and radians, and the six axis-orthogonal split directions are the
    camera's own degrees of freedom instead of single image coordinates. ``z`` is linear in ``e`` (the network
    still sees only ``e``); it depends on the goal only, which the model stores.
    """
    s_star = np.asarray(s_star, dtype=float).reshape(-1, 2)
    Z_star = np.asarray(Z_star, dtype=float).reshape(-1)
    return np.linalg.pinv(point_interaction(s_star, Z_star))


def tag_points(size: float) -> FloatArray:
    h = 0.5 * size
    return np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])


def sample_poses(cfg: HDVSDataConfig, rng: np.random.Generator, n: int) -> list[FloatArray]:
    """``n`` poses ``cMo`` with every corner at least ``margin_px`` inside the image."""
    cam = PinholeCamera(**cfg.camera)  # type: ignore[arg-type]
    P = tag_points(cfg.tag_size)
    poses: list[FloatArray] = []
    while len(poses) < n:
        Z = rng.uniform(*cfg.depth_range)
        u, v = rng.uniform(0, cam.width), rng.uniform(0, cam.height)
        t = np.array([(u - cam.u0) / cam.px * Z, (v - cam.v0) / cam.py * Z, Z])
        R = rotation_from_thetau([rng.uniform(-cfg.tilt_max, cfg.tilt_max), rng.uniform(-cfg.tilt_max, cfg.tilt_max), 0.0])
        R = R @ rotation_from_thetau([0.0, 0.0, rng.uniform(-cfg.roll_max, cfg.roll_max)])
        T = homogeneous(R, t)
        uv, zmin = cam.project_from_pose(T, P)
        if zmin > 0.05 and cam.all_in_image(uv, cfg.margin_px):
            poses.append(T)
    return poses


def generate(cfg: HDVSDataConfig, progress: Any = None) -> dict[str, Any]:
    """Arrays ``X_train, y_train, X_test, y_test`` (inputs: 8 feature errors; targets: 6-vector ``d``) + metadata."""
    rng = np.random.default_rng(cfg.seed)
    cam = PinholeCamera(**cfg.camera)  # type: ignore[arg-type]
    P = tag_points(cfg.tag_size)
    cdMo = pose_from_vector(cfg.desired_cdMo)
    s_star, Z_star = project_points(cdMo, P)
    law = HDVS()
    X = np.empty((cfg.n_samples, 8))
    Y = np.empty((cfg.n_samples, 6))
    poses_all: list[FloatArray] = []
    chunk = max(1, cfg.n_samples // 100)
    for start in range(0, cfg.n_samples, chunk):
        poses = sample_poses(cfg, rng, min(chunk, cfg.n_samples - start))
        for k, cMo in enumerate(poses):
            s, Z = project_points(cMo, P)
            m = Measurement(s, s_star, Z, Z_star, cMo, cdMo, P)
            e = m.image_error()
            X[start + k] = e
            Y[start + k] = law.direction(m, e)
        poses_all += poses
        if progress is not None:
            progress(min(start + chunk, cfg.n_samples), cfg.n_samples)
    n_train = int(round(cfg.train_fraction * cfg.n_samples))
    X_train, X_test = X[:n_train].copy(), X[n_train:].copy()
    px = np.tile([1.0 / cam.px, 1.0 / cam.py], 4)  # one pixel in normalized units, per coordinate
    if cfg.noise_px > 0.0:
        X_train += rng.normal(0.0, 1.0, X_train.shape) * (cfg.noise_px * px)
    X_test_noisy = X_test + rng.normal(0.0, 1.0, X_test.shape) * (cfg.test_noise_px * px)
    Y_an = np.empty_like(Y[n_train:])
    for k, (cMo, e_n) in enumerate(zip(poses_all[n_train:], X_test_noisy)):
        s_n = s_star + e_n.reshape(-1, 2)
        try:
            cMo_n = estimate_pose(s_n, P, previous=cMo)  # tracked from the true pose, as in a running loop
        except PoseEstimationError:
            Y_an[k] = np.nan
            continue
        _, Z_n = project_points(cMo_n, P)
        Y_an[k] = law.direction(Measurement(s_n, s_star, Z_n, Z_star, cMo_n, cdMo, P), e_n)
    meta = {"config": asdict(cfg), "s_star": s_star.tolist(), "Z_star": Z_star.tolist(),
            "inputs": "feature errors e = s − s* (x1, y1, …, x4, y4), normalized coordinates",
            "targets": "HDVS direction d (vx, vy, vz, ωx, ωy, ωz) per unit gain: v_c = −λ d (m/s, rad/s)",
            "X_test_noisy": f"test inputs with {cfg.test_noise_px} px Gaussian noise",
            "y_test_analytic_noisy": "analytic HDVS from the noisy test points and the pose estimated from them"}
    return {"X_train": X_train, "y_train": Y[:n_train], "X_test": X_test, "y_test": Y[n_train:],
            "X_test_noisy": X_test_noisy, "y_test_analytic_noisy": Y_an, "meta": meta}


def save_dataset(data: dict[str, Any], path: str | Path) -> Path:
    """Write a dataset as ``.npz`` (arrays + ``meta`` JSON string)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + ".tmp.npz")
    np.savez(tmp, **{k: v for k, v in data.items() if k != "meta"}, meta=np.array(json.dumps(data["meta"])))
    tmp.replace(p)
    return p


def load_dataset(path: str | Path) -> dict[str, Any]:
    with np.load(Path(path), allow_pickle=False) as f:
        out: dict[str, Any] = {k: f[k] for k in ("X_train", "y_train", "X_test", "y_test")}
        for k in ("X_test_noisy", "y_test_analytic_noisy"):  # absent in files written before they existed
            if k in f.files:
                out[k] = f[k]
        out["meta"] = json.loads(str(f["meta"]))
    return out
