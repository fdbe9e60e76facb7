"""Command-line interface ``visuomotor``: one module per command group.

======================  ===========================================================================================
module                  commands
======================  ===========================================================================================
:mod:`.servo`           ``servo`` (one scenario), ``bench servo`` (the chapter-2 suite)
:mod:`.learning`        ``lolimot``, ``train vs|contact``, ``evaluate vs``, ``sweep vs|contact``, ``bench contact``,
                        ``bench rl-throughput``
:mod:`.calibrate`       ``calibrate intrinsic|handeye``
:mod:`.disassembly`     ``cell``, ``bench cell``, ``disassemble``, ``bench disassembly``
:mod:`.teleop`          ``teleop``, ``console``, ``bench teleop``, ``bench console``
:mod:`.perception`      ``perception dataset|train|evaluate``, ``track``, ``bench tracked-servo``
:mod:`.reliability`     ``bench faults``, ``bench fuzz``
this module             ``doctor``, ``--version``
======================  ===========================================================================================

Exit codes: 0 done, 1 the task or its target failed, 2 bad input (the message names the field and the range).

A command whose ``--out`` is a folder also leaves ``DIR/command.json`` there: the command line, the start and end
times (UTC), the exit code, the version and the machine. The results pages of the documentation
(:mod:`visuomotor.bench.results_page`) take the command and the date of every figure from it.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

from visuomotor.cli import calibrate, disassembly, learning, perception, reliability, servo, teleop
from visuomotor.cli.servo import EXAMPLE_SCENARIO

__all__ = ["EXAMPLE_SCENARIO", "build_parser", "main"]


def _cmd_doctor(args: argparse.Namespace) -> int:
    from visuomotor.doctor import report, run_checks

    text, rc = report(run_checks())
    print(text)
    return rc


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="visuomotor", description="Vision-guided robot manipulation toolkit.")
    p.add_argument("--version", action="store_true", help="print the version and exit")
    sub = p.add_subparsers(dest="command")
    pdoc = sub.add_parser("doctor", help="check MuJoCo rendering, OpenCV, torch, the planner and the optional extras",
                          description="Prints one line per check with the fix for each failure; exit 1 when a required "
                                      "check fails.")
    pdoc.set_defaults(func=_cmd_doctor)

    pb = sub.add_parser("bench", help="benchmarks", description="Benchmarks that write JSON + HTML/Markdown reports.")
    bsub = pb.add_subparsers(dest="bench")
    for group in (servo, learning, calibrate, disassembly, teleop, perception, reliability):
        group.register(sub, bsub)
    return p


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
    started = datetime.now(timezone.utc)
    t0 = time.perf_counter()
    try:
        rc = int(args.func(args))
    except OSError as exc:  # a path the user gave is a file where a folder is needed, or the reverse, or unwritable
        option = _option_of_path(args, exc)
        if option is None:
            raise
        print(f"error: {option}: {exc.strerror or exc}: {exc.filename}", file=sys.stderr)
        return 2
    _record_run(args, sys.argv[1:] if argv is None else list(argv), started, time.perf_counter() - t0, rc)
    return rc


def _option_of_path(args: argparse.Namespace, exc: OSError) -> str | None:
    """The option (``--out``) whose value is the path of ``exc``, or a folder above it; ``None`` when the error is
    not about a path the user gave."""
    if not exc.filename:
        return None
    failed = Path(str(exc.filename))
    for dest, value in vars(args).items():
        for v in value if isinstance(value, (list, tuple)) else [value]:
            if isinstance(v, (str, Path)) and str(v) and (failed == Path(v) or Path(v) in failed.parents):
                return "--" + dest.replace("_", "-")
    return None


def _record_run(args: argparse.Namespace, argv: list[str], started: datetime, wall_s: float, rc: int) -> None:
    """Write ``DIR/command.json`` when the command's ``--out`` is a folder that exists after the run (not after bad
    input, exit 2: such a run leaves nothing behind)."""
    out = getattr(args, "out", None)
    if rc == 2 or out is None or not Path(out).is_dir():
        return
    from visuomotor import __version__
    from visuomotor.io import machine_info, write_json_atomic

    write_json_atomic(Path(out) / "command.json", {
        "command": shlex.join(["visuomotor", *argv]), "started_utc": started.isoformat(timespec="seconds"),
        "finished_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"), "wall_s": round(wall_s, 3),
        "exit_code": rc, "version": __version__, "machine": machine_info(),
    })
