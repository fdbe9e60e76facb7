"""``visuomotor bench faults``: the servo loop under injected faults (:mod:`visuomotor.sim.faults`).

Every fault kind, and all of them at once, is injected into eye-in-hand Panda runs (the kinematic loop) from
random start poses (the tag visible, the goal reachable by IK) for each of the thesis' four laws, beside the same
runs without faults. Per kind: the runs' statuses, the reactions the loop took, and the commands that were not
finite or beyond the arm's joint position or velocity limits — the target is none. A trial that raises is counted
as crashed, apart from the failed runs, and makes the command exit 1. Writes ``DIR/results.json``,
``DIR/report.md`` and ``DIR/figures/converged.png``.
"""

from __future__ import annotations

import traceback
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from visuomotor.bench.cases import THESIS_METHODS, _panda_base, _visible, _with_method, goal_reachable, \
    random_panda_pose
from visuomotor.io import machine_info, write_json_atomic, write_text_atomic

#: the events injected per kind (rates per control period; episodes of ``duration_steps``)
FAULT_EVENTS: dict[str, list[dict[str, Any]]] = {
    "dropped_frame": [{"kind": "dropped_frame", "rate": 0.05, "duration_steps": 2}],
    "nan_corners": [{"kind": "nan_corners", "rate": 0.05, "duration_steps": 2, "corners": 1}],
    "missing_corners": [{"kind": "missing_corners", "rate": 0.05, "duration_steps": 2, "corners": 2}],
    "corner_order": [{"kind": "corner_order", "rate": 0.05, "duration_steps": 3}],
    "latency_spike": [{"kind": "latency_spike", "rate": 0.02, "duration_steps": 8, "delay_steps": 4}],
    "frozen_camera": [{"kind": "frozen_camera", "rate": 0.01, "duration_steps": 6}],
    "joint_stuck": [{"kind": "joint_stuck", "rate": 0.002, "duration_steps": 40, "joint": 3}],
}
FAULT_EVENTS["all"] = [e for kind, ev in FAULT_EVENTS.items() for e in ev]
KINDS = ["none", *FAULT_EVENTS]


def _start(seed: int) -> list[float]:
    """A random start pose (tag in ``cMo``) with the tag in view and the goal reachable, drawn from ``seed``."""
    from visuomotor.bench.cases import GAZEBO_CAMERA

    rng = np.random.default_rng([seed, 0xFA])
    while True:
        cMo = random_panda_pose(rng)
        if _visible(cMo, GAZEBO_CAMERA, 0.12) and goal_reachable(_panda_base("start", cMo)):
            return cMo


def fault_trial(method: str, kind: str, seed: int, cMo: list[float], max_iterations: int) -> dict[str, Any]:
    """One run of ``method`` with the ``kind`` faults (``"none"``: without) from ``cMo``; its record."""
    from visuomotor.sim.loop import Simulation
    from visuomotor.sim.scenario import scenario_from_dict

    sc = _with_method(_panda_base(f"{kind}/{method}/{seed}", cMo), method)
    sc.update(max_iterations=max_iterations, seed=seed,
              faults={"events": FAULT_EVENTS.get(kind, [])})
    rec: dict[str, Any] = {"method": method, "kind": kind, "seed": seed}
    try:
        sim = Simulation(scenario_from_dict(sc))
        r = sim.run()
    except Exception as exc:  # noqa: BLE001 - a crash is a result here, counted apart from failed runs
        return {**rec, "crashed": True, "error": "".join(traceback.format_exception_only(exc)).strip()}
    robot = sim.robot
    assert robot is not None and r.q is not None and r.qd is not None
    s = r.summary
    finite = bool(np.isfinite(r.twist).all() and np.isfinite(r.qd).all())
    over_speed = int((np.abs(r.qd) > robot.qd_max * (1 + 1e-9)).any(axis=1).sum())
    out_of_range = int(((r.q < robot.q_min - 1e-9) | (r.q > robot.q_max + 1e-9)).any(axis=1).sum())
    return {**rec, "crashed": False, "status": s["status"], "converged": bool(s["converged"]),
            "iterations": s["iterations"], "injected": s["faults"]["injected"], "reactions": s["faults"]["reactions"],
            "nonfinite_commands": int(s["faults"]["nonfinite_commands"]) + (0 if finite else 1),
            "over_speed_steps": over_speed, "out_of_range_steps": out_of_range,
            "final_position_error_m": s["final_position_error_m"]}


def run_faults_bench(out: str | Path, seeds: int = 10, max_iterations: int = 2000, workers: int = 2,
                     methods: list[str] | None = None, progress: bool = True) -> dict[str, Any]:
    from visuomotor.jobs import execute_jobs

    if not 1 <= seeds <= 1000:
        raise ValueError(f"seeds must be within 1..1000, got {seeds}")
    if not 10 <= max_iterations <= 100_000:
        raise ValueError(f"max_iterations must be within 10..100000, got {max_iterations}")
    methods = methods or list(THESIS_METHODS)
    bad = [m for m in methods if m not in THESIS_METHODS]
    if bad:
        raise ValueError(f"methods must be among {THESIS_METHODS}, got {bad}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    starts = {s: _start(s) for s in range(seeds)}
    jobs = {f"{k}/{m}/{s}": (m, k, s, starts[s], max_iterations) for k in KINDS for m in methods for s in starts}
    res = execute_jobs(fault_trial, jobs, backend="processes" if workers > 1 else "sequential", workers=workers,
                       progress=progress, desc="bench faults")
    records = [res[name] for name in jobs]
    rows = []
    for k in KINDS:
        rs = [r for r in records if r["kind"] == k]
        ok = [r for r in rs if not r["crashed"]]
        reactions: Counter[str] = Counter()
        injected: Counter[str] = Counter()
        for r in ok:
            reactions.update(r["reactions"])
            injected.update(r["injected"])
        rows.append({
            "kind": k, "runs": len(rs), "crashed": len(rs) - len(ok),
            "converged": sum(r["converged"] for r in ok),
            "converged_by_method": {m: sum(r["converged"] for r in ok if r["method"] == m) for m in methods},
            "statuses": dict(Counter(r["status"] for r in ok)), "injected_steps": dict(injected),
            "reactions": dict(reactions), "nonfinite_commands": sum(r["nonfinite_commands"] for r in ok),
            "over_speed_steps": sum(r["over_speed_steps"] for r in ok),
            "out_of_range_steps": sum(r["out_of_range_steps"] for r in ok),
        })
    bad_cmds = sum(r["nonfinite_commands"] + r["over_speed_steps"] + r["out_of_range_steps"] for r in rows)
    crashed = sum(r["crashed"] for r in rows)
    faulty = [r for r in rows if r["kind"] != "none"]
    result = {
        "benchmark": "faults", "machine": machine_info(),
        "config": {"seeds": seeds, "max_iterations": max_iterations, "methods": methods, "events": FAULT_EVENTS},
        "rows": rows, "crashed_trials": crashed,
        "targets": [
            {"target": "0 non-finite or out-of-limit commands over all injected faults", "value": bad_cmds,
             "passed": bad_cmds == 0},
            {"target": "every fault class injected and reacted to",
             "value": sum(bool(r["injected_steps"]) and bool(r["reactions"]) for r in faulty),
             "passed": all(r["injected_steps"] and r["reactions"] for r in faulty)},
        ],
        "records": records,
    }
    write_json_atomic(out / "results.json", result)
    _plot(rows, methods, seeds, out / "figures" / "converged.png")
    write_text_atomic(out / "report.md", _report(result))
    return result


def _plot(rows: list[dict[str, Any]], methods: list[str], seeds: int, path: Path) -> None:
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(9, 3.6))
    x = np.arange(len(rows))
    w = 0.8 / len(methods)
    for i, m in enumerate(methods):
        ax.bar(x + (i - (len(methods) - 1) / 2) * w, [100 * r["converged_by_method"][m] / seeds for r in rows], w,
               label=m)
    ax.set_xticks(x, [r["kind"] for r in rows], rotation=20)
    ax.set_ylabel("converged (%)")
    ax.set_ylim(0, 105)
    ax.legend(ncol=len(methods), fontsize=8, loc="lower left")
    ax.set_title("Eye-in-hand Panda under injected faults (kinematic loop)")
    fig.tight_layout()
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)


def _report(res: dict[str, Any]) -> str:
    c = res["config"]
    lines = ["# The servo loop under injected faults", "",
             f"{len(c['methods'])} laws × {c['seeds']} random start poses per fault kind, eye-in-hand Panda, kinematic "
             f"loop, ≤ {c['max_iterations']} iterations. Events per kind: see `results.json` (`config.events`).", "",
             "| target | measured | verdict |", "|---|---|---|"]
    for t in res["targets"]:
        lines.append(f"| {t['target']} | {t['value']} | {'PASS' if t['passed'] else 'MISS'} |")
    lines += ["", f"Crashed trials (raised): {res['crashed_trials']}.", "",
              "| fault | runs | converged | statuses | reactions | non-finite / over-speed / out-of-range commands |",
              "|---|---|---|---|---|---|"]
    for r in res["rows"]:
        st = ", ".join(f"{k} {v}" for k, v in sorted(r["statuses"].items()))
        re = ", ".join(f"{k} {v}" for k, v in sorted(r["reactions"].items())) or "—"
        lines.append(f"| {r['kind']} | {r['runs']} | {r['converged']} | {st} | {re} | "
                     f"{r['nonfinite_commands']} / {r['over_speed_steps']} / {r['out_of_range_steps']} |")
    lines += ["", "![converged share per fault and law](figures/converged.png)", ""]
    return "\n".join(lines)
