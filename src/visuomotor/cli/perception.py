"""Perception of pack parts: ``perception dataset|train|evaluate``, ``track``, ``bench tracked-servo``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from visuomotor.cli.common import count_arg, _one_line, _parse_size


def _cmd_perception_dataset(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from visuomotor.perception.dataset import DatasetConfig, generate

    try:
        w, h = _parse_size(args.size)
        cfg = DatasetConfig(pack=args.pack, setup=args.setup, images=args.images, seed=args.seed, split=args.split,
                            views_per_scene=args.views_per_scene, width=w, height=h, randomization=args.randomization)
        from visuomotor.disassembly.setups import load_setup

        load_setup(cfg.setup)
    except (ValidationError, ValueError, KeyError) as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    if args.workers < 1:
        print(f"error: --workers must be ≥ 1, got {args.workers}", file=sys.stderr)
        return 2
    s = generate(cfg, args.out, workers=args.workers, backend=args.backend)
    n = {k: sum(v.values()) for k, v in s["instances"].items()}
    print(f"{s['images']['train']} train / {s['images']['val']} val images, {n['train']} / {n['val']} instances "
          f"({s['scenes']} scenes, {s['wall_s']:.0f} s); {Path(args.out) / 'annotations'}")
    return 0


def _cmd_perception_train(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from visuomotor.perception.dataset import DatasetError
    from visuomotor.perception.train import TrainConfig, train

    try:
        w, h = _parse_size(args.input_size)
        cfg = TrainConfig(epochs=args.epochs, batch=args.batch, lr=args.lr, input_w=w, input_h=h, width=args.width,
                          seed=args.seed, threads=args.threads, max_images=args.max_images)
        s = train(args.data, args.out, cfg, resume=not args.no_resume)
    except (ValidationError, ValueError, DatasetError) as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    last = s["history"][-1] if s["history"] else {}
    print(f"trained {s['epochs']} epochs on {s['images']} images ({s['wall_s']:.0f} s this run); final loss "
          f"{last.get('total', float('nan')):.3f}; model: {Path(args.out) / 'model.pt'}")
    return 0


def _cmd_perception_evaluate(args: argparse.Namespace) -> int:
    from visuomotor.bench.perception_report import write_evaluation
    from visuomotor.perception.dataset import DatasetError
    from visuomotor.perception.train import evaluate

    try:
        m = evaluate(args.data, args.model, split=args.split, max_images=args.max_images)
        second = evaluate(args.second, args.model, split=args.split, max_images=args.max_images) \
            if args.second else None
    except (ValueError, DatasetError, FileNotFoundError) as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    path = write_evaluation(args.out, m, second)
    print(f"mAP@0.5 {100 * m['map_50']:.1f} %, mAP@[.5:.95] {100 * m['map_50_95']:.1f} % on {m['images']} images; "
          f"inference {m['inference_ms']['median']:.1f} ms/frame (median)"
          + (f"; second set mAP@0.5 {100 * second['map_50']:.1f} %" if second else "") + f"; report: {path}")
    return 0


def _cmd_track(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from visuomotor.bench.track_report import TARGET_FPS, TARGET_R_DEG, TARGET_T_MM, write_track
    from visuomotor.perception.track_run import TrackScenario, load_scenario, run_sequence

    try:
        sc = load_scenario(args.scenario) if args.scenario else TrackScenario()
    except (ValidationError, ValueError) as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    try:
        sc.model()
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    res = run_sequence(sc, keep_frames=40 if args.video else 0)
    path = write_track(args.out, res)
    if args.video and res["overlays"]:
        from visuomotor.disassembly.trial import write_gif

        write_gif(Path(args.out) / "track.gif", res["overlays"], 8.0)
    s = res["summary"]
    t, r, fps = s["median_t_err_mm"], s["median_r_err_deg"], s["fps_tracking"]
    print(f"median error {t if t is not None else float('nan'):.2f} mm / {r if r is not None else float('nan'):.3f}°, "
          f"{s['lost_visible_frames']}/{s['visible_frames']} visible frames lost, "
          f"{fps or float('nan'):.1f} frames/s; report: {path}")
    good = t is not None and t <= TARGET_T_MM and r <= TARGET_R_DEG and (fps or 0) >= TARGET_FPS
    return 0 if good else 1


def _cmd_bench_tracked_servo(args: argparse.Namespace) -> int:
    from visuomotor.bench.tracked_servo import run_tracked_servo_bench

    try:
        res = run_tracked_servo_bench(args.out, n_starts=args.starts, workers=args.workers)
    except ValueError as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    for r in res["rows"]:
        s = r["success"]
        print(f"{r['method']:14s} success {s['k']}/{s['n']}")
    t = res["target"]
    print(f"{'PASS' if t['passed'] else 'MISS'} {t['text']}; report: {Path(args.out) / 'report.html'}")
    return 0 if t["passed"] else 1


def register(sub: argparse._SubParsersAction, bsub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add this group's sub-commands to the top-level parser (``sub``) and to ``bench`` (``bsub``)."""
    pbs = bsub.add_parser("tracked-servo", help="chapter-2 servoing on a tracked module (no tag) from random starts",
                          description=(
        "Random Panda eye-in-hand starts, IBVS/PBVS/HDVS in the rendered MuJoCo loop with the four corners of a "
        "Leaf module's face from the model-based edge tracker. Writes DIR/results.json and DIR/report.{md,html}. "
        "Exit 0 when every law converges in at least 90 % of the starts, 1 when not, 2 on bad input."))
    pbs.add_argument("--starts", type=int, default=10, help="random starts (default 10)")
    pbs.add_argument("--workers", type=count_arg, default=1)
    pbs.add_argument("--out", type=Path, default=Path("out/bench_tracked_servo"),
                     help="output folder (default: out/bench_tracked_servo)")
    pbs.set_defaults(func=_cmd_bench_tracked_servo)
    ptk = sub.add_parser("track", help="the model-based edge tracker on a rendered sequence with ground truth",
                         description=(
        "Renders a sequence (an object on a table, an orbiting camera, image noise, an optional full occlusion) and "
        "tracks the object with the ViSP-style edge tracker, initialised without clicks from a detection box and "
        "re-initialised after a loss. Writes DIR/track.json (per-frame pose error, losses, timing), "
        "DIR/report.{md,html} and with --video DIR/track.gif. Without --scenario the defaults run (a Leaf module, "
        "150 frames). Exit 0 when the median error and frame-rate targets are met, 1 when not, 2 on bad input."))
    ptk.add_argument("--scenario", type=Path, default=None, help="scenario file (YAML or JSON)")
    ptk.add_argument("--out", type=Path, default=Path("out/track"), help="output folder (default: out/track)")
    ptk.add_argument("--video", action="store_true", help="write DIR/track.gif with the tracked model drawn")
    ptk.set_defaults(func=_cmd_track)

    ppc = sub.add_parser("perception", help="perception of pack parts: synthetic data, detector, tracker")
    ppsub = ppc.add_subparsers(dest="perception_command")
    ppd = ppsub.add_parser("dataset", help="render a synthetic COCO detection dataset of the pack in the cell",
                           description=(
        "MuJoCo renders of the pack at random disassembly stages (overview and eye-in-hand cameras, arms as "
        "occluders) with domain randomization; ground truth (boxes, instance masks, 6-D poses, classes) from the "
        "simulator. Writes DIR/images/, DIR/annotations/{train,val}.json (COCO) and DIR/dataset.json; finished "
        "scenes are reused on a rerun. Exit 0, or 2 on bad input."))
    ppd.add_argument("--out", type=Path, default=Path("out/perception/dataset"),
                     help="output folder (default: out/perception/dataset)")
    ppd.add_argument("--images", type=int, default=200, help="number of images (default 200)")
    ppd.add_argument("--seed", type=int, default=0)
    ppd.add_argument("--split", type=float, default=0.7, help="fraction of the scenes in train (default 0.7)")
    ppd.add_argument("--views-per-scene", type=int, default=8, help="images per pack state (default 8)")
    ppd.add_argument("--randomization", default="normal", help="normal | strong (default normal)")
    ppd.add_argument("--size", default="640x480", help="image size WxH (default 640x480)")
    ppd.add_argument("--pack", default="leaf2011")
    ppd.add_argument("--setup", default="setup1")
    ppd.add_argument("--workers", type=count_arg, default=1, help="scenes rendered in parallel (default 1)")
    ppd.add_argument("--backend", choices=["processes", "ray"], default="processes",
                     help="local processes (default) or Ray tasks")
    ppd.set_defaults(func=_cmd_perception_dataset)
    ppt = ppsub.add_parser("train", help="train the detector (CenterNet-style, from scratch, CPU) on a dataset",
                           description=(
        "Trains the anchor-free detector of visuomotor.perception.detector on DATA's train split. Writes "
        "MODEL/model.pt, MODEL/checkpoint.pt (every epoch), MODEL/train_log.jsonl and MODEL/train_summary.json; a "
        "rerun resumes from the checkpoint. Exit 0, or 2 on bad input."))
    ppt.add_argument("--data", type=Path, default=Path("out/perception/dataset"),
                     help="dataset folder of `visuomotor perception dataset` (default: out/perception/dataset)")
    ppt.add_argument("--out", type=Path, default=Path("out/perception/model"),
                     help="model folder (default: out/perception/model)")
    ppt.add_argument("--epochs", type=int, default=30)
    ppt.add_argument("--batch", type=int, default=8)
    ppt.add_argument("--lr", type=float, default=2e-3)
    ppt.add_argument("--input-size", default="384x288", help="network input WxH, multiples of 32 (default 384x288)")
    ppt.add_argument("--width", type=int, default=32, help="channels of the first stage (default 32)")
    ppt.add_argument("--seed", type=int, default=0)
    ppt.add_argument("--threads", type=count_arg, default=None, help="torch threads (default: torch's choice)")
    ppt.add_argument("--max-images", type=int, default=None, help="train on the first N images only")
    ppt.add_argument("--no-resume", action="store_true", help="start afresh even if a checkpoint exists")
    ppt.set_defaults(func=_cmd_perception_train)
    ppe = ppsub.add_parser("evaluate", help="score a detector with pycocotools; report with Table 5.3 beside",
                           description=(
        "Runs the detector on DATA's split and writes DIR/metrics.json (map_50, map_50_95, per_class with AP@0.5 "
        "and instance counts, PR curves, confusion matrix, inference time), figures and DIR/report.{md,html}. "
        "--second scores a second dataset (e.g. another generator seed with --randomization strong) and reports "
        "the gap. Exit 0, or 2 on bad input."))
    ppe.add_argument("--data", type=Path, default=Path("out/perception/dataset"),
                     help="dataset folder (default: out/perception/dataset)")
    ppe.add_argument("--model", type=Path, default=Path("out/perception/model"),
                     help="model folder or model.pt (default: out/perception/model)")
    ppe.add_argument("--out", type=Path, default=Path("out/perception/evaluate"),
                     help="output folder (default: out/perception/evaluate)")
    ppe.add_argument("--split", default="val", help="train | val (default val)")
    ppe.add_argument("--second", type=Path, default=None, help="a second dataset scored on the same split")
    ppe.add_argument("--max-images", type=int, default=None)
    ppe.set_defaults(func=_cmd_perception_evaluate)
