r"""The chapter-2 benchmark report: ``DIR/report.md`` and ``DIR/report.html`` (same content) + ``DIR/figures/*.png``.

The report is assembled as a list of small blocks (headings, paragraphs, tables, figures, lists) that render
to both Markdown and self-contained HTML (the PNGs are referenced relatively). One module per suite (``classic``,
``case1`` … ``rendered``, ``lolimot``) holds the function of its section; each reads the records of its suite from
``results.json`` and the saved traces (:func:`visuomotor.bench.servo_records.load_trace`); a suite that was not run,
or a trace that is missing, only drops the corresponding table or figure. The shared pieces (display names,
thesis values, formatting, the context, plot helpers) are in ``common``. Missing or non-finite numbers print as
"—". Nothing here claims a performance target that the measured numbers do not meet.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from visuomotor.bench.cases import Case
from visuomotor.io import write_text_atomic
from visuomotor.reporting import Block, render_html, render_markdown
from visuomotor.bench.servo_records import summarize_records
from visuomotor.bench.servo_report.common import _Ctx
from visuomotor.bench.servo_report.case1 import _section_case1
from visuomotor.bench.servo_report.case2 import _section_case2
from visuomotor.bench.servo_report.case3 import _section_case3
from visuomotor.bench.servo_report.classic import _section_classic
from visuomotor.bench.servo_report.header import _section_header
from visuomotor.bench.servo_report.joint_limits import _section_joint_limits
from visuomotor.bench.servo_report.lolimot import _section_lolimot
from visuomotor.bench.servo_report.perf import _section_perf
from visuomotor.bench.servo_report.randomized import _section_random
from visuomotor.bench.servo_report.rendered import _section_rendered, _section_rendered_suite


def build_report(out: Path, results: dict[str, Any], cases: list[Case]) -> tuple[list[Block], list[str]]:
    """The report blocks and the relative paths of the figures written under ``out/figures``."""
    records = [r for r in (results.get("records") or []) if isinstance(r, dict) and r.get("id")]
    ctx = _Ctx(Path(out), results, {c.id: c for c in cases or []}, records, {r["id"]: r for r in records})
    summary = results.get("summary")
    if summary is None:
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
