"""``visuomotor bench teleop``: the thesis' Table 5.4 analogue with simulated operators on both masters.

Every trial is one task of Table 5.4 done by the simulated operator (:mod:`visuomotor.teleop.operator`, a model
of a person — the report says so) through one mapping: the haptic stylus with the Cartesian delta mapping, or the
identical leader arm with joint mirroring. A multi-target task (unbolting 4×, sorting 2×) succeeds when every
target does, first attempt (thesis §5.5.4); its time is the sum. Per task × mapping the benchmark reports the
success rate (Wilson 95 % interval), the completion time of the successful trials (mean ± sd) with the share of
each phase (coarse, fine, action, place), the failure causes, the peak force, the standardised mean difference of
the completion times between the mappings (Cohen's d, pooled sd), and the recording overhead; the thesis' numbers
are printed beside ours. Items are checkpointed to ``DIR/partial.jsonl``; a rerun resumes.
"""

from __future__ import annotations

import json
import math
import time
import traceback
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from visuomotor.bench.pool import execute_pool
from visuomotor.bench.stats import rate_with_ci
from visuomotor.io import machine_info, write_json_atomic

#: Table 5.4 tasks: name → (teleop task, targets of one trial); ``None``: not built yet
TASKS: dict[str, tuple[str, list[str]] | None] = {
    "unbolting (4x)": ("unbolt", ["front_lh.bb03.b01", "front_lh.bb03.b02", "front_lh.bb05.b01", "front_lh.bb05.b02"]),
    "nut/bolt removal (8x)": ("remove_fastener", [f"front_lh.bb0{k}.b0{j}" for k in (3, 5, 7, 9) for j in (1, 2)]),
    "cover removal": ("remove_part", ["front_rh.bus_bar_cover"]),
    "sorting modules (2x)": ("sort", ["front_lh.m01", "front_lh.m02"]),
    "cutting": ("cut", ["rear.m21.cover"]),
}
MAPPINGS = ("cartesian", "joint_mirror")
#: thesis Table 5.4: success %, mean s, sd s — haptic (Cartesian) and Franka (joint mirroring)
THESIS = {
    "unbolting (4x)": {"cartesian": (95, 188, 23), "joint_mirror": (85, 124, 13)},
    "nut/bolt removal (8x)": {"cartesian": (63, 713, 89), "joint_mirror": (50, 410, 63)},
    "cover removal": {"cartesian": (100, 101, 15), "joint_mirror": (100, 70, 6)},
    "sorting modules (2x)": {"cartesian": (90, 179, 19), "joint_mirror": (60, 77, 5)},
    "cutting": {"cartesian": (60, 122, 26), "joint_mirror": (80, 95, 18)},
}
PHASES = ("coarse", "fine", "action", "place")


@dataclass(frozen=True)
class Item:
    task: str  # Table 5.4 name
    mapping: str
    seed: int
    target: str

    @property
    def id(self) -> str:
        return f"{self.task}|{self.mapping}|{self.seed}|{self.target}"


def plan_items(seeds: int, quick: bool = False) -> list[Item]:
    items = []
    for name, spec in TASKS.items():
        if spec is None:
            continue
        targets = spec[1][:1] if quick else spec[1]
        for m in MAPPINGS:
            for s in range(seeds):
                items += [Item(name, m, s, t) for t in targets]
    return items


def run_item(item: Item) -> dict[str, Any]:
    """One teleoperated target (in a worker): the run's summary, or ``status: error`` with the traceback."""
    from visuomotor.teleop.tasks import TeleopTaskConfig, run_teleop_task

    spec = TASKS[item.task]
    assert spec is not None
    rec: dict[str, Any] = {"id": item.id, **asdict(item), "status": "ok"}
    t0 = time.perf_counter()
    try:
        r = run_teleop_task(TeleopTaskConfig(task=spec[0], mapping=item.mapping, target=item.target,
                                             seed=1000 * item.seed + spec[1].index(item.target)))
        rec["summary"] = r.summary()
    except Exception as exc:  # noqa: BLE001 - a crash is counted apart from a failed task
        rec["status"] = "error"
        rec["error"] = f"{type(exc).__name__}: {exc}"
        rec["traceback"] = traceback.format_exc(limit=8)[-4000:]
    rec["wall_s"] = time.perf_counter() - t0
    return rec


# ==================================================================================================================
# aggregation (pure)
# ==================================================================================================================
def trials(records: Iterable[dict[str, Any]], quick: bool = False) -> list[dict[str, Any]]:
    """Group target records into trials (task, mapping, seed): success when every target succeeded."""
    by: dict[tuple[str, str, int], list[dict[str, Any]]] = {}
    for r in records:
        by.setdefault((r["task"], r["mapping"], r["seed"]), []).append(r)
    out = []
    for (task, mapping, seed), recs in sorted(by.items()):
        spec = TASKS[task]
        want = len(spec[1][:1] if quick else spec[1]) if spec else 0
        sums = [r.get("summary") or {} for r in recs]
        crashed = any(r["status"] != "ok" for r in recs)
        ok = not crashed and len(recs) == want and all(s.get("success") for s in sums)
        first_fail = next((s.get("reason") for s in sums if not s.get("success")), None)
        phases = {p: float(sum((s.get("phase_time_s") or {}).get(p, 0.0) for s in sums)) for p in PHASES}
        rec_s = sum(s.get("record_wall_s") or 0.0 for s in sums)
        tick_s = sum(s.get("tick_wall_s") or 0.0 for s in sums)
        out.append({"task": task, "mapping": mapping, "seed": seed, "success": ok, "crashed": crashed,
                    "targets": len(recs), "reason": "crash" if crashed else first_fail,
                    "time_s": float(sum(s.get("time_s") or 0.0 for s in sums)), "phase_time_s": phases,
                    "peak_force_n": max((s.get("peak_force_n") or 0.0 for s in sums), default=0.0),
                    "clutches": int(sum(s.get("clutches") or 0 for s in sums)),
                    "record_wall_s": rec_s, "tick_wall_s": tick_s})
    return out


def smd(a: list[float], b: list[float]) -> float | None:
    """Cohen's d of ``a`` against ``b`` with the pooled standard deviation (``None`` under two values each)."""
    if len(a) < 2 or len(b) < 2:
        return None
    va, vb = float(np.var(a, ddof=1)), float(np.var(b, ddof=1))
    sp = math.sqrt(((len(a) - 1) * va + (len(b) - 1) * vb) / (len(a) + len(b) - 2))
    return None if sp == 0 else (float(np.mean(a)) - float(np.mean(b))) / sp


def aggregate(tr: list[dict[str, Any]]) -> list[dict[str, Any]]:
    rows = []
    for task in TASKS:
        for m in MAPPINGS:
            ts = [t for t in tr if t["task"] == task and t["mapping"] == m]
            row: dict[str, Any] = {"task": task, "mapping": m, "built": TASKS[task] is not None,
                                   "thesis": THESIS[task][m]}
            if ts:
                good = [t for t in ts if t["success"]]
                times = [t["time_s"] for t in good]
                total = sum(times)
                causes: dict[str, int] = {}
                for t in ts:
                    if not t["success"]:
                        causes[t["reason"] or "unknown"] = causes.get(t["reason"] or "unknown", 0) + 1
                row.update({
                    "success": rate_with_ci(len(good), len(ts)), "crashed": sum(t["crashed"] for t in ts),
                    "time_mean_s": float(np.mean(times)) if times else None,
                    "time_sd_s": float(np.std(times, ddof=1)) if len(times) > 1 else None,
                    "phase_share": {p: (sum(t["phase_time_s"][p] for t in good) / total if total else None)
                                    for p in PHASES},
                    "failure_causes": causes,
                    "peak_force_n": max(t["peak_force_n"] for t in ts),
                    "trials_over_40n": sum(t["peak_force_n"] > 40.0 for t in ts),
                })
            rows.append(row)
    for task in TASKS:
        a = [t["time_s"] for t in tr if t["task"] == task and t["mapping"] == "cartesian" and t["success"]]
        b = [t["time_s"] for t in tr if t["task"] == task and t["mapping"] == "joint_mirror" and t["success"]]
        d = smd(a, b)
        for r in rows:
            if r["task"] == task:
                r["smd_cartesian_vs_joint"] = d
    return rows


def targets(rows: list[dict[str, Any]], tr: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The issue's targets, evaluated on the data (``passed`` None where nothing was measured)."""
    built = [r for r in rows if r["built"] and "success" in r]
    every = all(r["success"]["rate"] == 1.0 for r in built) if built else None
    over = sum(t["peak_force_n"] > 40.0 for t in tr)
    rec = sum(t["record_wall_s"] for t in tr)
    tick = sum(t["tick_wall_s"] for t in tr)
    overhead = rec / (tick - rec) if tick > rec > 0 else None
    missing = [r["task"] for r in rows if not r["built"] and r["mapping"] == "cartesian"]
    return [
        {"target": "a zero-latency simulated operator completes every task with both masters",
         "value": ", ".join(f"{r['task']} / {r['mapping']}: {r['success']['k']}/{r['success']['n']}" for r in built)
         + (f"; not built: {', '.join(missing)}" if missing else ""),
         "passed": None if every is None else (every and not missing)},
        {"target": "force guard: no slave force over 40 N in any trial", "value": f"{over} of {len(tr)} trials",
         "passed": over == 0 if tr else None},
        {"target": "recording adds ≤ 5 % to the control-loop time",
         "value": None if overhead is None else f"{100 * overhead:.2f} % ({rec:.2f} s of {tick - rec:.1f} s)",
         "passed": None if overhead is None else overhead <= 0.05},
    ]


# ==================================================================================================================
def run_teleop_bench(out: str | Path, quick: bool = False, seeds: int | None = None, workers: int = 1,
                     resume: bool = True, log: Any = print) -> dict[str, Any]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    seeds = seeds if seeds is not None else (1 if quick else 10)
    if seeds < 1 or seeds > 1000:
        raise ValueError(f"seeds must be within 1..1000, got {seeds}")
    items = plan_items(seeds, quick)
    part = out / "partial.jsonl"
    done: dict[str, dict[str, Any]] = {}
    if resume and part.is_file():
        for line in part.read_text().splitlines():
            try:
                r = json.loads(line)
            except json.JSONDecodeError:
                continue  # a line cut by a kill
            done[r["id"]] = r
    else:
        part.unlink(missing_ok=True)
    todo = [i for i in items if i.id not in done]
    log(f"bench teleop: {len(items)} items ({len(done)} done, {len(todo)} to run) on {workers} worker(s)")
    t0 = time.perf_counter()
    with part.open("a") as fh:
        for k, rec in enumerate(execute_pool(todo, workers, run_item), 1):
            done[rec["id"]] = rec
            fh.write(json.dumps(rec) + "\n")
            fh.flush()
            s = rec.get("summary") or {}
            log(f"[{k}/{len(todo)}] {rec['id']}: {'ok' if s.get('success') else rec.get('error') or s.get('reason')} "
                f"({s.get('time_s', 0):.0f} s sim, {rec['wall_s']:.1f} s wall)")
    records = [done[i.id] for i in items if i.id in done]
    tr = trials(records, quick)
    rows = aggregate(tr)
    res = {"benchmark": "teleop", "quick": quick, "seeds": seeds, "workers": workers, "machine": machine_info(),
           "wall_s": time.perf_counter() - t0, "operator": "simulated (visuomotor.teleop.operator.OperatorModel "
           "defaults)", "rows": rows, "trials": tr, "targets": targets(rows, tr),
           "crashed_items": sum(r["status"] != "ok" for r in records)}
    write_json_atomic(out / "results.json", res)
    from visuomotor.bench.teleop_report import write_report

    write_report(out, res)
    return res
