"""Command-line interface: ``visuomotor servo`` (one run) and ``visuomotor bench servo`` (the ch. 2 suite)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

EXAMPLE_SCENARIO = """\
# visuomotor servo scenario (poses: tx ty tz θux θuy θuz in m / rad, θu rotation vector as ViSP)
name: example_roll90
camera: {px: 800, py: 800, u0: 320, v0: 240, width: 640, height: 480}   # the true camera
miscalibration: {fraction: 0.2}        # or believed_camera: {px: 640, ...}; omit both for a calibrated run
target: {tag_size: 0.2}                # or points: [[-0.1, -0.1, 0], [0.1, -0.1, 0], [0.1, 0.1, 0], [-0.1, 0.1, 0]]
robot: null                            # null = free-flying camera; or panda | iiwa | ur10e, or {name: panda, q0: [...], eMc: [...]}
initial: {cMo: [0.05, -0.03, 1.0, 0.0, 0.0, 1.5708]}
desired: {cdMo: [0, 0, 0.8, 0, 0, 0]}  # mode: teach (default) | model
method: hdvs                           # ibvs | pbvs | hvs | hdvs | partitioned | hdvs_as_coded | hdvs_as_coded_dhvs
interaction: current                   # current | desired | mean
gain: {at_zero: 4, at_infinity: 0.4, slope_at_zero: 30}   # or a number for a constant gain
gain_norm: inf_of_Lpinv_e              # inf_of_Lpinv_e (ViSP) | l2_e (thesis reading) | inf_e
dt: 0.025
saturation: {linear: 1.0, angular: 1.5708}
stop: {error_sq_below: 1.0e-4}
max_iterations: 2000
noise: {pixel_std: 0.5}
seed: 0
"""


def _cmd_servo(args: argparse.Namespace) -> int:
    from visuomotor.io import write_json_atomic
    from visuomotor.sim.loop import simulate
    from visuomotor.sim.scenario import ScenarioError, load_scenario, scenario_from_dict

    if args.example:
        sys.stdout.write(EXAMPLE_SCENARIO)
        return 0
    if args.scenario is None:
        print("error: --scenario FILE is required (or --example to print one)", file=sys.stderr)
        return 2
    try:
        sc = load_scenario(args.scenario)
        if args.method is not None or args.render or args.video:
            data = sc.model_dump()
            if args.method is not None:
                data["method"] = args.method
            if args.render or args.video:
                data["render"] = {**data.get("render", {}), "enabled": True}
                if args.video:
                    data["render"]["video"] = str(Path(args.out) / "run.gif")
            sc = scenario_from_dict(data)
        result = simulate(sc)
    except (ScenarioError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    write_json_atomic(out / "run.json", result.to_dict())
    if not args.no_plots:
        from visuomotor.sim.plots import plot_run

        plot_run(result, out)
    s = result.summary
    print(
        f"{s['method']}: {s['status']} after {s['iterations']} iterations, final Σe² = {s['final_error']:.3g}, "
        f"final pose error {1000 * s['final_position_error_m']:.2f} mm / {s['final_orientation_error_deg']:.3f}°"
    )
    print(f"wrote {out / 'run.json'}")
    return 0 if s["success"] else 1


def _cmd_bench_servo(args: argparse.Namespace) -> int:
    from visuomotor.bench.servo import run_servo_bench

    report = run_servo_bench(
        Path(args.out), quick=args.quick, workers=args.workers, resume=not args.no_resume,
        suites=args.suites, progress=not args.no_progress,
    )
    print(f"report: {report}")
    return 0


def _bar(desc: str, enabled: bool) -> tuple[object, object]:
    from tqdm import tqdm

    bar = tqdm(desc=desc, disable=not enabled, unit="step")

    def update(done: int, total: int) -> None:
        bar.total = total
        bar.n = done
        bar.refresh()

    return bar, update


def _cmd_lolimot_generate(args: argparse.Namespace) -> int:
    from visuomotor.learn.hdvs_data import HDVSDataConfig, generate, save_dataset

    try:
        import math

        cfg = HDVSDataConfig(n_samples=args.samples, noise_px=args.noise_px, seed=args.seed,
                             desired_cdMo=args.desired, tag_size=args.tag_size, depth_range=tuple(args.depth),
                             roll_max=math.radians(args.roll_max_deg), tilt_max=math.radians(args.tilt_max_deg))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    bar, update = _bar("generate", not args.no_progress)
    data = generate(cfg, progress=update)
    bar.close()  # type: ignore[attr-defined]
    print(f"wrote {save_dataset(data, args.out)} ({data['X_train'].shape[0]} train / {data['X_test'].shape[0]} test)")
    return 0


def _cmd_lolimot_fit(args: argparse.Namespace) -> int:
    from visuomotor.learn import LolimotRegressor
    from visuomotor.learn.hdvs_data import load_dataset

    data = load_dataset(args.data)
    mm = args.max_models[0] if len(args.max_models) == 1 else args.max_models
    try:
        model = LolimotRegressor(max_models=mm, k_sigma=args.k_sigma, rmse_target=args.rmse_target,
                                 validation_fraction=args.validation_fraction,
                                 select="validation" if args.validation_fraction > 0 else "last", n_jobs=args.jobs)
        bar, update = _bar("fit", not args.no_progress)
        model.fit(data["X_train"], data["y_train"], progress=update, eval_set=(data["X_test"], data["y_test"]))
        bar.close()  # type: ignore[attr-defined]
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    meta = {"dataset": str(args.data), "s_star": data["meta"]["s_star"], "Z_star": data["meta"]["Z_star"],
            "data_config": data["meta"]["config"], "targets": data["meta"]["targets"]}
    path = model.save(args.out, metadata=meta)
    rmse = model.rmse(data["X_test"], data["y_test"])
    print(f"fitted {model.n_models_} local models in {model.fit_time_s_:.1f} s; test RMSE {', '.join(f'{x:.4f}' for x in rmse)}")
    print(f"wrote {path}")
    return 0


def _cmd_lolimot_evaluate(args: argparse.Namespace) -> int:
    from visuomotor.bench.lolimot import evaluate
    from visuomotor.learn import LolimotRegressor
    from visuomotor.learn.hdvs_data import load_dataset

    model = LolimotRegressor.load(args.model)
    report = evaluate(model, load_dataset(args.data), Path(args.out), anchors=not args.no_anchors)
    print(f"report: {report}")
    return 0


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


def _write_yaml(path: Path, data: dict) -> None:
    import yaml

    from visuomotor.io import write_text_atomic

    write_text_atomic(path, yaml.safe_dump(data, sort_keys=False))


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


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="visuomotor", description="Vision-guided robot manipulation toolkit.")
    p.add_argument("--version", action="store_true", help="print the version and exit")
    sub = p.add_subparsers(dest="command")

    ps = sub.add_parser("servo", help="run one visual-servoing scenario", description=(
        "Run one closed-loop visual-servoing scenario from a YAML/JSON file; writes DIR/run.json and plots. "
        "Exit code 0 if the run succeeded, 1 if it did not converge, 2 on bad input."))
    ps.add_argument("--scenario", type=Path, help="scenario file (YAML or JSON); see --example")
    ps.add_argument("--method", help="override the scenario's method (ibvs, pbvs, hvs, hdvs, partitioned, ...)")
    ps.add_argument("--out", default="out/servo", help="output folder (default: out/servo)")
    ps.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    ps.add_argument("--render", action="store_true",
                    help="rendered perception: AprilTag corners detected in MuJoCo images (robot scenarios)")
    ps.add_argument("--video", action="store_true", help="with --render: write DIR/run.gif with overlays")
    ps.add_argument("--example", action="store_true", help="print an example scenario file and exit")
    ps.set_defaults(func=_cmd_servo)

    pb = sub.add_parser("bench", help="benchmarks", description="Benchmarks that write JSON + HTML/Markdown reports.")
    bsub = pb.add_subparsers(dest="bench")
    pbs = bsub.add_parser("servo", help="the chapter-2 visual-servoing benchmark", description=(
        "Classic cases, thesis cases 1-3, a randomized robustness suite and timings; writes DIR/results.json, "
        "DIR/report.md and DIR/report.html with figures. Interrupted runs resume from DIR/partial.jsonl."))
    pbs.add_argument("--out", default="out/bench_servo", help="output folder (default: out/bench_servo)")
    pbs.add_argument("--quick", action="store_true", help="small configuration (minutes instead of tens of minutes)")
    pbs.add_argument("--workers", type=int, default=None, help="worker processes (default: number of cores)")
    pbs.add_argument("--suites", nargs="*", default=None,
                     help="subset of suites: classic case1 case2 case3 random perf (default: all)")
    pbs.add_argument("--no-resume", action="store_true", help="ignore DIR/partial.jsonl and start over")
    pbs.add_argument("--no-progress", action="store_true", help="no progress bar")
    pbs.set_defaults(func=_cmd_bench_servo)

    pl = sub.add_parser("lolimot", help="LoLiMoT approximation of the HDVS law (thesis §2.3.3)",
                        description="Generate HDVS training data, fit LoLiMoT networks, evaluate them against anchors.")
    lsub = pl.add_subparsers(dest="lolimot")
    pg = lsub.add_parser("generate", help="sample feature errors and analytic HDVS velocities",
                         description="Writes an .npz with X_train, y_train, X_test, y_test (70/30) and metadata.")
    pg.add_argument("--out", default="out/lolimot/hdvs_data.npz")
    pg.add_argument("--samples", type=int, default=76_000, help="number of samples (thesis: 76000)")
    pg.add_argument("--noise-px", type=float, default=1.0, help="Gaussian input noise on the training split (px)")
    pg.add_argument("--tag-size", type=float, default=0.12, help="tag edge (m)")
    pg.add_argument("--desired", type=float, nargs=6, default=[0.0, 0.0, 0.4, 0.0, 0.0, 0.0],
                    metavar=("TX", "TY", "TZ", "TUX", "TUY", "TUZ"), help="desired pose cdMo (m, rad)")
    pg.add_argument("--depth", type=float, nargs=2, default=[0.25, 0.8], metavar=("MIN", "MAX"),
                    help="range of the tag depth (m)")
    pg.add_argument("--roll-max-deg", type=float, default=135.0, help="roll about the optical axis within ± this")
    pg.add_argument("--tilt-max-deg", type=float, default=30.0, help="tilts about x and y within ± this")
    pg.add_argument("--seed", type=int, default=0)
    pg.add_argument("--no-progress", action="store_true")
    pg.set_defaults(func=_cmd_lolimot_generate)
    pf = lsub.add_parser("fit", help="fit one LoLiMoT tree per output", description="Fit and save a model (.npz).")
    pf.add_argument("--data", required=True)
    pf.add_argument("--out", default="out/lolimot/hdvs_lolimot.npz")
    pf.add_argument("--max-models", type=int, nargs="+", default=[10], help="one value, or one per output")
    pf.add_argument("--k-sigma", type=float, default=1.0 / 3.0)
    pf.add_argument("--rmse-target", type=float, default=None, help="stop a tree at this training RMSE")
    pf.add_argument("--validation-fraction", type=float, default=0.0,
                    help="> 0: hold out this share of the training split and keep the best number of models")
    pf.add_argument("--jobs", type=int, default=2, help="processes (one tree per output)")
    pf.add_argument("--no-progress", action="store_true")
    pf.set_defaults(func=_cmd_lolimot_fit)
    pe = lsub.add_parser("evaluate", help="RMSE curves, timings and scikit-learn anchors",
                         description="Writes DIR/lolimot.json, lolimot.md, lolimot.html and figures.")
    pe.add_argument("--data", required=True)
    pe.add_argument("--model", required=True)
    pe.add_argument("--out", default="out/lolimot")
    pe.add_argument("--no-anchors", action="store_true", help="skip the MLP and gradient-boosting anchors")
    pe.set_defaults(func=_cmd_lolimot_evaluate)

    pc = sub.add_parser("calibrate", help="camera intrinsic and hand-eye calibration (thesis §7.1)",
                        description="Calibrate from rendered chessboard views (default) or a folder of real images.")
    csub = pc.add_subparsers(dest="calibrate")
    pci = csub.add_parser("intrinsic", help="intrinsics from chessboard images (cv2.calibrateCamera)")
    _calib_common(pci)
    pci.add_argument("--out", default="out/calibration/camera.yaml")
    pci.set_defaults(func=_cmd_calibrate_intrinsic)
    pch = csub.add_parser("handeye", help="eye-in-hand eMc (cv2.calibrateHandEye, Tsai/Park/Horaud/Daniilidis)")
    _calib_common(pch)
    pch.add_argument("--poses", help="with --images: YAML list of flange poses wMe (tx ty tz θux θuy θuz), one per image")
    pch.add_argument("--method", default="tsai", choices=["tsai", "park", "horaud", "daniilidis"])
    pch.add_argument("--out", default="out/calibration/eMc.yaml")
    pch.set_defaults(func=_cmd_calibrate_handeye)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.version:
        from visuomotor import __version__

        print(__version__)
        return 0
    if not hasattr(args, "func"):
        if args.command in ("bench", "lolimot", "calibrate"):
            parser.parse_args([args.command, "--help"])
        parser.print_help()
        return 2
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
