"""The run record the CLI leaves in an output folder and the results pages rendered from it."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from visuomotor.bench.results_page import PAGES, load_run, main, render_results_page
from visuomotor.cli import main as cli_main
from visuomotor.io import write_json_atomic


def _run_folder(tmp_path: Path, figure: bool = True) -> Path:
    run = tmp_path / "run"
    (run / "figures" / "sub").mkdir(parents=True)
    if figure:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(2, 2))
        fig.add_subplot().plot(np.arange(3))
        fig.savefig(run / "figures" / "sub" / "a.png")
    (run / "report.md").write_text(
        "# Bench report\n\nIntro with 3.5 mm.\n\n## Section\n\n```\n# not a heading\n```\n\n"
        "![error per step](figures/sub/a.png)\n\n*error per step*\n\n| a | b |\n|---|---|\n| 1 | 2 |\n")
    write_json_atomic(run / "command.json", {"command": "visuomotor bench x --quick --out run",
                                         "finished_utc": "2026-12-22T08:00:00+00:00", "exit_code": 1, "wall_s": 12.0,
                                         "version": "0.1.0", "machine": {"python": "3.11.7", "cpu_count": 2}})
    return run


def test_page_names_command_and_date_under_every_figure(tmp_path):
    page = render_results_page(_run_folder(tmp_path), tmp_path / "docs" / "servo.md", "Servo results")
    text = page.read_text()
    assert text.startswith("# Servo results\n")
    # the report's headings are one level down (the title is the only level-1 heading); code blocks are untouched
    assert [line for line in text.splitlines() if line.startswith("# ")] == ["# Servo results", "# not a heading"]
    assert "## Bench report" in text and "### Section" in text and "# not a heading" in text
    assert "`visuomotor bench x --quick --out run`" in text.split("\n\n")[1] and "exit code 1" in text
    assert "![error per step](servo/figures/sub/a.png)" in text
    assert "*error per step* — from `visuomotor bench x --quick --out run`, 2026-12-22" in text
    assert (tmp_path / "docs" / "servo" / "figures" / "sub" / "a.png").is_file()
    assert "| 1 | 2 |" in text and "3.5 mm" in text


def test_missing_figure_or_record_is_an_error(tmp_path):
    run = _run_folder(tmp_path, figure=False)
    with pytest.raises(FileNotFoundError, match="a.png"):
        render_results_page(run, tmp_path / "p.md", "t")
    (run / "command.json").unlink()
    with pytest.raises(FileNotFoundError, match="command.json"):
        load_run(run)
    assert main(["--run", str(run), "--page", str(tmp_path / "p.md"), "--title", "t"]) == 2
    assert main(["--all", "--only", "nope"]) == 2
    assert main([]) == 2


def test_page_specs_are_real_commands():
    from visuomotor.cli import build_parser

    parser = build_parser()
    assert len({s.name for s in PAGES}) == len(PAGES)
    for spec in PAGES:
        args = parser.parse_args([*spec.args, "--out", "x"])  # exits 2 if a page names an unknown command/option
        assert hasattr(args, "func") and str(args.out) == "x"


def test_cli_writes_its_run_record(tmp_path):
    out = tmp_path / "servo"
    scenario = tmp_path / "s.yaml"
    from visuomotor.cli.servo import EXAMPLE_SCENARIO

    assert "max_iterations: 2000" in EXAMPLE_SCENARIO
    scenario.write_text(EXAMPLE_SCENARIO.replace("max_iterations: 2000", "max_iterations: 20"))
    rc = cli_main(["servo", "--scenario", str(scenario), "--method", "hdvs", "--out", str(out)])
    rec = json.loads((out / "command.json").read_text())
    assert (out / "run.json").is_file()  # the run's own result is not overwritten
    assert rec["command"] == f"visuomotor servo --scenario {scenario} --method hdvs --out {out}"
    assert rec["exit_code"] == rc and rec["wall_s"] >= 0 and rec["finished_utc"] >= rec["started_utc"]
    assert rec["machine"]["cpu_count"] >= 1


def test_committed_results_pages_name_command_and_date_under_every_figure():
    pages = Path(__file__).resolve().parents[1] / "docs" / "results"
    names = sorted(p.stem for p in pages.glob("*.md") if p.stem != "index")
    assert names == sorted(s.name for s in PAGES)
    index = (pages / "index.md").read_text()
    for name in names:
        text = (pages / f"{name}.md").read_text()
        spec = next(s for s in PAGES if s.name == name)
        command = " ".join(["visuomotor", *spec.args, "--out", f"out/results/{name}"])
        assert f"comes from one run of `{command}`, finished 20" in text.split("\n\n")[1], name
        assert f"`{command}`" in index, name
        images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)\n\n\*[^\n]*\* — from `([^`]+)`, (\d{4}-\d\d-\d\d)", text)
        assert len(images) == text.count("!["), f"{name}: a figure without its command and date"
        for src, cmd, _date in images:
            assert cmd == command and (pages / src).is_file(), (name, src)
