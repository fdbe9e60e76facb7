"""Synthetic detection data and detection metrics (visuomotor.perception)."""

from __future__ import annotations

import warnings

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from visuomotor.perception.classes import CATEGORY_ID, CLASSES, check_class, instances
from visuomotor.perception.dataset import DatasetConfig, DatasetError, generate, load_coco, random_stage
from visuomotor.perception.metrics import coco_eval


def _gt() -> dict:
    cats = [{"id": CATEGORY_ID[c], "name": c} for c in CLASSES]
    anns = [{"id": 1, "image_id": 1, "category_id": CATEGORY_ID["module"], "bbox": [10, 10, 50, 40], "area": 2000,
             "iscrowd": 0},
            {"id": 2, "image_id": 1, "category_id": CATEGORY_ID["bus_bar"], "bbox": [100, 100, 30, 10], "area": 300,
             "iscrowd": 0}]
    return {"images": [{"id": 1, "width": 320, "height": 240, "file_name": "x.jpg"}], "annotations": anns,
            "categories": cats}


def test_coco_eval_one_perfect_and_one_zero_iou_detection_gives_half() -> None:
    gt = _gt()
    dets = [{"image_id": 1, "category_id": CATEGORY_ID["module"], "bbox": [10, 10, 50, 40], "score": 0.9},
            {"image_id": 1, "category_id": CATEGORY_ID["bus_bar"], "bbox": [200, 20, 30, 10], "score": 0.8}]
    r = coco_eval(gt, dets)
    assert r["map_50"] == pytest.approx(0.5)
    assert r["per_class"]["module"]["ap50"] == pytest.approx(1.0)
    assert r["per_class"]["bus_bar"]["ap50"] == pytest.approx(0.0)
    assert r["per_class"]["bolt_nut"] == {"ap50": None, "ap50_95": None, "instances": 0}  # no ground truth
    assert coco_eval(gt, [])["map_50"] == 0.0


def test_instances_cover_the_pack_and_classes_are_checked() -> None:
    from visuomotor.disassembly.pack import load_pack

    pack = load_pack("leaf2011")
    inst = instances(pack)
    by = {}
    for i in inst:
        by.setdefault(i.cls, []).append(i)
    assert len(by["module"]) == 48 and len(by["stack"]) == 3 and len(by["bms_board"]) == 1
    assert len(by["bus_bar"]) == 46 and len(by["connector"]) == 4
    m = next(i for i in by["module"] if i.id == "front_lh.m01")
    assert "front_lh.m01.cover" in m.members  # a module is seen with its cover
    with pytest.raises(ValueError, match="unknown class"):
        check_class("battery")


@pytest.mark.parametrize("seed", range(6))
def test_random_stages_are_admissible(seed: int) -> None:
    from visuomotor.disassembly.pack import load_pack

    pack = load_pack("leaf2011")
    removed = random_stage(pack, np.random.default_rng(seed))
    for x in removed:
        assert set(pack.prerequisites(x)) <= removed, x


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> tuple:
    out = tmp_path_factory.mktemp("ds")
    cfg = DatasetConfig(images=6, views_per_scene=2, width=480, height=360, seed=3)
    return cfg, out, generate(cfg, out, workers=1, progress=False, log=lambda m: None)


def test_dataset_annotations_match_the_renders(tiny) -> None:
    """Each box is its mask's extent, each area its pixel count, each image the configured size; the poses
    reproject onto their masks (plate-like parts, whose centre is on their visible face)."""
    import cv2
    from pycocotools import mask as mask_util

    cfg, out, summary = tiny
    assert summary["images"]["train"] + summary["images"]["val"] == 6
    assert summary["images"]["val"] > 0 and summary["images"]["train"] > 0
    hits, total, n_ann = 0, 0, 0
    for split in ("train", "val"):
        d = load_coco(out / "annotations" / f"{split}.json")
        ims = {im["id"]: im for im in d["images"]}
        for im in ims.values():
            img = cv2.imread(str(out / im["file_name"]))
            assert img.shape == (360, 480, 3)
        for a in d["annotations"]:
            n_ann += 1
            with warnings.catch_warnings():  # pycocotools' numpy-2 copy-keyword deprecation
                warnings.simplefilter("ignore", DeprecationWarning)
                m = mask_util.decode(a["segmentation"]).astype(bool)
            ys, xs = np.nonzero(m)
            x, y, w, h = a["bbox"]
            assert (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1) == (x, y, x + w, y + h)
            assert m.sum() == a["area"] >= cfg.min_area_px and a["iscrowd"] == 0
            if a["category_id"] in (CATEGORY_ID["bus_bar"], CATEGORY_ID["terminal_cover"], CATEGORY_ID["bolt_nut"]):
                K = np.array(ims[a["image_id"]]["K"])
                P = np.array(a["pose_cMo"])[:3, 3]
                u = K @ P
                ui, vi = int(round(u[0] / u[2])), int(round(u[1] / u[2]))
                total += 1
                hits += bool(0 <= vi < 360 and 0 <= ui < 480 and m[max(vi - 2, 0):vi + 3, max(ui - 2, 0):ui + 3].any())
    assert n_ann > 20 and total > 5
    assert hits / total >= 0.85, (hits, total)


def test_dataset_is_deterministic_across_workers_and_resumes(tiny, tmp_path) -> None:
    cfg, out, _ = tiny
    again = generate(cfg, tmp_path, workers=2, progress=False, log=lambda m: None)
    for split in ("train", "val"):
        a = json.loads((out / "annotations" / f"{split}.json").read_text())
        b = json.loads((tmp_path / "annotations" / f"{split}.json").read_text())
        assert a == b
    said = []
    third = generate(cfg, tmp_path, workers=1, progress=False, log=said.append)
    assert third["rendered_scenes"] == 0 and any("resuming" in s for s in said)
    assert again["instances"] == third["instances"]


def test_bad_dataset_inputs(tmp_path) -> None:
    from visuomotor.cli import main

    with pytest.raises(DatasetError, match="no annotation file"):
        load_coco(tmp_path / "missing.json")
    (tmp_path / "empty.json").write_text(json.dumps({"images": [], "annotations": [], "categories": []}))
    with pytest.raises(DatasetError, match="empty dataset"):
        load_coco(tmp_path / "empty.json")
    gt = _gt()
    gt["categories"].append({"id": 99, "name": "battery"})
    (tmp_path / "bad.json").write_text(json.dumps(gt))
    with pytest.raises(DatasetError, match="unknown class 'battery'"):
        load_coco(tmp_path / "bad.json")
    with pytest.raises(ValueError, match="unknown pack"):
        DatasetConfig(pack="tesla")
    assert main(["perception", "dataset", "--out", str(tmp_path / "d"), "--randomization", "wild"]) == 2
    assert main(["perception", "dataset", "--out", str(tmp_path / "d"), "--size", "big"]) == 2
    assert main(["perception", "dataset", "--out", str(tmp_path / "d"), "--images", "0"]) == 2


# ------------------------------------------------------------------------------------------------ the detector
def test_perfect_network_outputs_decode_to_the_encoded_boxes() -> None:
    """encode → (the heatmap, sizes and offsets a perfect network would output) → decode gives the boxes back."""
    import torch

    from visuomotor.perception.detector import STRIDE, decode, encode
    from visuomotor.perception.train import _iou

    boxes = np.array([[10.0, 20.0, 60.0, 50.0], [100.0, 30.0, 180.0, 90.0], [40.0, 70.0, 47.0, 78.0]])
    labels = np.array([0, 4, 5])
    W, H = 256 // STRIDE, 128 // STRIDE
    t = encode(boxes, labels, W, H, len(CLASSES))
    size = np.zeros((2, H * W), np.float32)
    off = np.zeros((2, H * W), np.float32)
    for k in range(3):
        size[:, t["ind"][k]] = t["wh"][k]
        off[:, t["ind"][k]] = t["off"][k]
    heat = torch.from_numpy(t["heat"])[None].clamp(1e-4, 1 - 1e-4)
    out = decode((heat, torch.from_numpy(size.reshape(1, 2, H, W)), torch.from_numpy(off.reshape(1, 2, H, W))),
                 max_dets=10, min_score=0.5)[0]
    assert len(out) == 3
    for b, lab in zip(boxes, labels):
        j = int(np.argmax(_iou(b[None], out[:, :4])[0]))
        assert _iou(b[None], out[j:j + 1, :4])[0, 0] > 0.999 and int(out[j, 5]) == lab


@settings(max_examples=50, deadline=None)
@given(w=st.floats(2.0, 200.0), h=st.floats(2.0, 200.0))
def test_gaussian_radius_keeps_the_iou(w: float, h: float) -> None:
    """A box whose corners move by the radius (the worst of CenterNet's three cases) overlaps by IoU ≥ 0.7."""
    from visuomotor.perception.detector import gaussian_radius
    from visuomotor.perception.train import _iou

    r = gaussian_radius(h, w)
    assert r >= 0
    b = np.array([[0.0, 0.0, w, h]])
    for shifted in ([r, r, w + r, h + r], [-r, -r, w + r, h + r], [r, r, w - r, h - r]):
        if shifted[2] > shifted[0] and shifted[3] > shifted[1]:
            assert _iou(b, np.array([shifted]))[0, 0] >= 0.7 - 1e-6


def test_a_tiny_training_run_lowers_its_loss_resumes_and_evaluates(tiny, tmp_path) -> None:
    from visuomotor.cli import main
    from visuomotor.perception.train import TrainConfig, train

    _, data, _ = tiny
    cfg = TrainConfig(epochs=2, batch=2, input_w=128, input_h=96, width=8, lr=3e-3, seed=0)
    s = train(data, tmp_path / "m", cfg, resume=False, progress=False, log=lambda m: None)
    said: list[str] = []
    with pytest.raises(ValueError, match="another training configuration"):
        train(data, tmp_path / "m", cfg.model_copy(update={"lr": 1e-3}), progress=False, log=lambda m: None)
    cfg4 = cfg.model_copy(update={"epochs": 4})
    full = train(data, tmp_path / "m4", cfg4, resume=False, progress=False, log=lambda m: None)
    h = [r["total"] for r in full["history"]]
    assert h[-1] < h[0], h
    assert len(s["history"]) == 2
    # resume: the same configuration continues from the checkpoint's epoch
    (tmp_path / "m4" / "train_log.jsonl").unlink()
    again = train(data, tmp_path / "m4", cfg4, progress=False, log=said.append)
    assert again["history"] == [] and any("resuming from epoch 4" in m for m in said)
    out = tmp_path / "eval"
    assert main(["perception", "evaluate", "--data", str(data), "--model", str(tmp_path / "m4"), "--out",
                 str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert set(m) >= {"map_50", "map_50_95", "per_class", "confusion", "inference_ms"}
    assert set(m["per_class"]) == set(CLASSES) and (out / "report.html").is_file()
    assert main(["perception", "evaluate", "--data", str(tmp_path / "nothing"), "--model", str(tmp_path / "m4"),
                 "--out", str(out)]) == 2
    assert main(["perception", "train", "--data", str(data), "--out", str(tmp_path / "x"), "--input-size",
                 "100x100"]) == 2


def test_an_image_of_the_wrong_size_is_refused(tiny, tmp_path) -> None:
    import shutil

    from visuomotor.perception.detector import DetectorConfig
    from visuomotor.perception.train import CocoImages

    _, data, _ = tiny
    shutil.copytree(data, tmp_path / "d")
    p = tmp_path / "d" / "annotations" / "train.json"
    d = json.loads(p.read_text())
    d["images"][0]["width"] = 999
    p.write_text(json.dumps(d))
    ds = CocoImages(tmp_path / "d", "train", DetectorConfig(classes=CLASSES, input_w=128, input_h=96), False)
    with pytest.raises(DatasetError, match="wrong image size"):
        ds[0]
