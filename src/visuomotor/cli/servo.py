"""``visuomotor servo`` (one visual-servoing scenario) and ``bench servo`` (the chapter-2 benchmark)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from visuomotor.cli.common import BENCH_EXIT, count_arg, _crashed, _progress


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
    if "faults" in s:
        f = s["faults"]
        print("faults injected (steps): " + (", ".join(f"{k} {v}" for k, v in f["injected"].items()) or "none")
              + "; reactions: " + (", ".join(f"{k} {v}" for k, v in f["reactions"].items()) or "none"))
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

    from visuomotor.bench.cases import SUITES

    accepted = [*SUITES, "perf", "lolimot"]
    unknown = sorted(set(args.suites or []) - set(accepted))
    if unknown:
        print(f"error: unknown suite(s) {', '.join(unknown)}; accepted: {', '.join(accepted)}", file=sys.stderr)
        return 2
    report = run_servo_bench(
        Path(args.out), quick=args.quick, workers=args.workers, resume=not args.no_resume,
        suites=args.suites, progress=_progress(args),
    )
    print(f"report: {report}")
    import json

    records = json.loads((Path(args.out) / "results.json").read_text()).get("records") or []
    return _crashed(records)


def register(sub: argparse._SubParsersAction, bsub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add this group's sub-commands to the top-level parser (``sub``) and to ``bench`` (``bsub``)."""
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

    pbs = bsub.add_parser("servo", help="the chapter-2 visual-servoing benchmark", description=(
        "Classic cases, thesis cases 1-3, a randomized robustness suite and timings; writes DIR/results.json, "
        "DIR/report.md and DIR/report.html with figures. Interrupted runs resume from DIR/partial.jsonl. " + BENCH_EXIT))
    pbs.add_argument("--out", default="out/bench_servo", help="output folder (default: out/bench_servo)")
    pbs.add_argument("--quick", action="store_true", help="small configuration (minutes instead of tens of minutes)")
    pbs.add_argument("--workers", type=count_arg, default=None, help="worker processes (default: number of cores)")
    pbs.add_argument("--suites", nargs="*", default=None,
                     help="subset of suites: classic case1 case2 case3 random random_nn (the learned laws only) rendered lolimot perf (default: all but random_nn, whose cases random includes)")
    pbs.add_argument("--no-resume", action="store_true", help="ignore DIR/partial.jsonl and start over")
    pbs.add_argument("--no-progress", action="store_true", help="no progress bar")
    pbs.set_defaults(func=_cmd_bench_servo)
