"""Shared pieces of the chapter-2 report: display names and colours, thesis reference values, number formatting,
the context (records, cases, traces, figures) and the plot helpers every section uses."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np
from matplotlib.figure import Figure

from visuomotor.bench.cases import Case
from visuomotor.reporting import (
    Block,
    Cell,
    Image,
    Para,
    _num,
    fmt,
    save_png,
)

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
        from visuomotor.bench.servo_records import load_trace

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
            rel = save_png(fig, self.out / "figures" / name)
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


