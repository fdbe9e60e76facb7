"""Detection metrics through pycocotools: mAP@0.5, mAP@[.5:.95] and AP@0.5 per class with instance counts.

The thesis reports AP@0.5 per class (MATLAB's ``evaluateDetectionPrecision``, IoU 0.5); COCO's interpolated AP
(101 recall points) at IoU 0.5 is the comparable figure. A class without ground-truth instances has no AP
(``None``), not zero.
"""

from __future__ import annotations

import contextlib
import copy
import io
from typing import Any

import numpy as np


def coco_eval(gt: dict[str, Any], detections: list[dict[str, Any]]) -> dict[str, Any]:
    """``gt``: a COCO dictionary (images, annotations with ``area`` and ``iscrowd``, categories); ``detections``:
    ``{"image_id", "category_id", "bbox" (xywh), "score"}``. Returns ``map_50``, ``map_50_95`` and ``per_class``
    (``{name: {"ap50", "ap50_95", "instances"}}``), plus the precision array's recall axis for PR curves
    (``pr_curves``: ``{name: [precision at the 101 recall points]}`` at IoU 0.5)."""
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    g = COCO()
    g.dataset = copy.deepcopy({k: gt[k] for k in ("images", "annotations", "categories")})
    for a in g.dataset["annotations"]:
        a.pop("segmentation", None)  # boxes only: no mask decoding
    with contextlib.redirect_stdout(io.StringIO()):
        g.createIndex()
    names = {c["id"]: c["name"] for c in gt["categories"]}
    inst = {names[c]: 0 for c in names}
    for a in gt["annotations"]:
        inst[names[a["category_id"]]] += 1
    empty = {"map_50": 0.0, "map_50_95": 0.0,
             "per_class": {n: {"ap50": None if inst[n] == 0 else 0.0, "ap50_95": None if inst[n] == 0 else 0.0,
                               "instances": inst[n]} for n in inst},
             "pr_curves": {}}
    if not detections:
        return empty
    with contextlib.redirect_stdout(io.StringIO()):
        d = g.loadRes(copy.deepcopy(detections))
        ev = COCOeval(g, d, "bbox")
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    prec = ev.eval["precision"]  # [T IoUs, R recalls, K classes, A areas, M maxDets]
    i50 = int(np.argmin(np.abs(ev.params.iouThrs - 0.5)))
    per_class, curves = {}, {}
    for k, cid in enumerate(ev.params.catIds):
        n = names[cid]
        p50 = prec[i50, :, k, 0, -1]
        pall = prec[:, :, k, 0, -1]
        ok50, okall = p50[p50 > -1], pall[pall > -1]
        per_class[n] = {"ap50": float(ok50.mean()) if ok50.size and inst[n] else None,
                        "ap50_95": float(okall.mean()) if okall.size and inst[n] else None, "instances": inst[n]}
        if inst[n]:
            curves[n] = np.where(p50 > -1, p50, 0.0).round(4).tolist()
    return {"map_50": float(max(ev.stats[1], 0.0)), "map_50_95": float(max(ev.stats[0], 0.0)),
            "per_class": per_class, "pr_curves": curves}
