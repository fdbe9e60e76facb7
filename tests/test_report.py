"""Tests for visuomotor.bench.servo_report: the benchmark report on small synthetic results and traces."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from visuomotor.bench.servo_records import save_trace, summarize_records
from visuomotor.bench.servo_report import write_report
from visuomotor.bench.servo_report.case2 import _ranking
from visuomotor.reporting import Cell, Heading, Image, Para, Table, fmt, render_html, render_markdown

METHODS = ["ibvs_current", "pbvs", "hvs", "hdvs"]


def _record(case_id: str, **kw: Any) -> dict[str, Any]:
    suite, scenario, method = case_id.split("/")[0], case_id.split("/")[1], case_id.split("/")[-1]
    rec: dict[str, Any] = {
        "id": case_id, "suite": suite, "scenario": scenario, "method": method, "seed": 0, "status": "converged",
        "success": True, "converged": True, "iterations": 120, "final_error": 1e-5, "final_position_error_m": 0.002,
        "final_orientation_error_deg": 0.1, "rmse_image": 0.03, "rmse_image_px": 12.0,
        "feature_error_range": [-0.2, 0.25], "rmse_position_m": 0.05, "rmse_orientation_deg": 5.0,
        "camera_path_m": 0.4, "max_retreat_m": 0.0, "min_depth_m": 0.5, "manipulability_mean": None,
        "manipulability_min": None, "manipulability_max": None, "fov_fraction": 1.0, "joint_limit_violations": 0,
        "step_time_us": 150.0,
    }
    rec.update(kw)
    return rec


def _trace(T: int = 30, manip: bool = False, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    decay = np.exp(-np.arange(T) / 8.0)[:, None]
    error = (rng.uniform(-0.3, 0.3, 8)[None] * decay).astype(np.float32)
    desired = np.array([[260.0, 180.0], [380.0, 180.0], [380.0, 300.0], [260.0, 300.0]])
    pixels = (desired[None] + 600.0 * error.reshape(T, 4, 2)).astype(np.float32)
    tr = {
        "error": error, "pixels": pixels, "desired_pixels": desired,
        "camera_position": np.cumsum(rng.normal(0, 0.01, (T, 3)), axis=0).astype(np.float32),
        "depth": np.linspace(1.0, 0.6, T).astype(np.float32),
    }
    if manip:
        tr["manipulability"] = np.linspace(0.08, 0.06, T).astype(np.float32)
    return tr


def _synthetic(out: Path) -> dict[str, Any]:
    """A little of every suite, with the traces the figures use, and a performance section."""
    recs: list[dict[str, Any]] = []
    traces: dict[str, dict[str, np.ndarray]] = {}
    for roll in (90, 180):
        for m in ["ibvs_current", "ibvs_desired", "hdvs"]:
            cid = f"classic/roll_{roll}/{m}"
            bad = m == "ibvs_desired" and roll == 180
            recs.append(_record(cid, roll_deg=roll, max_retreat_m=2.0 if m == "ibvs_current" else 1e-16,
                                status="features_lost" if bad else "converged", success=not bad))
            traces[cid] = _trace()
    for m in ["pbvs", "hdvs"]:
        cid = f"classic/pbvs_fov_loss/{m}"
        recs.append(_record(cid, status="features_lost" if m == "pbvs" else "converged", success=m != "pbvs",
                            fov_fraction=0.8 if m == "pbvs" else 1.0))
        traces[cid] = _trace()
    for g in ["constant_0.5", "adaptive_4_0.4_30"]:
        cid = f"classic/visp_s1/{g}"
        recs.append(_record(cid, iterations=190 if g.startswith("constant") else 90))
        traces[cid] = _trace()
    for m in METHODS:
        cid = f"case1/c1_roll_90/{m}"
        recs.append(_record(cid, manipulability_mean=0.05, manipulability_min=0.04, manipulability_max=0.08))
        traces[cid] = _trace(manip=True)
        for i in range(2):
            cid = f"case2/pose_{i}/{m}"
            recs.append(_record(cid, seed=i, rmse_image=0.02 + 0.001 * METHODS.index(m),
                                manipulability_mean=0.04 + 0.002 * METHODS.index(m), manipulability_min=0.02,
                                manipulability_max=0.08, success=not (i == 1 and m == "pbvs"),
                                status="max_iterations" if (i == 1 and m == "pbvs") else "converged"))
            if i == 0:
                traces[cid] = _trace(manip=True, seed=METHODS.index(m))
        for ns in (True, False):
            cid = f"case3/null_space_{'on' if ns else 'off'}/{m}"
            recs.append(_record(cid, null_space=ns, status="tracked", manipulability_mean=0.07,
                                manipulability_min=0.065 if ns else 0.06, manipulability_max=0.08))
            traces[cid] = _trace(manip=True)
    for level in ["nominal", "miscal_20", "noise_1px", "depth_x0.7"]:
        for i in range(3):
            for m in ["ibvs_current", "hdvs"]:
                ok = not (level == "miscal_20" and i == 0)
                recs.append(_record(f"random/{level}/{i}/{m}", start=i, success=ok,
                                    status="converged" if ok else "features_lost"))
    for cid, tr in traces.items():
        save_trace(out, cid, tr)
    perf = {
        "control_step": {
            m: {"law": {"median_us": 40.0 + i, "mean_us": 41.0, "p95_us": 50.0},
                "law_plus_robot": {"median_us": 150.0 + i, "mean_us": 160.0, "p95_us": 200.0}}
            for i, m in enumerate(METHODS)
        } | {"pose_estimation_tracking": {"median_us": 50.0, "mean_us": 52.0, "p95_us": 70.0}},
        "simulator": {"free_camera/hdvs/pose_true": {"steps": 1001, "steps_per_s": 5000.0, "status": "max_iterations"}},
    }
    return {
        "config": {"quick": True, "suites": ["classic", "case1", "case2", "case3", "random", "perf"]},
        "machine": {"python": "3.11", "platform": "test", "cpu_count": 1, "numpy": np.__version__},
        "wall_time_s": 12.5, "records": recs, "summary": summarize_records(recs), "performance": perf,
    }


def _referenced_pngs(html_text: str) -> list[str]:
    return re.findall(r'<img src="([^"]+\.png)"', html_text)


def test_full_report(tmp_path: Path) -> None:
    results = _synthetic(tmp_path)
    path = write_report(tmp_path, results, [])
    assert path == tmp_path / "report.html"
    html_text = path.read_text()
    md = (tmp_path / "report.md").read_text()
    for heading in ["Classic cases", "Thesis case 1", "Thesis case 2", "Thesis case 3", "Randomized robustness suite",
                    "Performance", "Joint-limit violations"]:
        assert heading in html_text and heading in md
    pngs = _referenced_pngs(html_text)
    assert len(pngs) >= 12
    for rel in pngs:
        assert not Path(rel).is_absolute()
        assert (tmp_path / rel).is_file() and (tmp_path / rel).stat().st_size > 1000
        assert f"]({rel})" in md
    names = {Path(p).name for p in pngs}
    assert {"classic_roll_retreat_iterations.png", "classic_roll_180_depth.png", "case2_success_rate.png",
            "case2_pose_0_path3d.png", "case3_manipulability.png", "random_success_rate.png"} <= names
    # thesis reference values sit next to ours, units and missing success numbers are explained
    assert "0.0222" in md and "0.942" in md and "0.0486" in md and "0.0684" in md
    assert "10/10" in md and "9/10" in md and "normalized camera coordinates" in md
    assert "Mean manipulability, ours: HDVS > HVS > PBVS > IBVS" in md
    # measured timings miss both targets: the report must say so and never claim them met
    assert "target NOT met" in md
    assert not re.search(r"HDVS control step.*target met", md)
    assert "visuomotor bench servo --quick --out DIR" in md
    assert "<style>" in html_text and "http" not in html_text.split("<body>")[1].split("Raw numbers")[0]


def test_missing_suites_and_traces(tmp_path: Path) -> None:
    results = _synthetic(tmp_path / "full")
    only = [r for r in results["records"] if r["suite"] == "case2"]
    sub = {"config": {"quick": False, "suites": ["case2"]}, "records": only, "summary": summarize_records(only),
           "performance": {}}
    path = write_report(tmp_path / "sub", sub, [])  # no traces at all in this folder
    text = path.read_text()
    assert "Thesis case 2" in text and "case2_success_rate.png" in text
    for absent in ["Classic cases", "Thesis case 3", "Randomized robustness suite", "Performance"]:
        assert absent not in text
    assert "case2_pose_0_errors.png" not in text  # its trace is missing
    assert "--suites case2" in text and "not run:" in text
    for rel in _referenced_pngs(text):
        assert (tmp_path / "sub" / rel).is_file()
    # nothing at all
    empty = write_report(tmp_path / "empty", {}, [])
    assert empty.is_file() and (tmp_path / "empty" / "report.md").is_file()


def test_none_nan_and_joint_limits(tmp_path: Path) -> None:
    recs = [
        {"id": "case1/c1_roll_90/hdvs", "suite": "case1", "scenario": "c1_roll_90", "method": "hdvs",
         "status": "diverged", "success": False, "iterations": None, "final_position_error_m": float("nan"),
         "manipulability_mean": 0.05, "joint_limit_violations": 3},
        {"id": "case3/null_space_on/hdvs", "suite": "case3", "scenario": "null_space_on", "method": "hdvs",
         "null_space": True, "status": "tracked", "success": True, "iterations": 10, "manipulability_min": None,
         "manipulability_mean": float("nan")},
    ]
    results = {"config": {"quick": True, "suites": ["case1", "case3"]}, "records": recs, "performance": None}
    text = (write_report(tmp_path, results, []).parent / "report.md").read_text()
    assert "—" in text and not re.search(r"\bnan\b", text, re.IGNORECASE)
    assert "3 steps with a joint beyond" in text and "expected 0" in text


def test_ranking_sentence_and_formatting() -> None:
    thesis = {"ibvs_current": 1.0, "pbvs": 2.0, "hvs": 3.0}
    same = _ranking("X", {"ibvs_current": 10.0, "pbvs": 20.0, "hvs": 30.0}, thesis, higher_better=False)
    assert "ours: IBVS < PBVS < HVS" in same and "the orders agree" in same
    flipped = _ranking("X", {"ibvs_current": 30.0, "pbvs": 20.0, "hvs": 10.0}, thesis, higher_better=False)
    assert "disagree" in flipped and "best: ours HVS, thesis IBVS" in flipped
    tied = _ranking("X", {"ibvs_current": 1.0, "pbvs": 1.0001, "hvs": 1.0002}, thesis, higher_better=True)
    assert "≈" in tied and "do not rank" in tied
    assert "not enough" in _ranking("X", {"pbvs": None}, thesis, True)
    assert fmt(None) == fmt(float("nan")) == fmt("x") == "—"
    assert fmt(0.12345, ".2f", " m") == "0.12 m"
    assert not math.isnan(float(fmt(1.0)))


def test_block_rendering() -> None:
    blocks = [Heading("Title", 1), Heading("A & B", 2), Para("with `code` and **bold** <x>", "warn"),
              Table(["a", "b|c"], [["1", Cell("bad", "bad")]], "cap"), Image("figures/f.png", "fig")]
    md = render_markdown(blocks)
    assert "# Title" in md and "## A & B" in md and "b\\|c" in md and "![fig](figures/f.png)" in md
    html_text = render_html(blocks, "t")
    assert '<h2 id="a-b">A &amp; B</h2>' in html_text and '<a href="#a-b">' in html_text
    assert "<code>code</code>" in html_text and "<strong>bold</strong>" in html_text and "&lt;x&gt;" in html_text
    assert '<td class="bad">bad</td>' in html_text and '<img src="figures/f.png"' in html_text


def test_corrupt_trace_does_not_break_report(tmp_path: Path) -> None:
    rec = _record("classic/visp_s1/constant_0.5")
    (tmp_path / "traces").mkdir()
    (tmp_path / "traces" / "classic__visp_s1__constant_0.5.npz").write_bytes(b"not an npz")
    results = {"config": {"quick": True, "suites": ["classic"]}, "records": [rec]}
    with pytest.warns(UserWarning):
        text = write_report(tmp_path, results, []).read_text()
    assert "ViSP tutorial S1" in text and "classic_visp_s1_error.png" not in text


def test_roll_paragraph_states_only_what_the_records_say() -> None:
    from visuomotor.bench.servo_report.classic import _roll_summary

    cell = {(180.0, "ibvs_current"): {"success": False, "status": "features_lost", "max_retreat_m": 4.2},
            (180.0, "pbvs"): {"success": True, "status": "converged", "max_retreat_m": 0.0}}
    text = _roll_summary(cell, ["ibvs_current", "pbvs"], [90.0, 180.0])
    assert "IBVS (current L) failed (features_lost), max retreat 4.200 m" in text
    assert "PBVS converged" in text
    flipped = {(180.0, "ibvs_current"): {"success": True, "status": "converged", "max_retreat_m": 0.01}}
    assert "failed" not in _roll_summary(flipped, ["ibvs_current"], [180.0])
    assert _roll_summary({}, [], []) == ""
