"""``visuomotor track``'s outputs: ``track.json`` and a Markdown + HTML report with the per-frame error plot; every
finding is computed from the run."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from visuomotor.reporting import Bullets, Heading, Image, Para, save_png, render_html, render_markdown
from visuomotor.io import write_json_atomic, write_text_atomic

#: the issue's targets for the tracker
TARGET_T_MM, TARGET_R_DEG, TARGET_FPS = 2.0, 0.5, 60.0


def write_track(out: str | Path, res: dict[str, Any]) -> Path:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "track.json", {k: v for k, v in res.items() if k != "overlays"})
    s, fr = res["summary"], res["frames"]
    blocks: list[Any] = [Heading("Model-based edge tracker", 1)]
    sc = res["scenario"]
    blocks.append(Para(f"Object `{sc['object']}`, {s['frames']} frames of {sc['width']}×{sc['height']} at "
                       f"{sc['distance_m'][0]}–{sc['distance_m'][1]} m, image noise σ {sc['noise_sigma']}, occlusion "
                       f"{sc['occlusion']}."))

    def met(ok: bool | None) -> str:
        return "n/a" if ok is None else ("met" if ok else "missed")

    t, r, fps = s["median_t_err_mm"], s["median_r_err_deg"], s["fps_tracking"]
    items = [f"median error {t:.2f} mm / {r:.3f}° over the tracked frames (p95 {s['p95_t_err_mm']:.2f} mm / "
             f"{s['p95_r_err_deg']:.3f}°): target ≤ {TARGET_T_MM} mm / {TARGET_R_DEG}° "
             f"{met(t <= TARGET_T_MM and r <= TARGET_R_DEG)}" if t is not None else "no frame was tracked",
             f"visible frames lost: {s['lost_visible_frames']} of {s['visible_frames']} "
             f"({100 * (s['loss_rate'] or 0):.1f} %)",
             f"tracking {fps:.1f} frames/s (median {s['tracking_ms_median']:.1f} ms a frame; anchor: a 256×256 matrix "
             f"product took {s['anchor_matmul256_ms']:.2f} ms in the same run): target ≥ {TARGET_FPS:.0f} "
             f"{met(fps >= TARGET_FPS)}" if fps else "no tracked frame timed"]
    if sc.get("occlusion"):
        back = s["recovered_after_frames"]
        items.append("after the full occlusion the track " + (f"came back {back} frame(s) after it ended "
                     "(re-detection + refinement)" if back is not None else "did not come back"))
    blocks.append(Bullets(items))
    fig = Figure(figsize=(8, 3.6), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    i = np.array([f["frame"] for f in fr])
    te = np.array([np.nan if f["t_err_m"] is None else 1e3 * f["t_err_m"] for f in fr])
    re = np.array([np.nan if f["r_err_rad"] is None else np.degrees(f["r_err_rad"]) for f in fr])
    ax1.plot(i, te, lw=1)
    ax1.axhline(TARGET_T_MM, color="k", ls=":", lw=1)
    ax1.set_xlabel("frame")
    ax1.set_ylabel("translation error (mm)")
    ax2.plot(i, re, lw=1, color="C1")
    ax2.axhline(TARGET_R_DEG, color="k", ls=":", lw=1)
    ax2.set_xlabel("frame")
    ax2.set_ylabel("rotation error (°)")
    occ = sc.get("occlusion")
    for ax in (ax1, ax2):
        if occ:
            ax.axvspan(occ[0], occ[1], color="0.85", label="occluded")
        lost = i[[not f["ok"] for f in fr]]
        if lost.size:
            ax.plot(lost, np.zeros(lost.size), "|", color="r", label="lost")
        ax.legend(fontsize=7)
    blocks.append(Image(save_png(fig, out / "figures" / "errors.png"), "pose error per frame (gaps: no pose)"))
    write_text_atomic(out / "report.md", render_markdown(blocks))
    return write_text_atomic(out / "report.html", render_html(blocks, "visuomotor — tracker"))
