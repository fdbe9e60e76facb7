r"""A small anchor-free object detector in plain PyTorch: objects as points (CenterNet, Zhou et al. 2019).

The network maps an image (resized to ``input_w × input_h``) to three maps at a quarter of that resolution:

* a **heatmap** per class, ``Ŷ ∈ [0, 1]^{C×H/4×W/4}``: a peak at each object's box centre;
* the box **size** ``(w, h)`` (in output cells) and the sub-cell **offset** of the centre, read at the peaks.

Training targets: for an object with centre ``c`` (output cells) and size ``(w, h)``, the class heatmap holds the
Gaussian ``exp(−‖x − ⌊c⌋‖² / 2σ²)`` with ``σ = r/3`` and ``r`` the radius within which a box of that size still
overlaps the true one by IoU ≥ 0.7 (:func:`gaussian_radius`); the loss is the penalty-reduced focal loss on
the heatmap (α = 2, β = 4, normalised by the number of objects) plus L1 on size (weight 0.1) and offset (weight 1)
at the true centres. Decoding: the 3×3 local maxima of the heatmap (max-pooling replaces NMS), the ``max_dets``
highest, each a box ``(c + offset) ± size/2`` scaled back to the image.

Backbone: a compact encoder (a two-convolution stem to stride 4, then residual stages with batch normalisation at
strides 8, 16 and 32) and a decoder that upsamples back to stride 4 with skip connections (a small feature
pyramid), heads sharing one 3×3 convolution; trained
from scratch (no pretrained weights exist offline, and none are needed on synthetic data). Why not torchvision's
detectors: the torchvision wheel that matches the project's CPU build of torch (0.28) cannot load its compiled
operators (``torchvision::nms``) beside it here, and a later torchvision pulls a multi-gigabyte CUDA torch; this
detector needs nothing beyond torch, runs its inference in tens of milliseconds on a CPU core, and its code is ours
(licence: the project's).
"""

from __future__ import annotations

import pickle

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from numpy.typing import NDArray
from torch import nn

STRIDE = 4


@dataclass(frozen=True)
class DetectorConfig:
    classes: tuple[str, ...]
    input_w: int = 384
    input_h: int = 288
    width: int = 32  # channels of the first stage (later stages: 2×, 3×, 4×, 4×)
    max_dets: int = 100

    def __post_init__(self) -> None:
        for name, v in (("input_w", self.input_w), ("input_h", self.input_h)):
            if v % 32 or not 64 <= v <= 2048:
                raise ValueError(f"{name} must be a multiple of 32 in [64, 2048], got {v}")
        if not self.classes:
            raise ValueError("classes must not be empty")


def _conv(c_in: int, c_out: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True))


class _Res(nn.Module):
    def __init__(self, c: int) -> None:
        super().__init__()
        self.a = _conv(c, c)
        self.b = nn.Sequential(nn.Conv2d(c, c, 3, 1, 1, bias=False), nn.BatchNorm2d(c))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(x + self.b(self.a(x)))


class CenterNet(nn.Module):
    """Encoder–decoder with heatmap, size and offset heads (see the module docstring)."""

    def __init__(self, cfg: DetectorConfig) -> None:
        super().__init__()
        self.cfg = cfg
        w = cfg.width
        # a light stem straight to stride 4 (the costly full-resolution layers kept to two plain convolutions),
        # then residual stages at strides 8, 16 and 32
        self.stem = nn.Sequential(_conv(3, w // 2, 2), _conv(w // 2, w, 2))
        ch = [w, 2 * w, 3 * w, 4 * w]  # strides 4, 8, 16, 32
        self.stages = nn.ModuleList([nn.Sequential(_conv(ch[i - 1], ch[i], 2), _Res(ch[i])) for i in (1, 2, 3)])
        d = w + w // 2  # decoder channels
        self.top = nn.Conv2d(ch[3], d, 1)
        self.lat = nn.ModuleList([nn.Conv2d(ch[i], d, 1) for i in (2, 1, 0)])
        self.smooth = nn.ModuleList([_conv(d, d) for _ in range(3)])
        self.shared = _conv(d, d)
        self.heat = nn.Conv2d(d, len(cfg.classes), 1)
        nn.init.constant_(self.heat.bias, -2.19)  # sigmoid(−2.19) = 0.1: CenterNet's prior for the heatmap
        self.size = nn.Conv2d(d, 2, 1)
        self.offset = nn.Conv2d(d, 2, 1)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        f4 = self.stem(x)
        feats = [f4]
        for s in self.stages:
            feats.append(s(feats[-1]))
        y = self.top(feats[3])
        for lat, sm, f in zip(self.lat, self.smooth, (feats[2], feats[1], feats[0])):
            y = sm(F.interpolate(y, size=f.shape[-2:], mode="nearest") + lat(f))
        y = self.shared(y)
        return torch.sigmoid(self.heat(y)).clamp(1e-4, 1 - 1e-4), self.size(y), self.offset(y)


# ------------------------------------------------------------------------------------------------------------------
# targets and loss
# ------------------------------------------------------------------------------------------------------------------
def gaussian_radius(h: float, w: float, min_overlap: float = 0.7) -> float:
    """Largest shift ``r`` (cells) of a box of size ``h × w`` that keeps IoU ≥ ``min_overlap`` with it in each of
    three cases: one corner pair moved diagonally by ``(r, r)``; both corners moved out by ``r``; both moved in by
    ``r``. Each case is a quadratic in ``r``; its admissible root is taken. (CornerNet's and CenterNet's published
    code take the other root of the first and divide the others by 2 instead of 2a, which gives larger radii; we
    use the roots of the stated condition.)"""
    s, p, o = h + w, h * w, min_overlap
    # (w − r)(h − r) ≥ 2o·wh/(1 + o)
    r1 = (s - math.sqrt(max(s * s - 4 * p * (1 - o) / (1 + o), 0.0))) / 2
    # (w + 2r)(h + 2r) ≤ wh/o
    r2 = (-2 * s + math.sqrt(max(4 * s * s - 16 * p * (1 - 1 / o), 0.0))) / 8
    # (w − 2r)(h − 2r) ≥ o·wh
    r3 = (2 * s - math.sqrt(max(4 * s * s - 16 * p * (1 - o), 0.0))) / 8
    return max(0.0, min(r1, r2, r3))


def encode(boxes: NDArray[np.float64], labels: NDArray[np.int64], out_w: int, out_h: int, n_classes: int,
           max_objs: int = 256) -> dict[str, NDArray[Any]]:
    """Training targets of one image: ``boxes`` (N, 4) xyxy in *input* pixels, ``labels`` (N,) class indices
    0..C−1. Returns ``heat`` (C, H, W), ``ind`` (M,) flat centre indices, ``wh`` and ``off`` (M, 2), ``mask`` (M,)."""
    heat = np.zeros((n_classes, out_h, out_w), np.float32)
    ind = np.zeros(max_objs, np.int64)
    wh = np.zeros((max_objs, 2), np.float32)
    off = np.zeros((max_objs, 2), np.float32)
    mask = np.zeros(max_objs, np.float32)
    yy, xx = np.mgrid[0:out_h, 0:out_w]
    k = 0
    for (x0, y0, x1, y1), lab in zip(np.asarray(boxes, float) / STRIDE, labels):
        w, h = x1 - x0, y1 - y0
        if w <= 0 or h <= 0 or k >= max_objs:
            continue
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        ix, iy = min(int(cx), out_w - 1), min(int(cy), out_h - 1)
        r = max(0.0, gaussian_radius(h, w))
        sigma = max((2 * int(r) + 1) / 6, 0.5)
        g = np.exp(-((xx - ix) ** 2 + (yy - iy) ** 2) / (2 * sigma**2)).astype(np.float32)
        np.maximum(heat[int(lab)], g, out=heat[int(lab)])
        ind[k] = iy * out_w + ix
        wh[k] = (w, h)
        off[k] = (cx - ix, cy - iy)
        mask[k] = 1.0
        k += 1
    return {"heat": heat, "ind": ind, "wh": wh, "off": off, "mask": mask}


def focal_loss(pred: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """CenterNet's penalty-reduced pixel-wise focal loss (α = 2, β = 4), normalised by the number of peaks."""
    pos = gt.eq(1).float()
    neg = 1.0 - pos
    pos_loss = torch.log(pred) * (1 - pred) ** 2 * pos
    neg_loss = torch.log(1 - pred) * pred**2 * (1 - gt) ** 4 * neg
    n = pos.sum()
    return -(pos_loss.sum() + neg_loss.sum()) / torch.clamp(n, min=1.0)


def _gather(feat: torch.Tensor, ind: torch.Tensor) -> torch.Tensor:
    b, c = feat.shape[:2]
    f = feat.view(b, c, -1).permute(0, 2, 1)  # B, HW, C
    return f.gather(1, ind.unsqueeze(2).expand(-1, -1, c))


def loss(outputs: tuple[torch.Tensor, torch.Tensor, torch.Tensor], t: dict[str, torch.Tensor],
         wh_weight: float = 0.1, off_weight: float = 1.0) -> tuple[torch.Tensor, dict[str, float]]:
    heat, size, offset = outputs
    l_heat = focal_loss(heat, t["heat"])
    m = t["mask"].unsqueeze(2)
    n = torch.clamp(t["mask"].sum(), min=1.0)
    l_wh = (torch.abs(_gather(size, t["ind"]) - t["wh"]) * m).sum() / n
    l_off = (torch.abs(_gather(offset, t["ind"]) - t["off"]) * m).sum() / n
    total = l_heat + wh_weight * l_wh + off_weight * l_off
    return total, {"heat": float(l_heat.detach()), "wh": float(l_wh.detach()), "off": float(l_off.detach()),
                   "total": float(total.detach())}


# ------------------------------------------------------------------------------------------------------------------
# inference
# ------------------------------------------------------------------------------------------------------------------
def decode(outputs: tuple[torch.Tensor, torch.Tensor, torch.Tensor], max_dets: int = 100,
           min_score: float = 0.01) -> list[NDArray[np.float64]]:
    """Per image an array (K, 6): x0, y0, x1, y1 (input pixels), score, class index."""
    heat, size, offset = outputs
    b, c, h, w = heat.shape
    peaks = heat * (F.max_pool2d(heat, 3, 1, 1) == heat).float()
    scores, idx = peaks.view(b, -1).topk(min(max_dets, c * h * w))
    cls = idx // (h * w)
    pix = idx % (h * w)
    ys, xs = (pix // w).float(), (pix % w).float()
    out = []
    for i in range(b):
        sz = size[i].view(2, -1)[:, pix[i]]
        of = offset[i].view(2, -1)[:, pix[i]]
        cx, cy = xs[i] + of[0], ys[i] + of[1]
        bw, bh = sz[0].clamp(min=0), sz[1].clamp(min=0)
        d = torch.stack([cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2], 1) * STRIDE
        keep = scores[i] >= min_score
        arr = torch.cat([d, scores[i][:, None], cls[i][:, None].float()], 1)[keep]
        out.append(arr.detach().cpu().numpy().astype(np.float64))
    return out


def preprocess(img_bgr: NDArray[np.uint8], cfg: DetectorConfig) -> tuple[torch.Tensor, float, float]:
    """An image (any size, BGR as OpenCV reads it) → the network's input tensor (1, 3, H, W) and the scale factors
    (input pixels per image pixel) along x and y."""
    import cv2

    if img_bgr.ndim != 3 or img_bgr.shape[2] != 3:
        raise ValueError(f"expected an H×W×3 colour image, got shape {img_bgr.shape}")
    h, w = img_bgr.shape[:2]
    x = cv2.resize(img_bgr, (cfg.input_w, cfg.input_h), interpolation=cv2.INTER_AREA)
    t = torch.from_numpy(x[:, :, ::-1].astype(np.float32) / 255.0).permute(2, 0, 1)
    t = (t - 0.45) / 0.25
    return t.unsqueeze(0), cfg.input_w / w, cfg.input_h / h


class Detector:
    """A trained network and its configuration: ``predict(image) → [(x0, y0, x1, y1, score, class), …]`` in the
    image's pixels."""

    def __init__(self, net: CenterNet) -> None:
        self.net = net.eval()
        self.cfg = net.cfg

    @torch.no_grad()
    def predict(self, img_bgr: NDArray[np.uint8], min_score: float = 0.01) -> NDArray[np.float64]:
        x, sx, sy = preprocess(img_bgr, self.cfg)
        d = decode(self.net(x), self.cfg.max_dets, min_score)[0]
        d[:, [0, 2]] /= sx
        d[:, [1, 3]] /= sy
        return d

    def save(self, path: Any) -> None:
        from visuomotor.io import atomic_path

        with atomic_path(path) as tmp:
            torch.save({"config": self.cfg.__dict__, "state": self.net.state_dict()}, tmp)

    @classmethod
    def load(cls, path: Any) -> "Detector":
        from pathlib import Path

        p = Path(path)
        if p.is_dir():
            p = p / "model.pt"
        if not p.is_file():
            raise FileNotFoundError(f"no detector model at {p}")
        try:  # tensors and plain data only: a model file is never executed
            d = torch.load(p, map_location="cpu", weights_only=True)
            cfg = DetectorConfig(**{**d["config"], "classes": tuple(d["config"]["classes"])})
            net = CenterNet(cfg)
            net.load_state_dict(d["state"])
        except (pickle.UnpicklingError, RuntimeError, EOFError, KeyError, TypeError, AttributeError) as exc:
            raise ValueError(f"{p} is not a visuomotor detector model (perception train writes one): {exc}") from exc
        return cls(net)
