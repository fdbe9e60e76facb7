r"""A model-based edge tracker in the ViSP manner: moving edges along the projected model edges and a robust
virtual-visual-servoing pose update.

The model is a set of boxes (a pack component's geometry, in its own frame ``o``). Each frame, from the previous
pose ``cMo``:

1. **Visible edges.** A box face is visible when the angle between its outward normal and the ray to the camera is
   below ``angle_appear`` (65°; once visible it stays so up to ``angle_disappear``, 75°); an edge is visible when
   one of its two faces is.
2. **Moving-edge sites.** Points are sampled every ``sample_step`` px along each visible projected edge (at most
   ``ntotal_sample`` in all), each with the 3D point it came from and the edge's image normal ``n``.
3. **Search.** Along ``n``, within ±``range`` px of the site, the image's contrast across the edge is measured at
   every pixel with an oriented step mask: the mean grey level over ``mask_size`` px on one side minus that on the
   other (bilinear samples). The site moves to the strongest response above ``threshold`` (grey levels); from the
   second frame on a site keeps only candidates of the same polarity whose contrast is within
   ``[1 − mu1, 1 + mu2]`` of the contrast it had (ViSP's contrast continuity). Sites with no candidate are
   suppressed for this frame.
4. **Pose.** Each found site ``x_i`` (normalised coordinates) gives the point-to-line residual
   ``e_i = n_iᵀ (x_i − π(cMo · X_i))``, whose interaction with the camera twist is ``−n_iᵀ L_x(X_i)`` (``L_x`` the
   point's interaction matrix at its depth): the site may slide along the edge, only its normal distance counts.
   Iteratively reweighted least squares with Tukey's biweight (``c = 4.6851 σ̂``, ``σ̂ = 1.4826 · MAD``, at least
   ``min_sigma_px``) gives the twist ``v = −λ (W J)⁺ W e`` and ``cMo ← exp(v)⁻¹ · cMo`` (virtual visual servoing,
   ViSP's ``vpMbEdgeTracker``), until the update is below ``1e-6`` or ``max_iter``.

Track quality: the fraction of sites found and the weighted residual; a frame with fewer than ``min_found`` of
the sites found, or a residual above ``max_residual_px``, is a loss of track (the pose is then not updated).

Parameters follow ViSP's ``vpMe`` defaults for 640×480 (``mask_size`` 3, ``range`` 10, ``sample_step`` 3,
``ntotal_sample`` 800, ``mu1`` = ``mu2`` = 0.5). ViSP's ``threshold`` (2000) is in the units of its convolution
masks; ours is a grey-level contrast (default 12).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from visuomotor.features import point_interaction
from visuomotor.spatial import exp_map, inverse

FloatArray = NDArray[np.float64]

# the 12 edges of a box as pairs of corner indices (corners ordered by the signs of x, y, z: bit 0 → x, …)
BOX_EDGES = [(0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5), (2, 6), (3, 7)]
# the two faces (axis, sign) each edge lies on
_FACES = [((a, sa), (b, sb)) for a, sa, b, sb in
          [(1, -1, 2, -1), (1, 1, 2, -1), (1, -1, 2, 1), (1, 1, 2, 1), (0, -1, 2, -1), (0, 1, 2, -1),
           (0, -1, 2, 1), (0, 1, 2, 1), (0, -1, 1, -1), (0, 1, 1, -1), (0, -1, 1, 1), (0, 1, 1, 1)]]


class TrackerConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    mask_size: int = Field(3, ge=1, le=15)
    range_px: int = Field(10, ge=1, le=100)
    threshold: float = Field(12.0, gt=0, le=255)
    mu1: float = Field(0.5, ge=0, le=1)
    mu2: float = Field(0.5, ge=0, le=10)
    sample_step: float = Field(3.0, gt=0.5, le=100)
    ntotal_sample: int = Field(800, ge=10, le=100_000)
    strip: int = Field(2, ge=0, le=50)  # image border (px) where no site is kept
    angle_appear_deg: float = Field(65.0, gt=0, lt=90)
    angle_disappear_deg: float = Field(75.0, gt=0, lt=90)
    gain: float = Field(1.0, gt=0, le=2)  # ViSP's lambda
    max_iter: int = Field(30, ge=1, le=500)
    min_sigma_px: float = Field(0.5, gt=0, le=10)
    min_found: float = Field(0.3, ge=0, le=1)
    max_residual_px: float = Field(3.0, gt=0, le=100)
    mode: Literal["edge", "klt", "hybrid"] = "edge"
    klt_max_features: int = Field(400, ge=10, le=100_000)
    klt_quality: float = Field(0.01, gt=0, le=1)
    klt_min_distance: float = Field(8.0, ge=1, le=100)
    klt_window: int = Field(21, ge=3, le=101)
    klt_pyramid_levels: int = Field(3, ge=0, le=8)
    klt_fb_px: float = Field(0.5, gt=0, le=10)  # forward–backward consistency
    klt_mask_border: int = Field(5, ge=0, le=50)
    klt_min_points: int = Field(30, ge=6, le=10_000)  # below this many the points are seeded again


@dataclass(frozen=True)
class BoxModel:
    """Boxes in the object frame: centres ``c`` (N, 3), rotations ``R`` (N, 3, 3; columns = box axes), full sizes
    ``size`` (N, 3)."""

    c: FloatArray
    R: FloatArray
    size: FloatArray

    @classmethod
    def box(cls, size: tuple[float, float, float] | FloatArray) -> "BoxModel":
        return cls(np.zeros((1, 3)), np.eye(3)[None], np.asarray(size, float).reshape(1, 3))

    @classmethod
    def of_component(cls, pack: Any, cid: str) -> "BoxModel":
        """The boxes of a pack component in its own frame (``pMo`` of the component)."""
        c = pack.components[cid]
        oMp = inverse(c.pMo())
        cs, Rs, ss = [], [], []
        for b in c.boxes:
            cs.append(oMp[:3, :3] @ b.center + oMp[:3, 3])
            Rs.append(oMp[:3, :3] @ b.R)
            ss.append(np.asarray(b.size, float))
        return cls(np.array(cs), np.array(Rs), np.array(ss))

    def corners(self, k: int) -> FloatArray:
        signs = np.array([[(i >> 0) & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], float) * 2 - 1
        return self.c[k] + (signs * (self.size[k] / 2)) @ self.R[k].T


def _bilinear(img: NDArray[np.float32], u: FloatArray, v: FloatArray) -> FloatArray:
    h, w = img.shape
    u = np.clip(u, 0, w - 1.001)
    v = np.clip(v, 0, h - 1.001)
    u0, v0 = np.floor(u).astype(int), np.floor(v).astype(int)
    du, dv = u - u0, v - v0
    return ((1 - du) * (1 - dv) * img[v0, u0] + du * (1 - dv) * img[v0, u0 + 1]
            + (1 - du) * dv * img[v0 + 1, u0] + du * dv * img[v0 + 1, u0 + 1])


@dataclass
class TrackResult:
    cMo: FloatArray
    ok: bool
    sites: int
    found: int
    residual_px: float
    iterations: int


@dataclass
class EdgeTracker:
    """The tracker of the module docstring for one object (``model``) seen by a camera with intrinsics ``K``."""

    model: BoxModel
    K: FloatArray
    config: TrackerConfig = field(default_factory=TrackerConfig)
    cMo: FloatArray | None = None
    _visible: dict[tuple[int, int, int], bool] = field(default_factory=dict)
    _contrast: dict[tuple[int, int, int], float] = field(default_factory=dict)
    _prev_grey: NDArray[np.uint8] | None = None
    _klt_X: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    _klt_uv: NDArray[np.float32] = field(default_factory=lambda: np.zeros((0, 2), np.float32))

    def init(self, cMo: FloatArray) -> None:
        self.cMo = np.asarray(cMo, float).copy()
        self._visible.clear()
        self._contrast.clear()
        self._prev_grey = None
        self._klt_X = np.zeros((0, 3))
        self._klt_uv = np.zeros((0, 2), np.float32)

    # ----------------------------------------------------------------------------------------- geometry
    def _visible_faces(self, cMo: FloatArray) -> dict[tuple[int, int, int], bool]:
        """Visibility of every face (box, axis, sign) with the appear/disappear hysteresis."""
        m = self.model
        cam_o = inverse(cMo)[:3, 3]
        cos_appear = math.cos(math.radians(self.config.angle_appear_deg))
        cos_disappear = math.cos(math.radians(self.config.angle_disappear_deg))
        out: dict[tuple[int, int, int], bool] = {}
        for k in range(len(m.c)):
            for axis in range(3):
                for sign in (-1, 1):
                    n_o = sign * m.R[k][:, axis]
                    ray = cam_o - (m.c[k] + n_o * m.size[k][axis] / 2)
                    cosang = float(n_o @ ray) / max(float(np.sqrt(ray @ ray)), 1e-12)
                    key = (k, axis, sign)
                    vis = cosang > (cos_disappear if self._visible.get(key) else cos_appear)
                    self._visible[key] = out[key] = vis
        return out

    def sites(self, cMo: FloatArray, width: int, height: int) -> tuple[FloatArray, FloatArray, list[tuple[int, int, int]]]:
        """Sample points of the visible edges: 3D points (object frame, (S, 3)), image normals ((S, 2), unit, in
        pixels) and their keys (box, edge, index along it)."""
        cfg, m, K = self.config, self.model, self.K
        faces = self._visible_faces(cMo)
        pts, normals, keys = [], [], []
        segs = []
        for k in range(len(m.c)):
            C = m.corners(k)
            for e, ((fa, sa), (fb, sb)) in enumerate(_FACES):
                if not (faces[(k, fa, sa)] or faces[(k, fb, sb)]):
                    continue
                A, B = C[BOX_EDGES[e][0]], C[BOX_EDGES[e][1]]
                a_c, b_c = cMo[:3, :3] @ A + cMo[:3, 3], cMo[:3, :3] @ B + cMo[:3, 3]
                if a_c[2] <= 0.01 or b_c[2] <= 0.01:
                    continue
                pa, pb = (K @ (a_c / a_c[2]))[:2], (K @ (b_c / b_c[2]))[:2]
                length = float(np.linalg.norm(pb - pa))
                if length < 2 * cfg.sample_step:
                    continue
                segs.append((k, e, A, B, pa, pb, length))
        total = sum(s[-1] for s in segs)
        step = max(cfg.sample_step, total / cfg.ntotal_sample) if total else cfg.sample_step
        for k, e, A, B, pa, pb, length in segs:
            d = (pb - pa) / length
            n = np.array([-d[1], d[0]])
            count = int(length // step)
            if count < 2:
                continue
            i = np.arange(1, count)
            sfrac = i / count
            p = pa + sfrac[:, None] * (pb - pa)
            inside = ((p[:, 0] >= cfg.strip) & (p[:, 0] < width - cfg.strip) & (p[:, 1] >= cfg.strip)
                      & (p[:, 1] < height - cfg.strip))
            # the 3D point at the same fraction (the projection is not affine, but at a site's scale the
            # difference is far below a pixel; the residual uses the 3D point's own projection anyway)
            pts.append(A + sfrac[inside, None] * (B - A))
            normals.append(np.repeat(n[None], int(inside.sum()), axis=0))
            keys += [(k, e, int(x)) for x in i[inside]]
        if not pts:
            return np.zeros((0, 3)), np.zeros((0, 2)), []
        return np.concatenate(pts), np.concatenate(normals), keys

    def _project(self, cMo: FloatArray, P_o: FloatArray) -> tuple[FloatArray, FloatArray]:
        P = P_o @ cMo[:3, :3].T + cMo[:3, 3]
        uv = P[:, :2] / P[:, 2:3] * np.array([self.K[0, 0], self.K[1, 1]]) + self.K[:2, 2]
        return uv, P

    # ------------------------------------------------------------------------------------------ search
    def _search(self, img: NDArray[np.float32], uv: FloatArray, n: FloatArray,
                keys: list[tuple[int, int, int]]) -> tuple[FloatArray, NDArray[np.bool_]]:
        cfg = self.config
        r = np.arange(-cfg.range_px, cfg.range_px + 1, dtype=float)
        h = np.arange(1, cfg.mask_size + 1, dtype=float)
        # contrast at each candidate t: mean over the mask on the +n side minus the −n side
        base = uv[:, None, :] + r[None, :, None] * n[:, None, :]  # S, R, 2
        plus = base[:, :, None, :] + h[None, None, :, None] * n[:, None, None, :]
        minus = base[:, :, None, :] - h[None, None, :, None] * n[:, None, None, :]
        ip = _bilinear(img, plus[..., 0], plus[..., 1]).mean(axis=2)
        im = _bilinear(img, minus[..., 0], minus[..., 1]).mean(axis=2)
        c = ip - im  # S, R
        prev = np.array([self._contrast.get(k, np.nan) for k in keys])
        have = np.isfinite(prev)
        ratio = c / np.where(have, prev, 1.0)[:, None]
        cont = (ratio >= 1 - cfg.mu1) & (ratio <= 1 + cfg.mu2)
        ok = (np.abs(c) >= cfg.threshold) & np.where(have[:, None], cont, True)
        score = np.where(ok, np.abs(c), -np.inf)
        j = np.argmax(score, axis=1)
        found = ok[np.arange(len(uv)), j]
        best = np.where(found, r[j], 0.0)
        for i in np.nonzero(found)[0]:
            self._contrast[keys[i]] = float(c[i, j[i]])
        return uv + best[:, None] * n, found

    # ---------------------------------------------------------------------------------------------- KLT
    def _face_labels(self, cMo: FloatArray, w: int, h: int) -> tuple[NDArray[np.int32], list[tuple[FloatArray, float]]]:
        """Label image of the visible faces (−1: none; drawn far to near) and each face's plane in the camera
        frame (normal n, offset d with n·X = d)."""
        import cv2

        m = self.model
        faces = self._visible_faces(cMo)
        labels = np.full((h, w), -1, np.int32)
        planes: list[tuple[FloatArray, float]] = []
        polys = []
        for k in range(len(m.c)):
            C = m.corners(k)
            for axis in range(3):
                for sign in (-1, 1):
                    if not faces[(k, axis, sign)]:
                        continue
                    sel = [i for i in range(8) if ((i >> axis) & 1) == (sign > 0)]
                    P = C[sel] @ cMo[:3, :3].T + cMo[:3, 3]
                    if (P[:, 2] <= 0.01).any():
                        continue
                    uv = P[:, :2] / P[:, 2:3] * np.array([self.K[0, 0], self.K[1, 1]]) + self.K[:2, 2]
                    hull = cv2.convexHull(uv.astype(np.float32)).astype(np.int32)
                    n_c = cMo[:3, :3] @ (sign * m.R[k][:, axis])
                    polys.append((float(P[:, 2].mean()), hull, n_c, float(n_c @ P[0])))
        for z, hull, n_c, d in sorted(polys, key=lambda q: -q[0]):
            planes.append((n_c, d))
            cv2.fillConvexPoly(labels, hull, len(planes) - 1)
        return labels, planes

    def _seed_klt(self, grey: NDArray[np.uint8], cMo: FloatArray) -> None:
        import cv2

        cfg = self.config
        h, w = grey.shape
        labels, planes = self._face_labels(cMo, w, h)
        mask = (labels >= 0).astype(np.uint8) * 255
        if cfg.klt_mask_border:
            mask = cv2.erode(mask, np.ones((2 * cfg.klt_mask_border + 1,) * 2, np.uint8))
        pts = cv2.goodFeaturesToTrack(grey, cfg.klt_max_features, cfg.klt_quality, cfg.klt_min_distance, mask=mask)
        self._klt_X = np.zeros((0, 3))
        self._klt_uv = np.zeros((0, 2), np.float32)
        if pts is None:
            return
        uv = pts.reshape(-1, 2)
        Kinv = np.linalg.inv(self.K)
        oMc = inverse(cMo)
        X, keep = [], []
        for i, (u, v) in enumerate(uv):
            lab = labels[int(round(v)), int(round(u))] if 0 <= int(round(v)) < h and 0 <= int(round(u)) < w else -1
            if lab < 0:
                continue
            n_c, d = planes[lab]
            ray = Kinv @ np.array([u, v, 1.0])
            den = float(n_c @ ray)
            if abs(den) < 1e-9:
                continue
            Xc = ray * (d / den)  # the ray meets the face's plane
            X.append(oMc[:3, :3] @ Xc + oMc[:3, 3])
            keep.append(i)
        self._klt_X = np.array(X).reshape(-1, 3)
        self._klt_uv = uv[keep].astype(np.float32)

    def _track_klt(self, grey: NDArray[np.uint8]) -> tuple[FloatArray, FloatArray, NDArray[np.int64]]:
        """Points of the previous frame followed into ``grey`` (pyramidal Lucas–Kanade, forward–backward check):
        their 3D points, the measured pixels and their indices in the tracked set."""
        import cv2

        cfg = self.config
        if self._prev_grey is None or len(self._klt_uv) == 0:
            return np.zeros((0, 3)), np.zeros((0, 2)), np.zeros(0, np.int64)
        lk = {"winSize": (cfg.klt_window, cfg.klt_window), "maxLevel": cfg.klt_pyramid_levels}
        p0 = self._klt_uv.reshape(-1, 1, 2)
        p1, st1, _ = cv2.calcOpticalFlowPyrLK(self._prev_grey, grey, p0, None, **lk)
        p0b, st2, _ = cv2.calcOpticalFlowPyrLK(grey, self._prev_grey, p1, None, **lk)
        fb = np.linalg.norm((p0 - p0b).reshape(-1, 2), axis=1)
        good = (st1.ravel() == 1) & (st2.ravel() == 1) & (fb < cfg.klt_fb_px)
        idx = np.nonzero(good)[0]
        return self._klt_X[idx], p1.reshape(-1, 2)[idx].astype(float), idx

    # -------------------------------------------------------------------------------------------- track
    def track(self, image: NDArray[Any], cMo: FloatArray | None = None) -> TrackResult:
        """One frame (a grey image, or an RGB one: converted with OpenCV's weights): the edge search and/or the
        KLT points followed from the previous frame (``mode``), then the robust pose update over all residuals.
        ``ok`` is False on a loss of track (the pose is then kept)."""
        import cv2

        if cMo is not None:
            self.cMo = np.asarray(cMo, float).copy()
        if self.cMo is None:
            raise ValueError("the tracker has no pose: call init(cMo) first")
        grey8 = image if image.ndim == 2 else cv2.cvtColor(np.ascontiguousarray(image[..., :3]), cv2.COLOR_RGB2GRAY)
        grey8 = np.ascontiguousarray(grey8, dtype=np.uint8)
        img = grey8.astype(np.float32)
        h, w = img.shape
        cfg = self.config
        fx, fy, cx, cy = self.K[0, 0], self.K[1, 1], self.K[0, 2], self.K[1, 2]
        scale = float(np.sqrt(fx * fy))  # normalised → pixel distance
        use_edges, use_klt = cfg.mode in ("edge", "hybrid"), cfg.mode in ("klt", "hybrid")
        P_e, x_e, n_e = np.zeros((0, 3)), np.zeros((0, 2)), np.zeros((0, 2))
        sites = found_n = 0
        if use_edges:
            P_o, n_img, keys = self.sites(self.cMo, w, h)
            sites = len(P_o)
            if len(P_o) >= 6:
                uv0, _ = self._project(self.cMo, P_o)
                meas, found = self._search(img, uv0, n_img, keys)
                found_n = int(found.sum())
                P_e, n_img, meas = P_o[found], n_img[found], meas[found]
                x_e = np.column_stack([(meas[:, 0] - cx) / fx, (meas[:, 1] - cy) / fy])
                n_e = n_img * np.array([fx, fy])  # the normal in normalised coordinates
                n_e /= np.maximum(np.linalg.norm(n_e, axis=1, keepdims=True), 1e-12)
            if found_n < max(6, cfg.min_found * max(sites, 1)) and not use_klt:
                return TrackResult(self.cMo.copy(), False, sites, found_n, float("inf"), 0)
        P_k, uv_k, idx_k = (self._track_klt(grey8) if use_klt else (np.zeros((0, 3)), np.zeros((0, 2)), None))
        x_k = np.column_stack([(uv_k[:, 0] - cx) / fx, (uv_k[:, 1] - cy) / fy]) if len(uv_k) else np.zeros((0, 2))
        if use_klt and len(P_k) < 6 and found_n < 6:
            if self._prev_grey is None or len(self._klt_uv) == 0:  # first frame of KLT: seed at the given pose
                self._seed_klt(grey8, self.cMo)
                self._prev_grey = grey8
                if not use_edges:
                    return TrackResult(self.cMo.copy(), len(self._klt_X) >= 6, len(self._klt_X),
                                       len(self._klt_X), 0.0, 0)
            return TrackResult(self.cMo.copy(), False, sites + len(self._klt_uv), found_n + len(P_k),
                               float("inf"), 0)
        cMo_k = self.cMo.copy()
        it, res_px = 0, float("inf")
        n1 = len(P_e)
        wts = np.ones(n1 + 2 * len(P_k))
        for it in range(1, cfg.max_iter + 1):
            es, Js = [], []
            if n1:
                P = P_e @ cMo_k[:3, :3].T + cMo_k[:3, 3]
                x = P[:, :2] / P[:, 2:3]
                es.append(np.sum(n_e * (x_e - x), axis=1))
                L = point_interaction(x, P[:, 2]).reshape(-1, 2, 6)
                Js.append(-np.einsum("ni,nij->nj", n_e, L))
            if len(P_k):
                P = P_k @ cMo_k[:3, :3].T + cMo_k[:3, 3]
                x = P[:, :2] / P[:, 2:3]
                es.append((x_k - x).ravel())
                Js.append(-point_interaction(x, P[:, 2]))
            e, J = np.concatenate(es), np.concatenate(Js)
            med = np.median(e)
            sigma = max(1.4826 * np.median(np.abs(e - med)), cfg.min_sigma_px / scale)
            u = e / (4.6851 * sigma)
            wts = np.where(np.abs(u) < 1, (1 - u * u) ** 2, 0.0)
            sw = np.sqrt(wts)
            v = -cfg.gain * np.linalg.lstsq(J * sw[:, None], e * sw, rcond=None)[0]
            cMo_k = inverse(exp_map(v, 1.0)) @ cMo_k
            res_px = float(np.sqrt(np.sum(wts * e * e) / max(np.sum(wts), 1e-9))) * scale
            if np.linalg.norm(v) < 1e-6:
                break
        ok = res_px <= cfg.max_residual_px and bool(np.isfinite(cMo_k).all())
        if use_klt:
            if ok and idx_k is not None and len(idx_k):
                inlier = (wts[n1::2] > 0) & (wts[n1 + 1::2] > 0)
                self._klt_X = P_k[inlier]
                self._klt_uv = uv_k[inlier].astype(np.float32)
            if ok and len(self._klt_X) < cfg.klt_min_points:
                self._seed_klt(grey8, cMo_k)
            self._prev_grey = grey8
        if ok:
            self.cMo = cMo_k
        return TrackResult(self.cMo.copy(), ok, sites + (len(idx_k) if idx_k is not None else 0),
                           found_n + len(P_k), res_px, it)


def coarse_pose_from_box(box_xyxy: FloatArray, model: BoxModel, K: FloatArray, cRo: FloatArray) -> FloatArray:
    """A coarse ``cMo`` from a detection box and the model: the orientation ``cRo`` is a prior (the cell knows
    roughly how a part lies and where its camera looks); the depth is the one at which the model's projected
    extent matches the box's diagonal, and the position puts the model's projected centre at the box centre."""
    b = np.asarray(box_xyxy, float)
    pts = np.concatenate([model.corners(k) for k in range(len(model.c))])
    centre_o = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    uc, vc = (b[0] + b[2]) / 2, (b[1] + b[3]) / 2
    ray = np.array([(uc - cx) / fx, (vc - cy) / fy, 1.0])
    diag_box = float(np.hypot(b[2] - b[0], b[3] - b[1]))
    Z = 1.0
    for _ in range(4):  # projection scales as 1/Z: a few fixed-point steps settle the perspective effects
        cMo = np.eye(4)
        cMo[:3, :3] = cRo
        cMo[:3, 3] = ray * Z - cRo @ centre_o
        P = pts @ cRo.T + cMo[:3, 3]
        if (P[:, 2] <= 0).any():
            Z *= 2
            continue
        uv = P[:, :2] / P[:, 2:3] * np.array([fx, fy])
        diag = float(np.hypot(*(uv.max(axis=0) - uv.min(axis=0))))
        Z *= diag / max(diag_box, 1e-6)
    cMo = np.eye(4)
    cMo[:3, :3] = cRo
    cMo[:3, 3] = ray * Z - cRo @ centre_o
    return cMo


def init_from_box(tracker: "EdgeTracker", image: NDArray[Any], box_xyxy: FloatArray, cRo_true: FloatArray,
                  prior_error_rad: float, rng: np.random.Generator) -> TrackResult:
    """Initialisation without clicks: the orientation prior is ``cRo_true`` turned by ``prior_error_rad`` about a
    random axis (how well the cell knows how a part lies), then :func:`coarse_pose_from_box` and :func:`refine`."""
    from visuomotor.spatial import rotation_from_thetau

    a = rng.normal(size=3)
    cRo = cRo_true @ rotation_from_thetau(a / np.linalg.norm(a) * prior_error_rad)
    return refine(tracker, image, coarse_pose_from_box(box_xyxy, tracker.model, tracker.K, cRo))


def refine(tracker: "EdgeTracker", image: NDArray[Any], cMo: FloatArray, ranges: tuple[int, ...] = (40, 25, 15, 10),
           rounds: int = 3) -> TrackResult:
    """Initialise ``tracker`` at a coarse ``cMo`` and refine it on one image: rounds of edge search + pose update
    with a search range shrinking from wide (the coarse pose may be centimetres off) to the tracker's own. The
    refinement always uses the edges — KLT points only follow relative motion, so they are seeded afterwards, at
    the refined pose (in ``klt`` and ``hybrid`` modes)."""
    tracker.init(cMo)
    keep = tracker.config
    try:
        for r in ranges:
            tracker.config = keep.model_copy(update={"range_px": r, "min_found": min(keep.min_found, 0.2),
                                                     "max_residual_px": max(keep.max_residual_px, 6.0),
                                                     "mode": "edge"})
            for _ in range(rounds):
                tracker._contrast.clear()  # no contrast continuity while the pose is still coarse
                tracker.track(image)
        tracker.config = keep.model_copy(update={"mode": "edge"})
        tracker._contrast.clear()
        final = tracker.track(image)
    finally:
        tracker.config = keep
    if final.ok and keep.mode != "edge":
        pose = tracker.cMo
        contrast = dict(tracker._contrast)
        tracker.init(pose)
        tracker._contrast.update(contrast)
        seeded = tracker.track(image)  # seeds the KLT points at the refined pose
        return TrackResult(tracker.cMo.copy(), seeded.ok, final.sites, final.found, final.residual_px,
                           final.iterations)
    return final
