r"""``visuomotor bench disassembly``: whole-pack disassembly runs under rising fault rates, over seeds.

Each run is one :func:`visuomotor.planning.run.disassemble` call — plan, allocate, schedule and execute a pack in
the simulated cell (thesis Table 5.1) — with every fault injected at probability ``R`` per attempt (fault spec
``all:R``; ``R = 0``: no faults), into ``DIR/runs/<R>_s<seed>/`` with its own report.

* Default: pack ``leaf2011``, stack front-left (``front_lh``), ``setup1``, rates 0, 0.1 and 0.3, 2 seeds per rate;
  ``--quick``: pack ``mini_stack``, rates 0 and 0.3, 1 seed.
* Runs go to a ``multiprocessing`` pool (``spawn``; ``workers = 1`` runs in this process). A run checkpoints itself
  after every task (``state.json``); with ``resume`` a finished run (``summary.json`` of the same configuration) is
  skipped and an unfinished one resumed, so an interrupted benchmark loses at most the task in progress per run.
* :func:`aggregate` turns the run summaries into one row per rate (completion with a Wilson 95 % interval,
  automated share, operator takeovers and their causes, retries, the multi-arm makespan against the single-arm
  baseline, planning and re-planning times, precedence violations); :func:`evaluate_targets` checks the targets
  (PASS / MISS with the measured number).

``DIR/results.json`` (atomic) holds everything :mod:`visuomotor.bench.disassembly_report` builds the report from.
"""

from __future__ import annotations

import json
import os
import sys
import time
import traceback
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from visuomotor.bench.pool import execute_pool
from visuomotor.bench.disassembly_records import MAKESPAN_RATIO_TARGET, PLANNING_S_TARGET, REPLAN_S_TARGET
from visuomotor.bench.stats import describe, rate_with_ci
from visuomotor.io import _clean, machine_info, write_json_atomic

SCHEMA = "visuomotor.bench.disassembly/1"
DEFAULT_PACK = "leaf2011"
DEFAULT_STACKS = ("front-left",)
DEFAULT_SETUP = "setup1"
DEFAULT_RATES = (0.0, 0.1, 0.3)
DEFAULT_SEEDS = 2
QUICK_PACK = "mini_stack"
QUICK_RATES = (0.0, 0.3)
QUICK_SEEDS = 1
#: targets
COMPLETION_TARGET = 1.0  # every run completes, at every rate
AUTOMATED_SHARE_TARGET = 1.0  # at rate 0 every At/S-At task is done automatically


def rate_name(rate: float) -> str:
    return f"{float(rate):g}"


@dataclass(frozen=True)
class RunSpec:
    """One benchmark run: a fault rate and a seed (with the pack, stacks and set-up of the benchmark)."""

    rate: float
    seed: int
    pack: str
    stacks: tuple[str, ...]
    setup: str
    folder: str  # DIR/runs/<id>
    resume: bool = False
    echo: bool = False  # print a line per attempt (prefixed with the run id)

    @property
    def id(self) -> str:
        return f"{rate_name(self.rate)}_s{self.seed}"

    def config(self) -> Any:
        from visuomotor.planning.run import DisassembleConfig, parse_fault_spec

        faults = parse_fault_spec(f"all:{self.rate}") if self.rate > 0 else {}
        return DisassembleConfig(pack=self.pack, stacks=list(self.stacks), setup=self.setup, faults=faults,
                                 seed=self.seed)


# ==================================================================================================================
# validation and the run plan
# ==================================================================================================================
def parse_rates(text: str | Iterable[float] | None) -> list[float]:
    """``"0,0.1,0.3"`` → ``[0.0, 0.1, 0.3]``; ``ValueError`` for a value that is not a probability."""
    if text is None:
        return []
    items = [x.strip() for x in text.split(",") if x.strip()] if isinstance(text, str) else list(text)
    out = []
    for x in items:
        try:
            r = float(x)
        except (TypeError, ValueError):
            raise ValueError(f"--rates takes comma-separated fault probabilities in [0, 1], got {x!r}") from None
        if not 0.0 <= r <= 1.0:
            raise ValueError(f"fault rate must be within [0, 1], got {r:g}")
        out.append(r)
    if not out:
        raise ValueError("--rates needs at least one fault probability, e.g. 0,0.1,0.3")
    return list(dict.fromkeys(out))


def check_inputs(pack: str, stacks: list[str], setup: str) -> tuple[list[str], str]:
    """The pack's stack ids and the set-up name; ``ValueError`` (naming the valid choices) for an unknown pack,
    stack or set-up."""
    from visuomotor.disassembly.pack import load_pack
    from visuomotor.disassembly.setups import load_setup
    from visuomotor.planning.run import resolve_setup, resolve_stacks

    model = load_pack(pack)
    ids = resolve_stacks(list(model.stacks), stacks)
    name = resolve_setup(setup)
    load_setup(name)
    return ids, name


def plan_runs(out: Path, rates: list[float], seeds: int, pack: str, stacks: list[str], setup: str,
              resume: bool = False, echo: bool = False) -> list[RunSpec]:
    return [RunSpec(r, k, pack, tuple(stacks), setup, str(out / "runs" / f"{rate_name(r)}_s{k}"), resume, echo)
            for r in rates for k in range(seeds)]


def finished(spec: RunSpec) -> dict[str, Any] | None:
    """The summary of a finished run of the same configuration in ``spec.folder``, if any."""
    folder = Path(spec.folder)
    try:
        saved = json.loads((folder / "config.json").read_text())
        summary = json.loads((folder / "summary.json").read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return summary if saved == spec.config().model_dump() and isinstance(summary, dict) else None


# ==================================================================================================================
# one run (in a worker process)
# ==================================================================================================================
def run_one(spec: RunSpec, runner: Callable[..., Any] | None = None) -> dict[str, Any]:
    """Run (or resume) one disassembly; a record ``{id, rate, seed, folder, status, wall_s, summary}`` (status
    ``error`` with ``error``/``traceback`` if it raised: one crashing run must not take the benchmark down)."""
    from visuomotor.planning.run import disassemble

    rec: dict[str, Any] = {"id": spec.id, "rate": spec.rate, "seed": spec.seed, "folder": spec.folder,
                           "status": "ok", "resumed": False}
    t0 = time.perf_counter()
    try:
        folder = Path(spec.folder)
        cfg = spec.config()
        same = False
        try:
            same = json.loads((folder / "config.json").read_text()) == cfg.model_dump()
        except (OSError, json.JSONDecodeError):
            pass
        resume = spec.resume and same and (folder / "state.json").is_file()
        if not resume:  # a fresh run: no stale summary or report of an earlier one may survive it
            for name in ("summary.json", "report.html", "report.md"):
                (folder / name).unlink(missing_ok=True)
        rec["resumed"] = resume
        say = (lambda m: print(f"[{spec.id}] {m}", flush=True)) if spec.echo else None
        rec["summary"] = _clean(disassemble(cfg, folder, resume=resume, progress=say, report=True, runner=runner))
    except Exception as exc:  # noqa: BLE001 - recorded, counted as a run that did not complete
        rec["status"] = "error"
        rec["error"] = f"{type(exc).__name__}: {exc}"
        rec["traceback"] = traceback.format_exc(limit=8)[-4000:]
    rec["wall_s"] = time.perf_counter() - t0
    return rec


def _execute(todo: list[RunSpec], workers: int, runner: Callable[..., Any] | None = None) -> Iterable[dict[str, Any]]:
    """The runs as they finish: a spawn pool of ``workers`` (the cell benchmark's), in this process with a scripted
    ``runner``."""
    if runner is not None:
        return (run_one(spec, runner) for spec in todo)
    return execute_pool(todo, workers, run_one)


# ==================================================================================================================
# aggregation (pure: records in, rows out)
# ==================================================================================================================
_rate = rate_with_ci


def _vals(sums: list[dict[str, Any]], key: str) -> list[float]:
    return [float(s[key]) for s in sums if s.get(key) is not None]


def _capable_note(sums: list[dict[str, Any]]) -> str:
    """The share among the At/S-At tasks that some arm of the set-up can do (tool and reach)."""
    v = [float(s["automated_share_of_capable"]) for s in sums if s.get("automated_share_of_capable") is not None]
    return f"; of the tasks an arm can do: min {min(v):.3f}" if v else ""


def aggregate_rate(rate: float, recs: list[dict[str, Any]]) -> dict[str, Any]:
    n = len(recs)
    sums = [r["summary"] for r in recs if r.get("status") == "ok" and isinstance(r.get("summary"), dict)]
    completed = sum(bool(s.get("completed")) for s in sums)
    takeovers: Counter[str] = Counter()
    failures: Counter[str] = Counter()
    for s in sums:
        takeovers.update({str(k): int(v) for k, v in (s.get("takeovers_by_cause") or {}).items()})
        failures.update({str(k): int(v) for k, v in (s.get("failures_by_reason") or {}).items()})
    pv = [int(s["precedence_violations"]) for s in sums if s.get("precedence_violations") is not None]
    replan_max = _vals(sums, "replan_s_max")
    return {
        "rate": rate, "n": n, "errors": n - len(sums),
        "completed": _rate(completed, n),
        "automated_share": describe(_vals(sums, "automated_share")),
        "automated_share_of_capable": describe(_vals(sums, "automated_share_of_capable")),
        "steps_total": describe(_vals(sums, "steps_total")),
        "steps_auto": describe(_vals(sums, "steps_auto")),
        "teleop": describe(_vals(sums, "steps_teleop")),
        "teleop_total": int(sum(_vals(sums, "steps_teleop"))),
        # takeovers after a failed automatic attempt (the M steps and tasks no arm can do are planned hand-work)
        "takeovers_after_failure": sum(v for k, v in takeovers.items() if k not in ("M step", "no capable arm")),
        "takeover_causes": dict(takeovers.most_common()),
        "failures_by_reason": dict(failures.most_common()),
        "retries": describe(_vals(sums, "retries")),
        "retries_total": int(sum(_vals(sums, "retries"))),
        "attempts_auto": describe(_vals(sums, "attempts_auto")),
        "makespan_s": describe(_vals(sums, "makespan_s")),
        "single_arm_makespan_s": describe(_vals(sums, "single_arm_makespan_s")),
        "makespan_ratio": describe(_vals(sums, "makespan_ratio")),
        "planned_makespan_s": describe(_vals(sums, "planned_makespan_s")),
        "planned_single_arm_makespan_s": describe(_vals(sums, "planned_single_arm_makespan_s")),
        "planned_makespan_ratio": describe(_vals(sums, "planned_makespan_ratio")),
        "planning_s": describe(_vals(sums, "planning_s")),
        "replans": int(sum(_vals(sums, "replans"))),
        "replan_s_max": max(replan_max) if replan_max else None,
        "precedence_violations": sum(pv),
        "precedence_checked": len(pv),
        "symbolic_agrees": sum(bool(s.get("symbolic_agrees")) for s in sums),
        "replan_disagreements": int(sum(_vals(sums, "replan_disagreements"))),
        "wall_s": describe(r.get("wall_s") for r in recs),
    }


def aggregate(records: Iterable[dict[str, Any]], rates: list[float] | None = None) -> list[dict[str, Any]]:
    """One row per fault rate (in ``rates`` order, default: ascending)."""
    by: dict[float, list[dict[str, Any]]] = {}
    for r in records:
        by.setdefault(float(r["rate"]), []).append(r)
    order = [float(x) for x in rates if float(x) in by] if rates is not None else sorted(by)
    order += [r for r in sorted(by) if r not in order]
    return [aggregate_rate(r, sorted(by[r], key=lambda x: int(x.get("seed") or 0))) for r in order]


def _pct(r: dict[str, Any]) -> str:
    if not r or r.get("rate") is None:
        return "—"
    lo, hi = r["ci95"]
    return f"{100 * r['rate']:.0f} % ({r['k']}/{r['n']}, 95 % CI {100 * lo:.0f}–{100 * hi:.0f} %)"


def evaluate_targets(rows: list[dict[str, Any]], records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The targets, each ``{"id", "target", "scope", "value", "threshold", "display", "passed"}`` (``passed``:
    ``None`` when there is nothing to judge)."""
    out: list[dict[str, Any]] = []

    def add(tid: str, text: str, scope: str, value: Any, threshold: Any, display: str, passed: bool | None) -> None:
        out.append({"id": tid, "target": text, "scope": scope, "value": value, "threshold": threshold,
                    "display": display, "passed": passed})

    for g in rows:
        c = g["completed"]
        add(f"completion/{rate_name(g['rate'])}", "completion 100 %", f"fault rate {rate_name(g['rate'])}",
            c["rate"], COMPLETION_TARGET, _pct(c) + (f"; {g['errors']} crashed" if g["errors"] else ""),
            None if c["rate"] is None else c["rate"] >= COMPLETION_TARGET - 1e-12)
    sums = [r["summary"] for r in records if r.get("status") == "ok" and isinstance(r.get("summary"), dict)]
    pv = [int(s["precedence_violations"]) for s in sums if s.get("precedence_violations") is not None]
    unchecked = len(records) - len(pv)
    add("precedence", "0 precedence violations", "every run", sum(pv) if pv else None, 0,
        f"{sum(pv)} in {len(pv)} completed run(s)" + (f"; {unchecked} run(s) not checked (incomplete)"
                                                        if unchecked else ""),
        (sum(pv) == 0) if pv else None)
    zero = [r["summary"] for r in records if float(r["rate"]) == 0.0 and r.get("status") == "ok"
            and isinstance(r.get("summary"), dict)]
    n_zero = sum(1 for r in records if float(r["rate"]) == 0.0)
    shares = [float(s["automated_share"]) for s in zero if s.get("automated_share") is not None]
    if n_zero:
        worst = min(shares) if shares else None
        left = sum(int(s.get("auto_capable_tasks") or 0) - int(s.get("steps_auto") or 0) for s in zero)
        add("automated_share/0", "every At/S-At task automatic (automated share = 1.0)", "fault rate 0",
            worst, AUTOMATED_SHARE_TARGET,
            "—" if worst is None else f"min {worst:.3f} over {len(shares)} run(s) (mean {np.mean(shares):.3f}); "
                                      f"{left} At/S-At task(s) by the operator"
                                      + _capable_note(zero),
            None if worst is None else (worst >= AUTOMATED_SHARE_TARGET - 1e-12 and len(shares) == n_zero))
        ratios = [float(s["makespan_ratio"]) for s in zero if s.get("makespan_ratio") is not None]
        worst_r = max(ratios) if ratios else None
        add("makespan_ratio/0", f"multi-arm makespan ≤ {MAKESPAN_RATIO_TARGET:g} × single-arm (realized)",
            "fault rate 0", worst_r, MAKESPAN_RATIO_TARGET,
            "—" if worst_r is None else f"max {worst_r:.2f} over {len(ratios)} run(s) (mean {np.mean(ratios):.2f})",
            None if worst_r is None else worst_r <= MAKESPAN_RATIO_TARGET)
    planned = [float(s["planned_makespan_ratio"]) for s in sums if s.get("planned_makespan_ratio") is not None]
    worst_p = max(planned) if planned else None
    add("makespan_ratio/planned", f"multi-arm makespan ≤ {MAKESPAN_RATIO_TARGET:g} × single-arm (planned)",
        "every run", worst_p, MAKESPAN_RATIO_TARGET,
        "—" if worst_p is None else f"max {worst_p:.2f} over {len(planned)} run(s) (mean {np.mean(planned):.2f})",
        None if worst_p is None else worst_p <= MAKESPAN_RATIO_TARGET)
    pl = [float(s["planning_s"]) for s in sums if s.get("planning_s") is not None]
    worst_pl = max(pl) if pl else None
    add("planning_s", f"planning ≤ {PLANNING_S_TARGET:g} s", "every run", worst_pl, PLANNING_S_TARGET,
        "—" if worst_pl is None else f"max {worst_pl:.3f} s over {len(pl)} run(s) (median {np.median(pl):.3f} s)",
        None if worst_pl is None else worst_pl <= PLANNING_S_TARGET)
    rp = [float(s["replan_s_max"]) for s in sums if s.get("replan_s_max") is not None]
    n_rp = int(sum(float(s.get("replans") or 0) for s in sums))
    worst_rp = max(rp) if rp else None
    add("replan_s", f"re-planning ≤ {REPLAN_S_TARGET:g} s (max)", "every re-plan", worst_rp, REPLAN_S_TARGET,
        "no re-plans" if worst_rp is None else f"max {worst_rp:.3f} s over {n_rp} re-plan(s)",
        None if worst_rp is None else worst_rp <= REPLAN_S_TARGET)
    return out


# ==================================================================================================================
# the benchmark
# ==================================================================================================================
def _log_line(i: int, total: int, rec: dict[str, Any]) -> str:
    head = f"[{i}/{total}] {rec['id']}"
    if rec.get("status") != "ok":
        return f"{head}: ERROR {rec.get('error')}"
    s = rec.get("summary") or {}
    share = s.get("automated_share")
    ratio = s.get("makespan_ratio")
    what = "completed" if s.get("completed") else f"NOT completed ({s.get('status')})"
    return (f"{head}: {what}; {s.get('steps_done')}/{s.get('steps_total')} tasks ({s.get('steps_auto')} automatic, "
            f"{s.get('steps_teleop')} operator), automated share {'—' if share is None else f'{share:.2f}'}, "
            f"makespan {float(s.get('makespan_s') or 0) / 60:.1f} min (ratio "
            f"{'—' if ratio is None else f'{ratio:.2f}'}), {float(rec.get('wall_s') or 0):.0f} s wall"
            + (" (reused)" if rec.get("reused") else " (resumed)" if rec.get("resumed") else ""))


def run_disassembly_bench(out: str | Path, quick: bool = False, seeds: int | None = None,
                          rates: list[float] | None = None, pack: str | None = None,
                          stacks: list[str] | None = None, setup: str | None = None, workers: int = 1,
                          resume: bool = False, progress: bool | None = None,
                          log: Callable[[str], None] | None = None,
                          runner: Callable[..., Any] | None = None) -> dict[str, Any]:
    """Run the benchmark into ``out`` (see the module docstring); write ``results.json``, ``report.md`` and
    ``report.html``; return the results. ``progress=None``: a progress bar on a terminal, log lines otherwise
    (one per attempt with one worker, one per run). ``runner`` replaces the physics (tests; runs in this
    process)."""
    from visuomotor import __version__

    out = Path(out)
    pack = pack or (QUICK_PACK if quick else DEFAULT_PACK)
    if stacks is None:
        stacks = list(DEFAULT_STACKS) if pack == DEFAULT_PACK else []
    setup = setup or DEFAULT_SETUP
    rates = parse_rates(rates) if rates is not None else list(QUICK_RATES if quick else DEFAULT_RATES)
    n_seeds = seeds if seeds is not None else (QUICK_SEEDS if quick else DEFAULT_SEEDS)
    if n_seeds < 1:
        raise ValueError(f"seeds must be ≥ 1, got {n_seeds}")
    n_workers = max(1, int(workers or 1))
    stacks, setup = check_inputs(pack, stacks, setup)
    tty = sys.stderr.isatty() if progress is None else progress
    say = log or (lambda m: print(m, flush=True))
    out.mkdir(parents=True, exist_ok=True)
    echo = not tty and n_workers == 1
    specs = plan_runs(out, rates, n_seeds, pack, stacks, setup, resume, echo)
    config = {"pack": pack, "stacks": stacks, "setup": setup, "rates": rates, "seeds": n_seeds, "quick": quick,
              "workers": n_workers, "fault_spec": "all:R", "version": __version__, "runs": len(specs)}
    records: dict[str, dict[str, Any]] = {}
    todo: list[RunSpec] = []
    for sp in specs:
        summary = finished(sp) if resume else None
        if summary is not None:
            records[sp.id] = {"id": sp.id, "rate": sp.rate, "seed": sp.seed, "folder": sp.folder, "status": "ok",
                              "reused": True, "wall_s": float(summary.get("wall_s") or 0.0), "summary": summary}
            if not (Path(sp.folder) / "report.html").is_file():
                _rebuild_report(sp.folder)
        else:
            todo.append(sp)
    t0 = time.perf_counter()
    if records:
        say(f"resuming: {len(records)} of {len(specs)} runs already finished in {out / 'runs'}")
    if todo:
        from tqdm import tqdm

        bar = tqdm(total=len(specs), initial=len(specs) - len(todo), desc="bench disassembly", unit="run",
                   disable=not tty)
        i = len(specs) - len(todo)
        try:
            for rec in _execute(todo, min(n_workers, len(todo)), runner):
                records[rec["id"]] = rec
                i += 1
                if tty:
                    bar.update(1)
                    bar.write(_log_line(i, len(specs), rec))
                else:
                    say(_log_line(i, len(specs), rec))
        finally:
            bar.close()
    runs = [records[sp.id] for sp in specs if sp.id in records]
    rows = aggregate(runs, rates)
    results: dict[str, Any] = {
        "schema": SCHEMA,
        "config": config,
        "machine": machine_info(),
        "wall_time_s": time.perf_counter() - t0,  # this invocation (a resumed benchmark reuses earlier runs)
        "run_wall_time_s": float(sum(float(r.get("wall_s") or 0.0) for r in runs)),
        "rates": rows,
        "targets": evaluate_targets(rows, runs),
        "runs": [{**r, "folder": os.path.relpath(r["folder"], out)} for r in runs],
    }
    write_json_atomic(out / "results.json", results)
    from visuomotor.bench.disassembly_report import write_disassembly_report

    write_disassembly_report(out, results)
    return results


def _rebuild_report(folder: str | Path) -> None:
    try:
        from visuomotor.planning.report import write_report_from_dir

        write_report_from_dir(folder)
    except Exception:  # noqa: BLE001 - the benchmark's numbers do not depend on a run's report
        pass


def load_results(out: str | Path) -> dict[str, Any]:
    return json.loads((Path(out) / "results.json").read_text())
