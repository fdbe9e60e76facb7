"""Section 2: the classic cases (roll about the optical axis, depth, field of view, the S1 set)."""

from __future__ import annotations

import re
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from visuomotor.reporting import Block, Cell, Heading, Para, Table, _num, fmt
from visuomotor.bench.servo_report.common import _Ctx, _color, _image_grid, _methods, _name, _ok, _status_cell, _style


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
