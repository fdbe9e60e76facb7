"""Section 1: the header (what was run, where, on which machine)."""

from __future__ import annotations

import time

from visuomotor.reporting import Block, Bullets, Code, Heading, Para, _num, fmt
from visuomotor.bench.servo_report.common import DASH, _Ctx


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
