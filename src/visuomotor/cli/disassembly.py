"""The disassembly cell and planner: ``cell``, ``bench cell``, ``disassemble``, ``bench disassembly``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from visuomotor.cli.common import BENCH_EXIT, count_arg, _crashed, _one_line, _pack_params, _split_list


def _cell_list(pack_name: str) -> int:
    import textwrap

    from visuomotor.disassembly.faults import APPLICABLE, EXPECTED_REASONS, FAULTS
    from visuomotor.disassembly.pack import PackError, available_packs, load_pack
    from visuomotor.disassembly.setups import available_setups, load_setup
    from visuomotor.disassembly.skills import SKILLS
    from visuomotor.disassembly.trial import DEFAULT_SETUP, target_pool

    def wrap(items: list[str], first: str = "    ", rest: str = "    ") -> str:
        return textwrap.fill(", ".join(items), width=118, initial_indent=first, subsequent_indent=rest,
                             break_on_hyphens=False)

    try:
        pack = load_pack(pack_name)
    except PackError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print("packs: " + ", ".join(available_packs()) + " (or a path to a .yaml/.json pack file)")
    print("setups:")
    for name in available_setups():
        s = load_setup(name)
        arms = ", ".join(f"{a.id} ({a.tool_spec().kind})" for a in s.arms)
        print(f"  {name}: {s.title or s.description}\n    arms: {arms}; overview cameras: "
              f"{', '.join(c.id for c in s.cameras) or '—'}; fixtures: {', '.join(s.fixtures) or '—'}")
    print("skills:")
    for name, cls in SKILLS.items():
        kinds = cls.tool_kind if isinstance(cls.tool_kind, str) else " or ".join(cls.tool_kind)
        try:
            pool = target_pool(pack, name)
        except Exception as exc:  # noqa: BLE001 - a listing never fails for one skill
            pool, note = [], f" (no target pool: {exc})"
        else:
            note = ""
        print(f"  {name}: tool {kinds}; default setup {DEFAULT_SETUP.get(name, '—')}; faults: "
              f"{', '.join(APPLICABLE.get(name, ())) or '—'}")
        print(f"    default target: {pool[0] if pool else '—'}{note}")
        if pool:
            print(wrap(pool, "    benchmark targets: ", " " * 23))
    print("faults (NAME or NAME:PROBABILITY, comma-separated):")
    for name, ranges in FAULTS.items():
        mag = ", ".join(f"{k} {lo:g}..{hi:g}" for k, (lo, hi) in ranges.items())
        skills = [s for s, fs in APPLICABLE.items() if name in fs and s in SKILLS]
        print(f"  {name}: {mag}; applies to {', '.join(skills) or '—'}; handled if the skill ends with "
              f"{' | '.join(EXPECTED_REASONS.get(name, ())) or '—'} (or succeeds)")
    by_type: dict[str, list[str]] = {}
    for c in pack.components.values():
        by_type.setdefault(c.type, []).append(c.id)
    for f in pack.fasteners.values():
        by_type.setdefault(f"fastener ({f.kind})", []).append(f.id)
    print(f"pack {pack.name} items ({len(pack.components)} components, {len(pack.fasteners)} fasteners):")
    for kind, ids in by_type.items():
        print(f"  {kind} ({len(ids)}):")
        print(wrap(ids))
    return 0


def _cell_config(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    """Validate the ``cell`` arguments without building the simulation: ``(TrialConfig, None)`` or
    ``(None, message)`` naming the valid choices."""
    from types import SimpleNamespace

    from pydantic import ValidationError

    from visuomotor.disassembly.faults import APPLICABLE, parse_faults
    from visuomotor.disassembly.outcome import SkillError
    from visuomotor.disassembly.pack import PackError, load_pack
    from visuomotor.disassembly.setups import load_setup
    from visuomotor.disassembly.skills import SKILLS
    from visuomotor.disassembly.trial import DEFAULT_SETUP, TrialConfig, target_pool

    if args.skill is None:
        return None, f"--skill is required (one of: {', '.join(SKILLS)}); --list prints skills, targets and faults"
    if args.skill not in SKILLS:
        return None, f"unknown skill {args.skill!r}; valid skills: {', '.join(SKILLS)}"
    params: dict[str, float] = {}
    for item in args.param or []:
        name, eq, value = item.partition("=")
        try:
            params[f"parameters.{name.strip()}"] = float(value)
        except ValueError:
            return None, f"--param takes NAME=NUMBER, got {item!r}"
        if not eq or not name.strip():
            return None, f"--param takes NAME=NUMBER, got {item!r}"
    try:
        pack = load_pack(args.pack, params)
    except PackError as exc:
        return None, str(exc)
    setup_name = args.setup or DEFAULT_SETUP.get(args.skill)
    if setup_name is None:
        return None, f"skill {args.skill} has no default setup; give --setup NAME"
    try:
        setup = load_setup(setup_name)
    except PackError as exc:
        return None, str(exc)
    try:
        faults = parse_faults(args.faults)
    except ValueError as exc:
        return None, str(exc)
    applicable = APPLICABLE.get(args.skill, ())
    wrong = [f for f in faults if f not in applicable]
    if wrong:
        return None, (f"fault(s) {', '.join(wrong)} do not apply to {args.skill}; faults of {args.skill}: "
                      f"{', '.join(applicable) or 'none'}")
    try:
        pool = target_pool(pack, args.skill)
    except SkillError:
        pool = []
    hint = f"; {args.skill} targets of the benchmark: {', '.join(pool)}" if pool else ""
    target = args.target or (pool[0] if pool else None)
    if target is None:
        return None, f"skill {args.skill} has no default target; give --target ID"
    try:
        pack.get(target)
    except KeyError as exc:
        return None, f"{exc.args[0]}{hint}"
    try:  # the skill's own check of the kind of target (it reads only the pack)
        SKILLS.make(args.skill).check_target(SimpleNamespace(pack=pack, setup=setup), target)
    except SkillError as exc:
        return None, f"{exc}{hint}"
    except AttributeError:
        pass  # a check that needs the running cell: run_trial repeats it
    camera = args.camera
    if camera is not None:
        names = [c.id for c in setup.cameras] + [f"{a.id}/eye" for a in setup.arms if a.camera is not None]
        bare = camera[4:] if camera.startswith("cam:") else camera
        if bare not in names:
            return None, f"unknown camera {camera!r} in {setup.name}; cameras: {', '.join(names)}"
        camera = bare if "/" in bare else f"cam:{bare}"
    try:
        cfg = TrialConfig(pack=args.pack, setup=setup_name, skill=args.skill, target=target, faults=faults,
                          seed=args.seed, video=bool(args.video or args.camera), video_camera=camera,
                          video_fps=args.fps, pack_params=params)
    except ValidationError as exc:
        return None, "invalid trial: " + "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors())
    return cfg, None


def _cmd_cell(args: argparse.Namespace) -> int:
    if args.list:
        return _cell_list(args.pack)
    cfg, err = _cell_config(args)
    if err is not None:
        print(f"error: {err}", file=sys.stderr)
        return 2
    from visuomotor.disassembly.trial import run_trial, write_gif
    from visuomotor.io import write_json_atomic

    try:
        res = run_trial(cfg)
    except ValueError as exc:  # SkillError / PackError raised while setting up the trial
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # MuJoCo or its OpenGL backend unavailable (video)
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    s = res.summary()
    write_json_atomic(out / "run.json", {"config": cfg.model_dump(mode="json"), "summary": s,
                                         "trace": {k: list(v) for k, v in res.outcome.trace.items()}})
    wrote = [str(out / "run.json")]
    if cfg.video:
        if res.frames:
            wrote.append(str(write_gif(out / "run.gif", res.frames, cfg.video_fps)))
        else:
            print("warning: no video frames were rendered", file=sys.stderr)
    ok = bool(s["success"] and s["verdict_success"])
    if s["success"]:
        what = ("success" if s["verdict_success"]
                else f"SILENT FAILURE (claimed success, referee: {s['verdict_reason']})")
    else:
        what = f"failed: {s['reason']}" + (f" ({s['message']})" if s.get("message") else "")
        if s["verdict_success"]:
            what += " although the referee finds the task done"
    faults = ", ".join(s.get("faults") or {}) or "none"
    rec = f", recoveries: {', '.join(s['recoveries'])}" if s.get("recoveries") else ""
    print(f"{cfg.skill} {s['target']} ({cfg.setup}, seed {cfg.seed}, faults {faults}): {what}; {s['sim_time_s']:.1f} s "
          f"sim in {s['wall_time_s']:.1f} s, peak force {s['peak_force_n']:.1f}/{s['force_limit_n']:.0f} N{rec} "
          f"-> {', '.join(wrote)}")
    return 0 if ok else 1


def _cmd_bench_cell(args: argparse.Namespace) -> int:
    from visuomotor.bench.cell import run_cell_bench

    skills = [s.strip() for s in args.skills.split(",") if s.strip()] if args.skills else None
    dyn = True if args.with_dynamic_servo else (False if args.without_dynamic_servo else None)
    try:
        res = run_cell_bench(args.out, quick=args.quick, seeds=args.seeds, skills=skills, workers=args.workers,
                             resume=args.resume, pack=args.pack, with_dynamic_servo=dyn,
                             only_conditions=[c.strip() for c in args.conditions.split(",") if c.strip()]
                             if args.conditions else None, render=not args.no_render,
                             progress=False if args.no_progress else None)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"interrupted: finished trials are in {Path(args.out) / 'trials.jsonl'}; rerun with --resume",
              file=sys.stderr)
        return 130
    for g in res["groups"]:
        h = g["handled"]
        print(f"{g['skill']:>12} {g['condition']:<16} n={g['n']:<3} "
              f"verified {100 * (g['verified']['rate'] or 0):5.1f} % "
              f"claimed {100 * (g['claimed']['rate'] or 0):5.1f} %"
              + (f" handled {100 * (h['rate'] or 0):5.1f} %" if h else "")
              + f" silent {g['silent_failures']} sim {g['sim_time_s']['mean'] or 0:.1f} s")
    judged = [t for t in res["targets"] if t["passed"] is not None]
    for t in res["targets"]:
        mark = {True: "PASS", False: "FAIL", None: "n/a "}[t["passed"]]
        print(f"{mark} {t['target']} [{t['scope']}]: {t['display']}")
    print(f"targets met: {sum(bool(t['passed']) for t in judged)}/{len(judged)}; "
          f"report: {Path(args.out) / 'report.html'} (and report.md, results.json)")
    trials = res.get("trials")
    return _crashed(trials if isinstance(trials, list) else [], "trial")


def _disassemble_config(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    """Validate the ``disassemble`` arguments without planning: ``(DisassembleConfig, None)`` or ``(None, message)``
    naming the valid choices."""
    from pydantic import ValidationError

    from visuomotor.disassembly.outcome import SkillError
    from visuomotor.disassembly.pack import PackError, load_pack
    from visuomotor.disassembly.setups import load_setup
    from visuomotor.planning.operator import OPERATOR_NAMES
    from visuomotor.planning.plan import PlanError
    from visuomotor.planning.run import DisassembleConfig, parse_fault_spec, resolve_setup, resolve_stacks

    params, err = _pack_params(args.param)
    if err is not None:
        return None, err
    try:
        pack = load_pack(args.pack, params)
        stacks = resolve_stacks(list(pack.stacks), _split_list(args.stack))  # the pack's ids: resume compares them
        setup = resolve_setup(args.setup)
        load_setup(setup)
        if args.operator not in OPERATOR_NAMES:
            raise PlanError(f"unknown operator {args.operator!r}; valid operators: {', '.join(OPERATOR_NAMES)}")
        try:
            faults = parse_fault_spec(args.faults)
        except ValueError as exc:
            if "could not convert" in str(exc):  # all:abc
                raise ValueError(f"--faults: {exc}; give NAME[:P] or all:P with P in [0, 1]") from None
            raise
        cfg = DisassembleConfig(pack=args.pack, stacks=stacks, setup=setup, faults=faults,
                                operator=args.operator, seed=args.seed, retries=args.retries, pack_params=params)
    except (PlanError, PackError, SkillError, ValidationError, ValueError) as exc:
        return None, _one_line(exc)
    return cfg, None


def _list_steps(cfg) -> int:  # type: ignore[no-untyped-def]
    from visuomotor.disassembly.pack import load_pack
    from visuomotor.planning.plan import build_plan
    from visuomotor.planning.run import resolve_stacks

    pack = load_pack(cfg.pack, cfg.pack_params)
    plan = build_plan(pack, resolve_stacks(list(pack.stacks), cfg.stacks) or None, cfg.goal)
    print(f"plan of {pack.name} (stacks {', '.join(plan.stacks)}; goal: {plan.goal}): "
          f"{plan.graph.number_of_nodes()} tasks, {plan.graph.number_of_edges()} precedence edges")
    print(f"{'step':>4}  {'level':<5} {'status':<16} {'tasks':>5}  name")
    for s in plan.steps:
        print(f"{s.step:>4}  {s.level:<5} {s.status:<16} {len(s.tasks):>5}  {s.name}")
    counts, thesis, tasks = plan.counts(), plan.thesis_counts, plan.task_counts()
    print("planned steps per level (thesis Table 5.1): "
          + ", ".join(f"{lv} {counts[lv]} ({thesis.get(lv, '?')})" for lv in counts)
          + "; tasks per level: " + ", ".join(f"{lv} {tasks[lv]}" for lv in tasks))
    return 0


def _plan_only(cfg, out: Path) -> int:  # type: ignore[no-untyped-def]
    from visuomotor.io import write_json_atomic
    from visuomotor.planning.run import plan_json, prepare

    prep = prepare(cfg)
    plan = prep["plan"]
    write_json_atomic(out / "plan.json", plan_json(plan, prep))
    m, s1 = prep["schedule"].makespan_s, prep["single"].makespan_s
    ex = sorted(set(prep["assign"].values()))
    sym, cmp = prep["symbolic"], prep["comparison"]
    print(f"plan of {plan.pack} (stacks {', '.join(plan.stacks)}): {plan.graph.number_of_nodes()} tasks on "
          f"{', '.join(ex)}")
    print(f"planned makespan {m / 60:.1f} min vs single arm {s1 / 60:.1f} min (ratio "
          f"{m / s1 if s1 > 0 else float('nan'):.2f}); planning time {prep['planning_s']:.3f} s (plan build "
          f"{prep['build_s']:.3f} s)")
    print(f"symbolic planner {sym.engine}: {sym.status} in {sym.solve_s:.2f} s; "
          f"{'agrees' if cmp.agree else 'DISAGREES'} with the topological fallback")
    print(f"wrote {out / 'plan.json'}")
    return 0


def _cmd_disassemble(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from visuomotor.disassembly.outcome import SkillError
    from visuomotor.disassembly.pack import PackError
    from visuomotor.planning.plan import PlanError

    cfg, err = _disassemble_config(args)
    if err is not None:
        print(f"error: {err}", file=sys.stderr)
        return 2
    out = Path(args.out)
    bad = (PlanError, PackError, SkillError, ValidationError)
    try:
        if args.list_steps:
            return _list_steps(cfg)
        if args.plan_only:
            return _plan_only(cfg, out)
        from visuomotor.planning.run import disassemble

        op = None
        if cfg.operator == "console":
            from visuomotor.console.operator import ConsoleOperator

            op = ConsoleOperator(port=args.port)
        summary = disassemble(cfg, out, resume=args.resume, progress=lambda m: print(m, flush=True),
                              report=not args.no_report, operator=op)
    except bad as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"interrupted: finished tasks are in {out / 'state.json'}; rerun with --resume", file=sys.stderr)
        return 130
    s = summary

    def num(key: str, spec: str, scale: float = 1.0, unit: str = "") -> str:
        v = s.get(key)
        return "—" if v is None else f"{float(v) / scale:{spec}}{unit}"

    what = "completed" if s["completed"] else f"NOT completed ({s['status']}" + (
        f"; {s['aborted']})" if s.get("aborted") else ")")
    print(f"{what}: {s['steps_done']}/{s['steps_total']} tasks ({s['steps_auto']} automatic, {s['steps_teleop']} by "
          f"the operator), automated share {num('automated_share', '.2f')}, {s['retries']} retries; makespan "
          f"{num('makespan_s', '.1f', 60, ' min')} vs single arm {num('single_arm_makespan_s', '.1f', 60, ' min')} "
          f"(ratio {num('makespan_ratio', '.2f')}); planning {num('planning_s', '.3f', unit=' s')}, {s['replans']} "
          f"re-plans (max {num('replan_s_max', '.3f', unit=' s')})")
    print(f"wrote {out / 'summary.json'}" + ("" if args.no_report else f", report: {out / 'report.html'}"))
    return 0 if s["completed"] else 1


def _cmd_bench_disassembly(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from visuomotor.bench.disassembly import run_disassembly_bench

    try:
        res = run_disassembly_bench(args.out, quick=args.quick, seeds=args.seeds, rates=args.rates, pack=args.pack,
                                    stacks=_split_list(args.stack) if args.stack else None, setup=args.setup,
                                    workers=args.workers, resume=args.resume,
                                    progress=False if args.no_progress else None)
    except (ValueError, ValidationError) as exc:  # PlanError, PackError: unknown pack, stack, set-up, rate
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"interrupted: every run checkpoints in {Path(args.out) / 'runs'}; rerun with --resume",
              file=sys.stderr)
        return 130
    for g in res["rates"]:
        c, sh, mr = g["completed"], g["automated_share"], g["makespan_ratio"]
        print(f"rate {g['rate']:<4g} runs {g['n']}: completed {100 * (c['rate'] or 0):.0f} %, automated share "
              f"mean {sh['mean'] if sh['mean'] is not None else float('nan'):.3f}, takeovers after failure "
              f"{g['takeovers_after_failure']}, retries {g['retries_total']}, makespan ratio mean "
              f"{mr['mean'] if mr['mean'] is not None else float('nan'):.2f}")
    judged = [t for t in res["targets"] if t["passed"] is not None]
    for t in res["targets"]:
        mark = {True: "PASS", False: "MISS", None: "n/a "}[t["passed"]]
        print(f"{mark} {t['target']} [{t['scope']}]: {t['display']}")
    print(f"targets met: {sum(bool(t['passed']) for t in judged)}/{len(judged)}; "
          f"report: {Path(args.out) / 'report.html'} (and report.md, results.json)")
    return _crashed(res.get("runs") or [])


def register(sub: argparse._SubParsersAction, bsub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add this group's sub-commands to the top-level parser (``sub``) and to ``bench`` (``bsub``)."""
    pbl = bsub.add_parser("cell", help="the disassembly-cell benchmark (every skill, nominal and under faults)",
                          description=(
        "For each skill: the nominal condition and one condition per applicable fault (probability 1), each over N "
        "seeded trials (targets cycle through the skill's target pool), in a process pool; finished trials go to "
        "DIR/trials.jsonl at once (--resume skips them). Writes DIR/results.json, DIR/report.md and DIR/report.html "
        "with the targets (nominal verified success, fault handled, silent failures, force and joint/torque limits, "
        "real-time factor, render speed) as PASS/FAIL with the measured numbers. " + BENCH_EXIT))
    pbl.add_argument("--out", default="out/bench_cell", help="output folder (default: out/bench_cell)")
    pbl.add_argument("--quick", action="store_true", help="3 seeds per condition, no dynamic servo rerun")
    pbl.add_argument("--seeds", type=int, default=None, help="trials per skill × condition (default 20, quick 3)")
    pbl.add_argument("--skills", default=None, help="comma-separated subset of the skills (default: all)")
    pbl.add_argument("--conditions", default=None,
                     help="comma-separated subset of the conditions: nominal and/or fault names (default: all)")
    pbl.add_argument("--pack", default="leaf2011", help="pack name or file (default leaf2011)")
    pbl.add_argument("--workers", type=count_arg, default=None, help="worker processes (default: min(2, CPUs))")
    pbl.add_argument("--resume", action="store_true", help="keep the finished trials of DIR/trials.jsonl")
    pbl.add_argument("--with-dynamic-servo", action="store_true",
                     help="also rerun thesis case 1 in MuJoCo dynamics (default on without --quick, ~2.5 min)")
    pbl.add_argument("--without-dynamic-servo", action="store_true", help="skip the dynamic servo rerun")
    pbl.add_argument("--no-render", action="store_true", help="skip the render-speed trial (overview video)")
    pbl.add_argument("--no-progress", action="store_true", help="no progress bar (log lines instead)")
    pbl.set_defaults(func=_cmd_bench_cell)

    pbd = bsub.add_parser("disassembly", help="whole-pack disassembly under fault rates (thesis Table 5.1)",
                          description=(
        "One 'visuomotor disassemble' run per fault rate (every fault at probability R per attempt) and seed, into "
        "DIR/runs/<R>_s<seed>/ with its own report, in a process pool; every run checkpoints after each task, "
        "--resume skips finished runs and resumes unfinished ones. Writes DIR/results.json, DIR/report.md and "
        "DIR/report.html with the targets (completion, precedence, automated share at rate 0, multi- vs "
        "single-arm makespan, planning and re-planning time) as PASS/MISS with the measured numbers. " + BENCH_EXIT))
    pbd.add_argument("--out", default="out/bench_disassembly", help="output folder (default: out/bench_disassembly)")
    pbd.add_argument("--quick", action="store_true", help="pack mini_stack, rates 0 and 0.3, 1 seed (minutes)")
    pbd.add_argument("--seeds", type=int, default=None, help="runs per fault rate (default 2, quick 1)")
    pbd.add_argument("--rates", default=None, help="comma-separated fault probabilities (default 0,0.1,0.3; "
                     "quick 0,0.3)")
    pbd.add_argument("--pack", default=None, help="pack name or file (default leaf2011, quick mini_stack)")
    pbd.add_argument("--stack", action="append", default=None, metavar="STACK",
                     help="stack(s) in scope, repeatable or comma list (default front-left for leaf2011, else all)")
    pbd.add_argument("--setup", default=None, help="cell set-up: 1, 3, setup1, setup3 or a file (default setup1)")
    pbd.add_argument("--workers", type=count_arg, default=1, help="runs in parallel (default 1)")
    pbd.add_argument("--resume", action="store_true", help="skip finished runs, resume unfinished ones")
    pbd.add_argument("--no-progress", action="store_true", help="no progress bar (log lines instead)")
    pbd.set_defaults(func=_cmd_bench_disassembly)

    pda = sub.add_parser("disassemble", help="plan and execute the disassembly of a pack (thesis Table 5.1)",
                         description=(
        "Expands thesis Table 5.1 onto the pack, allocates the tasks to the cell's arms and the operator, schedules "
        "them and runs the behaviour tree in the simulated cell (retries, operator takeover, re-planning), "
        "checkpointing after every task. Writes DIR/config.json, plan.json, state.json, log.jsonl, summary.json "
        "and report.html/.md with figures. Exit code 0 if the pack was taken apart to sorted modules, 1 if not, 2 "
        "on bad input (the message lists the valid names)."))
    pda.add_argument("--pack", default="leaf2011", help="pack name or file (default leaf2011)")
    pda.add_argument("--stack", action="append", default=None, metavar="STACK",
                     help="stack(s) in scope, repeatable or comma list, e.g. front-left (default: every stack)")
    pda.add_argument("--setup", default="setup1", help="cell set-up: 1, 3, setup1, setup3 or a file (default setup1)")
    pda.add_argument("--faults", default=None,
                     help="faults per attempt: 'all:0.1' (every fault) or e.g. 'seized_bolt:0.2,pose_error:0.1'")
    pda.add_argument("--operator", default="simulated", help="simulated (default: the simulated person "
                     "teleoperates the arm, or works by hand), prompt (asks at the terminal) or console (the web "
                     "console on --port flags each step; done/abort there)")
    pda.add_argument("--port", type=int, default=8765, help="the console operator's port (default 8765)")
    pda.add_argument("--seed", type=int, default=0, help="seeds the pack placement, faults and the operator")
    pda.add_argument("--retries", type=int, default=2,
                     help="automatic attempts before the operator takes over (default 2)")
    pda.add_argument("--param", action="append", metavar="NAME=VALUE",
                     help="override an uncertain pack parameter (repeatable), e.g. module_mass_kg=3.7")
    pda.add_argument("--resume", action="store_true", help="continue the run in DIR from its last finished task")
    pda.add_argument("--out", default="out/disassemble", help="output folder (default: out/disassemble)")
    pda.add_argument("--list-steps", action="store_true",
                     help="print the plan's steps (step, level, status, tasks) and exit without executing")
    pda.add_argument("--plan-only", action="store_true",
                     help="write DIR/plan.json, print the planned makespan and planning time, and exit")
    pda.add_argument("--no-report", action="store_true", help="skip report.html/.md and the figures")
    pda.set_defaults(func=_cmd_disassemble)

    pce = sub.add_parser("cell", help="run one disassembly skill in the simulated cell", description=(
        "One reproducible trial of a skill (unbolt, remove_part, sort, ...) on a pack in a cell set-up, with "
        "optional injected faults; writes DIR/run.json (config, summary, trace) and with --video DIR/run.gif. "
        "Exit code 0 if the skill succeeded and the referee confirms it, 1 if it failed (run.json is still "
        "written), 2 on bad input (the message lists the valid names). --list prints packs, setups, skills, "
        "targets and faults."))
    pce.add_argument("--pack", default="leaf2011", help="pack name or file (default leaf2011)")
    pce.add_argument("--skill", default=None, help="skill to run (see --list)")
    pce.add_argument("--target", default=None, help="pack item id (default: the skill's default target)")
    pce.add_argument("--faults", default=None, help="faults to inject, e.g. 'seized_bolt' or 'pose_error:0.5'")
    pce.add_argument("--setup", default=None, help="cell set-up name or file (default: the skill's set-up)")
    pce.add_argument("--seed", type=int, default=0, help="seeds the pack placement, faults and sensor noise")
    pce.add_argument("--param", action="append", metavar="NAME=VALUE",
                     help="override an uncertain pack parameter (repeatable), e.g. module_mass_kg=3.7")
    pce.add_argument("--out", default="out/cell", help="output folder (default: out/cell)")
    pce.add_argument("--video", action="store_true", help="write DIR/run.gif from an overview camera")
    pce.add_argument("--camera", default=None, help="camera of the video (an overview camera id or ARM/eye; "
                     "implies --video)")
    pce.add_argument("--fps", type=float, default=10.0, help="video frames per second of simulated time (default 10)")
    pce.add_argument("--list", action="store_true", help="print packs, setups, skills, targets and faults")
    pce.set_defaults(func=_cmd_cell)
