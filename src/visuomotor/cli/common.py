"""Helpers shared by the command groups: progress bars only on a terminal, JSON and list arguments, one-line errors."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


#: the exit-code sentence of every benchmark's ``--help`` (``cli/__init__`` states the convention)
BENCH_EXIT = ("Exit 0 when every run finished (met and missed targets are in the report), 1 when a run crashed, "
              "2 on bad input.")


def count_arg(text: str) -> int:
    """An argparse type for ``--workers``, ``--jobs`` and ``--threads``: an integer within 1..1024."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer within 1..1024, got {text!r}") from None
    if not 1 <= n <= 1024:
        raise argparse.ArgumentTypeError(f"must be within 1..1024, got {n}")
    return n


def _crashed(records: list[dict], what: str = "run") -> int:
    """Exit code of a finished benchmark: 1 (after naming them) when some records crashed, else 0."""
    bad = [r for r in records if r.get("status") in ("error", "invalid")]
    for r in bad[:5]:
        print(f"crashed {what} {r.get('id') or r.get('folder') or '?'}: {r.get('error_message') or r.get('error')}",
              file=sys.stderr)
    if bad:
        print(f"{len(bad)} {what}(s) crashed; the report counts them", file=sys.stderr)
    return 1 if bad else 0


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


def _json_arg(text: str | None, name: str) -> dict:
    import json

    if not text:
        return {}
    try:
        val = json.loads(text)
    except json.JSONDecodeError as exc:
        val = exc
    if not isinstance(val, dict):  # bad input: the message, then exit 2 (as argparse does)
        hint = f": {val}" if isinstance(val, json.JSONDecodeError) else ""
        print(f"error: {name} must be a JSON object, e.g. '{{\"miscalibration\": 0.3}}'{hint}", file=sys.stderr)
        raise SystemExit(2)
    return val


def _one_line(exc: Exception) -> str:
    from pydantic import ValidationError

    if isinstance(exc, ValidationError):
        return "invalid configuration: " + "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}"
                                                     for e in exc.errors())
    return " ".join(str(exc).split())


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


def _parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"size must be WxH, e.g. 640x480, got {text!r}") from None
    return w, h


def _write_yaml(path: Path, data: dict) -> None:
    """YAML without anchors: a value that appears twice (the same list object) is written out twice, not as
    ``&id001`` / ``*id001`` (which other tools and readers trip over)."""
    import yaml

    from visuomotor.io import write_text_atomic

    class _NoAliases(yaml.SafeDumper):
        def ignore_aliases(self, data: object) -> bool:
            return True

    write_text_atomic(path, yaml.dump(data, Dumper=_NoAliases, sort_keys=False))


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


def _teleop_task_args(p: argparse.ArgumentParser) -> None:
    """The task, pack, set-up, target and seed of a teleoperated task (``teleop``, ``console``)."""
    p.add_argument("--task", default="unbolt",
                   help="unbolt | remove_fastener | remove_part | sort | cut (default unbolt)")
    p.add_argument("--pack", default="leaf2011")
    p.add_argument("--setup", default=None, help="cell set-up (default: setup3 for cut, setup1 otherwise)")
    p.add_argument("--target", default=None, help="pack item id (default: the cell benchmark's first target)")
    p.add_argument("--seed", type=int, default=0)
