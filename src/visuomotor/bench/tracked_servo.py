"""``visuomotor bench tracked-servo``: chapter-2 servoing on a tracked module, no tag (issue target: ≥ 90 %
success from the random starts).

Random starts in the manner of the chapter-2 random suite (case 2): a Panda with the eye-in-hand camera at its
home pose and the target near the base plane, here a Leaf-module-sized box (0.303 × 0.223 × 0.035 m) instead of a
0.12 m tag, so the depths are scaled up (0.5–0.8 m at the start, 0.6 m at the goal) to keep the module in the
640 × 480 view. A start is kept when the module's face is in view with a 30 px margin and the goal has an IK
solution. Each start runs IBVS (current interaction matrix), PBVS and HDVS in the rendered MuJoCo loop with
``render.perception: tracker``: the four face corners come from the model-based edge tracker's pose in the
rendered frames (initialised without clicks from a noisy detection box and an orientation prior off by 5°, and
re-initialised after a loss). Success = the run converged (Σe² < 1e-4). JSON + Markdown/HTML report.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from visuomotor.bench.cases import GAZEBO_CAMERA, LABELS, goal_reachable
from visuomotor.bench.stats import rate_with_ci
from visuomotor.io import machine_info, write_json_atomic, write_text_atomic

MODULE = (0.303, 0.223, 0.035)
GOAL = [0.0, 0.0, 0.6, 0.0, 0.0, 0.0]
METHODS = ("ibvs_current", "pbvs", "hdvs")
TARGET_RATE = 0.9


def _visible(cMo: list[float], margin: float) -> bool:
    from visuomotor.camera import PinholeCamera
    from visuomotor.spatial import pose_from_vector

    cam = PinholeCamera(**GAZEBO_CAMERA)  # type: ignore[arg-type]
    L, W, _ = MODULE
    P = np.array([[-L / 2, -W / 2, 0], [L / 2, -W / 2, 0], [L / 2, W / 2, 0], [-L / 2, W / 2, 0]])
    T = pose_from_vector(cMo)
    uv, Z = cam.project(P @ T[:3, :3].T + T[:3, 3])
    return bool(np.all(Z > 0.05) and np.all(cam.in_image(uv, margin)))


def scenario(cMo: list[float], label: str, seed: int) -> dict[str, Any]:
    method, interaction = LABELS[label]
    return {"name": f"tracked_{seed}_{label}", "camera": GAZEBO_CAMERA, "target": {}, "robot": {"name": "panda"},
            "initial": {"cMo": cMo}, "desired": {"cdMo": GOAL}, "noise": {"pixel_std": 0.0}, "max_iterations": 800,
            "method": method, "interaction": interaction, "seed": seed,
            "render": {"enabled": True, "perception": "tracker", "object_size_m": list(MODULE)}}


def starts(n: int, seed: int = 505) -> list[list[float]]:
    rng = np.random.default_rng(seed)
    out: list[list[float]] = []
    while len(out) < n:
        t = [rng.uniform(-0.1, 0.1), rng.uniform(-0.08, 0.08), rng.uniform(0.5, 0.8)]
        tilt = rng.uniform(-0.35, 0.35, 2)
        p = [*t, float(tilt[0]), float(tilt[1]), float(rng.uniform(-np.pi / 2, np.pi / 2))]
        if _visible(p, 30.0) and goal_reachable({**scenario(p, "hdvs", 0), "render": {"enabled": False},
                                                  "target": {"tag_size": 0.12}}):
            out.append(p)
    return out


def run_one(item: tuple[int, str, list[float]]) -> dict[str, Any]:
    from visuomotor.sim.loop import simulate
    from visuomotor.sim.scenario import scenario_from_dict

    i, label, cMo = item
    t0 = time.perf_counter()
    s = simulate(scenario_from_dict(scenario(cMo, label, i))).summary
    keep = ("status", "converged", "iterations", "final_position_error_m", "final_orientation_error_rad",
            "detection_rate", "detect_ms", "render_ms")
    return {"start": i, "method": label, "cMo0": cMo, **{k: s.get(k) for k in keep},
            "wall_s": time.perf_counter() - t0}


def run_tracked_servo_bench(out: str | Path, n_starts: int = 10, workers: int = 1,
                            log: Any = None) -> dict[str, Any]:
    from visuomotor.bench.pool import execute_pool

    if n_starts < 1:
        raise ValueError(f"starts must be ≥ 1, got {n_starts}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    say = log or (lambda m: print(m, flush=True))
    t0 = time.perf_counter()
    todo = [(i, m, p) for i, p in enumerate(starts(n_starts)) for m in METHODS]
    runs = []
    for k, r in enumerate(execute_pool(todo, max(1, workers), run_one), 1):
        runs.append(r)
        say(f"[{k}/{len(todo)}] start {r['start']} {r['method']}: {r['status']} ({r['iterations']} iterations, "
            f"{r['wall_s']:.0f} s)")
    runs.sort(key=lambda r: (r["start"], METHODS.index(r["method"])))
    rows = []
    for m in METHODS:
        rr = [r for r in runs if r["method"] == m]
        ok = [r for r in rr if r["converged"]]
        rows.append({"method": m, "success": rate_with_ci(len(ok), len(rr)),
                     "iterations_median": float(np.median([r["iterations"] for r in ok])) if ok else None,
                     "final_error_mm_median": float(np.median([1e3 * r["final_position_error_m"] for r in ok]))
                     if ok else None,
                     "detection_rate_mean": float(np.mean([r["detection_rate"] or 0 for r in rr])) if rr else None,
                     "tracking_ms_median": float(np.median([r["detect_ms"] for r in rr if r["detect_ms"]]))
                     if rr else None})
    best = max(rows, key=lambda r: r["success"]["rate"] or 0)
    res = {"benchmark": "tracked_servo", "starts": n_starts, "workers": workers, "object_size_m": MODULE,
           "goal_cdMo": GOAL, "rows": rows, "runs": runs, "wall_s": time.perf_counter() - t0,
           "machine": machine_info(),
           "target": {"text": f"servoing on the tracked module converges from the random starts with ≥ "
                              f"{100 * TARGET_RATE:.0f} % success",
                      "passed": all((r["success"]["rate"] or 0) >= TARGET_RATE for r in rows),
                      "best": best["method"]}}
    write_json_atomic(out / "results.json", res)
    from visuomotor.reporting import Heading, Para, Table, render_html, render_markdown

    def fmt(v: float | None, f: str) -> str:
        return "—" if v is None else format(v, f)

    table = []
    for r in rows:
        s = r["success"]
        lo, hi = s["ci95"]
        table.append([r["method"], f"{s['k']}/{s['n']} ({100 * s['rate']:.0f} %; CI {100 * lo:.0f}–{100 * hi:.0f})",
                      fmt(r["iterations_median"], ".0f"), fmt(r["final_error_mm_median"], ".2f"),
                      fmt(r["detection_rate_mean"], ".3f"), fmt(r["tracking_ms_median"], ".1f")])
    blocks: list[Any] = [
        Heading("Servoing on a tracked module (no tag)", 1),
        Para(f"`visuomotor bench tracked-servo --starts {n_starts}`: {n_starts} random starts × {len(METHODS)} laws, "
             "Panda eye-in-hand, rendered MuJoCo frames, the four face corners from the model-based edge tracker."),
        Table(["law", "success", "median iterations", "median final error (mm)", "frames tracked",
               "tracking (ms/frame)"], table, "success = converged (Σe² < 1e-4); Wilson 95 % intervals"),
        Para(f"Target ({res['target']['text']}, every law): {'met' if res['target']['passed'] else 'missed'}.",
             "good" if res["target"]["passed"] else "warn"),
    ]
    fails = [r for r in runs if not r["converged"]]
    if fails:
        blocks.append(Para("Failed runs: " + ", ".join(f"start {r['start']} {r['method']} ({r['status']})"
                                                       for r in fails)))
    write_text_atomic(out / "report.md", render_markdown(blocks))
    write_text_atomic(out / "report.html", render_html(blocks, "visuomotor — tracked servo"))
    return res
