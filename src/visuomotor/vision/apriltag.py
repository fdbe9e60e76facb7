r"""AprilTag 36h11 markers: generated images, corner detection (OpenCV ``ArucoDetector``) and tag pose (PnP).

Corner order everywhere is the order of the tag model points of :mod:`visuomotor.sim` —
``(−h, −h), (h, −h), (h, h), (−h, h)`` in the tag frame (``h`` = half the black square's edge, the tag size as ViSP
and the thesis define it) — which is the order OpenCV returns (top-left, top-right, bottom-right, bottom-left of
the marker image) when the marker image's columns run along the tag's +x and its rows along +y.

The tag pose uses ``cv2.solvePnPGeneric`` with ``SOLVEPNP_IPPE_SQUARE``, which returns both solutions of the
planar ambiguity; the one with the smaller reprojection error is kept unless the other is within
``ambiguity_ratio`` and closer to a previous pose (tracking), as recommended for fronto-parallel tags.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def _cv2():  # imported lazily: OpenCV is only needed by the perception layer
    import cv2

    return cv2


def marker_bits(tag_id: int) -> NDArray[np.uint8]:
    """The 8×8 cell pattern (1 = white) of AprilTag 36h11 ``tag_id``: a black border around 6×6 data bits."""
    cv2 = _cv2()
    if not 0 <= tag_id < 587:
        raise ValueError(f"tag_id must be within [0, 586] for AprilTag 36h11, got {tag_id}")
    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    img = cv2.aruco.generateImageMarker(d, tag_id, 8 * 10)
    return (img[5::10, 5::10] > 127).astype(np.uint8)


@dataclass
class Detection:
    tag_id: int
    corners: FloatArray  # (4, 2) pixels, model order


def detect_tags(image: NDArray[np.uint8], refine: bool = True) -> list[Detection]:
    """All AprilTag 36h11 markers in an RGB or grey image, corners refined to sub-pixel accuracy."""
    cv2 = _cv2()
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] in (3, 4):
        gray = cv2.cvtColor(np.ascontiguousarray(img[..., :3]), cv2.COLOR_RGB2GRAY)
    elif img.ndim == 2:
        gray = img
    else:
        raise ValueError(f"image must be (H, W), (H, W, 3) or (H, W, 4), got shape {img.shape}")
    if gray.dtype != np.uint8:
        raise ValueError(f"image must be uint8, got {gray.dtype}")
    params = cv2.aruco.DetectorParameters()
    if refine:
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11), params)
    corners, ids, _ = det.detectMarkers(gray)
    if ids is None:
        return []
    return [Detection(int(i), np.asarray(c, dtype=float).reshape(4, 2)) for c, i in zip(corners, ids.ravel())]


def tag_pose(
    corners: FloatArray, K: FloatArray, tag_size: float, dist: FloatArray | None = None,
    previous: FloatArray | None = None, ambiguity_ratio: float = 0.5,
) -> tuple[FloatArray, float]:
    """``cMo`` (4×4) of a square tag from its 4 corners (model order) and the reprojection RMS (px)."""
    cv2 = _cv2()
    if tag_size <= 0:
        raise ValueError(f"tag_size must be > 0 m, got {tag_size}")
    c = np.asarray(corners, dtype=float).reshape(4, 2)
    h = 0.5 * tag_size
    obj = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], dtype=float)  # IPPE_SQUARE's fixed order
    # IPPE_SQUARE expects (−h, h), (h, h), (h, −h), (−h, −h): our order 3, 2, 1, 0
    img = c[[3, 2, 1, 0]]
    n, rvecs, tvecs, errs = cv2.solvePnPGeneric(obj, img, np.asarray(K, float), dist, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    if n == 0:
        raise ValueError("tag pose: PnP found no solution")
    sols = []
    for rv, tv, er in zip(rvecs, tvecs, np.ravel(errs)):
        R, _ = cv2.Rodrigues(rv)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, np.ravel(tv)
        sols.append((float(er), T))
    sols.sort(key=lambda s: s[0])
    best = sols[0]
    if previous is not None and len(sols) > 1 and sols[0][0] >= ambiguity_ratio * sols[1][0]:
        # ambiguous: keep the solution closer to the previous pose
        best = min(sols, key=lambda s: np.linalg.norm(s[1][:3, :3] - previous[:3, :3]))
    return best[1], best[0]
