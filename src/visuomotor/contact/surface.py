r"""Workpiece surfaces for contact-rich path following (thesis ch. 4): a planar cuboid top (case 1) and
procedurally generated height fields (case 2).

Both are height fields ``z = h(x, y)`` in the world frame (m) with the outward normal
``n = (−∂h/∂x, −∂h/∂y, 1)/‖·‖``. The signed distance of a point ``p`` used by the contact model is the vertical
gap scaled by the normal's z component, ``φ(p) = (p_z − h(p_x, p_y))·n_z`` — exact for a plane and first-order
accurate for smooth height fields (the bumps here have curvature radii ≫ the millimetre penetrations).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from visuomotor._jit import jit

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PlanarSurface:
    """Top face of a cuboid at height ``z0`` (m), optionally tilted by the slopes ``(∂h/∂x, ∂h/∂y)``."""

    z0: float = 0.30
    slope: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if not np.isfinite(self.z0) or not np.all(np.isfinite(self.slope)) or max(map(abs, self.slope)) > 1.0:
            raise ValueError(f"z0 must be finite and |slope| ≤ 1, got z0={self.z0}, slope={self.slope}")

    def height(self, xy: FloatArray) -> FloatArray:
        xy = np.asarray(xy, dtype=float)
        return self.z0 + self.slope[0] * xy[..., 0] + self.slope[1] * xy[..., 1]

    def gradient(self, xy: FloatArray) -> FloatArray:
        xy = np.asarray(xy, dtype=float)
        return np.broadcast_to(np.array(self.slope, dtype=float), xy.shape).copy()

    def normal(self, xy: FloatArray) -> FloatArray:
        return _normal(self.gradient(xy))

    def signed_distance(self, p: FloatArray) -> FloatArray:
        p = np.asarray(p, dtype=float)
        return (p[..., 2] - self.height(p[..., :2])) * self.normal(p[..., :2])[..., 2]

    def as_heightmap(self, centre: tuple[float, float] = (0.41, 0.0), size: float = 2.0) -> "HeightmapSurface":
        """The same plane as a 2×2 :class:`HeightmapSurface` over a square of side ``size`` (m) — bilinear
        interpolation and the finite-difference gradient are exact for a plane, so nothing is approximated."""
        x0, y0 = centre[0] - size / 2, centre[1] - size / 2
        X, Y = np.meshgrid([x0, x0 + size], [y0, y0 + size])
        return HeightmapSurface(self.height(np.stack([X, Y], axis=-1)), size, (x0, y0))


@dataclass(frozen=True)
class HeightmapSurface:
    """Bilinearly interpolated height grid ``heights[i, j]`` at ``(x0 + j·res, y0 + i·res)`` (m); outside the grid
    the border value continues."""

    heights: FloatArray
    resolution: float
    origin: tuple[float, float]
    _packed: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        H = np.asarray(self.heights, dtype=float)
        if H.ndim != 2 or min(H.shape) < 2 or not np.all(np.isfinite(H)):
            raise ValueError(f"heights must be a finite 2-D grid of at least 2×2, got shape {H.shape}")
        if not (np.isfinite(self.resolution) and self.resolution > 0):
            raise ValueError(f"resolution must be > 0 m, got {self.resolution}")
        object.__setattr__(self, "heights", H)
        gy, gx = np.gradient(H, self.resolution)
        object.__setattr__(self, "_packed", np.ascontiguousarray(np.stack([H, gx, gy], axis=-1)))

    @property
    def packed(self) -> FloatArray:
        """``(ny, nx, 3)`` grid of ``(h, ∂h/∂x, ∂h/∂y)`` — the array the compiled kernels interpolate."""
        return self._packed

    def _interp(self, xy: FloatArray) -> FloatArray:
        xy = np.asarray(xy, dtype=float)
        flat = np.ascontiguousarray(xy.reshape(-1, 2))
        out = bilinear(self._packed, float(self.origin[0]), float(self.origin[1]), float(self.resolution), flat)
        return out.reshape(xy.shape[:-1] + (3,))

    def height(self, xy: FloatArray) -> FloatArray:
        return self._interp(xy)[..., 0]

    def gradient(self, xy: FloatArray) -> FloatArray:
        return self._interp(xy)[..., 1:]

    def normal(self, xy: FloatArray) -> FloatArray:
        return _normal(self.gradient(xy))

    def signed_distance(self, p: FloatArray) -> FloatArray:
        p = np.asarray(p, dtype=float)
        return (p[..., 2] - self.height(p[..., :2])) * self.normal(p[..., :2])[..., 2]


@jit
def bilinear_point(packed: FloatArray, x0: float, y0: float, res: float, x: float, y: float) -> tuple[float, float, float]:
    """``(h, ∂h/∂x, ∂h/∂y)`` at ``(x, y)`` (m) by bilinear interpolation of ``packed`` (``HeightmapSurface.packed``);
    outside the grid the border values continue."""
    ny, nx = packed.shape[0], packed.shape[1]
    fx = min(max((x - x0) / res, 0.0), nx - 1.000001)
    fy = min(max((y - y0) / res, 0.0), ny - 1.000001)
    j, i = int(math.floor(fx)), int(math.floor(fy))
    tx, ty = fx - j, fy - i
    w00, w01, w10, w11 = (1 - ty) * (1 - tx), (1 - ty) * tx, ty * (1 - tx), ty * tx
    h = w00 * packed[i, j, 0] + w01 * packed[i, j + 1, 0] + w10 * packed[i + 1, j, 0] + w11 * packed[i + 1, j + 1, 0]
    gx = w00 * packed[i, j, 1] + w01 * packed[i, j + 1, 1] + w10 * packed[i + 1, j, 1] + w11 * packed[i + 1, j + 1, 1]
    gy = w00 * packed[i, j, 2] + w01 * packed[i, j + 1, 2] + w10 * packed[i + 1, j, 2] + w11 * packed[i + 1, j + 1, 2]
    return h, gx, gy


@jit
def bilinear(packed: FloatArray, x0: float, y0: float, res: float, xy: FloatArray) -> FloatArray:
    """:func:`bilinear_point` for ``(N, 2)`` points → ``(N, 3)``."""
    out = np.empty((xy.shape[0], 3))
    for k in range(xy.shape[0]):
        out[k, 0], out[k, 1], out[k, 2] = bilinear_point(packed, x0, y0, res, xy[k, 0], xy[k, 1])
    return out


def _normal(grad: FloatArray) -> FloatArray:
    n = np.concatenate([-grad, np.ones(grad.shape[:-1] + (1,))], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def random_heightmap(rng: np.random.Generator, centre: tuple[float, float] = (0.41, 0.0), size: float = 0.4,
                     base: float = 0.30, amplitude: float = 0.02, bumps: int = 6, resolution: float = 0.002) -> HeightmapSurface:
    """A smooth random workpiece: ``base`` plus ``bumps`` Gaussian bumps/dents of height ≤ ``amplitude`` (m) and
    widths 0.04–0.12 m over a square of side ``size`` around ``centre`` (case 2's generated surfaces)."""
    if not (0 < size <= 5 and 0 <= amplitude <= 0.2 and 0 <= bumps <= 100 and 0 < resolution <= size / 4):
        raise ValueError("random_heightmap: need 0 < size ≤ 5 m, 0 ≤ amplitude ≤ 0.2 m, 0 ≤ bumps ≤ 100, "
                         "0 < resolution ≤ size/4")
    n = int(round(size / resolution)) + 1
    x0, y0 = centre[0] - size / 2, centre[1] - size / 2
    xs = x0 + resolution * np.arange(n)
    ys = y0 + resolution * np.arange(n)
    X, Y = np.meshgrid(xs, ys)
    H = np.full(X.shape, base)
    for _ in range(bumps):
        cx, cy = rng.uniform(x0, x0 + size), rng.uniform(y0, y0 + size)
        w = rng.uniform(0.04, 0.12)
        H += rng.uniform(-amplitude, amplitude) * np.exp(-((X - cx) ** 2 + (Y - cy) ** 2) / (2 * w * w))
    return HeightmapSurface(H, resolution, (x0, y0))
