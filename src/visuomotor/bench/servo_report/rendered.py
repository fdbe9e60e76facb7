"""The rendered (AprilTag) suites."""

from __future__ import annotations

import numpy as np

from visuomotor.reporting import Block, Cell, Heading, Para, Table, _num, fmt
from visuomotor.bench.servo_report.common import _Ctx, _methods, _mm, _name, _ok, _pct
from visuomotor.bench.servo_report.perf import _met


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
