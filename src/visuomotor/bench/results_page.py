"""Results pages of the documentation, rendered from a benchmark run folder.

A benchmark writes ``DIR/report.md`` (rendered from its ``results.json``) and the command line leaves
``DIR/command.json`` beside it (the command, the start and end times, the exit code, the version, the machine; see
:mod:`visuomotor.cli`). :func:`render_results_page` turns the two into one page of the documentation:

* a header that names the command and the date of the run, the version and the machine;
* the report's own text and tables, its headings one level down (the page title is the only level-1 heading);
* each figure copied next to the page (``PAGE_DIR/<page name>/``) with the command and the date under it.

Nothing is typed by hand: a number on a results page is what the named command printed on the named day.
:data:`PAGES` lists the pages of the site; ``make results`` (``python -m visuomotor.bench.results_page --all``)
runs their commands into ``out/results/<name>`` and rewrites ``docs/results/``. One page from a folder you ran::

    python -m visuomotor.bench.results_page --run out/bench_servo --title "Visual servoing" \\
        --page docs/results/servo.md
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from visuomotor.io import write_text_atomic


@dataclass(frozen=True)
class PageSpec:
    """One results page: its file name (``<name>.md``), title and the command (without ``--out``) that feeds it."""

    name: str
    title: str
    args: tuple[str, ...]


#: the results pages of the site, in the order of the thesis chapters, each benchmark in its default (full)
#: configuration; ``make results`` takes about 1.5 h on two cores. ``bench contact`` is not among them: its full run
#: takes about 1.5 h more (the contact guide quotes it with its command) and its quick configuration trains for a
#: few episodes only, a smoke test rather than a result.
PAGES = (
    PageSpec("servo", "Visual servoing benchmark (chapter 2)", ("bench", "servo")),
    PageSpec("cell", "Disassembly cell skills (chapter 5)", ("bench", "cell", "--workers", "2")),
    PageSpec("disassembly", "Planning and execution with teleoperation fallback",
             ("bench", "disassembly", "--workers", "2")),
    PageSpec("teleop", "Teleoperation (Table 5.4 analogue)", ("bench", "teleop", "--workers", "2")),
    PageSpec("track", "Model-based tracking of a pack module", ("track",)),
    PageSpec("tracked_servo", "Visual servoing on a tracked module", ("bench", "tracked-servo", "--starts", "20")),
)

_IMAGE = re.compile(r"!\[(?P<cap>[^\]]*)\]\((?P<src>[^)\s]+)\)(?P<below>\n\n\*(?P<cap2>[^\n]*)\*)?")
_FENCE = re.compile(r"^(```|~~~)")


def load_run(run_dir: str | Path) -> dict[str, Any]:
    """The ``command.json`` of ``run_dir``; :class:`FileNotFoundError` naming the file when the folder has none (a run
    made before the record existed, or not from the command line)."""
    path = Path(run_dir) / "command.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no run record; run the benchmark from the command line (visuomotor bench "
                                "...) so that it writes one")
    run = json.loads(path.read_text())
    for key in ("command", "finished_utc"):
        if not isinstance(run.get(key), str):
            raise ValueError(f"{path}: field {key!r} must be a string, got {run.get(key)!r}")
    return run


def _demote_headings(text: str) -> str:
    out, fenced = [], False
    for line in text.splitlines():
        if _FENCE.match(line):
            fenced = not fenced
        elif not fenced and re.match(r"^#{1,5} ", line):
            line = "#" + line
        out.append(line)
    return "\n".join(out)


def _machine_text(run: dict[str, Any]) -> str:
    m = run.get("machine") or {}
    parts = [f"visuomotor {run.get('version', '?')}"]
    if m.get("python"):
        parts.append(f"Python {m['python']}")
    if m.get("cpu_count"):
        parts.append(f"{m['cpu_count']} CPUs")
    if m.get("platform"):
        parts.append(str(m["platform"]))
    return ", ".join(parts)


def render_results_page(run_dir: str | Path, page: str | Path, title: str) -> Path:
    """Write the results page ``page`` (Markdown) from the benchmark folder ``run_dir``; returns ``page``.

    The figures the report links are copied to ``page.parent / page.stem``; a figure the report names but the
    folder lacks raises :class:`FileNotFoundError` (a page never links a missing image).
    """
    run_dir, page = Path(run_dir), Path(page)
    run = load_run(run_dir)
    report_path = run_dir / "report.md"
    if not report_path.is_file():
        raise FileNotFoundError(f"{report_path}: the run wrote no report")
    command, date = run["command"], run["finished_utc"][:10]
    fig_dir = page.parent / page.stem
    if fig_dir.exists():
        shutil.rmtree(fig_dir)
    provenance = f"`{command}`, {date}"

    def image(m: re.Match[str]) -> str:
        src = run_dir / m["src"]
        if not src.is_file():
            raise FileNotFoundError(f"{src}: figure named by {report_path} is missing")
        rel = Path(m["src"])
        if rel.is_absolute() or ".." in rel.parts:
            raise ValueError(f"{report_path}: figure path {m['src']!r} must lie inside the run folder")
        dest = fig_dir / rel
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, dest)
        caption = m["cap2"] if m["below"] else m["cap"]
        return f"![{m['cap']}]({page.stem}/{rel.as_posix()})\n\n*{caption}* — from {provenance}"

    body = _IMAGE.sub(image, _demote_headings(report_path.read_text()))
    rc = run.get("exit_code")
    header = (
        f"# {title}\n\n"
        f"Every number and figure on this page comes from one run of `{command}`, finished "
        f"{run['finished_utc']} (exit code {rc}, {run.get('wall_s', '?')} s; {_machine_text(run)}). The page is "
        "rendered from that run's report by `make results`; timings depend on the machine.\n"
    )
    return write_text_atomic(page, header + "\n" + body.rstrip() + "\n")


def run_pages(specs: tuple[PageSpec, ...] | list[PageSpec], out_root: str | Path, pages_dir: str | Path) -> Path:
    """Run the command of each page into ``out_root/<name>`` (exit 0 or 1 — a missed target — is a result; any
    other exit raises :class:`RuntimeError`), render ``pages_dir/<name>.md`` and the index ``pages_dir/index.md``;
    returns the index. A page whose run folder already holds a finished run of the same command is re-rendered
    without running again (delete the folder to re-measure)."""
    out_root, pages_dir = Path(out_root), Path(pages_dir)
    for spec in specs:
        run_dir = out_root / spec.name
        argv = [*spec.args, "--out", str(run_dir)]
        try:
            done = load_run(run_dir)["command"].split()[1:] == argv
        except (FileNotFoundError, ValueError):
            done = False
        if not done:
            print(f"[results] {spec.name}: visuomotor {' '.join(argv)}", flush=True)
            rc = subprocess.call([sys.executable, "-m", "visuomotor.cli", *argv])
            if rc not in (0, 1):
                raise RuntimeError(f"{spec.name}: `visuomotor {' '.join(argv)}` exited {rc}")
        render_results_page(run_dir, pages_dir / f"{spec.name}.md", spec.title)
    rows = []
    for spec in PAGES:  # the index lists every page rendered so far, not only this call's
        try:
            run = load_run(out_root / spec.name)
        except (FileNotFoundError, ValueError):
            continue
        if (pages_dir / f"{spec.name}.md").is_file():
            rows.append(f"| [{spec.title}]({spec.name}.md) | `{run['command']}` | {run['finished_utc'][:10]} | "
                        f"{run.get('exit_code')} | {run.get('wall_s')} |")
    index = ("# Results\n\nEach page is rendered from one run of the command beside it (`make results` runs them "
             "all and rewrites these pages). Exit code 1 means the run finished and missed at least one of its "
             "targets; the page says which.\n\n| page | command | date | exit code | wall s |\n|---|---|---|---|---|\n"
             + "\n".join(rows) + "\n")
    return write_text_atomic(pages_dir / "index.md", index)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m visuomotor.bench.results_page",
                                description="Render a documentation results page from a benchmark folder. Exit 0 "
                                            "when written, 2 on bad input (no run record, no report, a missing "
                                            "figure).")
    p.add_argument("--all", action="store_true", help="run every page's command and render all pages")
    p.add_argument("--only", default=None, help="with --all: comma-separated page names (of: "
                   + ", ".join(s.name for s in PAGES) + ")")
    p.add_argument("--out", default="out/results", help="with --all: run folders (default: out/results)")
    p.add_argument("--pages", default="docs/results", help="with --all: pages folder (default: docs/results)")
    p.add_argument("--run", help="benchmark output folder (holds command.json and report.md)")
    p.add_argument("--page", help="Markdown page to write, e.g. docs/results/servo.md")
    p.add_argument("--title", help="the page's title")
    args = p.parse_args(argv)
    try:
        if args.all:
            names = {s.name for s in PAGES}
            only = [n for n in (args.only or "").split(",") if n]
            if set(only) - names:
                raise ValueError(f"--only: unknown page(s) {sorted(set(only) - names)}; accepted: {sorted(names)}")
            print(run_pages([s for s in PAGES if not only or s.name in only], args.out, args.pages))
        elif args.run and args.page and args.title:
            print(render_results_page(args.run, args.page, args.title))
        else:
            raise ValueError("give --all, or --run, --page and --title")
    except (FileNotFoundError, ValueError, RuntimeError) as exc:
        print(f"error: {exc}")
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
