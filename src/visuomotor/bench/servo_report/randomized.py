"""Section 6: the randomized suite (success rates per perturbation axis and level)."""

from __future__ import annotations

import math
import re
from typing import Any, Callable

import numpy as np
from matplotlib.figure import Figure

from visuomotor.reporting import Block, Cell, Heading, Para, Table, _num, fmt
from visuomotor.bench.servo_report.common import DASH, _Ctx, _color, _methods, _mm, _name, _ordered, _pct, _stat, _style


_AXES = [  # (axis label, level name pattern, baseline value of the nominal level)
    ("miscalibration (%)", r"miscal_(\d+(?:\.\d+)?)", 0.0),
    ("pixel noise σ (px)", r"noise_(\d+(?:\.\d+)?)px", 0.0),
    ("depth scale (×)", r"depth_x(\d+(?:\.\d+)?)", 1.0),
]


def _axis_points(level: str) -> list[tuple[str, float]]:
    """``(axis, value)`` pairs a randomized level contributes to (the nominal level is every axis' baseline)."""
    if level == "nominal":
        return [(name, base) for name, _, base in _AXES]
    for name, pat, _ in _AXES:
        m = re.fullmatch(pat, level)
        if m:
            return [(name, float(m.group(1)))]
    return []


def _section_random(ctx: _Ctx, summary: list[dict[str, Any]]) -> list[Block]:
    rows_s = [s for s in summary if s.get("suite") == "random"]
    if not rows_s:
        return []
    methods = _ordered(str(s.get("method")) for s in rows_s)
    recs = ctx.suite("random")
    if recs:  # keep the suite's own order of methods and levels
        methods = _methods(recs) + [m for m in methods if m not in _methods(recs)]
    levels = _ordered([str(r.get("scenario")) for r in recs] + [str(s.get("scenario")) for s in rows_s])
    cell = {(s.get("scenario"), s.get("method")): s for s in rows_s}
    n_starts = max((int(s.get("n") or 0) for s in rows_s), default=0)
    t1, t2 = [], []
    for lev in levels:
        r1: list[str | Cell] = [lev]
        r2: list[str | Cell] = [lev]
        for m in methods:
            s = cell.get((lev, m))
            if s is None:
                r1.append(Cell(DASH, "muted"))
                r2.append(Cell(DASH, "muted"))
                continue
            rate = _num(s.get("success_rate"))
            kind = "good" if rate is not None and rate >= 0.95 else "bad" if rate is not None and rate < 0.8 else "warn"
            r1.append(Cell(f"{_pct(rate, s.get('success_ci95'))} · {fmt(_stat(s, 'iterations'), '.0f')}", kind))
            err, path = _mm(_stat(s, "final_position_error_m"), ".2f"), fmt(_stat(s, "camera_path_m"), ".3f")
            r2.append(f"{err} mm · {path} m")
        t1.append(r1)
        t2.append(r2)
    blocks: list[Block] = [
        Heading("Randomized robustness suite", 2, "random"),
        Para(f"{n_starts} seeded random starts per level (CNS-style shell sampling: camera 0.5–0.9 m from the "
             "target, elevation 30–90°, any azimuth, ±90° roll), free camera, one robustness axis varied at a time: "
             "intrinsics miscalibration, pixel noise, depth (tag-size) error."),
        Table(["level"] + [_name(m) for m in methods], t1,
              "Success rate [Wilson 95 % CI] · median iterations of the successful runs."),
        Table(["level"] + [_name(m) for m in methods], t2,
              "Median final position error of the successful runs (mm) · median camera path (m)."),
        Para("The final errors are those left when the image error first satisfies the stop rule Σe² < 1e-4 "
             "(the ViSP tutorial threshold). For a 0.12 m tag at 0.6 m that rule allows centimetre pose errors along "
             "the weakly observable translation/rotation direction; tighten `stop.error_sq_below` for precision."),
    ]
    series = {m: {} for m in methods}  # method → axis → [(value, summary row)]
    for (lev, m), s in cell.items():
        for axis, value in _axis_points(str(lev)):
            series.setdefault(str(m), {}).setdefault(axis, []).append((value, s))
    axes_present = [a for a, _, _ in _AXES if any(a in d and len(d[a]) for d in series.values())]
    if not axes_present:
        return blocks

    def panel(ax: Any, axis: str, getter: Callable[[dict[str, Any]], tuple[float | None, float | None, float | None]],
              ylabel: str) -> None:
        vals = sorted({v for d in series.values() for v, _ in d.get(axis, [])})
        span = (max(vals) - min(vals)) if len(vals) > 1 else 1.0
        for i, m in enumerate(methods):
            pts = sorted(series.get(m, {}).get(axis, []), key=lambda p: p[0])
            if not pts:
                continue
            off = span * 0.02 * (i - (len(methods) - 1) / 2)
            x = np.array([p[0] for p in pts]) + off
            got = [getter(p[1]) for p in pts]
            y = np.array([np.nan if g[0] is None else g[0] for g in got])
            lo = np.array([np.nan if g[1] is None else g[1] for g in got])
            hi = np.array([np.nan if g[2] is None else g[2] for g in got])
            ax.plot(x, y, marker="o", ms=4, lw=1.3, ls=_style(m), color=_color(m), label=_name(m))
            if np.isfinite(lo).any():
                ax.errorbar(x, y, yerr=[np.nan_to_num(y - lo), np.nan_to_num(hi - y)], fmt="none",
                            ecolor=_color(m), capsize=3, lw=1)
        ax.set_xticks(vals)
        ax.set_xlabel(axis)
        if ax.get_subplotspec().is_first_col():
            ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)

    def success(s: dict[str, Any]) -> tuple[float | None, float | None, float | None]:
        ci = s.get("success_ci95") or [None, None]
        return _num(s.get("success_rate")), _num(ci[0]), _num(ci[1])

    def draw_success(fig: Figure) -> None:
        axes = fig.subplots(1, len(axes_present), sharey=True, squeeze=False).ravel()
        for ax, axis in zip(axes, axes_present):
            panel(ax, axis, success, "success rate")
        lows = [_num((s.get("success_ci95") or [None])[0]) for s in cell.values()]
        low = min([v for v in lows if v is not None] + [1.0])
        axes[0].set_ylim(max(-0.02, math.floor(10 * low - 0.5) / 10), 1.03)
        axes[-1].legend(fontsize=8, loc="center left", bbox_to_anchor=(1.02, 0.5))

    def draw_err_path(fig: Figure) -> None:
        axes = fig.subplots(2, len(axes_present), squeeze=False)
        for j, axis in enumerate(axes_present):
            panel(axes[0, j], axis, lambda s: ((_stat(s, "final_position_error_m") or np.nan) * 1000, None, None),
                  "median final position error (mm)")
            panel(axes[1, j], axis, lambda s: (_stat(s, "camera_path_m"), None, None), "median camera path (m)")
        axes[0, -1].legend(fontsize=8, loc="center left", bbox_to_anchor=(1.02, 0.5))

    w = 3.6 * len(axes_present) + 1.8
    blocks += ctx.figure("random_success_rate.png", (w, 3.6), draw_success,
                         "Success rate (Wilson 95 % CI) vs robustness level, per axis and method "
                         "(the nominal level is each axis' baseline).")
    blocks += ctx.figure("random_error_path.png", (w, 6.6), draw_err_path,
                         "Median final position error (successful runs) and median camera path vs robustness level.")
    return blocks
