"""Teleoperation: ``teleop``, ``console``, ``bench teleop``, ``bench console``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from visuomotor.cli.common import count_arg, _one_line, _parse_size, _teleop_task_args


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
    except (TeleopError, PackError, SkillError, ValidationError, ValueError) as exc:  # MappingError: bad preset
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


def register(sub: argparse._SubParsersAction, bsub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add this group's sub-commands to the top-level parser (``sub``) and to ``bench`` (``bsub``)."""
    pbk = bsub.add_parser("console", help="the operator console's key-to-frame latency and frames/s per view",
                          description=("Runs the console in this process and a WebSocket client on 127.0.0.1 that "
                                       "presses keys; writes DIR/results.json and DIR/report.md. Exit 0, or 2 on bad input."))
    pbk.add_argument("--out", default="out/bench_console", help="output folder (default: out/bench_console)")
    pbk.add_argument("--duration", type=float, default=10.0, help="seconds measured (default 10)")
    pbk.add_argument("--fps", type=float, default=25.0, help="frames/s requested per view (default 25)")
    pbk.add_argument("--size", default="640x480", help="view size WxH (default 640x480)")
    pbk.set_defaults(func=_cmd_bench_console)

    pbt = bsub.add_parser("teleop", help="Table 5.4 analogue: simulated operators on both teleoperation mappings",
                          description=(
        "Unbolting (4x), nut/bolt removal (8x), cover removal, sorting (2x) and cutting by the simulated operator "
        "through the haptic stylus "
        "(Cartesian mapping) and the leader arm (joint mirroring), N seeds each: success rate, completion time with "
        "phase shares, failure causes, peak force, SMD between the mappings, recording overhead; the thesis' "
        "Table 5.4 beside ours. Writes DIR/results.json, report.md, report.html; items checkpoint to "
        "DIR/partial.jsonl and a rerun resumes. Exit 0 when every item finished, 1 if any item crashed, 2 on bad "
        "input."))
    pbt.add_argument("--out", default="out/bench_teleop", help="output folder (default: out/bench_teleop)")
    pbt.add_argument("--quick", action="store_true", help="one target per task, one seed (about a minute)")
    pbt.add_argument("--seeds", type=int, default=None, help="trials per task and mapping (default 10, quick 1)")
    pbt.add_argument("--workers", type=count_arg, default=1, help="items in parallel (default 1)")
    pbt.add_argument("--fresh", action="store_true", help="ignore DIR/partial.jsonl and run everything again")
    pbt.set_defaults(func=_cmd_bench_teleop)

    pco = sub.add_parser("console", help="the operator console: a web page with the cell's views, the plan, "
                         "force/torque and takeover controls", description=(
        "Serves http://HOST:PORT/ (127.0.0.1 by default): two fixed camera views and the eye-in-hand view "
        "streamed from the simulation, the flagged step with its level, live force/torque, and takeover controls "
        "(keyboard, the browser Gamepad API, a clutch, done/abort). The cell is in the state of the task's "
        "target, the teleoperated arm is the one with the task's tool. Runs until interrupted (Ctrl-C): exit 0, "
        "or 2 on bad input."))
    _teleop_task_args(pco)
    pco.add_argument("--host", default="127.0.0.1")
    pco.add_argument("--port", type=int, default=8765)
    pco.add_argument("--fps", type=float, default=25.0, help="frames per second per view (default 25)")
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
