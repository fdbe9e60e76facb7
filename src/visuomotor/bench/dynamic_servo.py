r"""Thesis case 1 (Figs. 2.10–2.12) with the camera arm in MuJoCo dynamics, against the kinematic simulator.

The kinematic simulator does not reproduce case 1 (every law converges on the three scenarios, see ``visuomotor
bench servo --suites case1``). This experiment asks whether the missing ingredient is the robot: the same
scenarios (:data:`~visuomotor.bench.cases.CASE1` with the :func:`~visuomotor.bench.cases._panda_base` settings —
Panda, Gazebo-like 640×480 camera, 20 % miscalibrated intrinsics, 0.5 px pixel noise) and laws
(:data:`~visuomotor.bench.cases.THESIS_METHODS`) run on the kinematic loop and on the MuJoCo backend
(:mod:`visuomotor.sim.dynamic_loop`: torque-controlled arm under joint impedance, perception latency of 0, 1, 2
control periods, rendered AprilTag detection or projected corners).

* :func:`run_dynamic_case1` runs everything (sequentially, deterministic) and writes ``DIR/dynamic_case1.json``
  atomically: one record per scenario × method × backend/latency, with a decimated ``Σe²`` curve for figures;
* :func:`dynamic_case1_blocks` turns those results into report blocks (:mod:`visuomotor.reporting`): the
  success/iteration table, a figure of the feature-error curves (``DIR/figures/dynamic_case1_errors.png``) and
  one sentence per thesis claim saying whether it is reproduced.

Thesis claims checked (scenario → claim):

* ``c1_offset_tilt`` — PBVS loses the features (Fig. 2.10): reproduced where PBVS ends ``features_lost``;
* ``c1_roll_90`` — IBVS retreats into the joint limits under the 90° roll (Fig. 2.11): reproduced where IBVS fails;
  "partly" where it converges but a joint came within :data:`NEAR_LIMIT_RAD` of its limit (or a command was
  clamped, or a limit violated);
* ``c1_far_roll`` — HVS fails (Fig. 2.12): reproduced where HVS fails;
* HDVS succeeds in all three: reproduced where HDVS converges everywhere *and* some other law fails (when every
  law converges there is no advantage to show: not reproduced).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
from matplotlib.figure import Figure

from visuomotor.bench.cases import CASE1, THESIS_METHODS, _panda_base, _with_method
from visuomotor.bench.servo_report.common import DISPLAY
from visuomotor.reporting import Cell, Heading, Image, Para, Table, save_png
from visuomotor.io import write_json_atomic

RESULTS_FILE = "dynamic_case1.json"
FIGURE_FILE = "dynamic_case1_errors.png"
#: the CI-sized subset of ``quick=True``
QUICK_SCENARIOS = ["c1_offset_tilt"]
QUICK_METHODS = ["pbvs", "hdvs"]
#: at most this many points of each Σe² curve are stored
CURVE_POINTS = 400
#: a joint closer than this to its range limit (rad) counts as "at the limit" in the table and the claims
NEAR_LIMIT_RAD = 0.05
_SUMMARY_KEYS = [
    "status", "success", "iterations", "final_error", "final_pixel_error", "final_position_error_m",
    "final_orientation_error_deg", "max_retreat_m", "fov_fraction", "lost_steps", "clamped_steps",
    "joint_limit_violations", "manipulability_min", "time_s",
    # mujoco backend only
    "peak_torque_ratio", "peak_speed_ratio", "torque_saturation_steps", "joint_range_violation_steps",
    "joint_speed_violation_steps", "physics_dt", "real_time_factor", "render_ms", "detect_ms", "detection_rate",
]
CLAIMS = [
    ("c1_offset_tilt", "pbvs", "PBVS loses the features in `c1_offset_tilt` (thesis Fig. 2.10)"),
    ("c1_roll_90", "ibvs_current",
     "IBVS retreats into the joint limits under the 90° roll of `c1_roll_90` (Fig. 2.11)"),
    ("c1_far_roll", "hvs", "HVS fails in `c1_far_roll` (Fig. 2.12)"),
    ("*", "hdvs", "HDVS succeeds in every case-1 scenario while the other laws fail (Figs. 2.10–2.12)"),
]


def case1_scenario(name: str, label: str, backend: str, latency: int | None, detection: str) -> dict[str, Any]:
    """The scenario dictionary of one run: the ``case1`` suite's, plus the ``dynamics`` block on the MuJoCo
    backend."""
    sc = _with_method(_panda_base(name, CASE1[name]), label)
    if backend == "mujoco":
        sc["dynamics"] = {"latency_frames": int(latency or 0), "detection": detection}
    return sc


def column_key(rec: dict[str, Any]) -> str:
    """``"kinematic"`` or ``"latency_L"``: the table column of a record."""
    return "kinematic" if rec.get("backend") == "kinematic" else f"latency_{rec.get('latency_frames')}"


def _curve(error_sq: np.ndarray, dt: float) -> dict[str, list[float]]:
    """``Σe²`` every ``⌈T / CURVE_POINTS⌉`` records (and the last one), with its time in s."""
    n = error_sq.shape[0]
    stride = max(1, math.ceil(n / CURVE_POINTS))
    idx = np.unique(np.r_[np.arange(0, n, stride), n - 1])
    return {"t": (idx * dt).tolist(), "error_sq": [float(x) for x in error_sq[idx]]}


def _run_one(name: str, label: str, backend: str, latency: int | None, detection: str) -> dict[str, Any]:
    from visuomotor.sim.dynamic_loop import simulate_dynamic
    from visuomotor.sim.loop import simulate
    from visuomotor.sim.scenario import scenario_from_dict

    col = "kinematic" if backend == "kinematic" else f"latency_{latency}"
    rec: dict[str, Any] = {"id": f"{name}/{label}/{col}", "scenario": name, "method": label, "backend": backend,
                           "latency_frames": latency, "detection": "projected" if backend == "kinematic" else detection}
    sc = scenario_from_dict(case1_scenario(name, label, backend, latency, detection))
    t0 = time.perf_counter()
    try:
        res = simulate(sc) if backend == "kinematic" else simulate_dynamic(sc)
    except Exception as exc:  # noqa: BLE001 - one failing run must stay visible without ending the experiment
        rec.update({"status": "error", "success": False, "error_message": f"{type(exc).__name__}: {exc}"})
        return rec
    wall = time.perf_counter() - t0
    s = res.summary
    rec.update({k: s.get(k) for k in _SUMMARY_KEYS})
    if backend == "kinematic":
        rec["real_time_factor"] = s["time_s"] / wall if wall > 0 else None
    rec["limit_violations"] = int(s.get("joint_limit_violations") or 0)
    rec.update(_joint_margin(res.q, sc.robot.name))  # type: ignore[union-attr]
    rec["curve"] = _curve(res.error_sq, sc.dt)
    return rec


def _joint_margin(q: np.ndarray | None, robot_name: str) -> dict[str, Any]:
    """Smallest distance (rad) of any joint to its range limit over the run, and which joint (1-based)."""
    from visuomotor.robots import get_robot

    if q is None or not len(q):
        return {"min_joint_margin_rad": None, "closest_joint": None}
    robot = get_robot(robot_name)
    margin = np.minimum(q - robot.q_min, robot.q_max - q)  # (T, n)
    j = int(np.argmin(margin.min(axis=0)))
    return {"min_joint_margin_rad": float(margin[:, j].min()), "closest_joint": j + 1}


def _at_limit(rec: dict[str, Any]) -> bool:
    m = rec.get("min_joint_margin_rad")
    return m is not None and m < NEAR_LIMIT_RAD


def run_dynamic_case1(out_dir: str | Path, latencies: tuple[int, ...] = (0, 1, 2), quick: bool = False,
                      detection: str = "rendered", progress: bool = True) -> dict[str, Any]:
    """Run case 1 on the kinematic loop and on the MuJoCo backend at each latency; write and return the results.

    ``quick=True`` runs the CI-sized subset: :data:`QUICK_SCENARIOS` × :data:`QUICK_METHODS`, the smallest and the
    largest of ``latencies``, projected detection. Returns (and writes to ``out_dir/dynamic_case1.json``)
    ``{"config", "records", "claims", "timing", "wall_time_s"}``; each record has ``success``, ``status``,
    ``iterations``, ``final_error`` (Σe²), ``final_position_error_m`` / ``final_orientation_error_deg``,
    ``peak_torque_ratio`` (max |τ_i| / τ_max,i commanded; MuJoCo only), ``limit_violations`` (control periods with
    a joint beyond its range or speed limit), the monitor counts (physics steps), ``real_time_factor`` and a
    decimated ``curve`` of Σe² against time.
    """
    if detection not in ("rendered", "projected"):
        raise ValueError(f"detection must be 'rendered' or 'projected', got {detection!r}")
    lats = sorted({int(x) for x in latencies})
    if not lats or lats[0] < 0 or lats[-1] > 10:
        raise ValueError(f"latencies must be 1 or more integers within [0, 10] control periods, got {latencies}")
    scenarios, methods = list(CASE1), list(THESIS_METHODS)
    if quick:
        scenarios, methods, detection = list(QUICK_SCENARIOS), list(QUICK_METHODS), "projected"
        lats = sorted({lats[0], lats[-1]})
    runs: list[tuple[str, str, str, int | None]] = []
    for name in scenarios:
        for label in methods:
            runs.append((name, label, "kinematic", None))
            runs += [(name, label, "mujoco", lat) for lat in lats]
    out = Path(out_dir)
    t0 = time.perf_counter()
    records = []
    for i, (name, label, backend, lat) in enumerate(runs):
        rec = _run_one(name, label, backend, lat, detection)
        records.append(rec)
        if progress:
            print(f"[{i + 1}/{len(runs)}] {rec['id']}: {rec.get('status')} after {rec.get('iterations')} it.",
                  flush=True)
    wall = time.perf_counter() - t0
    results: dict[str, Any] = {
        "config": {"scenarios": scenarios, "methods": methods, "latencies": lats, "detection": detection,
                   "quick": quick, "miscalibration": 0.2, "pixel_noise_px": 0.5, "robot": "panda"},
        "records": records,
        "wall_time_s": wall,
    }
    results["timing"] = _timing(records)
    results["claims"] = thesis_claims(results)
    write_json_atomic(out / RESULTS_FILE, results)
    return results


def _timing(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Mean render and detection time per frame (rendered runs, weighted by frames) and real-time factors."""
    dyn = [r for r in records if r.get("backend") == "mujoco" and r.get("iterations") is not None]
    out: dict[str, Any] = {"render_ms": None, "detect_ms": None, "real_time_factor_median": None,
                           "real_time_factor_min": None, "frames": int(sum(r["iterations"] + 1 for r in dyn))}
    rendered = [r for r in dyn if r.get("render_ms") is not None]
    if rendered:
        w = np.array([r["iterations"] + 1 for r in rendered], dtype=float)
        out["render_ms"] = float(np.average([r["render_ms"] for r in rendered], weights=w))
        out["detect_ms"] = float(np.average([r["detect_ms"] for r in rendered], weights=w))
    rtf = [r["real_time_factor"] for r in dyn if r.get("real_time_factor") is not None]
    if rtf:
        out["real_time_factor_median"] = float(np.median(rtf))
        out["real_time_factor_min"] = float(np.min(rtf))
    return out


# ==== claims ======================================================================================================
def _columns(results: dict[str, Any]) -> list[str]:
    lats = results.get("config", {}).get("latencies") or sorted(
        {r["latency_frames"] for r in results.get("records", []) if r.get("backend") == "mujoco"})
    return ["kinematic"] + [f"latency_{lat}" for lat in lats]


def _col_name(col: str) -> str:
    return "kinematic" if col == "kinematic" else f"latency {col.split('_', 1)[1]}"


def _index(results: dict[str, Any]) -> dict[tuple[str, str, str], dict[str, Any]]:
    return {(r["scenario"], r["method"], column_key(r)): r for r in results.get("records", [])}


def _verdict(claim: tuple[str, str, str], recs: dict[tuple[str, str, str], dict[str, Any]],
             col: str, scenarios: list[str]) -> str | None:
    """``"yes"``, ``"partly"``, ``"no"`` or ``None`` (not run) for one claim in one column."""
    scen, method, _ = claim
    if scen == "*":
        hd = [recs.get((s, "hdvs", col)) for s in scenarios]
        if any(r is None for r in hd) or not hd:
            return None
        if not all(r.get("success") for r in hd):  # type: ignore[union-attr]
            return "no"
        others = [r for (s, m, c), r in recs.items() if c == col and m != "hdvs" and s in scenarios]
        return "yes" if any(not r.get("success") for r in others) else "no"  # no failure: no advantage to show
    rec = recs.get((scen, method, col))
    if rec is None:
        return None
    if method == "pbvs":
        if rec.get("status") == "features_lost":
            return "yes"
        return "partly" if (rec.get("fov_fraction") or 1.0) < 1.0 else "no"
    if method == "ibvs_current":
        if not rec.get("success"):
            return "yes"
        hit = (rec.get("clamped_steps") or 0) + (rec.get("limit_violations") or 0)
        return "partly" if hit > 0 or _at_limit(rec) else "no"
    return "no" if rec.get("success") else "yes"


def _outcome(rec: dict[str, Any] | None) -> str:
    if rec is None:
        return "not run"
    it = rec.get("iterations")
    text = f"{rec.get('status')} ({it} it." if it is not None else f"{rec.get('status')} ("
    if rec.get("method") == "ibvs_current" and rec.get("max_retreat_m") is not None:
        text += f", retreat {100 * rec['max_retreat_m']:.1f} cm"
    if rec.get("method") == "pbvs" and rec.get("fov_fraction") is not None and rec["fov_fraction"] < 1.0:
        text += f", all corners visible in {100 * rec['fov_fraction']:.0f} % of the frames"
    if _at_limit(rec):
        text += f", q{rec['closest_joint']} within {1000 * rec['min_joint_margin_rad']:.0f} mrad of its limit"
    return text + ")"


def _hdvs_outcome(recs: dict[tuple[str, str, str], dict[str, Any]], col: str, scenarios: list[str]) -> str:
    failed = [s for s in scenarios if not (recs.get((s, "hdvs", col)) or {}).get("success")]
    if failed:
        return "HDVS failed in " + ", ".join(failed)
    failing = [f"{DISPLAY.get(m, m)} in {s}" for (s, m, c), r in recs.items()
               if c == col and m != "hdvs" and s in scenarios and not r.get("success")]
    if not failing:
        return "HDVS converged everywhere, and so did every other law"
    return "HDVS converged everywhere while " + ", ".join(failing) + " failed"


def thesis_claims(results: dict[str, Any]) -> list[dict[str, Any]]:
    """One entry per thesis claim: ``{"claim", "verdicts": {column: yes|partly|no|None}, "reproduced", "text"}``;
    ``reproduced`` is ``"yes"`` if some column reproduces the claim, else ``"partly"`` or ``"no"``; a claim whose
    runs are not part of the results is left out."""
    recs = _index(results)
    cols = _columns(results)
    scenarios = results.get("config", {}).get("scenarios") or list(dict.fromkeys(r["scenario"] for r in recs.values()))
    out = []
    for claim in CLAIMS:
        scen, method, what = claim
        if scen != "*" and scen not in scenarios:
            continue
        verdicts = {c: _verdict(claim, recs, c, scenarios) for c in cols}
        got = [v for v in verdicts.values() if v is not None]
        if not got:
            continue
        overall = "yes" if "yes" in got else "partly" if "partly" in got else "no"
        word = {"yes": "reproduced", "partly": "partly reproduced", "no": "not reproduced"}[overall]
        if scen == "*":
            detail = "; ".join(f"{_col_name(c)}: {_hdvs_outcome(recs, c, scenarios)}" for c in cols
                               if verdicts[c] is not None)
        else:
            detail = "; ".join(f"{_col_name(c)}: {_outcome(recs.get((scen, method, c)))}" for c in cols
                               if verdicts[c] is not None)
        out.append({"claim": what, "scenario": scen, "method": method, "verdicts": verdicts, "reproduced": overall,
                    "text": f"{what}: **{word}** — {detail}."})
    return out


# ==== report blocks ===============================================================================================
def _figure(out: Path, name: str, size: tuple[float, float], draw: Callable[[Figure], None], caption: str) -> list[Any]:
    fig = Figure(figsize=size, layout="constrained")
    try:
        draw(fig)
        rel = save_png(fig, out / "figures" / name)
    except Exception as exc:  # noqa: BLE001 - a broken figure must not cost the report
        return [Para(f"Figure `{name}` could not be drawn: {exc!r}", "warn")]
    return [Image(rel, caption)]


def _cell(rec: dict[str, Any] | None) -> Cell:
    if rec is None:
        return Cell("—", "muted")
    it = rec.get("iterations")
    limit = f" (q{rec['closest_joint']} at limit)" if _at_limit(rec) else ""
    if rec.get("success"):
        return Cell(f"✓ {it} it{limit}", "good")
    return Cell(f"✗ {rec.get('status', '?')} @{it if it is not None else '?'}{limit}", "bad")


_LINE = {"kinematic": ("k", "-"), "latency_0": ("#1f77b4", "-"), "latency_1": ("#ff7f0e", "--"),
         "latency_2": ("#d62728", ":")}


def dynamic_case1_blocks(results: dict[str, Any], out_dir: str | Path) -> list[Any]:
    """Report blocks of :func:`run_dynamic_case1`'s results (pure apart from writing
    ``out_dir/figures/dynamic_case1_errors.png``)."""
    recs = _index(results)
    if not recs:
        return []
    cfg = results.get("config", {})
    cols = _columns(results)
    scenarios = cfg.get("scenarios") or list(dict.fromkeys(s for s, _, _ in recs))
    methods = cfg.get("methods") or list(dict.fromkeys(m for _, m, _ in recs))
    rows: list[list[str | Cell]] = []
    for s in scenarios:
        for m in methods:
            rows.append([s, DISPLAY.get(m, m)] + [_cell(recs.get((s, m, c))) for c in cols])
    timing = results.get("timing", {})
    dyn = [r for r in recs.values() if r.get("backend") == "mujoco"]
    peak = max((r.get("peak_torque_ratio") or 0.0 for r in dyn), default=None)
    sat = sum(int(r.get("torque_saturation_steps") or 0) for r in dyn)
    viol = sum(int(r.get("limit_violations") or 0) for r in dyn)
    physics = next((r.get("physics_dt") for r in dyn if r.get("physics_dt")), None)
    det = cfg.get("detection", "?")
    setup = (f"The case-1 scenarios (Panda, 640×480 camera, {100 * cfg.get('miscalibration', 0.2):.0f} % "
             f"miscalibrated intrinsics, {cfg.get('pixel_noise_px', 0.5)} px pixel noise) on the kinematic loop and "
             f"with the camera arm in MuJoCo dynamics: joint impedance with gravity/Coriolis compensation tracking the "
             f"integrated joint-velocity command, torques clipped to the Panda limits, physics step "
             f"{'—' if physics is None else f'{1000 * physics:.3g} ms'}, {det} corner detection, perception latency "
             f"of {', '.join(c.split('_')[1] for c in cols[1:])} control periods (25 ms).")
    stats = [f"Peak commanded torque {'—' if peak is None else f'{100 * peak:.0f} %'} of the limit; "
             f"{sat} torque-saturated physics steps and {viol} control periods with a joint beyond its range or speed "
             f"limit over all dynamic runs."]
    if timing.get("real_time_factor_median") is not None:
        stats.append(f"Real-time factor (sim time / wall time) median {timing['real_time_factor_median']:.3g}, "
                     f"min {timing['real_time_factor_min']:.3g}.")
    if timing.get("render_ms") is not None:
        stats.append(f"Rendering {timing['render_ms']:.1f} ms and AprilTag detection {timing['detect_ms']:.1f} ms "
                     f"per 640×480 frame ({timing.get('frames')} frames).")
    blocks: list[Any] = [
        Heading("Thesis case 1 in MuJoCo dynamics", 2, "dynamic-case1"),
        Para(setup),
        Table(["scenario", "method"] + [_col_name(c) for c in cols], rows,
              "Status and iterations per scenario × method: kinematic loop vs. MuJoCo dynamics at each latency; "
              f"'qN at limit': joint N came within {1000 * NEAR_LIMIT_RAD:.0f} mrad of its range limit."),
        Para(" ".join(stats), "note"),
    ]
    for s in scenarios:
        runs = [r for (sc, _, _), r in recs.items() if sc == s]
        if runs and all(_at_limit(r) for r in runs) and len({r.get("closest_joint") for r in runs}) == 1:
            worst = max(r["min_joint_margin_rad"] for r in runs)
            blocks.append(Para(f"In `{s}` every run (all laws, both backends) brought q{runs[0]['closest_joint']} "
                               f"within {1000 * worst:.0f} mrad of its range limit.", "note"))

    def draw(fig: Figure) -> None:
        axes = fig.subplots(len(scenarios), len(methods), squeeze=False, sharex="row", sharey=True)
        for i, s in enumerate(scenarios):
            for j, m in enumerate(methods):
                ax = axes[i, j]
                for c in cols:
                    rec = recs.get((s, m, c))
                    if rec is None or not rec.get("curve"):
                        continue
                    t = np.asarray(rec["curve"]["t"], dtype=float)
                    e = np.asarray([np.nan if x is None else x for x in rec["curve"]["error_sq"]], dtype=float)
                    color, ls = _LINE.get(c, ("0.5", "-."))
                    ax.semilogy(t, np.sqrt(e), color=color, ls=ls, lw=1.2, label=_col_name(c))
                ax.set_title(f"{s} · {DISPLAY.get(m, m)}", fontsize=8)
                ax.tick_params(labelsize=7)
                ax.grid(alpha=0.3)
                if j == 0:
                    ax.set_ylabel("‖s − s*‖ (normalized)", fontsize=8)
                if i == len(scenarios) - 1:
                    ax.set_xlabel("time (s)", fontsize=8)
        axes[0, 0].legend(fontsize=7)

    blocks += _figure(Path(out_dir), FIGURE_FILE, (2.8 * len(methods) + 0.6, 2.3 * len(scenarios) + 0.4), draw,
                      "Feature error ‖s − s*‖ against time per scenario (rows) and law (columns): kinematic loop "
                      "(black) and MuJoCo dynamics at each latency.")
    for c in thesis_claims(results):  # recomputed from the records, not read from the results
        blocks.append(Para(c["text"], "good" if c["reproduced"] == "yes" else "note"))
    return blocks


def main(argv: list[str] | None = None) -> int:
    """``python -m visuomotor.bench.dynamic_servo DIR [--quick] [--detection projected] [--latencies 0 1 2]``:
    run the experiment, write ``DIR/dynamic_case1.json`` and ``DIR/dynamic_case1.md`` (+ ``DIR/figures``)."""
    import argparse

    from visuomotor.reporting import render_markdown
    from visuomotor.io import write_text_atomic

    p = argparse.ArgumentParser(prog="python -m visuomotor.bench.dynamic_servo", description=main.__doc__)
    p.add_argument("out", help="output folder")
    p.add_argument("--quick", action="store_true", help="the CI-sized subset (projected detection)")
    p.add_argument("--detection", choices=("rendered", "projected"), default="rendered")
    p.add_argument("--latencies", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    res = run_dynamic_case1(args.out, tuple(args.latencies), args.quick, args.detection, not args.no_progress)
    text = render_markdown([Heading("Thesis case 1: kinematic vs MuJoCo dynamics", 1),
                            *dynamic_case1_blocks(res, args.out)])
    write_text_atomic(Path(args.out) / "dynamic_case1.md", text)
    print(f"wrote {Path(args.out) / RESULTS_FILE} and {Path(args.out) / 'dynamic_case1.md'} "
          f"({res['wall_time_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
