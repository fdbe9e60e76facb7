"""Training and evaluation of the detector (:mod:`visuomotor.perception.detector`) on a COCO dataset written by
:mod:`visuomotor.perception.dataset`.

``train`` runs AdamW with a cosine learning-rate schedule over ``epochs``, with horizontal flips and brightness /
contrast jitter; after every epoch it writes ``MODEL/checkpoint.pt`` (network, optimiser, schedule, random states)
and ``MODEL/model.pt`` atomically, and appends the epoch's losses to ``MODEL/train_log.jsonl``; a rerun with
``resume`` continues from the checkpoint. ``evaluate`` runs the detector over a split and scores it with pycocotools
(:func:`~visuomotor.perception.metrics.coco_eval`), adds a confusion matrix (detections matched to ground truth at
IoU ≥ 0.5 whatever their class) and the inference time per frame.
"""

from __future__ import annotations

import pickle

import json
import math
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
from pydantic import BaseModel, ConfigDict, Field

from visuomotor.io import atomic_path, write_json_atomic
from visuomotor.perception.classes import CATEGORY_ID, CLASSES
from visuomotor.perception.dataset import DatasetError, load_coco
from visuomotor.perception.detector import STRIDE, CenterNet, Detector, DetectorConfig, encode, loss, preprocess


class TrainConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    epochs: int = Field(30, ge=1, le=1000)
    batch: int = Field(8, ge=1, le=256)
    lr: float = Field(2e-3, gt=0, le=1)
    weight_decay: float = Field(1e-4, ge=0, le=1)
    input_w: int = 384
    input_h: int = 288
    width: int = Field(32, ge=8, le=256)
    seed: int = 0
    threads: int | None = None  # torch threads (default: torch's choice)
    max_images: int | None = Field(None, ge=1)  # train on the first N images only (tests, quick runs)


class CocoImages(torch.utils.data.Dataset):  # type: ignore[type-arg]
    """Images and targets of one split, resized to the detector's input."""

    def __init__(self, root: Path, split: str, cfg: DetectorConfig, augment: bool, max_images: int | None = None,
                 seed: int = 0) -> None:
        self.root, self.cfg, self.augment = root, cfg, augment
        d = load_coco(root / "annotations" / f"{split}.json")
        self.coco = d
        self.images = sorted(d["images"], key=lambda im: im["id"])[:max_images]
        by: dict[int, list[dict[str, Any]]] = {}
        for a in d["annotations"]:
            by.setdefault(a["image_id"], []).append(a)
        self.anns = by
        names = {c["id"]: c["name"] for c in d["categories"]}
        self.label = {cid: cfg.classes.index(n) for cid, n in names.items() if n in cfg.classes}
        self.rng = np.random.default_rng(seed)

    def __len__(self) -> int:
        return len(self.images)

    def read(self, im: dict[str, Any]) -> np.ndarray:
        import cv2

        p = self.root / im["file_name"]
        img = cv2.imread(str(p))
        if img is None:
            raise DatasetError(f"cannot read image {p}")
        if img.shape[:2] != (im["height"], im["width"]):
            raise DatasetError(f"{p} is {img.shape[1]}×{img.shape[0]} but its annotation says "
                               f"{im['width']}×{im['height']} (wrong image size)")
        return img

    def __getitem__(self, i: int) -> dict[str, Any]:
        im = self.images[i]
        img = self.read(im)
        x, sx, sy = preprocess(img, self.cfg)
        x = x[0]
        boxes, labels = [], []
        for a in self.anns.get(im["id"], []):
            if a["category_id"] not in self.label:
                continue
            bx, by_, bw, bh = a["bbox"]
            boxes.append([bx * sx, by_ * sy, (bx + bw) * sx, (by_ + bh) * sy])
            labels.append(self.label[a["category_id"]])
        b = np.array(boxes, float).reshape(-1, 4)
        if self.augment:
            if self.rng.uniform() < 0.5:
                x = torch.flip(x, dims=[2])
                b[:, [0, 2]] = self.cfg.input_w - b[:, [2, 0]]
            x = x * float(self.rng.uniform(0.75, 1.25)) + float(self.rng.normal(0.0, 0.2))
        t = encode(b, np.array(labels, np.int64), self.cfg.input_w // STRIDE, self.cfg.input_h // STRIDE,
                   len(self.cfg.classes))
        return {"x": x, **{k: torch.from_numpy(v) for k, v in t.items()}}


def _collate(items: list[dict[str, Any]]) -> dict[str, torch.Tensor]:
    return {k: torch.stack([it[k] for it in items]) for k in items[0]}


def train(data: str | Path, out: str | Path, cfg: TrainConfig, resume: bool = True, progress: bool | None = None,
          log: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Train a detector on ``data``'s train split into ``out`` (see the module docstring); returns a summary."""
    from tqdm import tqdm

    data, out = Path(data), Path(out)
    say = log or (lambda m: print(m, flush=True))
    tty = sys.stderr.isatty() if progress is None else progress
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    dcfg = DetectorConfig(classes=CLASSES, input_w=cfg.input_w, input_h=cfg.input_h, width=cfg.width)
    ds = CocoImages(data, "train", dcfg, augment=True, max_images=cfg.max_images, seed=cfg.seed)
    if len(ds) == 0:
        raise DatasetError(f"{data} has no training images")
    torch.manual_seed(cfg.seed)
    net = CenterNet(dcfg)
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    steps_per_epoch = math.ceil(len(ds) / cfg.batch)
    total = cfg.epochs * steps_per_epoch
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: min(1.0, (s + 1) / max(1, min(200, total // 10))) * 0.5 * (1 + math.cos(math.pi * s / total)))
    out.mkdir(parents=True, exist_ok=True)
    ck = out / "checkpoint.pt"
    start = 0
    if resume and ck.is_file():
        try:
            st = torch.load(ck, map_location="cpu", weights_only=True)
        except (pickle.UnpicklingError, RuntimeError, EOFError) as exc:
            raise ValueError(f"{ck} is not a training checkpoint (delete it or use --no-resume): {exc}") from exc
        if not isinstance(st, dict) or st.get("train_config") != cfg.model_dump() or st.get("data") != str(data.resolve()):
            raise ValueError(f"{ck} was written by another training configuration or dataset; use another --out "
                             "or --no-resume")
        net.load_state_dict(st["net"])
        opt.load_state_dict(st["opt"])
        sched.load_state_dict(st["sched"])
        torch.set_rng_state(st["torch_rng"])
        start = int(st["epoch"])
        say(f"resuming from epoch {start} of {cfg.epochs} ({ck})")
    gen = torch.Generator().manual_seed(cfg.seed)
    t0 = time.perf_counter()
    history = []
    for epoch in range(start, cfg.epochs):
        ds.rng = np.random.default_rng([cfg.seed, epoch])
        gen.manual_seed(cfg.seed * 100003 + epoch)
        loader = torch.utils.data.DataLoader(ds, batch_size=cfg.batch, shuffle=True, collate_fn=_collate,
                                             generator=gen, num_workers=0)
        net.train()
        sums: dict[str, float] = {}
        n = 0
        bar = tqdm(loader, desc=f"epoch {epoch + 1}/{cfg.epochs}", unit="batch", disable=not tty, leave=False)
        for b in bar:
            outp = net(b["x"])
            l, parts = loss(outp, b)
            opt.zero_grad()
            l.backward()
            torch.nn.utils.clip_grad_norm_(net.parameters(), 10.0)
            opt.step()
            sched.step()
            for k, v in parts.items():
                sums[k] = sums.get(k, 0.0) + v
            n += 1
            bar.set_postfix(loss=f"{parts['total']:.3f}")
        rec = {"epoch": epoch + 1, **{k: v / max(n, 1) for k, v in sums.items()}, "lr": sched.get_last_lr()[0],
               "wall_s": time.perf_counter() - t0}
        history.append(rec)
        with (out / "train_log.jsonl").open("a") as f:
            f.write(json.dumps(rec) + "\n")
        Detector(net).save(out / "model.pt")
        with atomic_path(ck) as tmp:
            torch.save({"net": net.state_dict(), "opt": opt.state_dict(), "sched": sched.state_dict(),
                        "torch_rng": torch.get_rng_state(), "epoch": epoch + 1, "train_config": cfg.model_dump(),
                        "data": str(data.resolve())}, tmp)
        if not tty:
            say(f"epoch {epoch + 1}/{cfg.epochs}: loss {rec['total']:.3f} (heat {rec['heat']:.3f}, size "
                f"{rec['wh']:.2f}, offset {rec['off']:.3f}), {rec['wall_s']:.0f} s")
    summary = {"epochs": cfg.epochs, "images": len(ds), "train_config": cfg.model_dump(), "data": str(data),
               "wall_s": time.perf_counter() - t0, "history": history,
               "parameters": int(sum(p.numel() for p in net.parameters()))}
    write_json_atomic(out / "train_summary.json", summary)
    return summary


def _iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU matrix of xyxy boxes ``a`` (N, 4) and ``b`` (M, 4)."""
    x0 = np.maximum(a[:, None, 0], b[None, :, 0])
    y0 = np.maximum(a[:, None, 1], b[None, :, 1])
    x1 = np.minimum(a[:, None, 2], b[None, :, 2])
    y1 = np.minimum(a[:, None, 3], b[None, :, 3])
    inter = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)
    area = lambda z: (z[:, 2] - z[:, 0]) * (z[:, 3] - z[:, 1])  # noqa: E731
    return inter / np.maximum(area(a)[:, None] + area(b)[None, :] - inter, 1e-9)


def confusion(gt: list[tuple[np.ndarray, np.ndarray]], det: list[np.ndarray], n_classes: int,
              score: float = 0.3, iou: float = 0.5) -> np.ndarray:
    """(C+1)×(C+1) counts, rows = true class (last: background), columns = detected class (last: missed): each
    detection above ``score`` is matched greedily (highest IoU first, ≥ ``iou``) to a ground-truth box of any class."""
    M = np.zeros((n_classes + 1, n_classes + 1), np.int64)
    for (gb, gl), d in zip(gt, det):
        d = d[d[:, 4] >= score] if d.size else d.reshape(0, 6)
        used_g, used_d = set(), set()
        if gb.size and d.size:
            I = _iou(gb, d[:, :4])
            for gi, di in sorted(zip(*np.nonzero(I >= iou)), key=lambda p: -I[p[0], p[1]]):
                if gi in used_g or di in used_d:
                    continue
                used_g.add(gi)
                used_d.add(di)
                M[int(gl[gi]), int(d[di, 5])] += 1
        for gi in range(len(gb)):
            if gi not in used_g:
                M[int(gl[gi]), n_classes] += 1
        for di in range(len(d)):
            if di not in used_d:
                M[n_classes, int(d[di, 5])] += 1
    return M


def evaluate(data: str | Path, model: str | Path, split: str = "val", max_images: int | None = None,
             progress: bool | None = None) -> dict[str, Any]:
    """Detections of ``model`` on ``data``'s ``split``: COCO metrics, confusion matrix, inference time per frame
    (single image, batch 1, this process' torch threads) beside an anchor measured in the same run (a 512×512
    float32 matrix product in numpy)."""
    from tqdm import tqdm

    from visuomotor.perception.metrics import coco_eval

    data = Path(data)
    det = Detector.load(model)
    if tuple(det.cfg.classes) != CLASSES:
        raise ValueError(f"{model} detects {det.cfg.classes}, not this project's classes {CLASSES}")
    ds = CocoImages(data, split, det.cfg, augment=False, max_images=max_images)
    tty = sys.stderr.isatty() if progress is None else progress
    dets, gts, times = [], [], []
    results = []
    for im in tqdm(ds.images, desc="evaluate", unit="image", disable=not tty):
        img = ds.read(im)
        t = time.perf_counter()
        d = det.predict(img)
        times.append(time.perf_counter() - t)
        dets.append(d)
        anns = ds.anns.get(im["id"], [])
        gb = np.array([[a["bbox"][0], a["bbox"][1], a["bbox"][0] + a["bbox"][2], a["bbox"][1] + a["bbox"][3]]
                       for a in anns], float).reshape(-1, 4)
        gl = np.array([CLASSES.index(_name(ds.coco, a["category_id"])) for a in anns], np.int64)
        gts.append((gb, gl))
        for x0, y0, x1, y1, s, c in d:
            results.append({"image_id": im["id"], "category_id": CATEGORY_ID[CLASSES[int(c)]],
                            "bbox": [float(x0), float(y0), float(x1 - x0), float(y1 - y0)], "score": float(s)})
    gt = {**ds.coco, "images": ds.images,
          "annotations": [a for a in ds.coco["annotations"] if a["image_id"] in {im["id"] for im in ds.images}]}
    m = coco_eval(gt, results)
    a = np.random.default_rng(0).standard_normal((512, 512)).astype(np.float32)
    t = time.perf_counter()
    for _ in range(20):
        a @ a
    anchor_ms = 1e3 * (time.perf_counter() - t) / 20
    size = (ds.images[0]["width"], ds.images[0]["height"]) if ds.images else None
    return {**m, "split": split, "images": len(ds.images), "image_size": size,
            "confusion": {"labels": list(CLASSES) + ["background / missed"],
                          "matrix": confusion(gts, dets, len(CLASSES)).tolist(), "score_threshold": 0.3},
            "inference_ms": {"median": float(np.median(times)) * 1e3 if times else None,
                             "p95": float(np.percentile(times, 95)) * 1e3 if times else None,
                             "anchor_matmul512_ms": anchor_ms, "torch_threads": torch.get_num_threads()},
            "model": str(model), "data": str(data)}


def _name(coco: dict[str, Any], cid: int) -> str:
    for c in coco["categories"]:
        if c["id"] == cid:
            return str(c["name"])
    raise DatasetError(f"unknown category id {cid}")
