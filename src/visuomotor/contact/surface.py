r"""Workpiece surfaces for contact-rich path following (thesis ch. 4): a planar cuboid top (case 1) and
procedurally generated height fields (case 2).

Both are height fields ``z = h(x, y)`` in the world frame (m) with the outward normal
``n = (−∂h/∂x, −∂h/∂y, 1)/‖·‖``. The signed distance of a point ``p`` used by the contact model is the vertical
gap scaled by the normal's z component, ``φ(p) = (p_z − h(p_x, p_y))·n_z`` — exact for a plane and first-order
accurate for smooth height fields (the bumps here have curvature radii ≫ the millimetre penetrations).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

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


@dataclass(frozen=True)
class HeightmapSurface:
    """Bilinearly interpolated height grid ``heights[i, j]`` at ``(x0 + j·res, y0 + i·res)`` (m); outside the grid
    the border value continues."""

    heights: FloatArray
    resolution: float
    origin: tuple[float, float]
    _grad: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        H = np.asarray(self.heights, dtype=float)
        if H.ndim != 2 or min(H.shape) < 2 or not np.all(np.isfinite(H)):
            raise ValueError(f"heights must be a finite 2-D grid of at least 2×2, got shape {H.shape}")
        if not (np.isfinite(self.resolution) and self.resolution > 0):
            raise ValueError(f"resolution must be > 0 m, got {self.resolution}")
        object.__setattr__(self, "heights", H)
        gy, gx = np.gradient(H, self.resolution)
        object.__setattr__(self, "_grad", np.stack([gx, gy], axis=-1))

    def _interp(self, grid: FloatArray, xy: FloatArray) -> FloatArray:
        xy = np.asarray(xy, dtype=float)
        ny, nx = self.heights.shape
        fx = np.clip((xy[..., 0] - self.origin[0]) / self.resolution, 0.0, nx - 1.000001)
        fy = np.clip((xy[..., 1] - self.origin[1]) / self.resolution, 0.0, ny - 1.000001)
        j, i = np.floor(fx).astype(int), np.floor(fy).astype(int)
        tx, ty = fx - j, fy - i
        if grid.ndim == 3:
            tx, ty = tx[..., None], ty[..., None]
        return ((1 - ty) * ((1 - tx) * grid[i, j] + tx * grid[i, j + 1])
                + ty * ((1 - tx) * grid[i + 1, j] + tx * grid[i + 1, j + 1]))

    def height(self, xy: FloatArray) -> FloatArray:
        return self._interp(self.heights, xy)

    def gradient(self, xy: FloatArray) -> FloatArray:
        return self._interp(self._grad, xy)

    def normal(self, xy: FloatArray) -> FloatArray:
        return _normal(self.gradient(xy))

    def signed_distance(self, p: FloatArray) -> FloatArray:
        p = np.asarray(p, dtype=float)
        return (p[..., 2] - self.height(p[..., :2])) * self.normal(p[..., :2])[..., 2]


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
