r"""Camera calibration (thesis §7.1): intrinsics from chessboard views, eye-in-hand extrinsics ``eMc``.

* :func:`calibrate_intrinsics` — ``cv2.findChessboardCorners`` + ``cornerSubPix`` on every image, then
  ``cv2.calibrateCamera`` (pinhole + Brown–Conrady ``k1, k2, p1, p2, k3``); returns the RMS reprojection error,
  the intrinsics and the board pose in each view.
* :func:`calibrate_hand_eye` — ``cv2.calibrateHandEye`` on flange poses ``wMe`` (robot base → flange) and target
  poses ``cMt`` (camera → board, e.g. from :func:`calibrate_intrinsics` or a tag), for the methods Tsai, Park,
  Horaud and Daniilidis; returns ``eMc``.

Both take plain arrays, so the same functions serve rendered views (:mod:`visuomotor.sim.calibration_scene`)
and a lab's real images with a poses file. OpenCV ≥ 4.1 provides ``calibrateHandEye`` in Python (not the
5.0.0.93 wheel; the project pins around it).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
HAND_EYE_METHODS = ("tsai", "park", "horaud", "daniilidis")


def _cv2():
    import cv2

    return cv2


@dataclass
class IntrinsicResult:
    rms_px: float
    K: FloatArray
    dist: FloatArray
    image_size: tuple[int, int]
    used: list[int] = field(default_factory=list)  # indices of the images where the board was found
    cMt: list[FloatArray] = field(default_factory=list)  # board pose in each used view


def board_points(pattern: tuple[int, int], square: float) -> FloatArray:
    """Inner-corner coordinates ``(cols·rows, 3)`` of a chessboard in its own frame (z = 0), OpenCV order."""
    cols, rows = pattern
    g = np.zeros((rows * cols, 3))
    g[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
    return g


def find_corners(image: NDArray[np.uint8], pattern: tuple[int, int]) -> FloatArray | None:
    """Sub-pixel inner corners ``(N, 2)`` of a chessboard with ``pattern = (cols, rows)`` inner corners, or None."""
    cv2 = _cv2()
    gray = cv2.cvtColor(image[..., :3], cv2.COLOR_RGB2GRAY) if image.ndim == 3 else image
    ok, corners = cv2.findChessboardCorners(gray, pattern, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if not ok:
        return None
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
    corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), crit)
    return corners.reshape(-1, 2).astype(float)


def calibrate_intrinsics(images: list[NDArray[np.uint8]], pattern: tuple[int, int], square: float,
                         min_views: int = 5, fix_k3: bool = True) -> IntrinsicResult:
    """Intrinsic calibration from chessboard images (all the same size).

    ``pattern = (cols, rows)`` counts inner corners; use an odd × even pattern so the board's orientation is
    unambiguous. ``fix_k3`` keeps k3 = 0 (common for low-distortion lenses; it is poorly observable otherwise).
    """
    cv2 = _cv2()
    if square <= 0:
        raise ValueError(f"square must be > 0 m, got {square}")
    if not images:
        raise ValueError("calibrate_intrinsics needs images (got none)")
    h, w = images[0].shape[:2]
    obj, img, used = [], [], []
    grid = board_points(pattern, square).astype(np.float32)
    for i, im in enumerate(images):
        if im.shape[:2] != (h, w):
            raise ValueError(f"image {i} has size {im.shape[1]}×{im.shape[0]}, the first one {w}×{h}")
        c = find_corners(im, pattern)
        if c is not None:
            obj.append(grid)
            img.append(c.astype(np.float32).reshape(-1, 1, 2))
            used.append(i)
    if len(used) < min_views:
        raise ValueError(f"the chessboard was found in {len(used)} of {len(images)} images; calibration needs at "
                         f"least {min_views} views from different angles")
    flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(obj, img, (w, h), None, None, flags=flags)
    poses = []
    for rv, tv in zip(rvecs, tvecs):
        T = np.eye(4)
        T[:3, :3], _ = cv2.Rodrigues(rv)
        T[:3, 3] = np.ravel(tv)
        poses.append(T)
    return IntrinsicResult(float(rms), np.asarray(K, float), np.ravel(dist).astype(float), (w, h), used, poses)


def calibrate_hand_eye(wMe: list[FloatArray], cMt: list[FloatArray], method: str = "tsai") -> FloatArray:
    """Eye-in-hand ``eMc`` from flange poses ``wMe`` and target-in-camera poses ``cMt`` (same views, ≥ 3)."""
    cv2 = _cv2()
    if method not in HAND_EYE_METHODS:
        raise ValueError(f"method must be one of {HAND_EYE_METHODS}, got {method!r}")
    if len(wMe) != len(cMt):
        raise ValueError(f"wMe ({len(wMe)}) and cMt ({len(cMt)}) must list the same views")
    if len(wMe) < 3:
        raise ValueError(f"hand-eye calibration needs at least 3 views with different orientations, got {len(wMe)}")
    flag = {"tsai": cv2.CALIB_HAND_EYE_TSAI, "park": cv2.CALIB_HAND_EYE_PARK, "horaud": cv2.CALIB_HAND_EYE_HORAUD,
            "daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS}[method]
    R, t = cv2.calibrateHandEye([T[:3, :3] for T in wMe], [T[:3, 3] for T in wMe],
                                [T[:3, :3] for T in cMt], [T[:3, 3] for T in cMt], method=flag)
    eMc = np.eye(4)
    eMc[:3, :3], eMc[:3, 3] = R, np.ravel(t)
    return eMc
