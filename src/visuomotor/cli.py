"""Command-line interface: ``visuomotor servo`` (one run), ``bench servo`` (the ch. 2 suite), ``lolimot``,
``calibrate``, the chapter-3 RL commands ``train vs``, ``evaluate vs`` and ``sweep vs``, and the disassembly cell:
``cell`` (one skill trial), ``bench cell``, ``disassemble`` (a whole pack, thesis Table 5.1) and
``bench disassembly``."""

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
    if args.latency is not None and args.backend != "mujoco":
        print("error: --latency needs --backend mujoco (the kinematic loop has no perception latency)", file=sys.stderr)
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
                if args.backend == "mujoco":  # the dynamic backend takes its perception from dynamics.detection
                    data["dynamics"] = {**(data.get("dynamics") or {}), "detection": "rendered"}
            sc = scenario_from_dict(data)
        if args.backend == "mujoco":
            from visuomotor.sim.dynamic_loop import simulate_dynamic

            result = simulate_dynamic(sc, args.latency)
        else:
            result = simulate(sc)
            result.summary["backend"] = "kinematic"
    except (ScenarioError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # MuJoCo or its OpenGL backend unavailable (mujoco backend, rendering)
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
    if s.get("backend") == "mujoco":
        rtf = s.get("real_time_factor")
        print(
            f"mujoco backend: latency {s['latency_frames']} frame(s), {s['detection']} detection, physics step "
            f"{1000 * s['physics_dt']:.3g} ms, real-time factor {rtf:.3g}; limit monitor: torque saturation "
            f"{s['torque_saturation_steps']}, joint range {s['joint_range_violation_steps']}, joint speed "
            f"{s['joint_speed_violation_steps']} physics steps (peak |τ|/τ_max {s['peak_torque_ratio']:.2f})"
            if rtf is not None else "mujoco backend"
        )
    print(f"wrote {out / 'run.json'}")
    return 0 if s["success"] else 1


def _cmd_bench_servo(args: argparse.Namespace) -> int:
    from visuomotor.bench.servo import run_servo_bench

    report = run_servo_bench(
        Path(args.out), quick=args.quick, workers=args.workers, resume=not args.no_resume,
        suites=args.suites, progress=_progress(args),
    )
    print(f"report: {report}")
    return 0


def _cmd_bench_contact(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from visuomotor.bench.contact import ContactBenchConfig, run_contact_bench

    fields = _json_arg(args.set, "--set")
    for k in ("rl_episodes", "heightmap_episodes", "bounded_episodes", "jobs", "trials", "lbmpc_samples", "seed"):
        v = getattr(args, k)
        if v is not None:
            fields[k] = v
    try:
        cfg = ContactBenchConfig.quick(**fields) if args.quick else ContactBenchConfig(**fields)
    except ValidationError as exc:
        print(f"invalid benchmark configuration:\n{exc}", file=sys.stderr)
        return 2
    stages = tuple(args.stages.split(",")) if args.stages else None
    run_contact_bench(cfg, args.out, stages=stages)
    print(f"report: {Path(args.out) / 'report.md'} (and report.html, results.json)")
    return 0


def _cmd_sweep_contact(args: argparse.Namespace) -> int:
    from visuomotor.bench.contact import sweep_contact

    try:
        data = sweep_contact(args.seeds, args.out, episodes=args.episodes, surface=args.surface, reward=args.reward,
                             preset=args.preset, backend=args.backend, workers=args.workers,
                             ray_address=args.ray_address, progress=_progress(args))
    except ValueError as exc:
        print(f"invalid sweep: {exc}", file=sys.stderr)
        return 2
    for case, a in data["aggregate"].items():
        print(f"{case}: median RMSE from contact {a['rmse_tracking_mm_median']} mm over seeds {data['seeds']}")
    print(f"written: {Path(args.out) / 'sweep.json'}")
    return 0


def _progress(args: argparse.Namespace) -> bool:
    """Progress bars only on a terminal (and not with --no-progress): redirected output gets no carriage-return
    frames."""
    return not getattr(args, "no_progress", False) and sys.stderr.isatty()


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

        cfg = HDVSDataConfig(n_samples=args.samples, noise_px=args.noise_px, test_noise_px=args.test_noise_px,
                             seed=args.seed, desired_cdMo=args.desired, tag_size=args.tag_size, depth_range=tuple(args.depth),
                             roll_max=math.radians(args.roll_max_deg), tilt_max=math.radians(args.tilt_max_deg))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    bar, update = _bar("generate", _progress(args))
    data = generate(cfg, progress=update)
    bar.close()  # type: ignore[attr-defined]
    print(f"wrote {save_dataset(data, args.out)} ({data['X_train'].shape[0]} train / {data['X_test'].shape[0]} test)")
    return 0


def _cmd_lolimot_fit(args: argparse.Namespace) -> int:
    from visuomotor.learn.hdvs_data import load_dataset
    from visuomotor.learn.hdvs_nn import fit_hdvs_model

    data = load_dataset(args.data)
    mm = args.max_models[0] if len(args.max_models) == 1 else args.max_models
    try:
        bar, update = _bar("fit", _progress(args))
        model = fit_hdvs_model(data, max_models=mm, premise=args.premise, refit=args.refit, progress=update,
                               k_sigma=args.k_sigma, rmse_target=args.rmse_target,
                               validation_fraction=args.validation_fraction,
                               select="validation" if args.validation_fraction > 0 else "last", n_jobs=args.jobs)
        bar.close()  # type: ignore[attr-defined]
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    model.metadata_["dataset"] = str(args.data)
    path = model.save(args.out)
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
    """YAML without anchors: a value that appears twice (the same list object) is written out twice, not as
    ``&id001`` / ``*id001`` (which other tools and readers trip over)."""
    import yaml

    from visuomotor.io import write_text_atomic

    class _NoAliases(yaml.SafeDumper):
        def ignore_aliases(self, data: object) -> bool:
            return True

    write_text_atomic(path, yaml.dump(data, Dumper=_NoAliases, sort_keys=False))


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


def _json_arg(text: str | None, name: str) -> dict:
    import json

    if not text:
        return {}
    try:
        val = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SystemExit(f"{name} must be a JSON object, e.g. '{{\"miscalibration\": 0.3}}': {exc}") from None
    if not isinstance(val, dict):
        raise SystemExit(f"{name} must be a JSON object")
    return val


def _train_run(fields: dict, args: argparse.Namespace, default_out: str) -> tuple[str, dict] | None:
    """Validate ``fields`` (+ ``--set``) as a TrainConfig and train; ``None`` (after printing why) if invalid."""
    from pydantic import ValidationError

    from visuomotor.rl.train import TrainConfig, train

    fields.update(_json_arg(args.set, "--set"))
    try:
        cfg = TrainConfig(**fields)
    except ValidationError as exc:
        print(f"invalid training configuration:\n{exc}", file=sys.stderr)
        return None
    out = args.out or default_out.format(**cfg.model_dump())
    return out, train(cfg, out, resume=not args.no_resume, progress=_progress(args))


def _cmd_train_vs(args: argparse.Namespace) -> int:
    fields = {k: v for k, v in {
        "algo": args.algo, "variant": args.variant, "seed": args.seed, "total_timesteps": args.steps,
        "preset": args.preset, "threshold": args.threshold, "checkpoint_every": args.checkpoint_every,
        "tensorboard": args.tensorboard, "env": _json_arg(args.env, "--env"), "penalty_coef": args.penalty_coef,
        "hp_mode": args.hp_mode,
    }.items() if v is not None}
    run = _train_run(fields, args, "out/train_vs/{algo}-{variant}-s{seed}")
    if run is None:
        return 2
    out, summary = run
    hit = summary["threshold_hit"]
    print(f"{out}: {summary['timesteps']} steps, {summary['episodes']} episodes, final moving average "
          f"{summary['final_moving_average']}, threshold hit: {hit['timesteps'] if hit else 'no'}")
    return 0


def _cmd_train_contact(args: argparse.Namespace) -> int:
    env = _json_arg(args.env, "--env")
    if args.reward is not None:
        env["reward"] = args.reward
    if args.dr is not None:
        env["dr"] = args.dr
    fields = {k: v for k, v in {
        "task": "contact_heightmap" if args.surface == "heightmap" else "contact", "algo": args.algo, "seed": args.seed,
        "total_timesteps": args.steps, "max_episodes": args.episodes, "preset": args.preset,
        "threshold": args.threshold, "checkpoint_every": args.checkpoint_every, "tensorboard": args.tensorboard,
        "env": env, "eval_every": args.eval_every, "threshold_on": "train",
    }.items() if v is not None}
    run = _train_run(fields, args, "out/train_contact/{task}-{algo}-s{seed}")
    if run is None:
        return 2
    out, summary = run
    print(f"{out}: {summary['timesteps']} steps, {summary['episodes']} episodes, final moving average "
          f"{summary['final_moving_average']}, last evaluation {summary['last_eval_return']}")
    return 0


def _cmd_evaluate_vs(args: argparse.Namespace) -> int:
    from visuomotor.io import write_json_atomic
    from visuomotor.rl.evaluate import evaluate, expert_methods, load_run_policy
    from visuomotor.rl.report import write_eval_report

    env_cfg = _json_arg(args.env, "--env")
    methods = expert_methods(env_cfg) if not args.no_experts else {}
    for run in args.runs:
        name = Path(run).name
        methods[name] = load_run_policy(run)
    if not methods:
        print("nothing to evaluate: give run folders or drop --no-experts", file=sys.stderr)
        return 2
    seeds = list(range(args.first_seed, args.first_seed + args.episodes))
    res = evaluate(methods, seeds, keep_traces=1)
    out = Path(args.out)
    write_json_atomic(out / "evaluation.json", res)
    write_eval_report(res, out, runs={Path(r).name: r for r in args.runs})
    for k, v in res.items():
        s = v["summary"]
        print(f"{k:>24}: avg reward {s['return']['mean']:9.1f}  2-D RMSE {s['rmse_2d_px']['mean']:6.2f} px  "
              f"failures {s['failures']}/{s['episodes']}")
    print(f"report: {out / 'report.html'}")
    return 0


def _cmd_sweep_vs(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from visuomotor.rl.sweep import SweepConfig, rebuild_sweep, run_sweep

    if args.report_only:
        if not (Path(args.out) / "sweep.json").exists():
            print(f"--report-only needs a finished sweep in {args.out} (sweep.json)", file=sys.stderr)
            return 2
        data = rebuild_sweep(args.out)
        print(data["aggregate"].get("train_reduction_note", ""))
        print(f"report: {Path(args.out) / 'report.html'}")
        return 0

    fields = {k: v for k, v in {
        "variants": args.variants, "seeds": args.seeds, "algo": args.algo, "total_timesteps": args.steps,
        "preset": args.preset, "threshold": args.threshold, "backend": args.backend, "workers": args.workers,
        "ray_address": args.ray_address, "env": _json_arg(args.env, "--env"), "train": _json_arg(args.set, "--set"),
    }.items() if v is not None}
    if args.eval_episodes is not None:
        fields["eval_seeds"] = list(range(100_000, 100_000 + args.eval_episodes))
    if args.ray_address and args.backend is None:
        fields["backend"] = "ray"
    try:
        cfg = SweepConfig(**fields)
    except ValidationError as exc:
        print(f"invalid sweep configuration:\n{exc}", file=sys.stderr)
        return 2
    data = run_sweep(cfg, args.out, progress=_progress(args))
    agg = data["aggregate"]
    for v, d in agg["variants"].items():
        print(f"{v:>9}: reached {d['train']['reached']}/{d['runs']} (train) {d['eval']['reached']}/{d['runs']} (eval), "
              f"median steps {d['train']['median_steps']}, final eval avg reward {d['eval_return_mean']:.1f}")
    print(agg.get("train_reduction_note", ""))
    print(f"report: {Path(args.out) / 'report.html'}")
    return 0


# ---- disassembly cell --------------------------------------------------------------------------------------------
def _cell_list(pack_name: str) -> int:
    import textwrap

    from visuomotor.disassembly.faults import APPLICABLE, EXPECTED_REASONS, FAULTS
    from visuomotor.disassembly.pack import PackError, available_packs, load_pack
    from visuomotor.disassembly.setups import available_setups, load_setup
    from visuomotor.disassembly.skills import SKILLS
    from visuomotor.disassembly.trial import DEFAULT_SETUP, target_pool

    def wrap(items: list[str], first: str = "    ", rest: str = "    ") -> str:
        return textwrap.fill(", ".join(items), width=118, initial_indent=first, subsequent_indent=rest,
                             break_on_hyphens=False)

    try:
        pack = load_pack(pack_name)
    except PackError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print("packs: " + ", ".join(available_packs()) + " (or a path to a .yaml/.json pack file)")
    print("setups:")
    for name in available_setups():
        s = load_setup(name)
        arms = ", ".join(f"{a.id} ({a.tool_spec().kind})" for a in s.arms)
        print(f"  {name}: {s.title or s.description}\n    arms: {arms}; overview cameras: "
              f"{', '.join(c.id for c in s.cameras) or '—'}; fixtures: {', '.join(s.fixtures) or '—'}")
    print("skills:")
    for name, cls in SKILLS.items():
        kinds = cls.tool_kind if isinstance(cls.tool_kind, str) else " or ".join(cls.tool_kind)
        try:
            pool = target_pool(pack, name)
        except Exception as exc:  # noqa: BLE001 - a listing never fails for one skill
            pool, note = [], f" (no target pool: {exc})"
        else:
            note = ""
        print(f"  {name}: tool {kinds}; default setup {DEFAULT_SETUP.get(name, '—')}; faults: "
              f"{', '.join(APPLICABLE.get(name, ())) or '—'}")
        print(f"    default target: {pool[0] if pool else '—'}{note}")
        if pool:
            print(wrap(pool, "    benchmark targets: ", " " * 23))
    print("faults (NAME or NAME:PROBABILITY, comma-separated):")
    for name, ranges in FAULTS.items():
        mag = ", ".join(f"{k} {lo:g}..{hi:g}" for k, (lo, hi) in ranges.items())
        skills = [s for s, fs in APPLICABLE.items() if name in fs and s in SKILLS]
        print(f"  {name}: {mag}; applies to {', '.join(skills) or '—'}; handled if the skill ends with "
              f"{' | '.join(EXPECTED_REASONS.get(name, ())) or '—'} (or succeeds)")
    by_type: dict[str, list[str]] = {}
    for c in pack.components.values():
        by_type.setdefault(c.type, []).append(c.id)
    for f in pack.fasteners.values():
        by_type.setdefault(f"fastener ({f.kind})", []).append(f.id)
    print(f"pack {pack.name} items ({len(pack.components)} components, {len(pack.fasteners)} fasteners):")
    for kind, ids in by_type.items():
        print(f"  {kind} ({len(ids)}):")
        print(wrap(ids))
    return 0


def _cell_config(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    """Validate the ``cell`` arguments without building the simulation: ``(TrialConfig, None)`` or
    ``(None, message)`` naming the valid choices."""
    from types import SimpleNamespace

    from pydantic import ValidationError

    from visuomotor.disassembly.faults import APPLICABLE, parse_faults
    from visuomotor.disassembly.outcome import SkillError
    from visuomotor.disassembly.pack import PackError, load_pack
    from visuomotor.disassembly.setups import load_setup
    from visuomotor.disassembly.skills import SKILLS
    from visuomotor.disassembly.trial import DEFAULT_SETUP, TrialConfig, target_pool

    if args.skill is None:
        return None, f"--skill is required (one of: {', '.join(SKILLS)}); --list prints skills, targets and faults"
    if args.skill not in SKILLS:
        return None, f"unknown skill {args.skill!r}; valid skills: {', '.join(SKILLS)}"
    params: dict[str, float] = {}
    for item in args.param or []:
        name, eq, value = item.partition("=")
        try:
            params[f"parameters.{name.strip()}"] = float(value)
        except ValueError:
            return None, f"--param takes NAME=NUMBER, got {item!r}"
        if not eq or not name.strip():
            return None, f"--param takes NAME=NUMBER, got {item!r}"
    try:
        pack = load_pack(args.pack, params)
    except PackError as exc:
        return None, str(exc)
    setup_name = args.setup or DEFAULT_SETUP.get(args.skill)
    if setup_name is None:
        return None, f"skill {args.skill} has no default setup; give --setup NAME"
    try:
        setup = load_setup(setup_name)
    except PackError as exc:
        return None, str(exc)
    try:
        faults = parse_faults(args.faults)
    except ValueError as exc:
        return None, str(exc)
    applicable = APPLICABLE.get(args.skill, ())
    wrong = [f for f in faults if f not in applicable]
    if wrong:
        return None, (f"fault(s) {', '.join(wrong)} do not apply to {args.skill}; faults of {args.skill}: "
                      f"{', '.join(applicable) or 'none'}")
    try:
        pool = target_pool(pack, args.skill)
    except SkillError:
        pool = []
    hint = f"; {args.skill} targets of the benchmark: {', '.join(pool)}" if pool else ""
    target = args.target or (pool[0] if pool else None)
    if target is None:
        return None, f"skill {args.skill} has no default target; give --target ID"
    try:
        pack.get(target)
    except KeyError as exc:
        return None, f"{exc.args[0]}{hint}"
    try:  # the skill's own check of the kind of target (it reads only the pack)
        SKILLS.make(args.skill).check_target(SimpleNamespace(pack=pack, setup=setup), target)
    except SkillError as exc:
        return None, f"{exc}{hint}"
    except AttributeError:
        pass  # a check that needs the running cell: run_trial repeats it
    camera = args.camera
    if camera is not None:
        names = [c.id for c in setup.cameras] + [f"{a.id}/eye" for a in setup.arms if a.camera is not None]
        bare = camera[4:] if camera.startswith("cam:") else camera
        if bare not in names:
            return None, f"unknown camera {camera!r} in {setup.name}; cameras: {', '.join(names)}"
        camera = bare if "/" in bare else f"cam:{bare}"
    try:
        cfg = TrialConfig(pack=args.pack, setup=setup_name, skill=args.skill, target=target, faults=faults,
                          seed=args.seed, video=bool(args.video or args.camera), video_camera=camera,
                          video_fps=args.fps, pack_params=params)
    except ValidationError as exc:
        return None, "invalid trial: " + "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors())
    return cfg, None


def _cmd_cell(args: argparse.Namespace) -> int:
    if args.list:
        return _cell_list(args.pack)
    cfg, err = _cell_config(args)
    if err is not None:
        print(f"error: {err}", file=sys.stderr)
        return 2
    from visuomotor.disassembly.trial import run_trial, write_gif
    from visuomotor.io import write_json_atomic

    try:
        res = run_trial(cfg)
    except ValueError as exc:  # SkillError / PackError raised while setting up the trial
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # MuJoCo or its OpenGL backend unavailable (video)
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    s = res.summary()
    write_json_atomic(out / "run.json", {"config": cfg.model_dump(mode="json"), "summary": s,
                                         "trace": {k: list(v) for k, v in res.outcome.trace.items()}})
    wrote = [str(out / "run.json")]
    if cfg.video:
        if res.frames:
            wrote.append(str(write_gif(out / "run.gif", res.frames, cfg.video_fps)))
        else:
            print("warning: no video frames were rendered", file=sys.stderr)
    ok = bool(s["success"] and s["verdict_success"])
    if s["success"]:
        what = ("success" if s["verdict_success"]
                else f"SILENT FAILURE (claimed success, referee: {s['verdict_reason']})")
    else:
        what = f"failed: {s['reason']}" + (f" ({s['message']})" if s.get("message") else "")
        if s["verdict_success"]:
            what += " although the referee finds the task done"
    faults = ", ".join(s.get("faults") or {}) or "none"
    rec = f", recoveries: {', '.join(s['recoveries'])}" if s.get("recoveries") else ""
    print(f"{cfg.skill} {s['target']} ({cfg.setup}, seed {cfg.seed}, faults {faults}): {what}; {s['sim_time_s']:.1f} s "
          f"sim in {s['wall_time_s']:.1f} s, peak force {s['peak_force_n']:.1f}/{s['force_limit_n']:.0f} N{rec} "
          f"-> {', '.join(wrote)}")
    return 0 if ok else 1


def _cmd_bench_cell(args: argparse.Namespace) -> int:
    from visuomotor.bench.cell import run_cell_bench

    skills = [s.strip() for s in args.skills.split(",") if s.strip()] if args.skills else None
    dyn = True if args.with_dynamic_servo else (False if args.without_dynamic_servo else None)
    try:
        res = run_cell_bench(args.out, quick=args.quick, seeds=args.seeds, skills=skills, workers=args.workers,
                             resume=args.resume, pack=args.pack, with_dynamic_servo=dyn,
                             only_conditions=[c.strip() for c in args.conditions.split(",") if c.strip()]
                             if args.conditions else None, render=not args.no_render,
                             progress=False if args.no_progress else None)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"interrupted: finished trials are in {Path(args.out) / 'trials.jsonl'}; rerun with --resume",
              file=sys.stderr)
        return 130
    for g in res["groups"]:
        h = g["handled"]
        print(f"{g['skill']:>12} {g['condition']:<16} n={g['n']:<3} "
              f"verified {100 * (g['verified']['rate'] or 0):5.1f} % "
              f"claimed {100 * (g['claimed']['rate'] or 0):5.1f} %"
              + (f" handled {100 * (h['rate'] or 0):5.1f} %" if h else "")
              + f" silent {g['silent_failures']} sim {g['sim_time_s']['mean'] or 0:.1f} s")
    judged = [t for t in res["targets"] if t["passed"] is not None]
    for t in res["targets"]:
        mark = {True: "PASS", False: "FAIL", None: "n/a "}[t["passed"]]
        print(f"{mark} {t['target']} [{t['scope']}]: {t['display']}")
    print(f"targets met: {sum(bool(t['passed']) for t in judged)}/{len(judged)}; "
          f"report: {Path(args.out) / 'report.html'} (and report.md, results.json)")
    return 0


# ---- whole-pack disassembly -----------------------------------------------------------------------------------
def _split_list(items: list[str] | None) -> list[str]:
    """Repeatable options that also take comma lists: ``--stack a --stack b,c`` → ``[a, b, c]``."""
    return [x.strip() for item in items or [] for x in item.split(",") if x.strip()]


def _pack_params(items: list[str] | None) -> tuple[dict[str, float], str | None]:
    params: dict[str, float] = {}
    for item in items or []:
        name, eq, value = item.partition("=")
        if not eq or not name.strip():
            return {}, f"--param takes NAME=NUMBER, got {item!r}"
        try:
            params[f"parameters.{name.strip()}"] = float(value)
        except ValueError:
            return {}, f"--param takes NAME=NUMBER, got {item!r}"
    return params, None


def _one_line(exc: Exception) -> str:
    from pydantic import ValidationError

    if isinstance(exc, ValidationError):
        return "invalid configuration: " + "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}"
                                                     for e in exc.errors())
    return " ".join(str(exc).split())


def _disassemble_config(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    """Validate the ``disassemble`` arguments without planning: ``(DisassembleConfig, None)`` or ``(None, message)``
    naming the valid choices."""
    from pydantic import ValidationError

    from visuomotor.disassembly.outcome import SkillError
    from visuomotor.disassembly.pack import PackError, load_pack
    from visuomotor.disassembly.setups import load_setup
    from visuomotor.planning.operator import OPERATOR_NAMES
    from visuomotor.planning.plan import PlanError
    from visuomotor.planning.run import DisassembleConfig, parse_fault_spec, resolve_setup, resolve_stacks

    params, err = _pack_params(args.param)
    if err is not None:
        return None, err
    try:
        pack = load_pack(args.pack, params)
        stacks = resolve_stacks(list(pack.stacks), _split_list(args.stack))  # the pack's ids: resume compares them
        setup = resolve_setup(args.setup)
        load_setup(setup)
        if args.operator not in OPERATOR_NAMES:
            raise PlanError(f"unknown operator {args.operator!r}; valid operators: {', '.join(OPERATOR_NAMES)}")
        try:
            faults = parse_fault_spec(args.faults)
        except ValueError as exc:
            if "could not convert" in str(exc):  # all:abc
                raise ValueError(f"--faults: {exc}; give NAME[:P] or all:P with P in [0, 1]") from None
            raise
        cfg = DisassembleConfig(pack=args.pack, stacks=stacks, setup=setup, faults=faults,
                                operator=args.operator, seed=args.seed, retries=args.retries, pack_params=params)
    except (PlanError, PackError, SkillError, ValidationError, ValueError) as exc:
        return None, _one_line(exc)
    return cfg, None


def _list_steps(cfg) -> int:  # type: ignore[no-untyped-def]
    from visuomotor.disassembly.pack import load_pack
    from visuomotor.planning.plan import build_plan
    from visuomotor.planning.run import resolve_stacks

    pack = load_pack(cfg.pack, cfg.pack_params)
    plan = build_plan(pack, resolve_stacks(list(pack.stacks), cfg.stacks) or None, cfg.goal)
    print(f"plan of {pack.name} (stacks {', '.join(plan.stacks)}; goal: {plan.goal}): "
          f"{plan.graph.number_of_nodes()} tasks, {plan.graph.number_of_edges()} precedence edges")
    print(f"{'step':>4}  {'level':<5} {'status':<16} {'tasks':>5}  name")
    for s in plan.steps:
        print(f"{s.step:>4}  {s.level:<5} {s.status:<16} {len(s.tasks):>5}  {s.name}")
    counts, thesis, tasks = plan.counts(), plan.thesis_counts, plan.task_counts()
    print("planned steps per level (thesis Table 5.1): "
          + ", ".join(f"{lv} {counts[lv]} ({thesis.get(lv, '?')})" for lv in counts)
          + "; tasks per level: " + ", ".join(f"{lv} {tasks[lv]}" for lv in tasks))
    return 0


def _plan_only(cfg, out: Path) -> int:  # type: ignore[no-untyped-def]
    from visuomotor.io import write_json_atomic
    from visuomotor.planning.run import plan_json, prepare

    prep = prepare(cfg)
    plan = prep["plan"]
    write_json_atomic(out / "plan.json", plan_json(plan, prep))
    m, s1 = prep["schedule"].makespan_s, prep["single"].makespan_s
    ex = sorted(set(prep["assign"].values()))
    sym, cmp = prep["symbolic"], prep["comparison"]
    print(f"plan of {plan.pack} (stacks {', '.join(plan.stacks)}): {plan.graph.number_of_nodes()} tasks on "
          f"{', '.join(ex)}")
    print(f"planned makespan {m / 60:.1f} min vs single arm {s1 / 60:.1f} min (ratio "
          f"{m / s1 if s1 > 0 else float('nan'):.2f}); planning time {prep['planning_s']:.3f} s (plan build "
          f"{prep['build_s']:.3f} s)")
    print(f"symbolic planner {sym.engine}: {sym.status} in {sym.solve_s:.2f} s; "
          f"{'agrees' if cmp.agree else 'DISAGREES'} with the topological fallback")
    print(f"wrote {out / 'plan.json'}")
    return 0


def _cmd_console(args: argparse.Namespace) -> int:
    from visuomotor.console.app import serve
    from visuomotor.console.live import LiveCell
    from visuomotor.disassembly.pack import PackError
    from visuomotor.teleop.tasks import TeleopError

    try:
        w, h = _parse_size(args.size)
        live = LiveCell(pack=args.pack, setup=args.setup, task=args.task, target=args.target, seed=args.seed,
                        size=(w, h), fps=args.fps)
        server = serve(live, host=args.host, port=args.port)
    except (TeleopError, PackError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    live.start()
    print(f"operator console on http://{args.host}:{args.port}/ ({live.arm.id} on {live.target}); Ctrl-C stops it")
    try:
        server.run()
    finally:
        live.stop()
    return 0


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


def _parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"size must be WxH, e.g. 640x480, got {text!r}") from None
    return w, h


def _cmd_teleop(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from visuomotor.disassembly.outcome import SkillError
    from visuomotor.disassembly.pack import PackError
    from visuomotor.io import write_json_atomic
    from visuomotor.teleop.recording import save_lerobot, save_robomimic
    from visuomotor.teleop.tasks import TeleopError, TeleopTaskConfig, run_teleop_task

    try:
        cfg = TeleopTaskConfig(task=args.task, mapping=args.mapping, pack=args.pack, setup=args.setup,
                               target=args.target, seed=args.seed, pos_scale=args.pos_scale,
                               force_preset=args.force_preset)
        res = run_teleop_task(cfg)
    except (TeleopError, PackError, SkillError, ValidationError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    summary = res.summary()
    write_json_atomic(out / "summary.json", summary)
    if res.episode is not None:
        save_robomimic(out / "demo.hdf5", [res.episode])
        save_lerobot(out / "lerobot", [res.episode], overwrite=True)
    ok = "done" if res.success else f"FAILED ({res.reason}: {res.message})"
    print(f"{cfg.task} by a simulated operator ({cfg.mapping}): {ok} in {res.time_s:.1f} s, peak force "
          f"{res.peak_force_n:.1f} N, {res.clutches} clutch cycles; {out}/summary.json, demo.hdf5, lerobot/")
    return 0 if res.success else 1


def _cmd_disassemble(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from visuomotor.disassembly.outcome import SkillError
    from visuomotor.disassembly.pack import PackError
    from visuomotor.planning.plan import PlanError

    cfg, err = _disassemble_config(args)
    if err is not None:
        print(f"error: {err}", file=sys.stderr)
        return 2
    out = Path(args.out)
    bad = (PlanError, PackError, SkillError, ValidationError)
    try:
        if args.list_steps:
            return _list_steps(cfg)
        if args.plan_only:
            return _plan_only(cfg, out)
        from visuomotor.planning.run import disassemble

        op = None
        if cfg.operator == "console":
            from visuomotor.console.operator import ConsoleOperator

            op = ConsoleOperator(port=args.port)
        summary = disassemble(cfg, out, resume=args.resume, progress=lambda m: print(m, flush=True),
                              report=not args.no_report, operator=op)
    except bad as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"interrupted: finished tasks are in {out / 'state.json'}; rerun with --resume", file=sys.stderr)
        return 130
    s = summary

    def num(key: str, spec: str, scale: float = 1.0, unit: str = "") -> str:
        v = s.get(key)
        return "—" if v is None else f"{float(v) / scale:{spec}}{unit}"

    what = "completed" if s["completed"] else f"NOT completed ({s['status']}" + (
        f"; {s['aborted']})" if s.get("aborted") else ")")
    print(f"{what}: {s['steps_done']}/{s['steps_total']} tasks ({s['steps_auto']} automatic, {s['steps_teleop']} by "
          f"the operator), automated share {num('automated_share', '.2f')}, {s['retries']} retries; makespan "
          f"{num('makespan_s', '.1f', 60, ' min')} vs single arm {num('single_arm_makespan_s', '.1f', 60, ' min')} "
          f"(ratio {num('makespan_ratio', '.2f')}); planning {num('planning_s', '.3f', unit=' s')}, {s['replans']} "
          f"re-plans (max {num('replan_s_max', '.3f', unit=' s')})")
    print(f"wrote {out / 'summary.json'}" + ("" if args.no_report else f", report: {out / 'report.html'}"))
    return 0 if s["completed"] else 1


def _cmd_bench_console(args: argparse.Namespace) -> int:
    from visuomotor.bench.console import run_console_bench

    try:
        w, h = _parse_size(args.size)
        res = run_console_bench(args.out, duration_s=args.duration, size=(w, h), fps=args.fps)
    except ValueError as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    for t in res["targets"]:
        mark = {True: "PASS", False: "MISS", None: "n/a "}[t["passed"]]
        v = "—" if t["value"] is None else f"{t['value']:.1f}"
        print(f"{mark} {t['target']}: {v}")
    print("frames/s per view: " + ", ".join(f"{k} {v:.1f}" for k, v in res["fps_per_view"].items()))
    print(f"report: {Path(args.out) / 'report.md'}")
    return 0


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


def _cmd_bench_teleop(args: argparse.Namespace) -> int:
    from visuomotor.bench.teleop import run_teleop_bench

    try:
        res = run_teleop_bench(args.out, quick=args.quick, seeds=args.seeds, workers=args.workers,
                               resume=not args.fresh)
    except ValueError as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"interrupted: finished items are in {Path(args.out) / 'partial.jsonl'}; rerun to resume",
              file=sys.stderr)
        return 130
    for r in res["rows"]:
        if "success" in r:
            s = r["success"]
            t = r["time_mean_s"]
            print(f"{r['task']:<22} {r['mapping']:<13} success {s['k']}/{s['n']}, mean time "
                  f"{'—' if t is None else f'{t:.0f} s'}, peak force {r['peak_force_n']:.1f} N")
    for t in res["targets"]:
        mark = {True: "PASS", False: "MISS", None: "n/a "}[t["passed"]]
        print(f"{mark} {t['target']}: {t['value']}")
    print(f"report: {Path(args.out) / 'report.html'}")
    return 1 if res["crashed_items"] else 0


def _cmd_bench_disassembly(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from visuomotor.bench.disassembly import run_disassembly_bench

    try:
        res = run_disassembly_bench(args.out, quick=args.quick, seeds=args.seeds, rates=args.rates, pack=args.pack,
                                    stacks=_split_list(args.stack) if args.stack else None, setup=args.setup,
                                    workers=args.workers, resume=args.resume,
                                    progress=False if args.no_progress else None)
    except (ValueError, ValidationError) as exc:  # PlanError, PackError: unknown pack, stack, set-up, rate
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"interrupted: every run checkpoints in {Path(args.out) / 'runs'}; rerun with --resume",
              file=sys.stderr)
        return 130
    for g in res["rates"]:
        c, sh, mr = g["completed"], g["automated_share"], g["makespan_ratio"]
        print(f"rate {g['rate']:<4g} runs {g['n']}: completed {100 * (c['rate'] or 0):.0f} %, automated share "
              f"mean {sh['mean'] if sh['mean'] is not None else float('nan'):.3f}, takeovers after failure "
              f"{g['takeovers_after_failure']}, retries {g['retries_total']}, makespan ratio mean "
              f"{mr['mean'] if mr['mean'] is not None else float('nan'):.2f}")
    judged = [t for t in res["targets"] if t["passed"] is not None]
    for t in res["targets"]:
        mark = {True: "PASS", False: "MISS", None: "n/a "}[t["passed"]]
        print(f"{mark} {t['target']} [{t['scope']}]: {t['display']}")
    print(f"targets met: {sum(bool(t['passed']) for t in judged)}/{len(judged)}; "
          f"report: {Path(args.out) / 'report.html'} (and report.md, results.json)")
    return 0


def _teleop_task_args(p: argparse.ArgumentParser) -> None:
    """The task, pack, set-up, target and seed of a teleoperated task (``teleop``, ``console``)."""
    p.add_argument("--task", default="unbolt",
                   help="unbolt | remove_fastener | remove_part | sort | cut (default unbolt)")
    p.add_argument("--pack", default="leaf2011")
    p.add_argument("--setup", default=None, help="cell set-up (default: setup3 for cut, setup1 otherwise)")
    p.add_argument("--target", default=None, help="pack item id (default: the cell benchmark's first target)")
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
    ps.add_argument("--backend", choices=("kinematic", "mujoco"), default="kinematic",
                    help="kinematic: joint velocities integrated perfectly (default); mujoco: the camera arm in "
                         "MuJoCo dynamics under joint impedance, perception from the scenario's dynamics block "
                         "(needs a robot)")
    ps.add_argument("--latency", type=int, metavar="N",
                    help="with --backend mujoco: the controller uses the detection of N control periods earlier "
                         "(0-10; overrides dynamics.latency_frames)")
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
                     help="subset of suites: classic case1 case2 case3 random random_nn (the learned laws only) rendered lolimot perf (default: all but random_nn, whose cases random includes)")
    pbs.add_argument("--no-resume", action="store_true", help="ignore DIR/partial.jsonl and start over")
    pbs.add_argument("--no-progress", action="store_true", help="no progress bar")
    pbs.set_defaults(func=_cmd_bench_servo)

    pbc = bsub.add_parser("contact", help="the chapter-4 contact-rich path-following benchmark", description=(
        "Env speed, demonstrations and workspace volumes, TD3 training (cases 1-3, resumable), LBMPC, the Table 4.3 "
        "case studies against FDM-H/L, LBMPC and a hybrid force/position controller, heightmap paths and Table 4.6; "
        "writes DIR/results.json, DIR/report.md and DIR/report.html. A rerun continues where it stopped."))
    pbc.add_argument("--out", default="out/bench_contact")
    pbc.add_argument("--quick", action="store_true", help="CI-sized run of the same code paths (minutes)")
    pbc.add_argument("--rl-episodes", type=int, default=None, help="case-1 training episodes (default 3000)")
    pbc.add_argument("--heightmap-episodes", type=int, default=None, help="case-2 training episodes (default 2000)")
    pbc.add_argument("--bounded-episodes", type=int, default=None, help="case-3 episodes per bound (default 900)")
    pbc.add_argument("--jobs", type=int, default=None, help="training runs in parallel (default 2)")
    pbc.add_argument("--trials", type=int, default=None, help="Table 4.6 randomized trials (default 20)")
    pbc.add_argument("--lbmpc-samples", type=int, default=None, help="LBMPC training transitions (default 100000)")
    pbc.add_argument("--seed", type=int, default=None)
    pbc.add_argument("--stages", default=None, help="comma-separated subset of: throughput, demonstrations, "
                     "training, lbmpc, cases, heightmaps, bounded_trials")
    pbc.add_argument("--set", default=None, help="JSON object of further ContactBenchConfig fields")
    pbc.set_defaults(func=_cmd_bench_contact)

    pbl = bsub.add_parser("cell", help="the disassembly-cell benchmark (every skill, nominal and under faults)",
                          description=(
        "For each skill: the nominal condition and one condition per applicable fault (probability 1), each over N "
        "seeded trials (targets cycle through the skill's target pool), in a process pool; finished trials go to "
        "DIR/trials.jsonl at once (--resume skips them). Writes DIR/results.json, DIR/report.md and DIR/report.html "
        "with the targets (nominal verified success, fault handled, silent failures, force and joint/torque limits, "
        "real-time factor, render speed) as PASS/FAIL with the measured numbers."))
    pbl.add_argument("--out", default="out/bench_cell", help="output folder (default: out/bench_cell)")
    pbl.add_argument("--quick", action="store_true", help="3 seeds per condition, no dynamic servo rerun")
    pbl.add_argument("--seeds", type=int, default=None, help="trials per skill × condition (default 20, quick 3)")
    pbl.add_argument("--skills", default=None, help="comma-separated subset of the skills (default: all)")
    pbl.add_argument("--conditions", default=None,
                     help="comma-separated subset of the conditions: nominal and/or fault names (default: all)")
    pbl.add_argument("--pack", default="leaf2011", help="pack name or file (default leaf2011)")
    pbl.add_argument("--workers", type=int, default=None, help="worker processes (default: min(2, CPUs))")
    pbl.add_argument("--resume", action="store_true", help="keep the finished trials of DIR/trials.jsonl")
    pbl.add_argument("--with-dynamic-servo", action="store_true",
                     help="also rerun thesis case 1 in MuJoCo dynamics (default on without --quick, ~2.5 min)")
    pbl.add_argument("--without-dynamic-servo", action="store_true", help="skip the dynamic servo rerun")
    pbl.add_argument("--no-render", action="store_true", help="skip the render-speed trial (overview video)")
    pbl.add_argument("--no-progress", action="store_true", help="no progress bar (log lines instead)")
    pbl.set_defaults(func=_cmd_bench_cell)

    pbk = bsub.add_parser("console", help="the operator console's key-to-frame latency and frames/s per view",
                          description=("Runs the console in this process and a WebSocket client on 127.0.0.1 that "
                                       "presses keys; writes DIR/results.json and DIR/report.md."))
    pbk.add_argument("--out", default="out/bench_console", help="output folder (default: out/bench_console)")
    pbk.add_argument("--duration", type=float, default=10.0, help="seconds measured (default 10)")
    pbk.add_argument("--fps", type=float, default=20.0, help="frames/s requested per view (default 20)")
    pbk.add_argument("--size", default="640x480", help="view size WxH (default 640x480)")
    pbk.set_defaults(func=_cmd_bench_console)

    pbs = bsub.add_parser("tracked-servo", help="chapter-2 servoing on a tracked module (no tag) from random starts",
                          description=(
        "Random Panda eye-in-hand starts, IBVS/PBVS/HDVS in the rendered MuJoCo loop with the four corners of a "
        "Leaf module's face from the model-based edge tracker. Writes DIR/results.json and DIR/report.{md,html}. "
        "Exit 0 when every law converges in at least 90 % of the starts, 1 when not, 2 on bad input."))
    pbs.add_argument("--starts", type=int, default=10, help="random starts (default 10)")
    pbs.add_argument("--workers", type=int, default=1)
    pbs.add_argument("--out", type=Path, default=Path("out/bench_tracked_servo"),
                     help="output folder (default: out/bench_tracked_servo)")
    pbs.set_defaults(func=_cmd_bench_tracked_servo)
    pbt = bsub.add_parser("teleop", help="Table 5.4 analogue: simulated operators on both teleoperation mappings",
                          description=(
        "Unbolting (4x), nut/bolt removal (8x), cover removal, sorting (2x) and cutting by the simulated operator "
        "through the haptic stylus "
        "(Cartesian mapping) and the leader arm (joint mirroring), N seeds each: success rate, completion time with "
        "phase shares, failure causes, peak force, SMD between the mappings, recording overhead; the thesis' "
        "Table 5.4 beside ours. Writes DIR/results.json, report.md, report.html; items checkpoint to "
        "DIR/partial.jsonl and a rerun resumes. Exit 1 if any item crashed."))
    pbt.add_argument("--out", default="out/bench_teleop", help="output folder (default: out/bench_teleop)")
    pbt.add_argument("--quick", action="store_true", help="one target per task, one seed (about a minute)")
    pbt.add_argument("--seeds", type=int, default=None, help="trials per task and mapping (default 10, quick 1)")
    pbt.add_argument("--workers", type=int, default=1, help="items in parallel (default 1)")
    pbt.add_argument("--fresh", action="store_true", help="ignore DIR/partial.jsonl and run everything again")
    pbt.set_defaults(func=_cmd_bench_teleop)

    pbd = bsub.add_parser("disassembly", help="whole-pack disassembly under fault rates (thesis Table 5.1)",
                          description=(
        "One 'visuomotor disassemble' run per fault rate (every fault at probability R per attempt) and seed, into "
        "DIR/runs/<R>_s<seed>/ with its own report, in a process pool; every run checkpoints after each task, "
        "--resume skips finished runs and resumes unfinished ones. Writes DIR/results.json, DIR/report.md and "
        "DIR/report.html with the targets (completion, precedence, automated share at rate 0, multi- vs "
        "single-arm makespan, planning and re-planning time) as PASS/MISS with the measured numbers."))
    pbd.add_argument("--out", default="out/bench_disassembly", help="output folder (default: out/bench_disassembly)")
    pbd.add_argument("--quick", action="store_true", help="pack mini_stack, rates 0 and 0.3, 1 seed (minutes)")
    pbd.add_argument("--seeds", type=int, default=None, help="runs per fault rate (default 2, quick 1)")
    pbd.add_argument("--rates", default=None, help="comma-separated fault probabilities (default 0,0.1,0.3; "
                     "quick 0,0.3)")
    pbd.add_argument("--pack", default=None, help="pack name or file (default leaf2011, quick mini_stack)")
    pbd.add_argument("--stack", action="append", default=None, metavar="STACK",
                     help="stack(s) in scope, repeatable or comma list (default front-left for leaf2011, else all)")
    pbd.add_argument("--setup", default=None, help="cell set-up: 1, 3, setup1, setup3 or a file (default setup1)")
    pbd.add_argument("--workers", type=int, default=1, help="runs in parallel (default 1)")
    pbd.add_argument("--resume", action="store_true", help="skip finished runs, resume unfinished ones")
    pbd.add_argument("--no-progress", action="store_true", help="no progress bar (log lines instead)")
    pbd.set_defaults(func=_cmd_bench_disassembly)

    pda = sub.add_parser("disassemble", help="plan and execute the disassembly of a pack (thesis Table 5.1)",
                         description=(
        "Expands thesis Table 5.1 onto the pack, allocates the tasks to the cell's arms and the operator, schedules "
        "them and runs the behaviour tree in the simulated cell (retries, operator takeover, re-planning), "
        "checkpointing after every task. Writes DIR/config.json, plan.json, state.json, log.jsonl, summary.json "
        "and report.html/.md with figures. Exit code 0 if the pack was taken apart to sorted modules, 1 if not, 2 "
        "on bad input (the message lists the valid names)."))
    pda.add_argument("--pack", default="leaf2011", help="pack name or file (default leaf2011)")
    pda.add_argument("--stack", action="append", default=None, metavar="STACK",
                     help="stack(s) in scope, repeatable or comma list, e.g. front-left (default: every stack)")
    pda.add_argument("--setup", default="setup1", help="cell set-up: 1, 3, setup1, setup3 or a file (default setup1)")
    pda.add_argument("--faults", default=None,
                     help="faults per attempt: 'all:0.1' (every fault) or e.g. 'seized_bolt:0.2,pose_error:0.1'")
    pda.add_argument("--operator", default="simulated", help="simulated (default: the simulated person "
                     "teleoperates the arm, or works by hand), prompt (asks at the terminal) or console (the web "
                     "console on --port flags each step; done/abort there)")
    pda.add_argument("--port", type=int, default=8765, help="the console operator's port (default 8765)")
    pda.add_argument("--seed", type=int, default=0, help="seeds the pack placement, faults and the operator")
    pda.add_argument("--retries", type=int, default=2,
                     help="automatic attempts before the operator takes over (default 2)")
    pda.add_argument("--param", action="append", metavar="NAME=VALUE",
                     help="override an uncertain pack parameter (repeatable), e.g. module_mass_kg=3.7")
    pda.add_argument("--resume", action="store_true", help="continue the run in DIR from its last finished task")
    pda.add_argument("--out", default="out/disassemble", help="output folder (default: out/disassemble)")
    pda.add_argument("--list-steps", action="store_true",
                     help="print the plan's steps (step, level, status, tasks) and exit without executing")
    pda.add_argument("--plan-only", action="store_true",
                     help="write DIR/plan.json, print the planned makespan and planning time, and exit")
    pda.add_argument("--no-report", action="store_true", help="skip report.html/.md and the figures")
    pda.set_defaults(func=_cmd_disassemble)

    pco = sub.add_parser("console", help="the operator console: a web page with the cell's views, the plan, "
                         "force/torque and takeover controls", description=(
        "Serves http://HOST:PORT/ (127.0.0.1 by default): two fixed camera views and the eye-in-hand view "
        "streamed from the simulation, the flagged step with its level, live force/torque, and takeover controls "
        "(keyboard, the browser Gamepad API, a clutch, done/abort). The cell is in the state of the task's "
        "target, the teleoperated arm is the one with the task's tool."))
    _teleop_task_args(pco)
    pco.add_argument("--host", default="127.0.0.1")
    pco.add_argument("--port", type=int, default=8765)
    pco.add_argument("--fps", type=float, default=20.0, help="frames per second per view (default 20)")
    pco.add_argument("--size", default="640x480", help="view size WxH (default 640x480)")
    pco.set_defaults(func=_cmd_console)

    pte = sub.add_parser("teleop", help="one teleoperated task by the simulated operator (thesis §5.5)",
                         description=(
        "A simulated operator (a documented human model) performs one task through a master device and a mapping: "
        "'cartesian' = a Phantom-Omni-like stylus with the Cartesian delta mapping (eq. 5.2) and scaled force "
        "feedback (eq. 5.5), 'joint_mirror' = an identical leader arm (eqs. 5.6-5.8). Writes DIR/summary.json, "
        "DIR/demo.hdf5 (robomimic layout) and DIR/lerobot/ (LeRobot v3 layout). Exit 0 on success, 1 on a failed "
        "task, 2 on bad input."))
    _teleop_task_args(pte)
    pte.add_argument("--mapping", default="cartesian", help="cartesian | joint_mirror (default cartesian)")
    pte.add_argument("--pos-scale", type=float, default=3.0, help="slave metres per stylus metre (default 3)")
    pte.add_argument("--force-preset", default="thesis", help="thesis (G = 0.1) | as_coded (5e-4)")
    pte.add_argument("--out", default="out/teleop", help="output folder (default: out/teleop)")
    pte.set_defaults(func=_cmd_teleop)

    pce = sub.add_parser("cell", help="run one disassembly skill in the simulated cell", description=(
        "One reproducible trial of a skill (unbolt, remove_part, sort, ...) on a pack in a cell set-up, with "
        "optional injected faults; writes DIR/run.json (config, summary, trace) and with --video DIR/run.gif. "
        "Exit code 0 if the skill succeeded and the referee confirms it, 1 if it failed (run.json is still "
        "written), 2 on bad input (the message lists the valid names). --list prints packs, setups, skills, "
        "targets and faults."))
    pce.add_argument("--pack", default="leaf2011", help="pack name or file (default leaf2011)")
    pce.add_argument("--skill", default=None, help="skill to run (see --list)")
    pce.add_argument("--target", default=None, help="pack item id (default: the skill's default target)")
    pce.add_argument("--faults", default=None, help="faults to inject, e.g. 'seized_bolt' or 'pose_error:0.5'")
    pce.add_argument("--setup", default=None, help="cell set-up name or file (default: the skill's set-up)")
    pce.add_argument("--seed", type=int, default=0, help="seeds the pack placement, faults and sensor noise")
    pce.add_argument("--param", action="append", metavar="NAME=VALUE",
                     help="override an uncertain pack parameter (repeatable), e.g. module_mass_kg=3.7")
    pce.add_argument("--out", default="out/cell", help="output folder (default: out/cell)")
    pce.add_argument("--video", action="store_true", help="write DIR/run.gif from an overview camera")
    pce.add_argument("--camera", default=None, help="camera of the video (an overview camera id or ARM/eye; "
                     "implies --video)")
    pce.add_argument("--fps", type=float, default=10.0, help="video frames per second of simulated time (default 10)")
    pce.add_argument("--list", action="store_true", help="print packs, setups, skills, targets and faults")
    pce.set_defaults(func=_cmd_cell)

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
    ppd.add_argument("--out", required=True, type=Path, help="output folder")
    ppd.add_argument("--images", type=int, default=200, help="number of images (default 200)")
    ppd.add_argument("--seed", type=int, default=0)
    ppd.add_argument("--split", type=float, default=0.7, help="fraction of the scenes in train (default 0.7)")
    ppd.add_argument("--views-per-scene", type=int, default=8, help="images per pack state (default 8)")
    ppd.add_argument("--randomization", default="normal", help="normal | strong (default normal)")
    ppd.add_argument("--size", default="640x480", help="image size WxH (default 640x480)")
    ppd.add_argument("--pack", default="leaf2011")
    ppd.add_argument("--setup", default="setup1")
    ppd.add_argument("--workers", type=int, default=1, help="scenes rendered in parallel (default 1)")
    ppd.add_argument("--backend", choices=["processes", "ray"], default="processes",
                     help="local processes (default) or Ray tasks")
    ppd.set_defaults(func=_cmd_perception_dataset)
    ppt = ppsub.add_parser("train", help="train the detector (CenterNet-style, from scratch, CPU) on a dataset",
                           description=(
        "Trains the anchor-free detector of visuomotor.perception.detector on DATA's train split. Writes "
        "MODEL/model.pt, MODEL/checkpoint.pt (every epoch), MODEL/train_log.jsonl and MODEL/train_summary.json; a "
        "rerun resumes from the checkpoint. Exit 0, or 2 on bad input."))
    ppt.add_argument("--data", required=True, type=Path, help="dataset folder (visuomotor perception dataset)")
    ppt.add_argument("--out", required=True, type=Path, help="model folder")
    ppt.add_argument("--epochs", type=int, default=30)
    ppt.add_argument("--batch", type=int, default=8)
    ppt.add_argument("--lr", type=float, default=2e-3)
    ppt.add_argument("--input-size", default="384x288", help="network input WxH, multiples of 32 (default 384x288)")
    ppt.add_argument("--width", type=int, default=32, help="channels of the first stage (default 32)")
    ppt.add_argument("--seed", type=int, default=0)
    ppt.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's choice)")
    ppt.add_argument("--max-images", type=int, default=None, help="train on the first N images only")
    ppt.add_argument("--no-resume", action="store_true", help="start afresh even if a checkpoint exists")
    ppt.set_defaults(func=_cmd_perception_train)
    ppe = ppsub.add_parser("evaluate", help="score a detector with pycocotools; report with Table 5.3 beside",
                           description=(
        "Runs the detector on DATA's split and writes DIR/metrics.json (map_50, map_50_95, per_class with AP@0.5 "
        "and instance counts, PR curves, confusion matrix, inference time), figures and DIR/report.{md,html}. "
        "--second scores a second dataset (e.g. another generator seed with --randomization strong) and reports "
        "the gap. Exit 0, or 2 on bad input."))
    ppe.add_argument("--data", required=True, type=Path)
    ppe.add_argument("--model", required=True, type=Path, help="model folder or model.pt")
    ppe.add_argument("--out", required=True, type=Path)
    ppe.add_argument("--split", default="val", help="train | val (default val)")
    ppe.add_argument("--second", type=Path, default=None, help="a second dataset scored on the same split")
    ppe.add_argument("--max-images", type=int, default=None)
    ppe.set_defaults(func=_cmd_perception_evaluate)

    pl = sub.add_parser("lolimot", help="LoLiMoT approximation of the HDVS law (thesis §2.3.3)",
                        description="Generate HDVS training data, fit LoLiMoT networks, evaluate them against anchors.")
    lsub = pl.add_subparsers(dest="lolimot")
    pg = lsub.add_parser("generate", help="sample feature errors and analytic HDVS velocities",
                         description="Writes an .npz with X_train, y_train, X_test, y_test (70/30) and metadata.")
    pg.add_argument("--out", default="out/lolimot/hdvs_data.npz")
    pg.add_argument("--samples", type=int, default=76_000, help="number of samples (thesis: 76000)")
    pg.add_argument("--noise-px", type=float, default=1.0, help="Gaussian input noise on the training split (px)")
    pg.add_argument("--test-noise-px", type=float, default=1.0,
                    help="noise of the noisy test copy, on which the analytic law's own noise floor is measured (px)")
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
    pf.add_argument("--premise", choices=["camera", "errors"], default="camera",
                    help="partition on the camera displacement L(s*)⁺e (ours) or on the raw errors (thesis)")
    pf.add_argument("--refit", choices=["global", "local"], default="global",
                    help="re-estimate all local models after each split (ours) or only the two new ones (Nelles)")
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

    from visuomotor.rl.train import RUN_VARIANTS

    pt = sub.add_parser("train", help="train learning controllers", description="Reinforcement-learning training runs.")
    tsub = pt.add_subparsers(dest="train")
    ptv = tsub.add_parser("vs", help="AORLD TD3/DDPG on visuomotor/VisualServo-v0 (thesis ch. 3)", description=(
        "Trains one agent with progress bar, periodic checkpoints (model + replay buffer) and resume; writes "
        "DIR/monitor.csv, DIR/progress/progress.csv, DIR/model.zip and DIR/summary.json."))
    ptv.add_argument("--algo", choices=["td3", "ddpg"], default=None, help="td3 (default) or ddpg (case 1)")
    ptv.add_argument("--variant", choices=RUN_VARIANTS, default=None,
                     help="none | cl | hl | hf | hp | filter (case-1 DDPG) | residual (residual TD3 on HDVS)")
    ptv.add_argument("--seed", type=int, default=None)
    ptv.add_argument("--steps", type=int, default=None, help="total environment steps (default 20000)")
    ptv.add_argument("--preset", choices=["fast", "thesis"], default=None,
                     help="fast (64-64, batch 128; default) or thesis (Tables 3.1/3.3, 400-300, batch 512)")
    ptv.add_argument("--threshold", type=float, default=None,
                     help="record when the periodic deterministic evaluation (every eval_every steps) reaches this "
                          "return; --set '{\"threshold_on\": \"train\"}' uses the training moving average instead")
    ptv.add_argument("--penalty-coef", type=float, default=None, help="β of the CL/HL actor penalty (default 2.5)")
    ptv.add_argument("--hp-mode", choices=["exact", "legacy_alg7"], default=None)
    ptv.add_argument("--checkpoint-every", type=int, default=None, help="steps between checkpoints (default 5000)")
    ptv.add_argument("--tensorboard", action="store_true", default=None, help="also log TensorBoard (if installed)")
    ptv.add_argument("--env", default=None, help="JSON object of VisualServoConfig overrides")
    ptv.add_argument("--set", default=None, help="JSON object of further TrainConfig fields, e.g. "
                     "'{\"her\": true, \"eval_every\": 5000, \"net_arch\": [256, 256]}'")
    ptv.add_argument("--out", default=None, help="run folder (default out/train_vs/ALGO-VARIANT-sSEED)")
    ptv.add_argument("--no-resume", action="store_true", help="start over even if the folder holds a checkpoint")
    ptv.add_argument("--no-progress", action="store_true")
    ptv.set_defaults(func=_cmd_train_vs)

    ptc = tsub.add_parser("contact", help="TD3/DDPG on the contact path-following envs (thesis ch. 4)", description=(
        "Trains one agent on visuomotor/ContactPath-v0 (planar) or ContactPathHeightmap-v0 with the curriculum DR, "
        "progress bar, checkpoints and resume (the curriculum's episode counter resumes too); same outputs as "
        "'train vs'."))
    ptc.add_argument("--surface", choices=["planar", "heightmap"], default="planar")
    ptc.add_argument("--algo", choices=["td3", "ddpg"], default=None)
    ptc.add_argument("--seed", type=int, default=None)
    ptc.add_argument("--steps", type=int, default=1_500_000, help="environment-step budget (default 1.5e6)")
    ptc.add_argument("--episodes", type=int, default=None, help="stop after this many episodes (thesis: 3000)")
    ptc.add_argument("--preset", choices=["contact_fast", "contact_thesis"], default="contact_fast",
                     help="contact_fast (256-256, 1 update / 4 steps; default) or contact_thesis (Tables 4.1/4.5)")
    ptc.add_argument("--reward", default=None, help="reward preset: eq4_9 | table4_4 | as_coded | tracking")
    ptc.add_argument("--dr", choices=["none", "uniform", "curriculum"], default=None, help="default curriculum")
    ptc.add_argument("--threshold", type=float, default=None, help="training moving-average return to record")
    ptc.add_argument("--eval-every", type=int, default=20_000, help="steps between periodic evaluations (0 = off)")
    ptc.add_argument("--checkpoint-every", type=int, default=None)
    ptc.add_argument("--tensorboard", action="store_true", default=None)
    ptc.add_argument("--env", default=None, help="JSON object of ContactPathConfig overrides")
    ptc.add_argument("--set", default=None, help="JSON object of further TrainConfig fields")
    ptc.add_argument("--out", default=None, help="run folder (default out/train_contact/TASK-ALGO-sSEED)")
    ptc.add_argument("--no-resume", action="store_true")
    ptc.add_argument("--no-progress", action="store_true")
    ptc.set_defaults(func=_cmd_train_contact)

    pev = sub.add_parser("evaluate", help="evaluate controllers", description="Evaluation reports.")
    esub = pev.add_subparsers(dest="evaluate")
    pevs = esub.add_parser("vs", help="trained policies vs IBVS/PBVS/HDVS on the same starts (Table 3.2)",
                           description="Writes DIR/evaluation.json, DIR/report.md and DIR/report.html.")
    pevs.add_argument("runs", nargs="*", help="training run folders")
    pevs.add_argument("--episodes", type=int, default=20)
    pevs.add_argument("--first-seed", type=int, default=100_000)
    pevs.add_argument("--env", default=None, help="JSON VisualServoConfig overrides for the experts")
    pevs.add_argument("--no-experts", action="store_true")
    pevs.add_argument("--out", default="out/evaluate_vs")
    pevs.set_defaults(func=_cmd_evaluate_vs)

    psw = sub.add_parser("sweep", help="grids of training runs", description="Variant × seed grids with one report.")
    swsub = psw.add_subparsers(dest="sweep")
    _add_sweep_contact(swsub)
    psv = swsub.add_parser("vs", help="AORLD variants × seeds, steps-to-threshold (thesis ch. 3 headline)",
                           description="Writes DIR/sweep.json, DIR/report.md, DIR/report.html and DIR/runs/*.")
    psv.add_argument("--variants", nargs="+", default=None, help="default: none cl hl hf hp residual")
    psv.add_argument("--seeds", type=int, nargs="+", default=None, help="default: 0 1 2 3 4")
    psv.add_argument("--algo", choices=["td3", "ddpg"], default=None)
    psv.add_argument("--steps", type=int, default=None, help="environment steps per run (default 30000)")
    psv.add_argument("--preset", choices=["fast", "thesis"], default=None)
    psv.add_argument("--threshold", type=float, default=None,
                     help="default: the best expert's mean return on the runs' periodic-evaluation starts")
    psv.add_argument("--eval-episodes", type=int, default=None, help="evaluation starts (default 20)")
    psv.add_argument("--backend", choices=["sequential", "processes", "ray"], default=None,
                     help="sequential (default), processes (local pool) or ray")
    psv.add_argument("--workers", type=int, default=None, help="parallel runs for processes/local ray (default 2)")
    psv.add_argument("--ray-address", default=None, help="existing Ray cluster (implies --backend ray)")
    psv.add_argument("--env", default=None, help="JSON VisualServoConfig overrides")
    psv.add_argument("--set", default=None, help="JSON TrainConfig fields for every run")
    psv.add_argument("--out", default="out/sweep_vs")
    psv.add_argument("--no-progress", action="store_true")
    psv.add_argument("--report-only", action="store_true",
                     help="re-read the run folders of DIR (e.g. after extending runs) and rewrite sweep.json and the report")
    psv.set_defaults(func=_cmd_sweep_vs)
    return p


def _add_sweep_contact(swsub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    psc = swsub.add_parser("contact", help="TD3 seeds on the contact envs with their case-study RMSEs (thesis ch. 4)",
                           description="One resumable training run per seed, each evaluated on the Table 4.3 cases; "
                                       "writes DIR/sweep.json.")
    psc.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    psc.add_argument("--episodes", type=int, default=3000)
    psc.add_argument("--surface", choices=["planar", "heightmap"], default="planar")
    psc.add_argument("--reward", default="tracking")
    psc.add_argument("--preset", choices=["contact_fast", "contact_thesis"], default="contact_fast")
    psc.add_argument("--backend", choices=["sequential", "processes", "ray"], default="processes")
    psc.add_argument("--workers", type=int, default=2)
    psc.add_argument("--ray-address", default=None, help="address of an existing Ray cluster")
    psc.add_argument("--out", default="out/sweep_contact")
    psc.add_argument("--no-progress", action="store_true")
    psc.set_defaults(func=_cmd_sweep_contact)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.version:
        from visuomotor import __version__

        print(__version__)
        return 0
    if not hasattr(args, "func"):
        if args.command in ("bench", "lolimot", "calibrate", "train", "evaluate", "sweep", "perception"):
            parser.parse_args([args.command, "--help"])
        parser.print_help()
        return 2
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
