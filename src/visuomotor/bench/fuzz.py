"""``visuomotor bench fuzz``: random command lines and scenario files against the command line interface.

Every input must end in a run (exit 0 or 1) or a clean error (exit 2 with a message, or argparse's usage error),
never in a traceback. The inputs are drawn from the CLI's own parser: for every sub-command, a random subset of
its options with values that are valid, of the wrong type, out of range, non-finite, empty, or paths that do not
exist, are files where a folder is expected or folders where a file is expected. ``--scenario`` files are
mutations of ``visuomotor servo --example`` (a field replaced by a value of another type or out of range, a key
deleted, an unknown key added, the document replaced, the file truncated or not YAML at all). Only what a shell
can pass is generated (no NUL bytes). Every path lies in a sandbox folder, and the inputs run with that folder as
the working directory, so the default ``--out`` folders land there too.

A run still going after ``budget_s`` seconds is stopped (``SIGALRM``; its pool workers are terminated) and
counted as accepted: a valid long job (a benchmark, a training run). The next input then runs in a fresh process
(as after a traceback): a run stopped anywhere can leave the process changed, a half-done import or torch's
grad mode switched off. After one of those for a command, each
further input of that command (in the same chunk of inputs) carries one semantically invalid value (a negative
count, NaN, zero, an empty string), so the time goes to the error paths. Left out: ``console`` and ``bench console`` (they serve until interrupted), ``bench fuzz`` itself,
``--operator console``, ``--backend ray|processes`` and ``--workers``/``--jobs`` above 1 (``--workers`` and
``--jobs`` are always given, 1 or an invalid value, and ``--backend`` is ``sequential`` where that exists: a run
stopped at the budget would wait for its pool).
Standard input is empty: a command that prompts reads end-of-file.

Each chunk of inputs runs in a child process that logs every input to ``DIR/logs/`` before running it. A child
that dies (a crash, or the out-of-memory killer) is replaced, and the input it died on counts as ``killed``, a
failure like a traceback. Run again, the command continues from the logs. Writes ``DIR/results.json`` (counts per
command and outcome, every failure with its input, the inputs stopped at the budget) and ``DIR/report.md``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import signal
import sys
import traceback
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from visuomotor.io import machine_info, write_json_atomic, write_text_atomic

#: sub-commands that are not fuzzed (they serve until interrupted)
EXCLUDED = {("console",), ("bench", "console"), ("bench", "fuzz")}
#: option values that are not generated (see the module docstring)
EXCLUDED_VALUES = {"--operator": {"console"}, "--backend": {"ray", "processes"}}
#: options always given, with a value from the list (a pool stopped at the budget would wait for its workers)
FORCED = {"--workers": ["1", "0", "-1", "x"], "--jobs": ["1", "0", "-1", "x"]}
INTS = ["0", "1", "2", "3", "-1", "17", "1000000000", "x", "1.5", "", "nan"]
FLOATS = ["0", "0.5", "1", "-1", "1e9", "nan", "inf", "-inf", "x", ""]
WORDS = ["", "bogus", "1", "x y", "é", "-", "a" * 300, "0", "-1", "nan"]
POISON = ["-1", "nan", "0", "", "-1000000000", "inf"]
#: libraries a chunk's process imports before its first input (seconds each; torch most)
HEAVY = ("torch", "mujoco", "cv2", "matplotlib.pyplot", "stable_baselines3", "gymnasium", "scipy.optimize")
#: the share of inputs that are ``servo`` runs of a mutated scenario file
SERVO_SHARE = 0.25
#: runs of one command stopped at the budget (per chunk of inputs) before its inputs carry a poisoned value
POISON_AFTER = 1
PATH_HINTS = ("out", "dir", "path", "file", "scenario", "data", "model", "run", "checkpoint", "config", "trace",
              "video", "report", "resume", "plan", "pack", "setup", "demos", "hull")
NASTY = [None, "", "abc", -1, 0, 1e308, float("nan"), float("inf"), [], {}, True, [1, 2], {"x": 1}, 10**12, -0.5]


class _Budget(BaseException):
    """Raised by the alarm in a run that outlived its budget (a BaseException: ``except Exception`` misses it)."""


def leaf_commands(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], argparse.ArgumentParser]]:
    """Every runnable sub-command of ``parser``: ``(("bench", "servo"), its parser)``, …"""
    out = []
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sub in a.choices.items():
                path = (*prefix, name)
                if path in EXCLUDED:
                    continue
                if sub.get_default("func") is not None:
                    out.append((path, sub))
                out.extend(leaf_commands(sub, path))
    return out


def _options(sub: argparse.ArgumentParser) -> list[argparse.Action]:
    return [a for a in sub._actions if not isinstance(a, (argparse._HelpAction, argparse._SubParsersAction))]


def _scenario_file(rng: np.random.Generator, path: Path) -> Path:
    """A mutation of the example scenario, written to ``path``."""
    import yaml

    example = _cli("visuomotor.cli.servo").EXAMPLE_SCENARIO  # what `servo --example` prints
    doc: Any = yaml.safe_load(example)
    doc["max_iterations"] = 30
    r = rng.random()
    if r < 0.08:
        text = example[: int(rng.integers(0, len(example)))]  # truncated
    elif r < 0.12:
        text = rng.choice(["{{{", "\t- : :", "[1, 2", "", "null", "42", "- a\n- b", ":"])
    else:
        for _ in range(int(rng.integers(1, 4))):
            slots = _slots(doc, [])
            if not slots:
                break
            parent, key = slots[int(rng.integers(len(slots)))]
            m = rng.random()
            if m < 0.6:
                parent[key] = NASTY[int(rng.integers(len(NASTY)))]
            elif m < 0.8 and isinstance(parent, dict):
                parent.pop(key, None)
            elif isinstance(parent, dict):
                parent["bogus_key"] = 1
        text = yaml.safe_dump(doc, allow_unicode=True)
    path.write_text(text, encoding="utf-8")
    return path


def _slots(node: Any, acc: list[tuple[Any, Any]]) -> list[tuple[Any, Any]]:
    """Every (container, key) pair inside ``node``, at any depth."""
    items = list(node.items()) if isinstance(node, dict) else list(enumerate(node)) if isinstance(node, list) else []
    for k, v in items:
        acc.append((node, k))
        _slots(v, acc)
    return acc


def _value(a: argparse.Action, rng: np.random.Generator, sandbox: Path, k: int, poison: bool) -> list[str]:
    """Values for option ``a`` (``[]`` for a flag)."""
    if a.nargs == 0:
        return []
    if a.nargs == "*":
        n = int(rng.integers(0, 4))
    elif a.nargs == "+":
        n = int(rng.integers(1, 4))
    elif isinstance(a.nargs, int):
        n = a.nargs
    else:  # None or "?"
        n = 1
    return [_one(a, rng, sandbox, k, poison) for _ in range(n)]


def _one(a: argparse.Action, rng: np.random.Generator, sandbox: Path, k: int, poison: bool) -> str:
    opt = a.option_strings[-1] if a.option_strings else a.dest
    dest = a.dest.lower()
    if opt in FORCED:
        return str(rng.choice(FORCED[opt]))
    if poison:
        return str(rng.choice(POISON))
    if a.choices is not None:
        valid = [str(c) for c in a.choices if str(c) not in EXCLUDED_VALUES.get(opt, set())]
        return str(rng.choice(valid)) if valid and rng.random() < 0.8 else str(rng.choice(WORDS))
    if a.type is int:
        return str(rng.choice(INTS))
    if a.type is float:
        return str(rng.choice(FLOATS))
    if dest == "scenario":
        return str(_scenario_file(rng, sandbox / f"scenario_{k}.yaml"))
    if any(h in dest for h in PATH_HINTS):
        existing_file = sandbox / "a_file.txt"
        existing_file.write_text("not what you expected\n")
        (sandbox / "a_dir").mkdir(exist_ok=True)
        return str(rng.choice([str(sandbox / f"new_{k}"), str(existing_file), str(sandbox / "a_dir"), "",
                               str(sandbox / "missing" / "deeper" / f"x_{k}.json")]))
    return str(rng.choice(INTS + FLOATS + WORDS))


def draw_input(commands: list[tuple[tuple[str, ...], argparse.ArgumentParser]], rng: np.random.Generator,
               sandbox: Path, k: int, poisoned: set[tuple[str, ...]]) -> list[str]:
    """One random command line (a quarter of them ``servo`` with a mutated scenario file, the richest input)."""
    servo = [i for i, (p, _) in enumerate(commands) if p == ("servo",)]
    i = servo[0] if servo and rng.random() < SERVO_SHARE else int(rng.integers(len(commands)))
    path, sub = commands[i]
    argv = list(path)
    actions = _options(sub)
    opts = [a for a in actions if a.option_strings]
    poison_at = None
    if path in poisoned:
        typed = [a for a in actions if a.nargs != 0 and not set(a.option_strings) & set(FORCED)]
        if not typed:  # nothing to make invalid (doctor): the command has had its run
            return draw_input([c for c in commands if c[0] != path], rng, sandbox, k, poisoned)
        poison_at = typed[int(rng.integers(len(typed)))]
    for a in actions:
        forced = bool(set(a.option_strings) & set(FORCED)) or (
            "--backend" in a.option_strings and a.choices is not None and "sequential" in a.choices)
        if a.option_strings and not (a.required or forced or a is poison_at or rng.random() < 0.3):
            continue
        vals = _value(a, rng, sandbox, k, poison=a is poison_at)
        argv += ([a.option_strings[0]] if a.option_strings else []) + vals
    if rng.random() < 0.03:
        argv.append("--bogus-flag")
    elif opts and rng.random() < 0.03:
        argv.append(opts[int(rng.integers(len(opts)))].option_strings[0])  # an option without its value
    return argv


def _cli(entry: str) -> Any:
    """The command line's module (``main``, ``build_parser``), loaded by name: the fuzzer drives the CLI from
    outside, as a user does, and the CLI's ``bench fuzz`` command calls it (no import cycle)."""
    import importlib

    return importlib.import_module(entry)


def run_one(argv: list[str], budget_s: float, entry: str = "visuomotor.cli") -> dict[str, Any]:
    """Run ``visuomotor <argv>`` in this process; the outcome (``ran``, ``rejected``, ``usage``, ``budget``,
    ``traceback``, ``exit_<n>``) and, for a clean error, whether it said anything."""
    main = _cli(entry).main
    fired = []

    def alarm(signum: int, frame: Any) -> None:
        import multiprocessing

        fired.append(True)
        for child in multiprocessing.active_children():  # a pool's workers: its shutdown would wait for them
            child.terminate()
        # raised inside compiled code the exception can come back as another one, which the command may catch
        # and go on: the alarm fires again until the run is over
        signal.setitimer(signal.ITIMER_REAL, 0.5)
        raise _Budget()

    err = io.StringIO()
    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, budget_s)
    stdin = sys.stdin
    rec: dict[str, Any] = {"argv": argv}
    try:
        sys.stdin = io.StringIO("")
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            rc = main(argv)
        rec["outcome"] = "budget" if fired else "ran" if rc in (0, 1) else "rejected" if rc == 2 else f"exit_{rc}"
    except SystemExit as exc:
        rec["outcome"] = "budget" if fired else "usage" if exc.code == 2 else "ran" if exc.code in (0, None) \
            else f"exit_{exc.code}"
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # noqa: BLE001 - what this benchmark looks for
        if fired:  # the alarm, or what compiled code made of it
            rec["outcome"] = "budget"
        else:
            rec["outcome"] = "traceback"
            rec["error"] = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__)[-6:])
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
        sys.stdin = stdin
    if rec["outcome"] == "rejected" and not err.getvalue().strip():
        rec["outcome"] = "rejected_silently"
    return rec


def fuzz_chunk(seed: int, n: int, sandbox: str, budget_s: float, log: str, entry: str = "visuomotor.cli") -> None:
    """``n`` inputs from ``seed``, run one after the other with ``sandbox`` as the working directory. Each input is
    appended to the JSON-lines file ``log`` before it runs (``started``) and again with its outcome, so a process
    that dies on an input leaves it behind. A log that exists is continued: its finished inputs are not run again,
    and one that started without finishing is recorded as ``killed`` (the process died: a crash, or the kernel's
    out-of-memory killer)."""
    import importlib

    for lib in HEAVY:  # imported before any alarm: an import is not part of a run's budget
        with contextlib.suppress(ImportError):
            importlib.import_module(lib)
    box = Path(sandbox)
    box.mkdir(parents=True, exist_ok=True)
    logp = Path(log)
    done: dict[int, dict[str, Any]] = {}
    started: dict[int, list[str]] = {}
    if logp.exists():
        for line in logp.read_text().splitlines():
            try:
                r = json.loads(line)
            except json.JSONDecodeError:  # the line being written when the process died
                continue
            if "outcome" in r:
                done[r["k"]] = r
            else:
                started[r["k"]] = r["argv"]
    cwd = os.getcwd()
    os.chdir(box)
    rng = np.random.default_rng([seed, 0xF022])
    commands = leaf_commands(_cli(entry).build_parser())
    stopped: Counter[tuple[str, ...]] = Counter()
    poisoned: set[tuple[str, ...]] = set()
    try:
        with logp.open("a") as f:
            for k in range(n):
                argv = draw_input(commands, rng, box, k, poisoned)  # drawn again on a resume: the same inputs
                cmd = max((p for p, _ in commands if tuple(argv[: len(p)]) == p), key=len)
                if k in done:
                    rec = done[k]
                elif k in started:
                    rec = {"k": k, "argv": argv, "outcome": "killed", "command": " ".join(cmd)}
                    f.write(json.dumps(rec) + "\n")
                else:
                    f.write(json.dumps({"k": k, "argv": argv}) + "\n")
                    f.flush()
                    rec = {"k": k, **run_one(argv, budget_s, entry), "command": " ".join(cmd)}
                    f.write(json.dumps(rec) + "\n")
                    f.flush()
                    if rec["outcome"] in ("budget", "traceback"):
                        # a run stopped anywhere (or broken) can leave the process changed (a half-done import,
                        # torch's grad mode switched off): the next input starts in a fresh process
                        return
                if rec["outcome"] == "budget":
                    stopped[cmd] += 1
                    if stopped[cmd] >= POISON_AFTER:
                        poisoned.add(cmd)
    finally:
        os.chdir(cwd)


def _run_chunk(seed: int, n: int, sandbox: str, budget_s: float, log: str) -> list[dict[str, Any]]:
    """Run a chunk in child processes until every input has an outcome (a child that dies is replaced, and the
    input it died on counts as ``killed``); the chunk's records."""
    import subprocess

    args = json.dumps([seed, n, sandbox, budget_s, log])
    for _ in range(n + 1):  # every run of the child finishes at least one input
        subprocess.run([sys.executable, "-m", "visuomotor.bench.fuzz", args], check=False,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL)
        recs = {r["k"]: r for r in map(json.loads, Path(log).read_text().splitlines()) if "outcome" in r}
        if len(recs) >= n:
            return [recs[k] for k in range(n)]
    raise RuntimeError(f"fuzz chunk {log} did not finish")


def run_fuzz_bench(out: str | Path, inputs: int = 10_000, seed: int = 0, workers: int = 2, budget_s: float = 3.0,
                   progress: bool = True) -> dict[str, Any]:
    """Fuzz the CLI with ``inputs`` inputs from ``seed`` in ``workers`` parallel child processes (each a chunk of
    the inputs, resumed from its log ``DIR/logs/`` when the command is run again); writes the report."""
    from concurrent.futures import ThreadPoolExecutor

    from tqdm import tqdm

    if not 1 <= inputs <= 1_000_000:
        raise ValueError(f"inputs must be within 1..1000000, got {inputs}")
    if not (np.isfinite(budget_s) and 0.5 <= budget_s <= 600):
        raise ValueError(f"budget_s must be within 0.5..600 s, got {budget_s}")
    if not 1 <= workers <= 64:
        raise ValueError(f"workers must be within 1..64, got {workers}")
    out = Path(out).resolve()
    (out / "logs").mkdir(parents=True, exist_ok=True)
    n_chunks = min(inputs, 4 * workers)  # few chunks: each learns which commands run long (POISON_AFTER)
    chunk = -(-inputs // n_chunks)
    jobs = {f"chunk{i:04d}": (seed * 100_003 + i, min(chunk, inputs - i * chunk), str(out / "sandbox" / f"c{i:04d}"),
                              budget_s, str(out / "logs" / f"c{i:04d}_seed{seed}_budget{budget_s:g}.jsonl"))
            for i in range(n_chunks) if inputs - i * chunk > 0}
    res: dict[str, list[dict[str, Any]]] = {}
    with ThreadPoolExecutor(workers) as pool, tqdm(total=len(jobs), desc="bench fuzz", unit="chunk",
                                                   disable=not progress) as bar:
        futs = {name: pool.submit(_run_chunk, *a) for name, a in jobs.items()}
        for name, fut in futs.items():
            res[name] = fut.result()
            bar.update(1)
    records = [r for name in jobs for r in res[name]]
    by_cmd: dict[str, Counter[str]] = {}
    for r in records:
        by_cmd.setdefault(r["command"], Counter())[r["outcome"]] += 1
    totals = Counter(r["outcome"] for r in records)
    bad = [r for r in records
           if r["outcome"] in ("traceback", "rejected_silently", "killed") or r["outcome"].startswith("exit_")]
    result = {
        "benchmark": "fuzz", "machine": machine_info(),
        "config": {"inputs": inputs, "seed": seed, "budget_s": budget_s, "commands": len(by_cmd)},
        "totals": dict(totals), "by_command": {k: dict(v) for k, v in sorted(by_cmd.items())},
        "targets": [
            {"target": "≥ 10,000 fuzzed inputs across the commands", "value": len(records),
             "passed": len(records) >= 10_000},
            {"target": "0 tracebacks (and no process killed, no exit code other than 0, 1, 2, no silent rejection)",
             "value": len(bad),
             "passed": not bad},
        ],
        "failures": bad[:200], "stopped_at_budget": [r["argv"] for r in records if r["outcome"] == "budget"][:500],
    }
    write_json_atomic(out / "results.json", result)
    write_text_atomic(out / "report.md", _report(result))
    return result


def _report(res: dict[str, Any]) -> str:
    c = res["config"]
    lines = ["# Fuzzing the command line", "",
             f"{sum(res['totals'].values())} random inputs over {c['commands']} commands (seed {c['seed']}, budget "
             f"{c['budget_s']:g} s per run).", "", "| target | measured | verdict |", "|---|---|---|"]
    for t in res["targets"]:
        lines.append(f"| {t['target']} | {t['value']} | {'PASS' if t['passed'] else 'MISS'} |")
    kinds = ["ran", "rejected", "usage", "budget", "traceback", "killed", "rejected_silently"]
    lines += ["", "| command | " + " | ".join(kinds) + " |", "|---" * (len(kinds) + 1) + "|"]
    for cmd, counts in res["by_command"].items():
        lines.append(f"| {cmd} | " + " | ".join(str(counts.get(k, 0)) for k in kinds) + " |")
    if res["failures"]:
        lines += ["", "## Failures", ""]
        for f in res["failures"][:30]:
            lines += [f"- `{' '.join(f['argv'])}`: {f['outcome']}", "", "```", f.get("error", "").strip(), "```"]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":  # a chunk's child process (see _run_chunk)
    fuzz_chunk(*json.loads(sys.argv[1]))
