"""``visuomotor calibrate intrinsic|handeye`` (thesis §7.1)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from visuomotor.cli.common import _write_yaml


def _load_images(folder: str) -> list:
    import cv2

    files = sorted(p for p in Path(folder).iterdir() if p.suffix.lower() in (".png", ".jpg", ".jpeg", ".bmp"))
    if not files:
        raise ValueError(f"no images (.png/.jpg/.bmp) in {folder}")
    return [cv2.imread(str(f))[..., ::-1].copy() for f in files]


def _simulated_views(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    import numpy as np

    from visuomotor.camera import PinholeCamera
    from visuomotor.robots import get_robot
    from visuomotor.sim.calibration_scene import render_calibration_views
    from visuomotor.spatial import pose_from_vector

    cam = PinholeCamera(args.px, args.px, args.u0, args.v0, args.width, args.height)
    eMc = pose_from_vector(args.eMc)
    views = render_calibration_views(get_robot(args.robot), cam, eMc, n_views=args.views,
                                     pattern=tuple(args.pattern), square=args.square, seed=args.seed)
    return views, cam, eMc, np


def _cmd_calibrate_intrinsic(args: argparse.Namespace) -> int:
    from visuomotor.vision.calibration import calibrate_intrinsics

    try:
        truth = None
        if args.images:
            images = _load_images(args.images)
        else:
            views, cam, _, _ = _simulated_views(args)
            images, truth = views.images, cam
        res = calibrate_intrinsics(images, tuple(args.pattern), args.square)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    K = res.K
    out = {"camera": {"px": float(K[0, 0]), "py": float(K[1, 1]), "u0": float(K[0, 2]), "v0": float(K[1, 2]),
                      "width": res.image_size[0], "height": res.image_size[1],
                      "distortion": {"model": "opencv", **dict(zip(("k1", "k2", "p1", "p2", "k3"), map(float, res.dist[:5])))}},
           "reprojection_rms_px": res.rms_px, "views_used": len(res.used), "views_total": len(images)}
    if truth is not None:
        out["error_vs_truth_px"] = {"px": float(K[0, 0] - truth.px), "py": float(K[1, 1] - truth.py),
                                    "u0": float(K[0, 2] - truth.u0), "v0": float(K[1, 2] - truth.v0)}
    _write_yaml(Path(args.out), out)
    print(f"RMS {res.rms_px:.3f} px over {len(res.used)}/{len(images)} views; px={K[0, 0]:.2f} py={K[1, 1]:.2f} "
          f"u0={K[0, 2]:.2f} v0={K[1, 2]:.2f}" + (f"; error vs truth {out['error_vs_truth_px']}" if truth else ""))
    print(f"wrote {args.out} (its 'camera' block is a valid scenario camera)")
    return 0


def _cmd_calibrate_handeye(args: argparse.Namespace) -> int:
    import numpy as np
    import yaml

    from visuomotor.spatial import pose_from_vector, pose_to_vector, thetau_from_rotation
    from visuomotor.vision.calibration import HAND_EYE_METHODS, calibrate_hand_eye, calibrate_intrinsics

    try:
        truth = None
        if args.images:
            if not args.poses:
                raise ValueError("--images needs --poses FILE (YAML list of flange poses wMe, one 6-vector per image)")
            images = _load_images(args.images)
            wMe_all = [pose_from_vector(p) for p in yaml.safe_load(Path(args.poses).read_text())]
            if len(wMe_all) != len(images):
                raise ValueError(f"{len(images)} images but {len(wMe_all)} poses in {args.poses}")
        else:
            views, _, truth, _ = _simulated_views(args)
            images, wMe_all = views.images, views.wMe
        res = calibrate_intrinsics(images, tuple(args.pattern), args.square)
        wMe = [wMe_all[i] for i in res.used]
        results = {}
        for m in HAND_EYE_METHODS:
            E = calibrate_hand_eye(wMe, res.cMt, m)
            entry: dict = {"eMc": [float(x) for x in pose_to_vector(E)]}
            if truth is not None:
                entry["translation_error_mm"] = float(1000 * np.linalg.norm(E[:3, 3] - truth[:3, 3]))
                entry["rotation_error_deg"] = float(np.degrees(np.linalg.norm(thetau_from_rotation(E[:3, :3] @ truth[:3, :3].T))))
            results[m] = entry
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    best = results[args.method]
    _write_yaml(Path(args.out), {"eMc": best["eMc"], "method": args.method, "views_used": len(res.used),
                                 "intrinsic_rms_px": res.rms_px, "all_methods": results})
    for m, e in results.items():
        extra = f"  error {e['translation_error_mm']:.2f} mm / {e['rotation_error_deg']:.3f}°" if truth is not None else ""
        print(f"{m:>10}: eMc = {np.round(e['eMc'], 5).tolist()}{extra}")
    print(f"wrote {args.out} (eMc as the thesis' 6-vector: tx ty tz θux θuy θuz)")
    return 0


def _calib_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--images", help="folder of real images (otherwise views are rendered in simulation)")
    p.add_argument("--pattern", type=int, nargs=2, default=[9, 6], metavar=("COLS", "ROWS"), help="inner corners")
    p.add_argument("--square", type=float, default=0.03, help="chessboard square edge (m)")
    p.add_argument("--views", type=int, default=20, help="simulated views")
    p.add_argument("--robot", default="panda", help="simulated robot (panda, iiwa, ur10e)")
    p.add_argument("--px", type=float, default=600.0, help="simulated camera focal length (px)")
    p.add_argument("--u0", type=float, default=330.0)
    p.add_argument("--v0", type=float, default=230.0)
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--eMc", type=float, nargs=6, default=[0.05, -0.05, 0.04, 0.0, 0.0, -0.7853981633974483],
                   help="simulated camera mounting (m, rad)")
    p.add_argument("--seed", type=int, default=0)


def register(sub: argparse._SubParsersAction, bsub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add this group's sub-commands to the top-level parser (``sub``) and to ``bench`` (``bsub``)."""
    pc = sub.add_parser("calibrate", help="camera intrinsic and hand-eye calibration (thesis §7.1)",
                        description="Calibrate from rendered chessboard views (default) or a folder of real images.")
    csub = pc.add_subparsers(dest="calibrate")
    pci = csub.add_parser("intrinsic", help="intrinsics from chessboard images (cv2.calibrateCamera)",
                          description="Writes the camera YAML (intrinsics, distortion, RMS reprojection error). "
                                      "Exit 0, or 2 on bad input (too few views with a detected board included).")
    _calib_common(pci)
    pci.add_argument("--out", default="out/calibration/camera.yaml", help="output file (default: out/calibration/camera.yaml)")
    pci.set_defaults(func=_cmd_calibrate_intrinsic)
    pch = csub.add_parser("handeye", help="eye-in-hand eMc (cv2.calibrateHandEye, Tsai/Park/Horaud/Daniilidis)",
                          description="Writes eMc as YAML (pose vector and matrix; with rendered views also the "
                                      "error against the true eMc). Exit 0, or 2 on bad input.")
    _calib_common(pch)
    pch.add_argument("--poses", help="with --images: YAML list of flange poses wMe (tx ty tz θux θuy θuz), one per image")
    pch.add_argument("--method", default="tsai", choices=["tsai", "park", "horaud", "daniilidis"])
    pch.add_argument("--out", default="out/calibration/eMc.yaml", help="output file (default: out/calibration/eMc.yaml)")
    pch.set_defaults(func=_cmd_calibrate_handeye)
