r"""``visuomotor bench cell``: every disassembly skill, nominal and under each fault it can meet, over seeded trials.

For each skill of :data:`~visuomotor.disassembly.skills.SKILLS` the benchmark runs the **nominal** condition and
one condition per applicable fault (:data:`~visuomotor.disassembly.faults.APPLICABLE`, probability 1), each over
``N`` seeds; the target of seed ``k`` is ``pool[k % len(pool)]`` with ``pool = target_pool(pack, skill, fault)`` — the
skill's benchmark targets the condition's fault can act on (a suction leak needs a part taken by suction) — so that
conditions of a skill share targets and pack placements wherever the fault allows (paired conditions).

* Trials run in a ``multiprocessing`` pool (``spawn``); every finished trial is appended to
  ``DIR/trials.jsonl`` (flushed and ``fsync``-ed), so ``--resume`` skips the trials already done (a record is
  reused only if its full :class:`~visuomotor.disassembly.trial.TrialConfig` is unchanged; crashed trials are
  rerun).
* :func:`aggregate` turns the trial records into one row per skill × condition (claimed and referee-verified
  success with Wilson 95 % intervals, fault handled rate, silent failures, outcome histogram, sim time, peak
  force, limit counters, real-time factor, targets); :func:`evaluate_targets` checks the performance targets.
* One more trial with the overview-camera video measures the rendering speed (and gives the report its GIF).
* Optionally the dynamic visual-servoing case-1 rerun (:mod:`visuomotor.bench.dynamic_servo`).

``DIR/results.json`` (atomic) holds everything the report (:mod:`visuomotor.bench.cell_report`) is built from.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time
import traceback
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

import numpy as np

from visuomotor.bench.pool import execute_pool
from visuomotor.bench.cell_records import (  # noqa: F401  (the runner's public names)
    HANDLED_TARGET,
    RENDER_FPS_TARGET,
    RTF_TARGET,
    SUCCESS_TARGET,
    outcome_of,
)
from visuomotor.bench.stats import describe, rate_with_ci
from visuomotor.io import _clean, machine_info, write_json_atomic

SCHEMA = "visuomotor.bench.cell/1"
CHECKPOINT = "trials.jsonl"
NOMINAL = "nominal"
DEFAULT_SEEDS = 20
QUICK_SEEDS = 3
RENDER_ID = "render"


# ==================================================================================================================
# the trial plan
# ==================================================================================================================
@dataclass(frozen=True)
class TrialSpec:
    """One benchmark trial: a skill, a condition (``nominal`` or a fault name, injected with probability 1), a
    seed and the target."""

    skill: str
    condition: str
    seed: int
    target: str
    pack: str = "leaf2011"
    setup: str | None = None
    video: bool = False
    video_fps: float = 5.0  # only with video: the render-speed trial needs fewer frames than a smooth GIF

    @property
    def id(self) -> str:
        return RENDER_ID if self.video else f"{self.skill}/{self.condition}/s{self.seed}"

    def config(self) -> Any:
        from visuomotor.disassembly.trial import DEFAULT_SETUP, TrialConfig

        faults = {} if self.condition == NOMINAL else {self.condition: 1.0}
        return TrialConfig(pack=self.pack, setup=self.setup or DEFAULT_SETUP.get(self.skill), skill=self.skill,
                           target=self.target, faults=faults, seed=self.seed, video=self.video,
                           **({"video_fps": self.video_fps} if self.video else {}))

    @property
    def key(self) -> str:
        """Digest of the full trial configuration: a checkpointed record is reused only under the same key."""
        text = json.dumps(self.config().model_dump(mode="json"), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def conditions(skill: str, only: Iterable[str] | None = None) -> list[str]:
    """The nominal condition and one per applicable fault (those of ``only`` if given)."""
    from visuomotor.disassembly.faults import APPLICABLE

    every = [NOMINAL, *APPLICABLE.get(skill, ())]
    if only is None:
        return every
    keep = set(only)
    return [c for c in every if c in keep]


def check_conditions(only: Iterable[str] | None, skills: list[str]) -> list[str] | None:
    """Validate a condition filter (``nominal`` and fault names); ``ValueError`` listing the valid ones."""
    from visuomotor.disassembly.faults import FAULTS

    if not only:
        return None
    chosen = list(dict.fromkeys(only))
    unknown = [c for c in chosen if c != NOMINAL and c not in FAULTS]
    if unknown:
        raise ValueError(f"unknown condition(s) {', '.join(unknown)}; valid: {NOMINAL}, {', '.join(FAULTS)}")
    if not any(conditions(s, chosen) for s in skills):
        raise ValueError(f"none of the conditions {', '.join(chosen)} applies to {', '.join(skills)}; "
                         + "; ".join(f"{s}: {', '.join(conditions(s))}" for s in skills))
    return chosen


def check_skills(skills: Iterable[str] | None) -> list[str]:
    """The skills to benchmark (default: every registered skill); ``ValueError`` listing the valid ones."""
    from visuomotor.disassembly.skills import SKILLS

    if not skills:
        return list(SKILLS)
    chosen = list(dict.fromkeys(skills))
    unknown = [s for s in chosen if s not in SKILLS]
    if unknown:
        raise ValueError(f"unknown skill(s) {', '.join(unknown)}; valid skills: {', '.join(SKILLS)}")
    return chosen


def plan_trials(skills: list[str], seeds: int, pack: str = "leaf2011",
                only: Iterable[str] | None = None) -> list[TrialSpec]:
    """Every skill × condition × seed, targets cycling through the skill's target pool by seed."""
    from visuomotor.disassembly.pack import load_pack
    from visuomotor.disassembly.trial import target_pool

    model = load_pack(pack)
    specs = []
    for skill in skills:
        for cond in conditions(skill, only):
            pool = target_pool(model, skill, None if cond == NOMINAL else cond)
            specs += [TrialSpec(skill, cond, k, pool[k % len(pool)], pack) for k in range(seeds)]
    return specs


def render_spec(skills: list[str], pack: str = "leaf2011") -> TrialSpec:
    """The render-speed trial: the first skill's default target, nominal, seed 0, with the overview video."""
    from visuomotor.disassembly.pack import load_pack
    from visuomotor.disassembly.trial import target_pool

    skill = "unbolt" if "unbolt" in skills else skills[0]
    return TrialSpec(skill, NOMINAL, 0, target_pool(load_pack(pack), skill)[0], pack, video=True)


# ==================================================================================================================
# running one trial (in a worker process)
# ==================================================================================================================
def run_one(spec: TrialSpec, gif: str | None = None) -> dict[str, Any]:
    """Run one trial; a record ``{id, key, skill, condition, seed, target, status, wall_s, summary}`` (status
    ``error`` with ``error``/``traceback`` instead of a summary if the trial raised: one crashing trial must not
    take the benchmark down)."""
    rec: dict[str, Any] = {"id": spec.id, "key": spec.key, "skill": spec.skill, "condition": spec.condition,
                           "seed": spec.seed, "target": spec.target, "status": "ok"}
    t0 = time.perf_counter()
    try:
        from visuomotor.disassembly.trial import run_trial, write_gif

        cfg = spec.config()
        res = run_trial(cfg)
        rec["summary"] = _clean(res.summary())
        if spec.video:
            rec["frames"] = len(res.frames)
            rec["video_size"] = list(cfg.video_size)
            rec["video_fps"] = cfg.video_fps
            rec["camera"] = cfg.video_camera or _first_camera(cfg)
            if gif and res.frames:
                # half resolution keeps the report's GIF small; played at twice the simulated speed
                write_gif(gif, [f[::2, ::2] for f in res.frames], 2 * cfg.video_fps)
                rec["gif"] = Path(gif).name
    except Exception as exc:  # noqa: BLE001 - recorded, counted as a failed trial and shown in the report
        rec["status"] = "error"
        rec["error"] = f"{type(exc).__name__}: {exc}"
        rec["traceback"] = traceback.format_exc(limit=8)[-4000:]
    rec["wall_s"] = time.perf_counter() - t0
    return rec


def _first_camera(cfg: Any) -> str | None:
    from visuomotor.disassembly.setups import load_setup

    cams = load_setup(cfg.setup).cameras if cfg.setup else []
    return cams[0].id if cams else None


# ==================================================================================================================
# checkpoint
# ==================================================================================================================
class Checkpoint:
    """``DIR/trials.jsonl``: one record per finished trial, appended, flushed and fsync-ed."""

    def __init__(self, path: Path, resume: bool) -> None:
        self.path = Path(path)
        self.records: dict[str, dict[str, Any]] = {}
        if resume and self.path.is_file():
            for line in self.path.read_text().splitlines():
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:
                    continue  # a torn last line from an interruption
                if isinstance(rec, dict) and "id" in rec:
                    self.records[rec["id"]] = rec
            # rewrite without a torn line so that appended records start on a fresh line
            tmp = self.path.with_suffix(".jsonl.tmp")
            tmp.write_text("".join(json.dumps(r) + "\n" for r in self.records.values()))
            os.replace(tmp, self.path)
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.path.unlink(missing_ok=True)
        self._fp: Any = None

    def done(self, spec: TrialSpec) -> dict[str, Any] | None:
        """The finished record of ``spec`` (same configuration, not crashed), if any."""
        rec = self.records.get(spec.id)
        if rec is None or rec.get("key") != spec.key or rec.get("status") != "ok":
            return None
        return rec

    def append(self, rec: dict[str, Any]) -> None:
        if self._fp is None:
            self._fp = open(self.path, "a")
        self._fp.write(json.dumps(_clean(rec)) + "\n")
        self._fp.flush()
        os.fsync(self._fp.fileno())
        self.records[rec["id"]] = rec

    def close(self) -> None:
        if self._fp is not None:
            self._fp.close()
            self._fp = None


def _execute(todo: list[Any], workers: int, fn: Callable[[Any], Any] | None = None) -> Iterator[Any]:
    """``fn`` (default :func:`run_one`) of each item of ``todo`` as they finish (in this process for one worker,
    else a spawn pool)."""
    return execute_pool(todo, workers, fn or run_one)


# ==================================================================================================================
# aggregation (pure: records in, rows out)
# ==================================================================================================================
_rate = rate_with_ci


def _limit_totals(summaries: list[dict[str, Any]]) -> dict[str, Any]:
    tot = {"torque_saturated": 0, "joint_range": 0, "joint_speed": 0}
    trials_with = 0
    max_torque = max_speed = 0.0
    by_arm: dict[str, int] = {}
    for s in summaries:
        any_v = False
        for arm, lim in (s.get("limits") or {}).items():
            if not isinstance(lim, dict):
                continue
            v = 0
            for k in tot:
                c = int(lim.get(k) or 0)
                tot[k] += c
                v += c
            if v:
                any_v = True
                by_arm[arm] = by_arm.get(arm, 0) + v
            max_torque = max(max_torque, float(lim.get("max_torque_ratio") or 0.0))
            max_speed = max(max_speed, float(lim.get("max_speed_ratio") or 0.0))
        trials_with += any_v
    return {**tot, "total": sum(tot.values()), "trials_with_violations": trials_with, "by_arm": by_arm,
            "max_torque_ratio": max_torque, "max_speed_ratio": max_speed}


def _summarize_group(skill: str, cond: str, recs: list[dict[str, Any]]) -> dict[str, Any]:
    from visuomotor.disassembly.faults import fault_handled

    n = len(recs)
    ok = [r for r in recs if r.get("status") == "ok" and isinstance(r.get("summary"), dict)]
    sums = [r["summary"] for r in ok]
    claimed = sum(bool(s.get("success")) for s in sums)
    verified = sum(bool(s.get("verdict_success")) for s in sums)
    silent = sum(bool(s.get("success")) and not s.get("verdict_success") for s in sums)
    row: dict[str, Any] = {
        "skill": skill, "condition": cond, "fault": None if cond == NOMINAL else cond, "n": n,
        "errors": n - len(ok), "claimed": _rate(claimed, n), "verified": _rate(verified, n),
        "silent_failures": silent,
        "unclaimed_successes": sum(not s.get("success") and bool(s.get("verdict_success")) for s in sums),
        "outcomes": dict(Counter(outcome_of(r) for r in recs).most_common()),
        "verdict_reasons": dict(Counter(str(s.get("verdict_reason")) for s in sums
                                        if not s.get("verdict_success")).most_common()),
        "handled": None, "fault_active": None,
    }
    if cond != NOMINAL:
        handled = 0
        active_n = 0
        for s in sums:
            active = sorted(s.get("faults") or {})
            active_n += cond in active
            handled += fault_handled(active, bool(s.get("success")), s.get("reason"), bool(s.get("verdict_success")))
        row["handled"] = _rate(handled, n)  # crashed trials count as mishandled
        row["fault_active"] = active_n
    limit = [float(s["force_limit_n"]) for s in sums if s.get("force_limit_n") is not None]
    peaks = [(float(s.get("peak_force_n") or 0.0), float(s.get("force_limit_n") or float("inf"))) for s in sums]
    row["peak_force_n"] = {
        "max": max((p for p, _ in peaks), default=None),
        "median": float(np.median([p for p, _ in peaks])) if peaks else None,
        "limit": min(limit) if limit else None,
        "above_limit": sum(p > lim for p, lim in peaks),
        "max_ratio": max((p / lim for p, lim in peaks if lim > 0), default=None),
    }
    row["sim_time_s"] = describe(s.get("sim_time_s") for s in sums)
    row["sim_time_success_s"] = describe(s.get("sim_time_s") for s in sums if s.get("success")
                                         and s.get("verdict_success"))
    row["wall_time_s"] = describe(s.get("wall_time_s") for s in sums)
    row["physics_rtf"] = describe(s.get("physics_real_time_factor") for s in sums)
    row["limits"] = _limit_totals(sums)
    row["targets"] = dict(Counter(str(r.get("target")) for r in recs))
    row["recoveries"] = dict(Counter(x for s in sums for x in (s.get("recoveries") or [])).most_common())
    row["trials_with_recovery"] = sum(bool(s.get("recoveries")) for s in sums)
    return row


def aggregate(records: Iterable[dict[str, Any]], order: list[tuple[str, str]] | None = None) -> list[dict[str, Any]]:
    """One row per skill × condition (see the module docstring); ``order`` fixes the row order (default: skills
    in order of appearance, nominal first)."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in records:
        if r.get("id") == RENDER_ID:
            continue
        groups.setdefault((str(r.get("skill")), str(r.get("condition"))), []).append(r)
    if order is None:
        skills = list(dict.fromkeys(s for s, _ in groups))
        keys = sorted(groups, key=lambda k: (skills.index(k[0]), k[1] != NOMINAL))
    else:
        keys = [k for k in order if k in groups] + [k for k in groups if k not in order]
    return [_summarize_group(s, c, sorted(groups[(s, c)], key=lambda r: int(r.get("seed") or 0))) for s, c in keys]


def render_speed(rec: dict[str, Any] | None) -> dict[str, Any] | None:
    """Rendering speed from the video trial's record."""
    if rec is None:
        return None
    out: dict[str, Any] = {k: rec.get(k) for k in ("skill", "target", "seed", "frames", "video_size", "video_fps",
                                                    "camera", "gif", "status", "error")}
    s = rec.get("summary") or {}
    ms = s.get("render_ms_per_frame")
    out["render_ms_per_frame"] = ms
    out["fps"] = 1000.0 / ms if ms else None
    out["success"] = s.get("success")
    return out


def _pct(r: dict[str, Any]) -> str:
    if not r or r.get("rate") is None:
        return "—"
    lo, hi = r["ci95"]
    return f"{100 * r['rate']:.0f} % ({r['k']}/{r['n']}, 95 % CI {100 * lo:.0f}–{100 * hi:.0f} %)"


def evaluate_targets(groups: list[dict[str, Any]], render: dict[str, Any] | None) -> list[dict[str, Any]]:
    """The performance targets, each ``{"id", "target", "scope", "value", "threshold", "display", "passed"}``
    (``passed`` is ``None`` when there is nothing to judge)."""
    out: list[dict[str, Any]] = []

    def add(tid: str, text: str, scope: str, value: Any, threshold: Any, display: str, passed: bool | None) -> None:
        out.append({"id": tid, "target": text, "scope": scope, "value": value, "threshold": threshold,
                    "display": display, "passed": passed})

    for g in groups:
        if g["condition"] == NOMINAL:
            r = g["verified"]["rate"]
            add(f"nominal_success/{g['skill']}", f"nominal verified success ≥ {100 * SUCCESS_TARGET:.0f} %",
                g["skill"], r, SUCCESS_TARGET, _pct(g["verified"]), None if r is None else r >= SUCCESS_TARGET)
    for g in groups:
        if g["condition"] != NOMINAL and g["handled"] is not None:
            r = g["handled"]["rate"]
            add(f"fault_handled/{g['skill']}/{g['condition']}", f"fault handled ≥ {100 * HANDLED_TARGET:.0f} %",
                f"{g['skill']} · {g['condition']}", r, HANDLED_TARGET, _pct(g["handled"]),
                None if r is None else r >= HANDLED_TARGET)
    n = sum(g["n"] - g["errors"] for g in groups)
    judged = n > 0
    silent = sum(g["silent_failures"] for g in groups)
    where = ", ".join(f"{g['skill']}·{g['condition']} {g['silent_failures']}" for g in groups if g["silent_failures"])
    add("silent_failures", "zero silent failures", "all trials", silent, 0,
        f"{silent} of {n} trials" + (f" ({where})" if where else ""), silent == 0 if judged else None)
    above = sum(g["peak_force_n"]["above_limit"] for g in groups)
    ratios = [g["peak_force_n"]["max_ratio"] for g in groups if g["peak_force_n"]["max_ratio"] is not None]
    worst = max(ratios, default=None)
    add("force_limit", "no force above the task limit", "all trials", above, 0,
        f"{above} of {n} trials above the limit; max peak/limit {worst:.2f}" if worst is not None else f"{above}",
        above == 0 if judged else None)
    lim = {k: sum(g["limits"][k] for g in groups) for k in ("joint_range", "joint_speed", "torque_saturated")}
    tot = sum(lim.values())
    tmax = max((g["limits"]["max_torque_ratio"] for g in groups), default=None)
    add("joint_torque_limits", "no joint/torque limit violations", "all trials", tot, 0,
        f"{tot} steps (joint range {lim['joint_range']}, joint speed {lim['joint_speed']}, torque saturated "
        f"{lim['torque_saturated']}); max |τ|/τ_max {tmax:.2f}" if tmax is not None else str(tot),
        tot == 0 if judged else None)
    rtfs = [g["physics_rtf"]["median"] for g in groups if g["physics_rtf"]["median"] is not None]
    mins = [g["physics_rtf"]["min"] for g in groups if g["physics_rtf"]["min"] is not None]
    med = float(np.median(rtfs)) if rtfs else None
    add("real_time_factor", f"physics real-time factor ≥ {RTF_TARGET:g}", "median of the group medians", med,
        RTF_TARGET, "—" if med is None else f"{med:.1f}× (slowest trial {min(mins):.1f}×)",
        None if med is None else med >= RTF_TARGET)
    r = render or {}
    fps = r.get("fps")
    size = "×".join(map(str, r.get("video_size") or []))
    add("render_fps", f"overview render ≥ {RENDER_FPS_TARGET:g} frames/s", "video trial", fps, RENDER_FPS_TARGET,
        "—" if fps is None else f"{fps:.1f} frames/s ({r['render_ms_per_frame']:.1f} ms per {size} frame, "
        f"{r.get('frames')} frames)", None if fps is None else fps >= RENDER_FPS_TARGET)
    return out


# ==================================================================================================================
# the benchmark
# ==================================================================================================================
def _log_line(i: int, total: int, rec: dict[str, Any]) -> str:
    s = rec.get("summary") or {}
    head = f"[{i}/{total}] {rec['id']} {rec.get('target')}"
    if rec.get("status") != "ok":
        return f"{head}: ERROR {rec.get('error')}"
    oc = outcome_of(rec)
    what = {"success": "success (verified)", "silent_failure": "SILENT FAILURE (claimed success, referee: "
            f"{s.get('verdict_reason')})"}.get(oc, f"failed: {oc}")
    return (f"{head}: {what}; {float(s.get('sim_time_s') or 0):.1f} s sim, {float(rec.get('wall_s') or 0):.1f} s "
            f"wall, peak {float(s.get('peak_force_n') or 0):.1f}/{float(s.get('force_limit_n') or 0):.0f} N")


def run_cell_bench(out: str | Path, quick: bool = False, seeds: int | None = None, skills: list[str] | None = None,
                   workers: int | None = None, resume: bool = False, pack: str = "leaf2011",
                   only_conditions: list[str] | None = None,
                   with_dynamic_servo: bool | None = None, render: bool = True, progress: bool | None = None,
                   log: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run the benchmark into ``out`` (see the module docstring) and write ``results.json``, ``report.md`` and
    ``report.html``; returns the results. ``progress=None``: a progress bar on a terminal, log lines otherwise."""
    from visuomotor import __version__

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    chosen = check_skills(skills)
    only = check_conditions(only_conditions, chosen)
    chosen = [s for s in chosen if conditions(s, only)]
    n_seeds = seeds if seeds is not None else (QUICK_SEEDS if quick else DEFAULT_SEEDS)
    if n_seeds < 1:
        raise ValueError(f"seeds must be ≥ 1, got {n_seeds}")
    dyn = (not quick) if with_dynamic_servo is None else with_dynamic_servo
    tty = sys.stderr.isatty() if progress is None else progress
    say = log or (lambda m: print(m, flush=True))
    specs = plan_trials(chosen, n_seeds, pack, only)
    rspec = render_spec(chosen, pack) if render else None
    n_workers = max(1, int(workers if workers is not None else min(2, os.cpu_count() or 1)))
    config = {"pack": pack, "skills": chosen, "seeds": n_seeds, "quick": quick, "workers": n_workers,
              "conditions": {s: conditions(s, only) for s in chosen}, "with_dynamic_servo": dyn, "render": render,
              "version": __version__, "trials": len(specs)}
    ckpt = Checkpoint(out / CHECKPOINT, resume)
    records: dict[str, dict[str, Any]] = {}
    todo = []
    for sp in specs:
        rec = ckpt.done(sp)
        if rec is not None:
            records[sp.id] = rec
        else:
            todo.append(sp)
    t0 = time.perf_counter()
    if records:
        say(f"resuming: {len(records)} of {len(specs)} trials already in {ckpt.path}")
    try:
        if todo:
            from tqdm import tqdm

            bar = tqdm(total=len(specs), initial=len(specs) - len(todo), desc="bench cell", unit="trial",
                       disable=not tty, smoothing=0.1)
            i = len(specs) - len(todo)
            try:
                for rec in _execute(todo, min(n_workers, len(todo))):
                    ckpt.append(rec)
                    records[rec["id"]] = rec
                    i += 1
                    if tty:
                        bar.update(1)
                        if rec.get("status") != "ok":
                            bar.write(_log_line(i, len(specs), rec))
                    else:
                        say(_log_line(i, len(specs), rec))
            finally:
                bar.close()
        render_rec = None
        if rspec is not None:
            render_rec = ckpt.done(rspec)
            if render_rec is None or not (out / str(render_rec.get("gif") or "overview.gif")).is_file():
                if not tty:
                    say(f"render speed: {rspec.skill} {rspec.target} with the overview video…")
                render_rec = run_one(rspec, gif=str(out / "overview.gif"))
                ckpt.append(render_rec)
    finally:
        ckpt.close()
    dynamic = None
    if dyn:
        dynamic = _dynamic_servo(out, quick, resume, tty, say)
    order = [(s, c) for s in chosen for c in conditions(s, only)]
    trials = [records[sp.id] for sp in specs if sp.id in records]
    groups = aggregate(trials, order)
    rs = render_speed(render_rec)
    results: dict[str, Any] = {
        "schema": SCHEMA,
        "config": config,
        "machine": machine_info(),
        "wall_time_s": time.perf_counter() - t0,  # this invocation (a resumed run reuses earlier trials)
        "trial_wall_time_s": float(sum(float(r.get("wall_s") or 0.0) for r in trials)),
        "groups": groups,
        "render": rs,
        "targets": evaluate_targets(groups, rs),
        "dynamic_servo": dynamic,
        "trials": trials,
    }
    write_json_atomic(out / "results.json", results)
    from visuomotor.bench.cell_report import write_cell_report

    write_cell_report(out, results)
    return results


def _dynamic_servo(out: Path, quick: bool, resume: bool, tty: bool, say: Callable[[str], None]) -> dict[str, Any]:
    from visuomotor.bench.dynamic_servo import RESULTS_FILE, run_dynamic_case1

    path = out / RESULTS_FILE
    if resume and path.is_file():
        try:
            prev = json.loads(path.read_text())
            if bool(prev.get("config", {}).get("quick")) == quick:
                say(f"dynamic servo case 1: reusing {path}")
                return prev
        except (OSError, json.JSONDecodeError):
            pass
    say("dynamic servo case 1 (kinematic vs MuJoCo dynamics)…")
    try:
        return run_dynamic_case1(out, quick=quick, progress=not tty)
    except Exception as exc:  # noqa: BLE001 - the cell benchmark's results must not be lost to it
        return {"error": f"{type(exc).__name__}: {exc}"}


def load_results(out: str | Path) -> dict[str, Any]:
    return json.loads((Path(out) / "results.json").read_text())
