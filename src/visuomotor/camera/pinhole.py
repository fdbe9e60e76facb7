r"""Pinhole camera model: intrinsics, distortion, pixel ↔ normalized coordinates, projection.

Normalized (metric image-plane) coordinates are ``x = X/Z, y = Y/Z`` for a point ``(X, Y, Z)`` in the camera
frame (z along the optical axis, x right, y down). Without distortion ``u = u0 + px·x`` and ``v = v0 + py·y``.

Two distortion models:

* ``"visp"`` (thesis §7.1, eqs. 7.3–7.6, ViSP ``vpCameraParameters`` with distortion):
  metres → pixels ``u = u0 + px·x·(1 + kud·r²)``, ``r² = x² + y²``;
  pixels → metres ``x = (u − u0)(1 + kdu·r_p²)/px``, ``r_p² = ((u−u0)/px)² + ((v−v0)/py)²``.
  ``kud`` and ``kdu`` are two separately calibrated, approximately inverse coefficients (as in ViSP).
* ``"opencv"`` (Brown–Conrady, ``cv2.projectPoints``): radial ``k1, k2, k3`` and tangential ``p1, p2``;
  pixels → metres inverts the model by fixed-point iteration like ``cv2.undistortPoints``.

A controller never sees the true camera: it converts measured pixels with a *believed* camera, which
:meth:`PinholeCamera.miscalibrated` produces for robustness studies.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visuomotor._jit import jit

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Distortion:
    """Lens distortion coefficients. ``model="none"`` ignores every coefficient."""

    model: Literal["none", "visp", "opencv"] = "none"
    kud: float = 0.0
    kdu: float = 0.0
    k1: float = 0.0
    k2: float = 0.0
    p1: float = 0.0
    p2: float = 0.0
    k3: float = 0.0

    def __post_init__(self) -> None:
        if self.model not in ("none", "visp", "opencv"):
            raise ValueError(f"distortion.model must be one of 'none', 'visp', 'opencv', got {self.model!r}")
        for name in ("kud", "kdu", "k1", "k2", "p1", "p2", "k3"):
            value = getattr(self, name)
            if not np.isfinite(value) or abs(value) > 10.0:
                raise ValueError(f"distortion.{name} must be finite and within [-10, 10], got {value}")


@dataclass(frozen=True)
class PinholeCamera:
    """Intrinsics in pixels: ``px, py`` (focal length / pixel size), principal point ``(u0, v0)``, image size."""

    px: float
    py: float
    u0: float
    v0: float
    width: int = 640
    height: int = 480
    distortion: Distortion = field(default_factory=Distortion)

    def __post_init__(self) -> None:
        for name in ("px", "py"):
            value = getattr(self, name)
            if not np.isfinite(value) or not 1.0 <= value <= 1e5:
                raise ValueError(f"camera.{name} must be within [1, 1e5] pixels, got {value}")
        for name in ("width", "height"):
            value = getattr(self, name)
            if int(value) != value or not 1 <= value <= 100_000:
                raise ValueError(f"camera.{name} must be an integer within [1, 100000], got {value}")
        for name, limit in (("u0", self.width), ("v0", self.height)):
            value = getattr(self, name)
            if not np.isfinite(value) or not -limit <= value <= 2 * limit:
                raise ValueError(f"camera.{name} must be within [-{limit}, {2 * limit}] pixels, got {value}")
        if self.distortion.model != "none":
            self._check_distortion()

    def _check_distortion(self) -> None:
        """The distortion model must be monotonic (invertible) over the whole image, or pixels fold back."""
        d = self.distortion
        corners = np.array([[0.0, 0.0], [self.width - 1.0, 0.0], [0.0, self.height - 1.0],
                            [self.width - 1.0, self.height - 1.0]])
        rp = np.hypot((corners[:, 0] - self.u0) / self.px, (corners[:, 1] - self.v0) / self.py).max()
        r = np.linspace(0.0, 1.0, 201)
        if d.model == "visp":
            ru_max = rp * (1.0 + d.kdu * rp * rp)
            ok = np.all(1.0 + 3.0 * d.kdu * (r * rp) ** 2 > 0.0) and ru_max > 0.0 and np.all(
                1.0 + 3.0 * d.kud * (r * ru_max) ** 2 > 0.0
            )
        else:
            u, v = np.meshgrid(np.linspace(0, self.width - 1, 11), np.linspace(0, self.height - 1, 11))
            uv = np.stack([u.ravel(), v.ravel()], axis=1)
            xy = self.pixel_to_normalized(uv)
            ru_max = float(np.hypot(xy[:, 0], xy[:, 1]).max())
            rr = (r * ru_max) ** 2
            monotonic = np.all(1.0 + 3.0 * d.k1 * rr + 5.0 * d.k2 * rr**2 + 7.0 * d.k3 * rr**3 > 0.0)
            ok = monotonic and np.all(np.isfinite(xy)) and np.abs(self.normalized_to_pixel(xy) - uv).max() < 1e-2
        if not ok:
            raise ValueError(
                f"camera.distortion ({d.model}) is not invertible over the {self.width}×{self.height} image: the "
                "mapping folds back (coefficients too large for this field of view)"
            )

    # ----------------------------------------------------------------- constructors
    @classmethod
    def from_fov(cls, width: int = 640, height: int = 480, hfov_deg: float = 60.0) -> "PinholeCamera":
        """Ideal square-pixel camera with the given horizontal field of view (Gazebo-style)."""
        if not 1.0 <= hfov_deg <= 179.0:
            raise ValueError(f"hfov_deg must be within [1, 179], got {hfov_deg}")
        f = (width / 2.0) / np.tan(np.deg2rad(hfov_deg) / 2.0)
        return cls(px=f, py=f, u0=width / 2.0, v0=height / 2.0, width=width, height=height)

    def miscalibrated(
        self, fraction: float, signs: ArrayLike = (-1.0, -1.0, 1.0, 1.0)
    ) -> "PinholeCamera":
        """The camera a controller would believe after a calibration error of ``fraction`` (e.g. 0.2 = 20 %).

        Each of ``(px, py, u0, v0)`` is multiplied by ``1 + sᵢ·fraction`` with ``sᵢ`` from ``signs`` (each in
        [−1, 1]; the default makes the focal lengths 20 % short and shifts the principal point by 20 %).
        """
        if not np.isfinite(fraction) or not 0.0 <= fraction <= 0.9:
            raise ValueError(f"miscalibration fraction must be within [0, 0.9], got {fraction}")
        s = np.asarray(signs, dtype=float)
        if s.shape != (4,) or np.any(np.abs(s) > 1.0):
            raise ValueError(f"miscalibration signs must be 4 values in [-1, 1], got {signs}")
        k = 1.0 + s * fraction
        return replace(self, px=self.px * k[0], py=self.py * k[1], u0=self.u0 * k[2], v0=self.v0 * k[3])

    @property
    def K(self) -> FloatArray:
        """3×3 intrinsic matrix."""
        return np.array([[self.px, 0.0, self.u0], [0.0, self.py, self.v0], [0.0, 0.0, 1.0]])

    # ----------------------------------------------------------------- conversions
    @property
    def _params(self) -> tuple[float, float, float, float, int, FloatArray]:
        p = self.__dict__.get("_cached_params")
        if p is None:
            d = self.distortion
            code = {"none": 0, "visp": 1, "opencv": 2}[d.model]
            coeffs = np.array([d.kud, d.kdu, d.k1, d.k2, d.p1, d.p2, d.k3])
            p = (float(self.px), float(self.py), float(self.u0), float(self.v0), code, coeffs)
            object.__setattr__(self, "_cached_params", p)
        return p

    def normalized_to_pixel(self, xy: ArrayLike) -> FloatArray:
        """Normalized coordinates ``(N, 2)`` → pixels ``(N, 2)`` (applies distortion)."""
        xy = np.ascontiguousarray(xy, dtype=float).reshape(-1, 2)
        return _to_pixels(xy, *self._params)

    def pixel_to_normalized(self, uv: ArrayLike) -> FloatArray:
        """Pixels ``(N, 2)`` → normalized coordinates ``(N, 2)`` (removes distortion)."""
        uv = np.ascontiguousarray(uv, dtype=float).reshape(-1, 2)
        return _to_normalized(uv, *self._params)

    def project(self, points_c: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Project camera-frame points ``(N, 3)`` → ``(pixels (N, 2), depth Z (N,))``.

        Points with ``Z ≤ 0`` (behind the camera) get NaN pixels; callers treat them as not visible.
        """
        P = np.ascontiguousarray(points_c, dtype=float).reshape(-1, 3)
        return _project(P, *self._params)

    def project_from_pose(self, cMo: FloatArray, points_o: FloatArray) -> tuple[FloatArray, float]:
        """Object points ``(N, 3)`` seen from ``cMo`` → ``(pixels (N, 2), smallest depth Z in m)`` (hot path)."""
        return _project_pose(np.ascontiguousarray(cMo, dtype=float), np.ascontiguousarray(points_o, dtype=float),
                             *self._params)

    def in_image(self, uv: ArrayLike, margin: float = 0.0) -> NDArray[np.bool_]:
        """Which pixels lie inside the image with at least ``margin`` pixels to the border (NaN → False)."""
        uv = np.asarray(uv, dtype=float).reshape(-1, 2)
        with np.errstate(invalid="ignore"):
            return (
                (uv[:, 0] >= margin)
                & (uv[:, 0] <= self.width - 1 - margin)
                & (uv[:, 1] >= margin)
                & (uv[:, 1] <= self.height - 1 - margin)
            )

    def all_in_image(self, uv: FloatArray, margin: float = 0.0) -> bool:
        """``all(in_image(uv, margin))`` without temporaries (hot path)."""
        return bool(_all_inside(np.ascontiguousarray(uv, dtype=float), float(self.width - 1), float(self.height - 1),
                                float(margin)))


@jit
def _distort(x: float, y: float, code: int, c: FloatArray) -> tuple[float, float]:
    if code == 1:
        g = 1.0 + c[0] * (x * x + y * y)
        return x * g, y * g
    if code == 2:
        k1, k2, p1, p2, k3 = c[2], c[3], c[4], c[5], c[6]
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        return (x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
                y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y)
    return x, y


@jit
def _to_pixels(xy: FloatArray, px: float, py: float, u0: float, v0: float, code: int, c: FloatArray) -> FloatArray:
    out = np.empty_like(xy)
    for i in range(xy.shape[0]):
        x, y = _distort(xy[i, 0], xy[i, 1], code, c)
        out[i, 0], out[i, 1] = u0 + px * x, v0 + py * y
    return out


@jit
def _to_normalized(uv: FloatArray, px: float, py: float, u0: float, v0: float, code: int, c: FloatArray) -> FloatArray:
    out = np.empty_like(uv)
    for i in range(uv.shape[0]):
        xd, yd = (uv[i, 0] - u0) / px, (uv[i, 1] - v0) / py
        if code == 1:
            g = 1.0 + c[1] * (xd * xd + yd * yd)
            out[i, 0], out[i, 1] = xd * g, yd * g
        elif code == 2:
            # fixed-point inversion of the Brown–Conrady model (as cv2.undistortPoints, run to tolerance)
            k1, k2, p1, p2, k3 = c[2], c[3], c[4], c[5], c[6]
            x, y = xd, yd
            for _ in range(50):
                r2 = x * x + y * y
                radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
                dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
                dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
                xn, yn = (xd - dx) / radial, (yd - dy) / radial
                done = abs(xn - x) < 1e-12 and abs(yn - y) < 1e-12
                x, y = xn, yn
                if done:
                    break
            out[i, 0], out[i, 1] = x, y
        else:
            out[i, 0], out[i, 1] = xd, yd
    return out


@jit
def _project(P: FloatArray, px: float, py: float, u0: float, v0: float, code: int, c: FloatArray) -> tuple[FloatArray, FloatArray]:
    n = P.shape[0]
    uv = np.empty((n, 2))
    Z = P[:, 2].copy()
    for i in range(n):
        if Z[i] <= 0.0:
            uv[i, 0] = uv[i, 1] = np.nan
        else:
            x, y = _distort(P[i, 0] / Z[i], P[i, 1] / Z[i], code, c)
            uv[i, 0], uv[i, 1] = u0 + px * x, v0 + py * y
    return uv, Z


@jit
def _project_pose(
    cMo: FloatArray, P: FloatArray, px: float, py: float, u0: float, v0: float, code: int, c: FloatArray
) -> tuple[FloatArray, float]:
    Pc = P @ np.ascontiguousarray(cMo[:3, :3].T)
    for i in range(P.shape[0]):
        for j in range(3):
            Pc[i, j] += cMo[j, 3]
    uv, Z = _project(Pc, px, py, u0, v0, code, c)
    return uv, Z.min()


@jit
def _all_inside(uv: FloatArray, umax: float, vmax: float, margin: float) -> bool:
    for i in range(uv.shape[0]):
        u, v = uv[i, 0], uv[i, 1]
        if not (u >= margin and u <= umax - margin and v >= margin and v <= vmax - margin):
            return False  # NaN compares False: not visible
    return True


def project_points(cMo: ArrayLike, points_o: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Object-frame points ``(N, 3)`` seen from pose ``cMo`` → ``(normalized xy (N, 2), depth Z (N,))``."""
    T = np.asarray(cMo, dtype=float)
    P = np.asarray(points_o, dtype=float) @ T[:3, :3].T + T[:3, 3]
    Z = P[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return P[:, :2] / Z[:, None], Z
