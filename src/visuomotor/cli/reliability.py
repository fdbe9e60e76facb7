"""Reliability: ``bench faults`` (the servo loop under injected faults) and ``bench fuzz`` (random inputs against
the command line)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from visuomotor.cli.common import count_arg, _progress


def _cmd_bench_faults(args: argparse.Namespace) -> int:
    from visuomotor.bench.faults import run_faults_bench

    try:
        res = run_faults_bench(args.out, seeds=2 if args.quick else args.seeds,
                               max_iterations=300 if args.quick else args.max_iterations,
                               workers=max(1, args.workers), methods=args.methods, progress=_progress(args))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for r in res["rows"]:
        print(f"{r['kind']:<16} converged {r['converged']}/{r['runs']}, crashed {r['crashed']}, bad commands "
              f"{r['nonfinite_commands'] + r['over_speed_steps'] + r['out_of_range_steps']}")
    for t in res["targets"]:
        print(f"{'PASS' if t['passed'] else 'MISS'} {t['target']}: {t['value']}")
    print(f"report: {Path(args.out) / 'report.md'}")
    return 0 if all(t["passed"] for t in res["targets"]) and not res["crashed_trials"] else 1


def _cmd_bench_fuzz(args: argparse.Namespace) -> int:
    from visuomotor.bench.fuzz import run_fuzz_bench

    try:
        res = run_fuzz_bench(args.out, inputs=args.inputs, seed=args.seed, workers=args.workers,
                             budget_s=args.budget_s, progress=_progress(args))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(", ".join(f"{k} {v}" for k, v in sorted(res["totals"].items())))
    for t in res["targets"]:
        print(f"{'PASS' if t['passed'] else 'MISS'} {t['target']}: {t['value']}")
    print(f"report: {Path(args.out) / 'report.md'}")
    return 0 if all(t["passed"] for t in res["targets"]) else 1


def register(sub: argparse._SubParsersAction, bsub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add this group's sub-commands to ``bench`` (``bsub``)."""
    pbf = bsub.add_parser("faults", help="the servo loop under injected faults (dropped frames, NaN or missing "
                          "corners, wrong corner order, latency spikes, a frozen camera, a stuck joint)", description=(
        "Each fault kind, and all at once, injected into eye-in-hand Panda runs of the four thesis laws from random "
        "start poses, beside the same runs without faults: statuses, reactions, and commands that were not finite "
        "or beyond the joint limits (target: none). Writes DIR/results.json, DIR/report.md and a figure. Exit 0 when "
        "the targets hold and no trial crashed, 1 otherwise, 2 on bad input."))
    pbf.add_argument("--out", default="out/bench_faults", help="output folder (default: out/bench_faults)")
    pbf.add_argument("--seeds", type=int, default=10, help="start poses per fault kind and law (default 10)")
    pbf.add_argument("--max-iterations", type=int, default=2000, help="iteration budget per run (default 2000)")
    pbf.add_argument("--methods", nargs="*", default=None, help="subset of ibvs_current pbvs hvs hdvs (default all)")
    pbf.add_argument("--quick", action="store_true", help="2 start poses, 300 iterations")
    pbf.add_argument("--workers", type=count_arg, default=2, help="worker processes (default 2)")
    pbf.add_argument("--no-progress", action="store_true", help="no progress bar")
    pbf.set_defaults(func=_cmd_bench_faults)

    pbz = bsub.add_parser("fuzz", help="random command lines and scenario files against the CLI: every input must "
                          "end in a run or a clean error (exit 2), never a traceback", description=(
        "Draws inputs from the CLI's own parser (every sub-command's options with valid, wrong-typed, out-of-range, "
        "non-finite, empty or misplaced path values; mutated scenario files) and runs them in a sandbox folder "
        "(DIR/sandbox); a run longer than --budget-s is stopped and counted as accepted. Writes DIR/results.json and "
        "DIR/report.md. Exit 0 when there was no traceback, 1 otherwise, 2 on bad input."))
    pbz.add_argument("--out", default="out/bench_fuzz", help="output folder (default: out/bench_fuzz)")
    pbz.add_argument("--inputs", type=int, default=10_000, help="inputs to try (default 10000)")
    pbz.add_argument("--seed", type=int, default=0, help="seed of the input generator (default 0)")
    pbz.add_argument("--budget-s", type=float, default=3.0, help="seconds a run may take before it is stopped "
                     "(default 3)")
    pbz.add_argument("--workers", type=count_arg, default=2, help="worker processes (default 2)")
    pbz.add_argument("--no-progress", action="store_true", help="no progress bar")
    pbz.set_defaults(func=_cmd_bench_fuzz)
