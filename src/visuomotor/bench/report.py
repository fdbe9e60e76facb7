r"""The chapter-2 benchmark report: ``DIR/report.md`` and ``DIR/report.html`` (same content) + ``DIR/figures/*.png``.

The report is assembled as a list of small blocks (headings, paragraphs, tables, figures, lists) that render
to both Markdown and self-contained HTML (the PNGs are referenced relatively). One function per section
reads the records of its suite from ``results.json`` and the saved traces (:func:`visuomotor.bench.servo.load_trace`);
a suite that was not run, or a trace that is missing, only drops the corresponding table or figure.
Missing or non-finite numbers print as "—". Nothing here claims a performance target that the measured
numbers do not meet.
"""

from __future__ import annotations

import math
import re
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np
from matplotlib.figure import Figure

from visuomotor.bench.cases import Case
from visuomotor.stats import wilson_interval
from visuomotor.io import write_text_atomic
from visuomotor.reporting import (  # re-exported: the bench reports import them from here
    Block,
    Bullets,
    Cell,
    Code,
    Heading,
    Image,
    Para,
    Table,
    _num,
    _slug,
    fmt,
    render_html,
    render_markdown,
)
from visuomotor.reporting import save_png as _save_png

DASH = "—"
DPI = 110
IMAGE_SIZE = (640, 480)

DISPLAY = {
    "ibvs_current": "IBVS (current L)", "ibvs_desired": "IBVS (desired L)", "ibvs_mean": "IBVS (mean L)",
    "pbvs": "PBVS", "hvs": "HVS", "hdvs": "HDVS", "partitioned": "Partitioned", "hdvs_as_coded": "HDVS (as coded)",
    "hdvs_nn": "HDVS-NN (LoLiMoT)", "hdvs_nn_zeroed": "HDVS-NN, zeroed at goal",
    "hdvs_nn_camera": "HDVS-NN, camera premise, zeroed", "hdvs_nn_camera30": "HDVS-NN, camera premise, 30 models",
}
THESIS_NAME = {"ibvs_current": "IBVS", "pbvs": "PBVS", "hvs": "HVS", "hdvs": "HDVS"}
_COLOR_ORDER = ["ibvs_current", "ibvs_desired", "ibvs_mean", "pbvs", "hvs", "hdvs", "partitioned", "hdvs_as_coded",
                "hdvs_nn", "hdvs_nn_zeroed", "hdvs_nn_camera", "hdvs_nn_camera30",
                "constant_0.5", "adaptive_4_0.4_30", "adaptive_continuous_start"]

# ---- thesis reference values (chapter 2) --------------------------------------------------------------------------
THESIS_TABLE_2_1 = {  # image: RMSE, feature error range, iterations
    "ibvs_current": (0.0222, (-0.36, 0.310), 453), "pbvs": (0.0383, (-0.445, 0.507), 487),
    "hvs": (0.0273, (-0.448, 0.486), 624), "hdvs": (0.0249, (-0.419, 0.407), 505),
}
THESIS_TABLE_2_2 = {  # Cartesian: position RMSE m, orientation RMSE °, travelled distance m
    "ibvs_current": (0.036, 9.43, 0.942), "pbvs": (0.022, 6.54, 0.722),
    "hvs": (0.034, 8.41, 0.917), "hdvs": (0.027, 7.11, 0.746),
}
THESIS_TABLE_2_3 = {  # manipulability mean, [min, max]
    "ibvs_current": (0.0407, (0.0140, 0.0810)), "pbvs": (0.0446, (0.0245, 0.0807)),
    "hvs": (0.0396, (0.0208, 0.0806)), "hdvs": (0.0486, (0.0278, 0.0816)),
}
THESIS_CASE3_MIN = {"hdvs": 0.0684, "ibvs_current": 0.0588, "pbvs": 0.0613, "hvs": 0.0628}
CASE1_CAPTIONS = {
    "c1_offset_tilt": "lateral offset with a tilt (thesis Fig. 2.10, PBVS vs HDVS)",
    "c1_roll_90": "desired features rotated 90° about the optical axis (thesis Fig. 2.11, IBVS vs HDVS)",
    "c1_far_roll": "tilt and a large roll that drives joints 2 and 4 into their limits (thesis Fig. 2.12, HVS vs HDVS)",
    "c1_far_roll_jl_avoidance": "the same with the joint-limit avoidance secondary task (gain 1, not in the thesis)",
}
HDVS_STEP_TARGET_US = 100.0
SIM_TARGET_STEPS_PER_S = 20_000.0


# ==== numbers ======================================================================================================
def _mean(values: Iterable[Any]) -> float | None:
    arr = [f for f in (_num(v) for v in values) if f is not None]
    return float(np.mean(arr)) if arr else None


def _stat(row: dict[str, Any] | None, key: str, which: str = "median") -> float | None:
    d = (row or {}).get(key)
    return _num(d.get(which)) if isinstance(d, dict) else _num(d)


def _pct(rate: Any, ci: Sequence[Any] | None = None) -> str:
    r = _num(rate)
    if r is None:
        return DASH
    s = f"{100 * r:.0f} %"
    if ci is not None and len(ci) == 2 and _num(ci[0]) is not None and _num(ci[1]) is not None:
        s += f" [{100 * _num(ci[0]):.0f}–{100 * _num(ci[1]):.0f}]"  # type: ignore[operator]
    return s


def _mm(metres: Any, spec: str = ".1f") -> str:
    f = _num(metres)
    return fmt(None if f is None else 1000 * f, spec)


def _name(label: str) -> str:
    return DISPLAY.get(label, label)


def _ok(rec: dict[str, Any] | None) -> bool:
    return bool(rec and rec.get("success"))


# ==== context: records, cases, traces, figures =====================================================================
@dataclass
class _Ctx:
    out: Path
    results: dict[str, Any]
    cases: dict[str, Case]
    records: list[dict[str, Any]] = field(default_factory=list)
    by_id: dict[str, dict[str, Any]] = field(default_factory=dict)
    figures: list[str] = field(default_factory=list)

    def suite(self, name: str) -> list[dict[str, Any]]:
        return [r for r in self.records if r.get("suite") == name]

    def trace(self, case_id: str) -> dict[str, np.ndarray] | None:
        from visuomotor.bench.servo import load_trace

        try:
            return load_trace(self.out, case_id)
        except Exception as exc:  # a torn or corrupt npz only loses its figure
            warnings.warn(f"report: cannot read trace {case_id}: {exc}", stacklevel=2)
            return None

    def image_size(self, case_id: str) -> tuple[int, int]:
        case = self.cases.get(case_id)
        cam = (case.scenario.get("camera") if case is not None else None) or {}
        try:
            return int(cam.get("width", IMAGE_SIZE[0])), int(cam.get("height", IMAGE_SIZE[1]))
        except (TypeError, ValueError):
            return IMAGE_SIZE

    def figure(self, name: str, size: tuple[float, float], draw: Callable[[Figure], bool | None],
               caption: str) -> list[Block]:
        """Draw with ``draw(fig)`` (returns ``False`` when there is nothing to show) and save ``figures/name``."""
        fig = Figure(figsize=size, layout="constrained")
        try:
            if draw(fig) is False:
                return []
            rel = _save_png(fig, self.out / "figures" / name)
        except Exception as exc:  # a broken figure must not cost the whole report of a long benchmark
            warnings.warn(f"report: figure {name} failed: {exc!r}", stacklevel=2)
            return [Para(f"Figure `{name}` could not be drawn: {exc!r}", "warn")]
        self.figures.append(rel)
        return [Image(rel, caption)]


def _color(label: str) -> str:
    palette = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
               "#bcbd22", "#17becf", "#393b79"]
    i = _COLOR_ORDER.index(label) if label in _COLOR_ORDER else sum(map(ord, label))
    return palette[i % len(palette)]


def _style(label: str) -> str:
    """Line style per method so that coinciding curves stay distinguishable."""
    i = _COLOR_ORDER.index(label) if label in _COLOR_ORDER else sum(map(ord, label))
    return ["-", "--", "-.", ":"][i % 4]


def _ordered(values: Iterable[str]) -> list[str]:
    """Unique values in order of first appearance."""
    return list(dict.fromkeys(values))


def _methods(records: list[dict[str, Any]]) -> list[str]:
    return _ordered(str(r.get("method")) for r in records)


def _status_cell(rec: dict[str, Any] | None, extra: str = "") -> Cell:
    if rec is None:
        return Cell(DASH, "muted")
    it = rec.get("iterations")
    if _ok(rec):
        return Cell(f"✓ {fmt(it, '.0f')} it" + extra, "good")
    return Cell(f"✗ {rec.get('status', '?')} @{fmt(it, '.0f')}" + extra, "bad")


def _run_title(label: str, rec: dict[str, Any] | None) -> str:
    if rec is None:
        return _name(label)
    return f"{_name(label)}\n{rec.get('status', '?')}, {fmt(rec.get('iterations'), '.0f')} it"


# ==== shared plot pieces ===========================================================================================
def _grid(fig: Figure, n: int, max_cols: int = 4, **kw: Any) -> list[Any]:
    cols = max(1, min(max_cols, n))
    rows = max(1, math.ceil(n / cols))
    axes = fig.subplots(rows, cols, squeeze=False, **kw).ravel()
    for ax in axes[n:]:
        ax.set_visible(False)
    return list(axes[:n])


def _draw_image_traj(ax: Any, tr: dict[str, np.ndarray], size: tuple[int, int], title: str) -> None:
    w, h = size
    px = np.asarray(tr["pixels"], dtype=float)
    ax.add_patch(_rect(w, h))
    for i in range(px.shape[1]):
        c = f"C{i}"
        ax.plot(px[:, i, 0], px[:, i, 1], lw=1.2, color=c)
        first = np.where(np.isfinite(px[:, i]).all(axis=1))[0]
        if first.size:
            ax.plot(*px[first[0], i], "o", ms=4, color=c)
            ax.plot(*px[first[-1], i], "x", ms=6, mew=1.5, color=c)
    d = np.asarray(tr["desired_pixels"], dtype=float)
    ax.plot(d[:, 0], d[:, 1], "s", ms=9, mfc="none", mec="k", mew=1.5, label="desired")
    ax.set_xlim(-0.25 * w, 1.25 * w)
    ax.set_ylim(1.25 * h, -0.25 * h)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.25)


def _rect(w: int, h: int) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((0, 0), w, h, fill=False, ec="0.3", lw=1.2, ls="--")


def _image_grid(ctx: _Ctx, ids: list[tuple[str, str]], name: str, caption: str) -> list[Block]:
    """Image trajectories of ``(case_id, label)`` runs, one panel each."""
    items = [(cid, lab, tr) for cid, lab in ids if (tr := ctx.trace(cid)) is not None]
    if not items:
        return []
    rows = math.ceil(len(items) / 4)
    cols = math.ceil(len(items) / rows)  # balanced rows: 5 panels → 3 + 2, 7 → 4 + 3

    def draw(fig: Figure) -> None:
        axes = _grid(fig, len(items), cols)
        for ax, (cid, lab, tr) in zip(axes, items):
            _draw_image_traj(ax, tr, ctx.image_size(cid), _run_title(lab, ctx.by_id.get(cid)))
        axes[0].legend(loc="upper left", fontsize=7)
        fig.supxlabel("u (px)   (○ start, × end, □ desired; dashed: image border)", fontsize=9)
        fig.supylabel("v (px)", fontsize=9)

    return ctx.figure(name, (3.2 * cols, 2.8 * rows + 0.4), draw, caption)


def _error_row(ctx: _Ctx, ids: list[tuple[str, str]], name: str, caption: str) -> list[Block]:
    """Feature error s − s* vs iteration, one panel per run (shared y axis)."""
    items = [(cid, lab, tr) for cid, lab in ids if (tr := ctx.trace(cid)) is not None]
    if not items:
        return []

    def draw(fig: Figure) -> None:
        axes = _grid(fig, len(items), max_cols=len(items), sharey=True)
        for ax, (cid, lab, tr) in zip(axes, items):
            e = np.asarray(tr["error"], dtype=float)
            ax.plot(np.arange(e.shape[0]), e, lw=1)
            ax.axhline(0.0, color="k", lw=0.6)
            ax.set_title(_run_title(lab, ctx.by_id.get(cid)), fontsize=9)
            ax.set_xlabel("iteration", fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
        axes[0].set_ylabel("feature error s − s* (normalized)", fontsize=8)

    return ctx.figure(name, (2.9 * len(items) + 0.5, 3.0), draw, caption)


# ==== 1. header ====================================================================================================
def _section_header(ctx: _Ctx) -> list[Block]:
    from visuomotor.bench.cases import DEFAULT_SUITES

    cfg = ctx.results.get("config") or {}
    quick = bool(cfg.get("quick"))
    suites = list(cfg.get("suites") or [])
    every = DEFAULT_SUITES
    machine = ctx.results.get("machine") or {}
    wall = _num(ctx.results.get("wall_time_s"))
    cmd = "visuomotor bench servo" + (" --quick" if quick else "") + " --out DIR"
    if suites and set(suites) != set(every):
        cmd += " --suites " + " ".join(suites)
    not_run = [s for s in every if s not in suites] if suites else []
    statuses: dict[str, int] = {}
    for r in ctx.records:
        statuses[str(r.get("status"))] = statuses.get(str(r.get("status")), 0) + 1
    items = [
        f"**Configuration:** {'quick' if quick else 'full'}; suites run: {', '.join(suites) or DASH}"
        + (f" (not run: {', '.join(not_run)})" if not_run else ""),
        f"**Machine:** Python {machine.get('python', DASH)}, NumPy {machine.get('numpy', DASH)}, "
        f"{machine.get('cpu_count', DASH)} CPU cores, {machine.get('platform', DASH)}",
        f"**Wall time of the simulation runs:** {fmt(wall, '.1f', ' s')}"
        + (f" ({wall / 60:.1f} min; runs resumed from a checkpoint are not counted)" if wall is not None else ""),
        f"**Runs:** {len(ctx.records)} — " + (", ".join(f"{k} {v}" for k, v in sorted(statuses.items())) or DASH),
        f"**Generated:** {time.strftime('%Y-%m-%d %H:%M:%S')}",
    ]
    return [
        Heading("Visual-servoing benchmark (thesis chapter 2)", 1),
        Bullets(items),
        Para("Reproduce with:"),
        Code(cmd),
        Para("Raw numbers: `results.json` (one record per run plus per scenario × method summaries with Wilson 95 % "
             "intervals); traces of the runs shown in the figures: `traces/*.npz`. A run counts as a success when "
             "it converged (static target) or kept tracking (moving target).", "note"),
    ]


# ==== 2. classic cases =============================================================================================
def _roll_of(rec: dict[str, Any]) -> float | None:
    if _num(rec.get("roll_deg")) is not None:
        return _num(rec.get("roll_deg"))
    m = re.fullmatch(r"roll_(\d+(?:\.\d+)?)", str(rec.get("scenario")))
    return float(m.group(1)) if m else None


def _section_classic(ctx: _Ctx) -> list[Block]:
    recs = ctx.suite("classic")
    if not recs:
        return []
    blocks: list[Block] = [Heading("Classic cases", 2, "classic")]
    blocks += _classic_roll(ctx, [r for r in recs if _roll_of(r) is not None])
    blocks += _classic_fov(ctx, [r for r in recs if r.get("scenario") == "pbvs_fov_loss"])
    blocks += _classic_s1(ctx, [r for r in recs if r.get("scenario") == "visp_s1"])
    return blocks


def _roll_summary(cell: dict[tuple[Any, Any], dict[str, Any]], methods: list[str], rolls: list[Any]) -> str:
    """What the runs at the largest roll did, from their records only (status and max retreat)."""
    if not rolls:
        return ""
    top = rolls[-1]
    parts = []
    for m in methods:
        rec = cell.get((top, m))
        if rec is None:
            continue
        retreat = _num(rec.get("max_retreat_m"))
        what = "converged" if _ok(rec) else f"failed ({rec.get('status', '?')})"
        parts.append(f"{_name(m)} {what}" + (f", max retreat {retreat:.3f} m" if retreat is not None else ""))
    return f" Measured at {top:g}°: " + "; ".join(parts) + "." if parts else ""


def _classic_roll(ctx: _Ctx, recs: list[dict[str, Any]]) -> list[Block]:
    if not recs:
        return []
    methods = _methods(recs)
    rolls = sorted({_roll_of(r) for r in recs})  # type: ignore[type-var]
    cell = {(_roll_of(r), r.get("method")): r for r in recs}
    rows: list[list[str | Cell]] = []
    for roll in rolls:
        row: list[str | Cell] = [f"{roll:g}°"]
        for m in methods:
            rec = cell.get((roll, m))
            row.append(_status_cell(rec, f" · {fmt(rec.get('max_retreat_m'), '.3f')} m" if rec else ""))
        rows.append(row)
    blocks: list[Block] = [
        Heading("Rotation about the optical axis (Chaumette conundrum)", 3),
        Para("Free camera, ViSP square of 0.1 m seen at 1 m, initial pose rotated by the roll angle about the "
             "optical axis." + _roll_summary(cell, methods, rolls)),
        Table(["roll"] + [_name(m) for m in methods], rows,
              "Status, iterations and max retreat beyond the initial/desired depth (m) per roll angle × method."),
    ]

    def draw_curves(fig: Figure) -> None:
        ax1, ax2 = fig.subplots(1, 2)
        for m in methods:
            pts = sorted((_roll_of(r), r) for r in recs if r.get("method") == m)
            x = [p[0] for p in pts]
            for ax, key in ((ax1, "max_retreat_m"), (ax2, "iterations")):
                y = [_num(p[1].get(key)) for p in pts]
                y = [np.nan if v is None else v for v in y]
                ax.plot(x, y, "-o", ms=4, lw=1.3, color=_color(m), label=_name(m))
                bad = [(xi, yi) for xi, yi, p in zip(x, y, pts) if not _ok(p[1])]
                if bad:
                    ax.plot(*zip(*bad), "x", ms=10, mew=2.2, color=_color(m))
        ax1.set_yscale("symlog", linthresh=1e-3)
        ax1.set(xlabel="roll about the optical axis (°)", ylabel="max retreat (m, symlog)",
                title="retreat along the optical axis")
        ax2.set(xlabel="roll about the optical axis (°)", ylabel="iterations", title="iterations (× = failed run)")
        for ax in (ax1, ax2):
            ax.grid(alpha=0.3)
            ax.set_xticks(rolls)
        ax2.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.02, 0.5))

    blocks += ctx.figure("classic_roll_retreat_iterations.png", (11.5, 4.0), draw_curves,
                         "Max retreat (symlog) and iterations vs roll angle per method; × marks a failed run.")
    for roll in (90, 180):
        ids = [(r["id"], str(r.get("method"))) for r in recs if _roll_of(r) == roll]
        blocks += _image_grid(ctx, ids, f"classic_roll_{roll}_image.png",
                              f"Image trajectories at a {roll}° roll, per method (640×480 image).")
    blocks += _classic_depth(ctx, [r for r in recs if _roll_of(r) == 180])
    return blocks


def _classic_depth(ctx: _Ctx, recs: list[dict[str, Any]]) -> list[Block]:
    items = [(r, tr) for r in recs if (tr := ctx.trace(r["id"])) is not None]
    if not items:
        return []
    case = ctx.cases.get(items[0][0]["id"])
    z_goal = None
    if case is not None:
        try:
            z_goal = float(case.scenario["desired"]["cdMo"][2])
        except (KeyError, IndexError, TypeError, ValueError):
            z_goal = None

    def draw(fig: Figure) -> None:
        ax = fig.subplots()
        all_pos = True
        for r, tr in items:
            z = np.asarray(tr["depth"], dtype=float)
            all_pos &= bool(np.all(z[np.isfinite(z)] > 0))
            m = str(r.get("method"))
            ax.plot(np.arange(z.size), z, lw=1.8, ls=_style(m), color=_color(m),
                    label=f"{_name(m)} ({r.get('status')})")
            if not _ok(r) and z.size:
                ax.plot(z.size - 1, z[-1], "x", ms=10, mew=2.2, color=_color(m))
        if z_goal is not None:
            ax.axhline(z_goal, color="k", ls="--", lw=1, label="desired depth")
        if all_pos:
            ax.set_yscale("log")
        ax.set(xlabel="iteration", ylabel="target depth along the optical axis (m)",
               title="depth at a 180° roll (× = run ended in failure)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.02, 0.5))

    return ctx.figure("classic_roll_180_depth.png", (9.0, 4.2), draw,
                      "Target depth vs iteration at a 180° roll per method (× = the run ended in failure).")


def _classic_fov(ctx: _Ctx, recs: list[dict[str, Any]]) -> list[Block]:
    if not recs:
        return []
    rows: list[list[str | Cell]] = [[_name(str(r.get("method"))), _status_cell(r),
                                     fmt(_num(r.get("fov_fraction")) and 100 * r["fov_fraction"], ".0f", " %"),
                                     fmt(r.get("camera_path_m"), ".3f")] for r in recs]
    blocks: list[Block] = [
        Heading("PBVS field-of-view loss", 3),
        Para("A start pose where the straight Cartesian path of PBVS takes the target out of the image; the "
             "image-based and hybrid laws keep it in view."),
        Table(["method", "status", "features in view", "camera path (m)"], rows,
              "PBVS field-of-view-loss case per method."),
    ]
    ids = [(r["id"], str(r.get("method"))) for r in recs]
    return blocks + _image_grid(ctx, ids, "classic_pbvs_fov_loss_image.png",
                                "Image trajectories of the PBVS field-of-view-loss case, per method.")


def _classic_s1(ctx: _Ctx, recs: list[dict[str, Any]]) -> list[Block]:
    if not recs:
        return []
    rows: list[list[str | Cell]] = [[str(r.get("method")), _status_cell(r), fmt(r.get("final_error"), ".2e")]
                                    for r in recs]
    blocks: list[Block] = [
        Heading("ViSP tutorial S1: gain schedules", 3),
        Table(["gain", "status", "final Σe²"], rows,
              "IBVS on the ViSP tutorial start pose with a constant gain 0.5, the adaptive gain λ(0)=4, λ(∞)=0.4, "
              "λ'(0)=30, and the adaptive gain with a continuous start."),
    ]
    items = [(r, tr) for r in recs if (tr := ctx.trace(r["id"])) is not None]
    if not items:
        return blocks

    def draw(fig: Figure) -> None:
        ax = fig.subplots()
        for r, tr in items:
            e = np.asarray(tr["error"], dtype=float)
            e2 = np.clip(np.sum(e * e, axis=1), 1e-16, None)
            lab = str(r.get("method"))
            ax.semilogy(np.arange(e2.size), e2, lw=1.6, color=_color(lab),
                        label=f"{lab} ({fmt(r.get('iterations'), '.0f')} it, {r.get('status')})")
        ax.set(xlabel="iteration", ylabel="Σe² (log)", title="ViSP S1: squared feature error per gain setting")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)

    return blocks + ctx.figure("classic_visp_s1_error.png", (7.5, 4.2), draw,
                               "Σe² vs iteration for the three gain settings (iteration counts in the legend).")


# ==== 3. thesis case 1 =============================================================================================
def _section_case1(ctx: _Ctx) -> list[Block]:
    recs = ctx.suite("case1")
    if not recs:
        return []
    methods = _methods(recs)
    scenarios = _ordered(str(r.get("scenario")) for r in recs)
    cell = {(r.get("scenario"), r.get("method")): r for r in recs}
    rows: list[list[str | Cell]] = []
    for s in scenarios:
        row: list[str | Cell] = [s]
        for m in methods:
            rec = cell.get((s, m))
            row.append(_status_cell(rec, f" · {_mm(rec.get('final_position_error_m'))} mm" if rec else ""))
        rows.append(row)
    blocks: list[Block] = [
        Heading("Thesis case 1: predefined scenarios on the Panda", 2, "case1"),
        Para("Eye-in-hand Panda, Gazebo-like 640×480 camera, 20 % miscalibrated intrinsics, 0.5 px pixel noise. "
             "Each row of plots corresponds to one of thesis Figs. 2.10–2.12."),
        Table(["scenario"] + [_name(m) for m in methods], rows,
              "Status, iterations and final position error per scenario × method."),
    ]
    for s in scenarios:
        ids = [(cell[(s, m)]["id"], m) for m in methods if (s, m) in cell]
        what = CASE1_CAPTIONS.get(s, "feature error per method")
        blocks += _error_row(ctx, ids, f"case1_{_slug(s)}_errors.png", f"{s}: {what} — feature error vs iteration.")
    return blocks


# ==== 4. thesis case 2 =============================================================================================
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


# ==== 5. thesis case 3 =============================================================================================
def _section_case3(ctx: _Ctx) -> list[Block]:
    recs = ctx.suite("case3")
    if not recs:
        return []
    methods = _methods(recs)

    def ns_of(r: dict[str, Any]) -> bool | None:
        if isinstance(r.get("null_space"), bool):
            return bool(r["null_space"])
        s = str(r.get("scenario"))
        return True if s.endswith("_on") else False if s.endswith("_off") else None

    cell = {(ns_of(r), r.get("method")): r for r in recs}
    rows: list[list[str | Cell]] = []
    for m in methods:
        on, off = cell.get((True, m)), cell.get((False, m))
        w_on, w_off = (_num((rec or {}).get("manipulability_min")) for rec in (on, off))
        d = None if w_on is None or w_off is None else w_on - w_off
        rows.append([_name(m), fmt(w_on, ".4f"), fmt((on or {}).get("manipulability_mean"), ".4f"),
                     fmt(w_off, ".4f"), fmt((off or {}).get("manipulability_mean"), ".4f"), fmt(d, "+.4f"),
                     fmt(THESIS_CASE3_MIN.get(m), ".4f"), _status_cell(on), _status_cell(off)])
    ours_min = {m: _num((cell.get((True, m)) or {}).get("manipulability_min")) for m in methods}
    blocks: list[Block] = [
        Heading("Thesis case 3: moving target and null-space manipulability task", 2, "case3"),
        Para("The target is held by a second Panda moving sinusoidally; the servoing Panda tracks it with the "
             "secondary null-space task (manipulability gradient) on and off."),
        Table(["method", "on: min", "on: mean", "off: min", "off: mean", "Δ min (on − off)", "thesis min",
               "status (on)", "status (off)"], rows, "Manipulability per method × null-space task."),
        Bullets([_ranking("Minimum manipulability with the null-space task", ours_min, THESIS_CASE3_MIN, True)]),
    ]
    items = {key: (r, tr) for key, r in cell.items() if (tr := ctx.trace(r["id"])) is not None
             and tr.get("manipulability") is not None}
    if not items:
        return blocks

    def draw(fig: Figure) -> None:
        axes = fig.subplots(1, 2, sharey=True)
        for ax, ns in zip(axes, (True, False)):
            for m in methods:
                if (ns, m) not in items:
                    continue
                w = np.asarray(items[(ns, m)][1]["manipulability"], dtype=float)
                ax.plot(np.arange(w.size), w, lw=1.6, ls=_style(m), color=_color(m), label=_name(m))
                if ns and m in THESIS_CASE3_MIN:
                    ax.axhline(THESIS_CASE3_MIN[m], color=_color(m), ls=(0, (1, 3)), lw=1.2, alpha=0.9)
            ax.set(xlabel="iteration", title=f"null-space task {'on' if ns else 'off'}")
            ax.grid(alpha=0.3)
        axes[0].set_ylabel("manipulability √det(JJᵀ)")
        axes[0].legend(fontsize=8, title="dotted: thesis minima", title_fontsize=7)

    return blocks + ctx.figure("case3_manipulability.png", (11.0, 4.0), draw,
                               "Manipulability vs iteration per method with the null-space task on (left) and off "
                               "(right); dotted lines are the thesis minima.")


# ==== 6. randomized suite ==========================================================================================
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


# ==== 7. performance ===============================================================================================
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
             "the measured median reaches it."),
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
        blocks.append(Table(["law", "law alone: median µs", "p95 µs", "law + robot: median µs", "p95 µs",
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
                    f"HDVS control step (law + robot): median {full:.1f} µs against the target of "
                    f"≤ {HDVS_STEP_TARGET_US:.0f} µs — target {'met' if ok else 'NOT met'}"
                    + (f" (the law alone takes {law:.1f} µs)." if law is not None else "."), "good" if ok else "warn"))
    pe = [(name, cs[key]) for name, key in (("tracking (warm start from the previous pose)",
                                             "pose_estimation_tracking"), ("cold start", "pose_estimation_cold"))
          if isinstance(cs.get(key), dict)]
    if pe:
        blocks.append(Table(["pose estimation", "median µs", "mean µs", "p95 µs"],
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


# ==== 8. joint limits ==============================================================================================
def _section_joint_limits(ctx: _Ctx) -> list[Block]:
    robot = [r for r in ctx.records
             if r.get("suite") in ("case1", "case2", "case3") or _num(r.get("manipulability_mean")) is not None]
    if not robot:
        return []
    bad = [r for r in robot if (_num(r.get("joint_limit_violations")) or 0) > 0]
    total = int(sum(_num(r.get("joint_limit_violations")) or 0 for r in robot))
    blocks: list[Block] = [Heading("Joint-limit violations", 2, "joint-limits")]
    if total == 0:
        blocks.append(Para(f"0 steps with a joint beyond a position or velocity limit across the {len(robot)} robot "
                           "runs (expected 0).", "good"))
        return blocks
    blocks.append(Para(f"{total} steps with a joint beyond a position or velocity limit across {len(bad)} of the "
                       f"{len(robot)} robot runs — expected 0.", "warn"))
    blocks.append(Table(["run", "violating steps", "status"],
                        [[str(r.get("id")), Cell(fmt(r.get("joint_limit_violations"), ".0f"), "bad"),
                          str(r.get("status"))] for r in bad], "Robot runs with joint-limit violations."))
    return blocks


# ==== entry point ==================================================================================================
def _section_rendered_suite(ctx: _Ctx) -> list[Block]:
    """The same Panda starts with kinematic and with rendered (detected) corners: the perception gap."""
    recs = ctx.suite("rendered")
    if not recs:
        return []
    rows = []
    for method in _methods(recs):
        row: list[str | Cell] = [_name(method)]
        for mode in ("kinematic", "rendered"):
            rs = [r for r in recs if r.get("method") == method and r.get("scenario") == mode]
            ok = [r for r in rs if _ok(r)]
            errs = [_num(r.get("final_position_error_m")) for r in ok]
            its = [_num(r.get("iterations")) for r in ok]
            med = lambda v: float(np.median([x for x in v if x is not None])) if any(x is not None for x in v) else None  # noqa: E731
            row += [f"{len(ok)}/{len(rs)}", fmt(med(its), ".0f"), _mm(med(errs), ".1f")]
        rows.append(row)
    blocks: list[Block] = [
        Heading("Rendered perception vs kinematic projection", 2, "rendered-suite"),
        Para("The same reachable Panda starts (calibrated camera, 0.12 m tag, goal 0.4 m above it): corners from the "
             "kinematic projection with 0.5 px noise, and corners detected by OpenCV in rendered MuJoCo frames."),
        Table(["law", "kinematic: success", "iterations", "final error mm", "rendered: success", "iterations",
               "final error mm"], rows, "Success, median iterations and median final position error (successful runs)."),
    ]
    sweep = ((ctx.results.get("performance") or {}).get("detection_sweep")) or []
    if sweep:
        srows = [[fmt(r.get("distance_m"), ".2f"), fmt(r.get("tilt_deg"), ".0f"), "yes" if r.get("detected") else "no",
                  fmt(_num(r.get("corner_error_px")), ".2f"), fmt(_num(r.get("position_error_mm")), ".1f"),
                  fmt(_num(r.get("rotation_error_deg")), ".2f")] for r in sweep]
        blocks.append(Table(["distance m", "tilt °", "detected", "max corner error px", "position error mm",
                             "rotation error °"], srows,
                            "AprilTag detection and IPPE pose accuracy on rendered 640×480 frames (0.12 m tag)."))
    return blocks


def _section_rendered(ctx: _Ctx) -> list[Block]:
    """Rendered perception loop rates (issue 4): render + detect + PnP + control per frame."""
    rl = ((ctx.results.get("performance") or {}).get("rendered_loop")) or {}
    if not rl:
        return []
    rows = []
    for res, d in rl.items():
        hz = _num(d.get("hz"))
        rows.append([res, fmt(hz, ",.0f"), fmt(_num(d.get("render_ms")), ".2f"), fmt(_num(d.get("detect_ms")), ".2f"),
                     fmt(_num(d.get("control_us")), ".0f"), _pct(_num(d.get("detection_rate"))),
                     _met(None if hz is None else hz >= 100.0)])
    return [
        Heading("Rendered perception loop", 2, "rendered"),
        Para("Eye-in-hand Panda in a generated MuJoCo scene (fast settings: no shadows, no multisampling); each frame "
             "is rendered offscreen (MUJOCO_GL=egl), the AprilTag 36h11 corners are detected with OpenCV's "
             "ArucoDetector (sub-pixel refinement), then pose estimation, HDVS and the joint mapping run."),
        Table(["resolution", "loop Hz", "render ms", "detect ms", "control µs (PnP + law + robot)", "detected",
               "target ≥ 100 Hz"], rows, "Full rendered loop on one core."),
    ]


def _section_lolimot(ctx: _Ctx) -> list[Block]:
    """Learned HDVS (issue 3): LoLiMoT fit report written by ``visuomotor.bench.lolimot.evaluate``."""
    path = ctx.out / "lolimot" / "lolimot.json"
    if not path.is_file():
        return []
    import json as _json

    r = _json.loads(path.read_text())
    outputs = ["vx", "vy", "vz", "ωx", "ωy", "ωz"]
    n_models = r.get("n_models") or []
    rows = []
    for j, name in enumerate(outputs[: len(r.get("test_rmse") or [])]):
        rm = _num(r["test_rmse"][j])
        nm = n_models[j] if j < len(n_models) else None
        rows.append([name, fmt(nm, ".0f"), fmt(_num(r["train_rmse"][j]), ".4f"), fmt(rm, ".4f"),
                     _met(None if rm is None or nm is None else (rm <= 0.01 and nm <= 10))])
    blocks: list[Block] = [
        Heading("Learned HDVS: LoLiMoT approximation (thesis §2.3.3)", 2, "lolimot"),
        Para(f"{r.get('model', 'LoLiMoT')}: {r.get('n_train')} training / {r.get('n_test')} test samples of the "
             "analytic HDVS direction for the randomized suite's goal (calibrated camera, 1 px input noise on the "
             "training split, clean test inputs). Full report: `lolimot/lolimot.html`."),
        Table(["output", "local models", "train RMSE", "test RMSE", "target ≤ 0.01 with ≤ 10 models"], rows,
              "LoLiMoT per output (RMSE of the camera velocity per unit gain, m/s or rad/s)."),
        Para(f"Fit of all six outputs {fmt(_num(r.get('fit_s')), '.1f')} s (target ≤ 60 s); prediction "
             f"{fmt(_num(r.get('predict_us_per_sample')), '.2f')} µs per sample in a batch (target ≤ 20 µs), "
             f"{fmt(_num(r.get('latency_us_per_call')), '.1f')} µs per single call."),
    ]
    if r.get("analytic_noisy_rmse") and r.get("test_rmse_noisy_inputs"):
        blocks.append(Table(["", *outputs], [
            ["analytic HDVS on 1 px-noisy points", *(fmt(_num(x), ".4f") for x in r["analytic_noisy_rmse"])],
            ["network on the same noisy errors", *(fmt(_num(x), ".4f") for x in r["test_rmse_noisy_inputs"])]],
            "Error against the clean analytic law when the features carry 1 px noise: the analytic law's own "
            "noise floor beside the network's."))
    anchors = {**(r.get("variants") or {}), **(r.get("anchors") or {})}
    if anchors:
        arows = [[r.get("model", "LoLiMoT"), fmt(float(np.mean(r["test_rmse"])), ".4f"), fmt(_num(r.get("fit_s")), ".1f"),
                  fmt(_num(r.get("predict_us_per_sample")), ".2f"), fmt(_num(r.get("latency_us_per_call")), ".1f")]]
        for name, a in anchors.items():
            arows.append([name, fmt(float(np.mean(a["test_rmse"])), ".4f"), fmt(_num(a.get("fit_s")), ".1f"),
                          fmt(_num(a.get("predict_us_per_sample")), ".2f"), fmt(_num(a.get("latency_us_per_call")), ".1f")])
        blocks.append(Table(["model", "mean test RMSE", "fit s", "µs/sample (batch)", "µs/call"], arows,
                            "LoLiMoT configurations and anchors on the same data and split."))
    for fname in ("lolimot_rmse_translational.png", "lolimot_rmse_rotational.png"):
        if (ctx.out / "lolimot" / fname).is_file():
            blocks.append(Image(f"lolimot/{fname}", "Train/test RMSE against the number of local models "
                                                    "(thesis Figs. 2.4–2.5 style)."))
    blocks.append(Para("The closed-loop learned laws (`hdvs_nn`: the thesis' raw network; `hdvs_nn_zeroed`: its output "
                       "at e = 0 subtracted; `hdvs_nn_camera`: our camera-premise network, zeroed; "
                       "`hdvs_nn_camera30`: the same with 30 local models per output) are in the randomized suite "
                       "above, beside the analytic laws."))
    return blocks


def build_report(out: Path, results: dict[str, Any], cases: list[Case]) -> tuple[list[Block], list[str]]:
    """The report blocks and the relative paths of the figures written under ``out/figures``."""
    records = [r for r in (results.get("records") or []) if isinstance(r, dict) and r.get("id")]
    ctx = _Ctx(Path(out), results, {c.id: c for c in cases or []}, records, {r["id"]: r for r in records})
    summary = results.get("summary")
    if summary is None:
        from visuomotor.bench.servo import summarize_records

        summary = summarize_records(records)
    blocks: list[Block] = []
    for section in (_section_header, _section_classic, _section_case1, _section_case2, _section_case3,
                    lambda c: _section_random(c, summary or []), _section_lolimot, _section_rendered_suite,
                    _section_perf, _section_rendered,
                    _section_joint_limits):
        blocks += section(ctx)
    return blocks, ctx.figures


def write_report(out: Path, results: dict[str, Any], cases: list[Case]) -> Path:
    """Write ``out/report.md``, ``out/report.html`` and ``out/figures/*.png``; returns the path of report.html."""
    out = Path(out)
    blocks, _ = build_report(out, results, cases)
    write_text_atomic(out / "report.md", render_markdown(blocks))
    return write_text_atomic(out / "report.html", render_html(blocks, "Visual-servoing benchmark report"))
