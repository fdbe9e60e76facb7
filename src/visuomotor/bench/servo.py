"""``visuomotor bench servo``: run the chapter-2 suites in parallel with checkpoints, then write the report.

Each finished run is appended to ``DIR/partial.jsonl`` at once, so an interrupted benchmark resumes where it
stopped (``--no-resume`` starts over). Traces of the runs the figures need go to ``DIR/traces/*.npz``.
The final ``DIR/results.json`` (records, per scenario × method summaries with Wilson 95 % intervals, timings)
and the reports are written atomically.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from visuomotor.bench.cases import DEFAULT_SUITES, SUITES, Case
from visuomotor.bench.servo_records import RECORD_KEYS, save_trace, summarize_records
from visuomotor.io import machine_info, write_json_atomic

def _run_case(case: Case) -> tuple[dict[str, Any], dict[str, np.ndarray] | None]:
    from visuomotor.sim.loop import simulate
    from visuomotor.sim.scenario import scenario_from_dict

    record: dict[str, Any] = {"id": case.id, "suite": case.suite, "scenario": case.group, "method": case.label,
                              "seed": case.seed, **case.tags}
    try:
        res = simulate(scenario_from_dict(case.scenario))
    except ValueError as exc:  # an invalid case is a bug in the suite: keep it visible in the results
        record.update({"status": "invalid", "success": False, "error_message": str(exc)})
        return record, None
    except Exception as exc:  # noqa: BLE001 - one crashing run must not take the benchmark down
        record.update({"status": "error", "success": False, "error_message": f"{type(exc).__name__}: {exc}"})
        return record, None
    record.update({k: res.summary.get(k) for k in RECORD_KEYS})
    trace = None
    if case.keep_trace:
        trace = {
            "error": res.error.astype(np.float32),
            "pixels": res.pixels.astype(np.float32),
            "desired_pixels": res.desired_pixels,
            "camera_position": res.wMc[:, :3, 3].astype(np.float32),
            "depth": res.cMo[:, 2, 3].astype(np.float32),
        }
        if res.manipulability is not None:
            trace["manipulability"] = res.manipulability.astype(np.float32)
    return record, trace


def _train_hdvs_nn(out: Path, quick: bool, progress: bool, with_anchors: bool) -> dict[str, str]:
    """Generate data and fit the learned HDVS for the randomized suite (cached in ``DIR/lolimot``): ours (camera
    premise, global estimation; 10 and 30 models per output) and the thesis' configuration (raw-error premise,
    local estimation, 10 models). Optionally writes the LoLiMoT report (Fig. 2.4/2.5 curves, both 10-model
    configurations, anchors) to ``DIR/lolimot/lolimot.html``. Returns ``{"camera": path, "thesis": path, "camera30": path}``."""
    from dataclasses import asdict

    from visuomotor.bench.cases import hdvs_nn_data_config
    from visuomotor.learn import LolimotRegressor
    from visuomotor.learn.hdvs_data import generate, load_dataset, save_dataset
    from visuomotor.learn.hdvs_nn import fit_hdvs_model

    cfg = hdvs_nn_data_config(quick)
    folder = out / "lolimot"
    folder.mkdir(parents=True, exist_ok=True)
    ours = {"max_models": 10, "premise": "camera", "refit": "global", "n_jobs": 2}
    configs = {"camera": ours, "thesis": {**ours, "premise": "errors", "refit": "local"},
               # the closed-loop law may use more local models than the ≤ 10 of the accuracy target
               "camera30": {**ours, "max_models": 30}}

    def key(obj: Any) -> str:
        return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()[:12]

    data_path = folder / f"hdvs_data_{key(asdict(cfg))}.npz"
    if progress:
        print("learned HDVS: generating data and fitting LoLiMoT (cached in", folder, ")…", flush=True)
    data = load_dataset(data_path) if data_path.is_file() else None
    if data is None:
        data = generate(cfg)
        save_dataset(data, data_path)
    paths = {}
    for name, kwargs in configs.items():
        path = folder / f"hdvs_lolimot_{key([asdict(cfg), kwargs])}.npz"
        if not path.is_file():
            fit_hdvs_model(data, **kwargs).save(path)
        paths[name] = str(path)
    if with_anchors:
        from visuomotor.bench.lolimot import evaluate

        evaluate(LolimotRegressor.load(paths["camera"]), data, folder, anchors=True,
                 variants={"LoLiMoT as in the thesis (raw-error premise, local estimation)":
                           LolimotRegressor.load(paths["thesis"])})
    return paths


def run_servo_bench(
    out: Path, quick: bool = False, workers: int | None = None, resume: bool = True,
    suites: list[str] | None = None, progress: bool = True,
) -> Path:
    """Run the benchmark into ``out``; returns the path of ``report.html``."""
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
    chosen = suites or list(DEFAULT_SUITES)
    unknown = [s for s in chosen if s not in SUITES and s not in ("perf", "lolimot")]
    if unknown:
        raise ValueError(f"unknown suite(s) {unknown}; accepted: {[*SUITES, 'perf', 'lolimot']}")
    hdvs_nn_models: dict[str, str] | None = None
    if {"random", "random_nn", "lolimot"} & set(chosen):
        hdvs_nn_models = _train_hdvs_nn(out, quick, progress, with_anchors="lolimot" in chosen)
    cases = []
    for name in chosen:
        if name in ("random", "random_nn"):
            cases += SUITES[name](quick, hdvs_nn_models)
        elif name in SUITES:
            cases += SUITES[name](quick)
    cases = list({c.id: c for c in cases}.values())  # random and random_nn share the learned laws' cases
    partial = out / "partial.jsonl"
    from visuomotor import __version__

    digest = hashlib.sha256(json.dumps([[c.id, c.scenario] for c in cases], sort_keys=True).encode()).hexdigest()
    config = {"quick": quick, "suites": sorted(chosen), "version": __version__, "cases_sha256": digest}
    done: dict[str, dict[str, Any]] = {}
    if resume and partial.is_file() and (out / "config.json").is_file():
        if json.loads((out / "config.json").read_text()) == config:
            for line in partial.read_text().splitlines():
                try:
                    r = json.loads(line)
                except json.JSONDecodeError:
                    continue  # a torn last line from an interruption
                done[r["id"]] = r
        # rewrite without a torn last line so that appended records start on a fresh line
        tmp = partial.with_suffix(".jsonl.tmp")
        tmp.write_text("".join(json.dumps(r) + "\n" for r in done.values()))
        os.replace(tmp, partial)
    else:
        partial.unlink(missing_ok=True)
    write_json_atomic(out / "config.json", config)
    todo = [c for c in cases if c.id not in done]
    n_workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    t0 = time.time()
    if todo:
        bar = tqdm(total=len(cases), initial=len(cases) - len(todo), desc="bench servo", disable=not progress,
                   unit="run", smoothing=0.05)
        with open(partial, "a") as fp:
            if n_workers == 1:
                results: Iterable[tuple[dict[str, Any], Any]] = map(_run_case, todo)
                pool = None
            else:
                from visuomotor.jobs import die_with_parent

                pool = get_context("spawn").Pool(n_workers, initializer=die_with_parent, initargs=(os.getpid(),))
                results = pool.imap_unordered(_run_case, todo, chunksize=4)
            try:
                for record, trace in results:
                    if trace is not None:
                        save_trace(out, record["id"], trace)
                    fp.write(json.dumps(record) + "\n")
                    fp.flush()
                    done[record["id"]] = record
                    bar.update(1)
            finally:
                if pool is not None:
                    pool.close()
                    pool.join()
        bar.close()
    records = [done[c.id] for c in cases if c.id in done]
    perf: dict[str, Any] = {}
    if "perf" in chosen:
        from visuomotor.bench.perf import control_step_timings, detection_sweep, rendered_loop_rate, simulator_throughput

        if progress:
            print("timing control steps and simulator throughput (single process)…", flush=True)
        perf = {"control_step": control_step_timings(500 if quick else 2000, hdvs_nn_models),
                "simulator": simulator_throughput(1000 if quick else 3000, 3 if quick else 7),
                "rendered_loop": rendered_loop_rate(100 if quick else 400),
                "detection_sweep": detection_sweep((0.3, 0.8) if quick else (0.3, 0.5, 0.8, 1.2))}
    results = {
        "config": config,
        "machine": machine_info(),
        "wall_time_s": time.time() - t0,
        "records": records,
        "summary": summarize_records(records),
        "performance": perf,
    }
    write_json_atomic(out / "results.json", results)
    from visuomotor.bench.servo_report import write_report

    return write_report(out, results, cases)
