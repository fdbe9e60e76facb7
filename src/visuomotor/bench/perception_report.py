"""``visuomotor perception evaluate``'s report: ``metrics.json``, PR curves, the confusion matrix, and Markdown +
HTML with the thesis' Table 5.3 beside ours. Every finding sentence is computed from the metrics."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from visuomotor.reporting import Bullets, Heading, Image, Para, Table, save_png, render_html, render_markdown
from visuomotor.io import write_json_atomic, write_text_atomic
from visuomotor.perception.classes import CLASSES, THESIS_AP50

DASH = "—"


def _pct(v: float | None) -> str:
    return DASH if v is None else f"{100 * v:.1f} %"


def _figures(out: Path, m: dict[str, Any]) -> list[Any]:
    blocks: list[Any] = []
    curves = m.get("pr_curves") or {}
    if curves:
        fig = Figure(figsize=(6, 4), layout="constrained")
        ax = fig.subplots()
        r = np.linspace(0, 1, 101)
        for name, p in curves.items():
            ap = (m["per_class"].get(name) or {}).get("ap50")
            ax.plot(r, p, label=f"{name} (AP@0.5 {_pct(ap)})")
        ax.set_xlabel("recall")
        ax.set_ylabel("precision (interpolated)")
        ax.set_title("precision–recall at IoU 0.5", fontsize=9)
        ax.legend(fontsize=7)
        blocks.append(Image(save_png(fig, out / "figures" / "pr_curves.png"), "PR curves at IoU 0.5 (COCO, 101 "
                                                                                "recall points)"))
    conf = m.get("confusion")
    if conf:
        M = np.array(conf["matrix"], float)
        fig = Figure(figsize=(6.5, 5.5), layout="constrained")
        ax = fig.subplots()
        norm = M / np.maximum(M.sum(axis=1, keepdims=True), 1)
        ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
        labels = conf["labels"]
        ax.set_xticks(range(len(labels)), labels, rotation=45, ha="right", fontsize=7)
        ax.set_yticks(range(len(labels)), labels, fontsize=7)
        for i in range(M.shape[0]):
            for j in range(M.shape[1]):
                if M[i, j]:
                    ax.text(j, i, f"{int(M[i, j])}", ha="center", va="center", fontsize=6,
                            color="white" if norm[i, j] > 0.5 else "black")
        ax.set_xlabel("detected (last column: missed)")
        ax.set_ylabel("true (last row: background)")
        blocks.append(Image(save_png(fig, out / "figures" / "confusion.png"),
                            f"confusion matrix (detections with score ≥ {conf['score_threshold']}, matched at IoU ≥ "
                            "0.5 whatever their class; rows normalised)"))
    return blocks


def write_evaluation(out: str | Path, m: dict[str, Any], second: dict[str, Any] | None = None) -> Path:
    """Write ``metrics.json`` (and ``metrics_<name>.json`` for the second set), figures and the report."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "metrics.json", m)
    if second is not None:
        write_json_atomic(out / "metrics_second.json", second)
    rows = []
    for c in CLASSES:
        pc = m["per_class"].get(c) or {}
        row = [c, _pct(pc.get("ap50")), str(pc.get("instances", 0)), _pct(pc.get("ap50_95"))]
        if second is not None:
            sc = second["per_class"].get(c) or {}
            row.append(_pct(sc.get("ap50")))
        row.append(f"{THESIS_AP50[c]:.2f} %" if c in THESIS_AP50 else DASH)
        rows.append(row)
    cols = ["class", "AP@0.5", "instances", "AP@[.5:.95]"] + (["AP@0.5, second set"] if second else []) + \
        ["thesis Table 5.3 (AP@0.5)"]
    inf = m.get("inference_ms") or {}
    blocks: list[Any] = [
        Heading("Detector evaluation", 1),
        Para(f"Model `{m['model']}` on `{m['data']}` ({m['split']} split, {m['images']} images of "
             f"{m['image_size'][0]}×{m['image_size'][1]})." if m.get("image_size") else f"Model `{m['model']}`."),
        Bullets([f"mAP@0.5 {_pct(m['map_50'])}, mAP@[.5:.95] {_pct(m['map_50_95'])} (pycocotools)",
                 f"inference {inf.get('median', float('nan')):.1f} ms per frame (median; p95 "
                 f"{inf.get('p95', float('nan')):.1f} ms), {inf.get('torch_threads')} torch threads; anchor: a "
                 f"512×512 float32 matrix product took {inf.get('anchor_matmul512_ms', float('nan')):.2f} ms in the "
                 "same run"]),
    ]
    ap = [m["per_class"][c]["ap50"] for c in CLASSES if (m["per_class"].get(c) or {}).get("ap50") is not None]
    if ap:
        worst = min((c for c in CLASSES if (m["per_class"].get(c) or {}).get("ap50") is not None),
                    key=lambda c: m["per_class"][c]["ap50"])
        meets = all(v >= 0.9 for v in ap)
        blocks.append(Para(f"Target AP@0.5 ≥ 90 % for every class: {'met' if meets else 'missed'} (lowest: "
                           f"{worst}, {_pct(m['per_class'][worst]['ap50'])}).", "good" if meets else "warn"))
    if second is not None:
        gap = m["map_50"] - second["map_50"]
        where = "below" if gap >= 0 else "above"
        blocks.append(Para(f"On the second set (`{second['data']}`) mAP@0.5 is {_pct(second['map_50'])}, "
                           f"{abs(100 * gap):.1f} points {where} the held-out split (the sim-to-sim gap)."))
    blocks += [Table(cols, rows, "AP per class; a class without instances has no AP. The thesis' YOLOv3 was "
                     "trained and tested on real images of a different pack and set-up; its test sets were small.")]
    blocks += _figures(out, m)
    write_text_atomic(out / "report.md", render_markdown(blocks))
    return write_text_atomic(out / "report.html", render_html(blocks, "visuomotor — detector evaluation"))
