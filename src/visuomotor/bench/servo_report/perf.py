"""Section 7: performance (control-law step time, simulator throughput) against the targets."""

from __future__ import annotations

from visuomotor.reporting import Block, Cell, Heading, Para, Table, _num, fmt
from visuomotor.bench.servo_report.common import DASH, HDVS_STEP_TARGET_US, SIM_TARGET_STEPS_PER_S, _Ctx, _name


def _met(ok: bool | None) -> Cell:
    if ok is None:
        return Cell(DASH, "muted")
    return Cell("met", "good") if ok else Cell("NOT met", "bad")


def _section_perf(ctx: _Ctx) -> list[Block]:
    perf = ctx.results.get("performance") or {}
    cs = perf.get("control_step") or {}
    sim = perf.get("simulator") or {}
    if not cs and not sim:
        return []
    blocks: list[Block] = [
        Heading("Performance", 2, "performance"),
        Para("Single process, measured on the machine in the header. Per-call times: the lowest of 5 round "
             "medians (robust to bursts of load from other processes), p95 over all calls; simulator throughput: "
             "median over repeated runs. These are measurements, not claims: a target is reported as met only when "
             "the measured value in its column reaches it. \"best median\" below is that lowest round median, not "
             "the median over all calls."),
    ]
    laws = [k for k, v in cs.items() if isinstance(v, dict) and "law" in v]
    if laws:
        rows: list[list[str | Cell]] = []
        for k in laws:
            law, full = cs[k].get("law") or {}, cs[k].get("law_plus_robot") or {}
            med = _num(full.get("median_us"))
            target = _met(None if k != "hdvs" or med is None else med <= HDVS_STEP_TARGET_US)
            rows.append([_name(k), fmt(law.get("median_us"), ".1f"), fmt(law.get("p95_us"), ".1f"),
                         fmt(full.get("median_us"), ".1f"), fmt(full.get("p95_us"), ".1f"), target])
        blocks.append(Table(["law", "law alone: best median µs", "p95 µs", "law + robot: best median µs", "p95 µs",
                             f"target ≤ {HDVS_STEP_TARGET_US:.0f} µs (HDVS)"], rows,
                            "Control-step time per law on the Panda; \"law + robot\" adds forward kinematics, the "
                            "Jacobian, the damped least-squares inverse, the null-space task and the limits."))
        hd = cs.get("hdvs")
        if isinstance(hd, dict):
            full = _num((hd.get("law_plus_robot") or {}).get("median_us"))
            law = _num((hd.get("law") or {}).get("median_us"))
            if full is not None:
                ok = full <= HDVS_STEP_TARGET_US
                blocks.append(Para(
                    f"HDVS control step (law + robot): best round median {full:.1f} µs against the target of "
                    f"≤ {HDVS_STEP_TARGET_US:.0f} µs — target {'met' if ok else 'NOT met'}"
                    + (f" (the law alone takes {law:.1f} µs)." if law is not None else "."), "good" if ok else "warn"))
    pe = [(name, cs[key]) for name, key in (("tracking (warm start from the previous pose)",
                                             "pose_estimation_tracking"), ("cold start", "pose_estimation_cold"))
          if isinstance(cs.get(key), dict)]
    if pe:
        blocks.append(Table(["pose estimation", "best median µs", "mean µs", "p95 µs"],
                            [[n, *(fmt(d.get(k), ".1f") for k in ("median_us", "mean_us", "p95_us"))] for n, d in pe],
                            "Pose estimation from the four tag corners."))
    if sim:
        rows = []
        rates = []
        for key, d in sim.items():
            parts = str(key).split("/")
            robot, law, pose = (parts + ["", "", ""])[:3]
            sps = _num((d or {}).get("steps_per_s"))
            rates.append((key, sps))
            rows.append([robot.replace("_", " "), _name(law), pose.replace("pose_", ""), fmt(d.get("steps"), ".0f"),
                         fmt(sps, ",.0f"), fmt(_num((d or {}).get("steps_per_s_best")), ",.0f"),
                         _met(None if sps is None else sps >= SIM_TARGET_STEPS_PER_S)])
        blocks.append(Table(["robot", "law", "pose estimation", "steps per run", "steps/s (median)", "best run",
                             f"target ≥ {SIM_TARGET_STEPS_PER_S:,.0f} (median)"], rows,
                            "Closed-loop simulator throughput on one core (projection, noise, pose estimation, law, "
                            "integration, recording), median over repeated runs; 'pose estimation: true' gives the "
                            "law the exact pose instead of estimating it from the corners."))
        valid = [(k, v) for k, v in rates if v is not None]
        if valid:
            best = max(valid, key=lambda kv: kv[1])
            n_ok = sum(v >= SIM_TARGET_STEPS_PER_S for _, v in valid)
            blocks.append(Para(
                f"Simulator throughput: {n_ok} of {len(valid)} configurations reach the target of "
                f"≥ {SIM_TARGET_STEPS_PER_S:,.0f} steps/s on one core; the fastest, {best[0]}, runs at "
                f"{best[1]:,.0f} steps/s — target {'met' if n_ok else 'NOT met'}"
                + (" for every configuration." if n_ok == len(valid) else "." if not n_ok else
                   " only for some configurations."),
                "good" if n_ok == len(valid) else "warn"))
    return blocks
