"""Section 4: thesis case 2 (Tables 2.1–2.3): aggregates, rankings against the thesis, success and paths."""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure

from visuomotor.reporting import Block, Bullets, Cell, Heading, Para, Table, _num, fmt
from visuomotor.stats import wilson_interval
from visuomotor.bench.servo_report.common import DASH, THESIS_NAME, THESIS_TABLE_2_1, THESIS_TABLE_2_2, THESIS_TABLE_2_3, _Ctx, _color, _error_row, _mean, _methods, _name, _ok, _ordered, _pct, _style


TIE_REL = 0.01  # our values closer than 1 % of the largest are reported as ties ("≈")


def _order_text(order: list[str], values: dict[str, float], higher_better: bool, tol: float) -> str:
    rel = " > " if higher_better else " < "
    text = THESIS_NAME.get(order[0], order[0])
    for a, b in zip(order, order[1:]):
        text += (" ≈ " if abs(values[a] - values[b]) <= tol else rel) + THESIS_NAME.get(b, b)
    return text


def _ranking(metric: str, ours: dict[str, float | None], thesis: dict[str, float], higher_better: bool) -> str:
    """One data-driven sentence comparing our ranking of the methods with the thesis' (ties within 1 %)."""
    common = [m for m in thesis if _num(ours.get(m)) is not None]
    if len(common) < 2:
        return f"{metric}: not enough of our values to rank the methods."
    vo = {m: float(ours[m]) for m in common}  # type: ignore[arg-type]
    sign = -1.0 if higher_better else 1.0
    o = sorted(common, key=lambda m: sign * vo[m])
    t = sorted(common, key=lambda m: sign * thesis[m])
    tol = TIE_REL * max(abs(v) for v in vo.values())
    pairs = [(a, b) for i, a in enumerate(common) for b in common[i + 1:]]
    tied = [(a, b) for a, b in pairs if abs(vo[a] - vo[b]) <= tol]
    agree = sum((o.index(a) < o.index(b)) == (t.index(a) < t.index(b)) for a, b in pairs if (a, b) not in tied)
    ours_txt = _order_text(o, vo, higher_better, tol)
    thesis_txt = _order_text(t, thesis, higher_better, 0.0)
    if len(tied) == len(pairs):
        verdict = "ours are all within 1 % of each other, so they do not rank the methods"
    elif agree == len(pairs) - len(tied):
        verdict = "the orders agree" + (f" (apart from {len(tied)} tied pair{'s' * (len(tied) > 1)})" if tied else "")
    else:
        untied = f" untied ({len(tied)} tied)" if tied else ""
        verdict = (f"the orders disagree ({agree} of {len(pairs) - len(tied)}{untied} pairs agree; "
                   f"best: ours {THESIS_NAME.get(o[0], o[0])}, thesis {THESIS_NAME.get(t[0], t[0])})")
    return f"{metric}, ours: {ours_txt}; thesis: {thesis_txt} — {verdict}."


def _case2_aggregates(recs: list[dict[str, Any]], methods: list[str]) -> dict[str, dict[str, Any]]:
    agg: dict[str, dict[str, Any]] = {}
    for m in methods:
        rs = [r for r in recs if r.get("method") == m]
        ok = [r for r in rs if _ok(r)]
        rng = [r.get("feature_error_range") or [None, None] for r in rs]
        k = len(ok)
        agg[m] = {
            "n": len(rs), "k": k, "ci": wilson_interval(k, len(rs)),
            "rmse_image": _mean(r.get("rmse_image") for r in rs),
            "rmse_image_px": _mean(r.get("rmse_image_px") for r in rs),
            "range_lo": _mean(x[0] for x in rng), "range_hi": _mean(x[1] for x in rng),
            "iterations": _mean(r.get("iterations") for r in ok),
            "rmse_position_m": _mean(r.get("rmse_position_m") for r in rs),
            "rmse_orientation_deg": _mean(r.get("rmse_orientation_deg") for r in rs),
            "camera_path_m": _mean(r.get("camera_path_m") for r in rs),
            "manip_mean": _mean(r.get("manipulability_mean") for r in rs),
            "manip_lo": _mean(r.get("manipulability_min") for r in rs),
            "manip_hi": _mean(r.get("manipulability_max") for r in rs),
        }
    return agg


def _rng(lo: Any, hi: Any, spec: str = ".3f") -> str:
    return DASH if _num(lo) is None and _num(hi) is None else f"[{fmt(lo, spec)}, {fmt(hi, spec)}]"


def _section_case2(ctx: _Ctx) -> list[Block]:
    recs = ctx.suite("case2")
    if not recs:
        return []
    methods = _methods(recs)
    agg = _case2_aggregates(recs, methods)
    n_poses = len(_ordered(str(r.get("scenario")) for r in recs))
    blocks: list[Block] = [
        Heading("Thesis case 2: random target poses on the Panda", 2, "case2"),
        Para(f"{n_poses} random initial target poses × {len(methods)} laws, 20 % miscalibration, 0.5 px noise. "
             "Means are across the poses over all runs (iterations: over the successful runs only); ranges are the "
             "means of each run's minimum and maximum."),
    ]
    blocks += _case2_success(ctx, methods, agg)
    blocks += _case2_tables(methods, agg)
    pose0 = [r for r in recs if r.get("scenario") == "pose_0"]
    ids = [(r["id"], str(r.get("method"))) for r in pose0]
    blocks += _error_row(ctx, ids, "case2_pose_0_errors.png", "pose_0: feature error vs iteration per method.")
    blocks += _case2_path(ctx, ids)
    return blocks


def _case2_success(ctx: _Ctx, methods: list[str], agg: dict[str, dict[str, Any]]) -> list[Block]:
    rows: list[list[str | Cell]] = [[_name(m), f"{agg[m]['k']}/{agg[m]['n']}",
                                     _pct(agg[m]["k"] / agg[m]["n"] if agg[m]["n"] else None, agg[m]["ci"]),
                                     "10/10 sim, 9/10 real" if m == "hdvs" else "not given numerically"]
                                    for m in methods]

    def draw(fig: Figure) -> None:
        ax = fig.subplots()
        x = np.arange(len(methods))
        rate = np.array([agg[m]["k"] / agg[m]["n"] if agg[m]["n"] else np.nan for m in methods])
        lo = np.array([agg[m]["ci"][0] for m in methods], dtype=float)
        hi = np.array([agg[m]["ci"][1] for m in methods], dtype=float)
        ax.bar(x, rate, color=[_color(m) for m in methods], alpha=0.85)
        ax.errorbar(x, rate, yerr=[np.nan_to_num(rate - lo), np.nan_to_num(hi - rate)], fmt="none", ecolor="k",
                    capsize=6, lw=1.3)
        for xi, m in zip(x, methods):
            ax.text(xi, 0.03, f"{agg[m]['k']}/{agg[m]['n']}", ha="center", va="bottom", fontsize=9, color="w",
                    fontweight="bold")
        if "hdvs" in methods:
            i = methods.index("hdvs")
            ax.plot([i], [1.0], "k*", ms=12, label="thesis HDVS sim 10/10")
            ax.plot([i], [0.9], "kD", ms=7, mfc="none", label="thesis HDVS real 9/10")
            ax.legend(fontsize=8, loc="lower right")
        ax.set_xticks(x, [_name(m) for m in methods])
        ax.set(ylim=(0, 1.08), ylabel="success rate", title="case 2 success rate (Wilson 95 % CI)")
        ax.grid(alpha=0.3, axis="y")

    return [
        Table(["method", "successes", "rate [95 % CI]", "thesis (Fig. 2.13)"], rows,
              "Success rate per method with Wilson 95 % interval."),
        Para("The thesis gives the case-2 success rates (Fig. 2.13, 10 trials) only as a bar chart; the only "
             "numbers stated are HDVS 10/10 in simulation and 9/10 on the real robot.", "note"),
        *ctx.figure("case2_success_rate.png", (6.5, 4.0), draw,
                    "Success rate per method with Wilson 95 % error bars (Fig. 2.13 style)."),
    ]


def _case2_tables(methods: list[str], agg: dict[str, dict[str, Any]]) -> list[Block]:
    t1, t2, t3 = [], [], []
    for m in methods:
        a = agg[m]
        th1 = THESIS_TABLE_2_1.get(m)
        th2 = THESIS_TABLE_2_2.get(m)
        th3 = THESIS_TABLE_2_3.get(m)
        t1.append([_name(m), fmt(a["rmse_image"], ".4f"), fmt(th1 and th1[0], ".4f"), fmt(a["rmse_image_px"], ".1f"),
                   _rng(a["range_lo"], a["range_hi"]), _rng(*th1[1]) if th1 else DASH,
                   fmt(a["iterations"], ".0f"), fmt(th1 and th1[2], ".0f")])
        t2.append([_name(m), fmt(a["rmse_position_m"], ".3f"), fmt(th2 and th2[0], ".3f"),
                   fmt(a["rmse_orientation_deg"], ".2f"), fmt(th2 and th2[1], ".2f"),
                   fmt(a["camera_path_m"], ".3f"), fmt(th2 and th2[2], ".3f")])
        t3.append([_name(m), fmt(a["manip_mean"], ".4f"), fmt(th3 and th3[0], ".4f"),
                   _rng(a["manip_lo"], a["manip_hi"], ".4f"), _rng(*th3[1], ".4f") if th3 else DASH])
    ours = {k: {m: agg[m][k] for m in methods}
            for k in ("rmse_image", "rmse_position_m", "camera_path_m", "manip_mean", "iterations")}
    th = {
        "rmse_image": {m: v[0] for m, v in THESIS_TABLE_2_1.items()},
        "iterations": {m: float(v[2]) for m, v in THESIS_TABLE_2_1.items()},
        "rmse_position_m": {m: v[0] for m, v in THESIS_TABLE_2_2.items()},
        "camera_path_m": {m: v[2] for m, v in THESIS_TABLE_2_2.items()},
        "manip_mean": {m: v[0] for m, v in THESIS_TABLE_2_3.items()},
    }
    sentences = [
        _ranking("Mean RMSE image", ours["rmse_image"], th["rmse_image"], False),
        _ranking("Mean RMSE position", ours["rmse_position_m"], th["rmse_position_m"], False),
        _ranking("Mean camera path length", ours["camera_path_m"], th["camera_path_m"], False),
        _ranking("Mean manipulability", ours["manip_mean"], th["manip_mean"], True),
        _ranking("Mean iterations", ours["iterations"], th["iterations"], False),
    ]
    return [
        Table(["method", "RMSE image (ours)", "thesis", "ours (px)", "feature error range (ours)", "thesis",
               "iterations (ours)", "thesis"], t1, "Table 2.1 style: image-space performance."),
        Para("Units: the thesis reports image errors in normalized pixels relative to the 640×480 image; ours are "
             "normalized camera coordinates x = (u − u0)/px, y = (v − v0)/py (the controller-visible error), so "
             "the absolute values are not directly comparable — compare the orderings. The \"ours (px)\" column "
             "is the true pixel error against the teach image.", "note"),
        Table(["method", "RMSE position m (ours)", "thesis", "RMSE orientation ° (ours)", "thesis",
               "camera path m (ours)", "thesis"], t2, "Table 2.2 style: Cartesian performance."),
        Table(["method", "manipulability mean (ours)", "thesis", "range (ours)", "thesis"], t3,
              "Table 2.3 style: manipulability of the Panda along the run."),
        Bullets(sentences),
    ]


def _case2_path(ctx: _Ctx, ids: list[tuple[str, str]]) -> list[Block]:
    items = [(cid, lab, tr) for cid, lab in ids if (tr := ctx.trace(cid)) is not None]
    if not items:
        return []

    def draw(fig: Figure) -> None:
        ax = fig.add_subplot(projection="3d")
        allp = []
        for cid, lab, tr in items:
            p = np.asarray(tr["camera_position"], dtype=float)
            p = p[np.isfinite(p).all(axis=1)]
            if not len(p):
                continue
            allp.append(p)
            ax.plot(p[:, 0], p[:, 1], p[:, 2], lw=1.8, ls=_style(lab), color=_color(lab), label=_name(lab))
            ax.scatter(*p[-1], color=_color(lab), marker="x", s=40)
        if not allp:
            return
        p0 = allp[0][0]
        ax.scatter(*p0, color="k", s=30, label="start")
        cat = np.vstack(allp)
        span = np.maximum(np.ptp(cat, axis=0), 1e-3)
        ax.set_box_aspect(tuple(np.clip(span / span.max(), 0.4, 1.0)))  # roughly true shape, no flat axis
        from matplotlib.ticker import MaxNLocator

        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_major_locator(MaxNLocator(4))
        ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title="camera path, pose_0 (world frame)")
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=8, loc="upper left")

    return ctx.figure("case2_pose_0_path3d.png", (6.5, 5.5), draw,
                      "3-D camera path of every method for pose_0 (● start, × end).")
