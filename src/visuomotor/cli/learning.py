"""The learning commands: ``lolimot``, ``train``, ``evaluate``, ``sweep``, ``bench contact`` and ``bench rl-throughput``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from visuomotor.cli.common import count_arg, _bar, _json_arg, _one_line, _progress, _train_run


def _cmd_lolimot_generate(args: argparse.Namespace) -> int:
    from visuomotor.learn.hdvs_data import HDVSDataConfig, generate, save_dataset

    try:
        import math

        cfg = HDVSDataConfig(n_samples=args.samples, noise_px=args.noise_px, test_noise_px=args.test_noise_px,
                             seed=args.seed, desired_cdMo=args.desired, tag_size=args.tag_size, depth_range=tuple(args.depth),
                             roll_max=math.radians(args.roll_max_deg), tilt_max=math.radians(args.tilt_max_deg))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    bar, update = _bar("generate", _progress(args))
    data = generate(cfg, progress=update)
    bar.close()  # type: ignore[attr-defined]
    print(f"wrote {save_dataset(data, args.out)} ({data['X_train'].shape[0]} train / {data['X_test'].shape[0]} test)")
    return 0


def _cmd_lolimot_fit(args: argparse.Namespace) -> int:
    from visuomotor.learn.hdvs_data import load_dataset
    from visuomotor.learn.hdvs_nn import fit_hdvs_model

    try:
        data = load_dataset(args.data)
    except (OSError, ValueError, KeyError) as exc:
        print(f"error: --data {args.data}: cannot read the dataset ({_one_line(exc)}); make one with "
              "`visuomotor lolimot generate`", file=sys.stderr)
        return 2
    mm = args.max_models[0] if len(args.max_models) == 1 else args.max_models
    try:
        bar, update = _bar("fit", _progress(args))
        model = fit_hdvs_model(data, max_models=mm, premise=args.premise, refit=args.refit, progress=update,
                               k_sigma=args.k_sigma, rmse_target=args.rmse_target,
                               validation_fraction=args.validation_fraction,
                               select="validation" if args.validation_fraction > 0 else "last", n_jobs=args.jobs)
        bar.close()  # type: ignore[attr-defined]
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    model.metadata_["dataset"] = str(args.data)
    path = model.save(args.out)
    rmse = model.rmse(data["X_test"], data["y_test"])
    print(f"fitted {model.n_models_} local models in {model.fit_time_s_:.1f} s; test RMSE {', '.join(f'{x:.4f}' for x in rmse)}")
    print(f"wrote {path}")
    return 0


def _cmd_lolimot_evaluate(args: argparse.Namespace) -> int:
    from visuomotor.bench.lolimot import evaluate
    from visuomotor.learn import LolimotRegressor
    from visuomotor.learn.hdvs_data import load_dataset

    try:
        model = LolimotRegressor.load(args.model)
    except (OSError, ValueError, KeyError) as exc:
        print(f"error: --model {args.model}: cannot read the model ({_one_line(exc)})", file=sys.stderr)
        return 2
    try:
        data = load_dataset(args.data)
    except (OSError, ValueError, KeyError) as exc:
        print(f"error: --data {args.data}: cannot read the dataset ({_one_line(exc)})", file=sys.stderr)
        return 2
    report = evaluate(model, data, Path(args.out), anchors=not args.no_anchors)
    print(f"report: {report}")
    return 0


def _cmd_train_vs(args: argparse.Namespace) -> int:
    fields = {k: v for k, v in {
        "algo": args.algo, "variant": args.variant, "seed": args.seed, "total_timesteps": args.steps,
        "preset": args.preset, "threshold": args.threshold, "checkpoint_every": args.checkpoint_every,
        "tensorboard": args.tensorboard, "env": _json_arg(args.env, "--env"), "penalty_coef": args.penalty_coef,
        "hp_mode": args.hp_mode, "relax": args.relax, "relax_max": args.relax_max, "deploy": args.deploy,
        "n_envs": args.n_envs,
    }.items() if v is not None}
    run = _train_run(fields, args, "out/train_vs/{algo}-{variant}-s{seed}")
    if run is None:
        return 2
    out, summary = run
    hit = summary["threshold_hit"]
    print(f"{out}: {summary['timesteps']} steps, {summary['episodes']} episodes, final moving average "
          f"{summary['final_moving_average']}, threshold hit: {hit['timesteps'] if hit else 'no'}")
    return 0


def _cmd_train_contact(args: argparse.Namespace) -> int:
    env = _json_arg(args.env, "--env")
    if args.reward is not None:
        env["reward"] = args.reward
    if args.dr is not None:
        env["dr"] = args.dr
    fields = {k: v for k, v in {
        "task": "contact_heightmap" if args.surface == "heightmap" else "contact", "algo": args.algo, "seed": args.seed,
        "total_timesteps": args.steps, "max_episodes": args.episodes, "preset": args.preset,
        "threshold": args.threshold, "checkpoint_every": args.checkpoint_every, "tensorboard": args.tensorboard,
        "env": env, "eval_every": args.eval_every, "threshold_on": "train",
    }.items() if v is not None}
    run = _train_run(fields, args, "out/train_contact/{task}-{algo}-s{seed}")
    if run is None:
        return 2
    out, summary = run
    print(f"{out}: {summary['timesteps']} steps, {summary['episodes']} episodes, final moving average "
          f"{summary['final_moving_average']}, last evaluation {summary['last_eval_return']}")
    return 0


def _run_group_label(run: str) -> tuple[str, int]:
    """(configuration label, training seed) of a run folder: runs that differ only by seed share the label."""
    import json

    cfg = json.loads((Path(run) / "config.json").read_text())
    label = cfg["variant"] if cfg.get("algo", "td3") == "td3" else f"{cfg['algo']}-{cfg['variant']}"
    if cfg.get("relax", "none") != "none":
        label += f"+{cfg['relax']}{cfg['relax_max']:g}"
    if cfg.get("region_coef", 0.0):
        label += f"+region{cfg['region_coef']:g}"
    if cfg.get("projected_actor", False):
        label += "+pa"
    if cfg.get("total_timesteps"):
        label += f"@{cfg['total_timesteps'] // 1000}k"
    return label, int(cfg["seed"])


def _cmd_evaluate_table32(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from visuomotor.io import write_json_atomic
    from visuomotor.rl.evaluate import expert_methods, load_run_policy
    from visuomotor.rl.report import write_table32_report
    from visuomotor.rl.table32 import Table32Config, evaluate_protocol

    try:
        cfg = Table32Config(starts=args.starts, trials=args.trials, seed=args.protocol_seed)
        env_cfg = _json_arg(args.env, "--env")
        experts = expert_methods(env_cfg)
        groups: dict[str, dict[int, object]] = {}
        for run in args.runs:
            if not (Path(run) / "config.json").exists():
                raise ValueError(f"{run} is not a training run folder (no config.json)")
            label, seed = _run_group_label(run)
            for deploy in args.deploy or ["bounded", "free"]:
                key = f"{label} [{deploy}]"
                if seed in groups.setdefault(key, {}):
                    raise ValueError(f"two runs of {label} with seed {seed}: {run}")
                groups[key][seed] = load_run_policy(run, deploy)
    except (ValueError, ValidationError, FileNotFoundError) as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    log = (lambda m: print(f"  {m}", flush=True)) if not args.quiet else None
    res = evaluate_protocol(experts, groups, cfg, progress=log)
    out = Path(args.out)
    write_json_atomic(out / "table32.json", res)
    write_table32_report(res, out)
    b = res["best_expert"]
    print(f"best expert {b['name']}: average reward {b['return']:.1f} over {cfg.starts} starts × {cfg.trials} trials")
    for k, v in res["groups"].items():
        s = v["summary"]
        print(f"{k:>40}: {s['return_seed_mean']:8.1f} ({s['improvement']:+.1%}), seeds ≥ "
              f"{cfg.target_improvement:.0%}: {s['seeds_meeting']}/{s['seeds']}, failures {s['failures']['k']}/"
              f"{s['episodes']}{'  MET' if s['target_met'] else ''}")
    v = res["verdict"]
    if not groups:
        print(f"experts only (no runs given); report: {out / 'report.html'}")
        return 0
    print(f"{'PASS' if v['target_met'] else 'MISS'} ≥ {cfg.target_improvement:.0%} over the best expert in ≥ "
          f"{cfg.min_seeds} seeds with no failure; report: {out / 'report.html'}")
    return 0 if v["target_met"] else 1


def _cmd_evaluate_vs(args: argparse.Namespace) -> int:
    if args.protocol == "table32":
        return _cmd_evaluate_table32(args)
    from visuomotor.io import write_json_atomic
    from visuomotor.rl.evaluate import evaluate, expert_methods, load_run_policy
    from visuomotor.rl.report import write_eval_report

    env_cfg = _json_arg(args.env, "--env")
    methods = expert_methods(env_cfg) if not args.no_experts else {}
    try:
        for run in args.runs:
            name = Path(run).name
            if not (Path(run) / "config.json").exists():
                raise ValueError(f"{run} is not a training run folder (no config.json)")
            if args.deploy:
                for deploy in args.deploy:
                    methods[f"{name} [{deploy}]"] = load_run_policy(run, deploy)
            else:
                methods[name] = load_run_policy(run)
    except (ValueError, FileNotFoundError) as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    if not methods:
        print("nothing to evaluate: give run folders or drop --no-experts", file=sys.stderr)
        return 2
    seeds = list(range(args.first_seed, args.first_seed + args.episodes))
    res = evaluate(methods, seeds, keep_traces=1)
    out = Path(args.out)
    write_json_atomic(out / "evaluation.json", res)
    write_eval_report(res, out, runs={Path(r).name: r for r in args.runs})
    for k, v in res.items():
        s = v["summary"]
        print(f"{k:>24}: avg reward {s['return']['mean']:9.1f}  2-D RMSE {s['rmse_2d_px']['mean']:6.2f} px  "
              f"failures {s['failures']}/{s['episodes']}")
    print(f"report: {out / 'report.html'}")
    return 0


def _cmd_sweep_vs(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from visuomotor.rl.sweep import SweepConfig, rebuild_sweep, run_sweep

    if args.report_only:
        if not (Path(args.out) / "sweep.json").exists():
            print(f"--report-only needs a finished sweep in {args.out} (sweep.json)", file=sys.stderr)
            return 2
        data = rebuild_sweep(args.out)
        print(data["aggregate"].get("train_reduction_note", ""))
        print(f"report: {Path(args.out) / 'report.html'}")
        return 0

    fields = {k: v for k, v in {
        "variants": args.variants, "seeds": args.seeds, "algo": args.algo, "total_timesteps": args.steps,
        "preset": args.preset, "threshold": args.threshold, "backend": args.backend, "workers": args.workers,
        "ray_address": args.ray_address, "env": _json_arg(args.env, "--env"), "train": _json_arg(args.set, "--set"),
        "configs": _json_arg(args.configs, "--configs"),
    }.items() if v is not None}
    if args.eval_episodes is not None:
        fields["eval_seeds"] = list(range(100_000, 100_000 + args.eval_episodes))
    if args.ray_address and args.backend is None:
        fields["backend"] = "ray"
    try:
        cfg = SweepConfig(**fields)
    except ValidationError as exc:
        print(f"invalid sweep configuration:\n{exc}", file=sys.stderr)
        return 2
    data = run_sweep(cfg, args.out, progress=_progress(args))
    agg = data["aggregate"]
    for v, d in agg["variants"].items():
        print(f"{v:>9}: reached {d['train']['reached']}/{d['runs']} (train) {d['eval']['reached']}/{d['runs']} (eval), "
              f"median steps {d['train']['median_steps']}, final eval avg reward {d['eval_return_mean']:.1f}")
    print(agg.get("train_reduction_note", ""))
    print(f"report: {Path(args.out) / 'report.html'}")
    return 0


def _cmd_sweep_contact(args: argparse.Namespace) -> int:
    from visuomotor.bench.contact import sweep_contact

    try:
        data = sweep_contact(args.seeds, args.out, episodes=args.episodes, surface=args.surface, reward=args.reward,
                             preset=args.preset, backend=args.backend, workers=args.workers,
                             ray_address=args.ray_address, progress=_progress(args))
    except ValueError as exc:
        print(f"invalid sweep: {exc}", file=sys.stderr)
        return 2
    for case, a in data["aggregate"].items():
        print(f"{case}: median RMSE from contact {a['rmse_tracking_mm_median']} mm over seeds {data['seeds']}")
    print(f"written: {Path(args.out) / 'sweep.json'}")
    return 0


def _cmd_bench_contact(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from visuomotor.bench.contact import STAGES, ContactBenchConfig, run_contact_bench

    fields = _json_arg(args.set, "--set")
    for k in ("rl_episodes", "heightmap_episodes", "bounded_episodes", "jobs", "trials", "lbmpc_samples", "seed"):
        v = getattr(args, k)
        if v is not None:
            fields[k] = v
    try:
        cfg = ContactBenchConfig.quick(**fields) if args.quick else ContactBenchConfig(**fields)
    except ValidationError as exc:
        print(f"invalid benchmark configuration:\n{exc}", file=sys.stderr)
        return 2
    stages = tuple(x.strip() for x in args.stages.split(",") if x.strip()) if args.stages else None
    unknown = sorted(set(stages or ()) - set(STAGES))
    if unknown:
        print(f"error: unknown stage(s) {', '.join(unknown)}; accepted: {', '.join(STAGES)}", file=sys.stderr)
        return 2
    run_contact_bench(cfg, args.out, stages=stages)
    print(f"report: {Path(args.out) / 'report.md'} (and report.html, results.json)")
    return 0


def _cmd_bench_rl_throughput(args: argparse.Namespace) -> int:
    from visuomotor.bench.rl_throughput import DEFAULT_GRID, run

    grid = DEFAULT_GRID
    if args.grid:
        try:
            grid = tuple((int(a), float(b)) for a, b in (g.split(":") for g in args.grid))
        except ValueError:
            print("error: --grid takes N_ENVS:UPDATES_PER_ENV_STEP pairs, e.g. 4:0.5", file=sys.stderr)
            return 2
    try:
        run(args.out, variant=args.variant, grid=grid, steps=args.steps, sbx=not args.no_sbx)
    except ValueError as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    print(f"report: {Path(args.out) / 'report.html'}")
    return 0


def _add_sweep_contact(swsub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    psc = swsub.add_parser("contact", help="TD3 seeds on the contact envs with their case-study RMSEs (thesis ch. 4)",
                           description="One resumable training run per seed, each evaluated on the Table 4.3 cases; "
                                       "writes DIR/sweep.json. Exit 0 when every run finished, 2 on bad input.")
    psc.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    psc.add_argument("--episodes", type=int, default=3000)
    psc.add_argument("--surface", choices=["planar", "heightmap"], default="planar")
    psc.add_argument("--reward", default="tracking")
    psc.add_argument("--preset", choices=["contact_fast", "contact_thesis"], default="contact_fast")
    psc.add_argument("--backend", choices=["sequential", "processes", "ray"], default="processes")
    psc.add_argument("--workers", type=count_arg, default=2)
    psc.add_argument("--ray-address", default=None, help="address of an existing Ray cluster")
    psc.add_argument("--out", default="out/sweep_contact", help="output folder (default: out/sweep_contact)")
    psc.add_argument("--no-progress", action="store_true")
    psc.set_defaults(func=_cmd_sweep_contact)


def register(sub: argparse._SubParsersAction, bsub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add this group's sub-commands to the top-level parser (``sub``) and to ``bench`` (``bsub``)."""
    from visuomotor.rl.train import RUN_VARIANTS

    pbc = bsub.add_parser("contact", help="the chapter-4 contact-rich path-following benchmark", description=(
        "Env speed, demonstrations and workspace volumes, TD3 training (cases 1-3, resumable), LBMPC, the Table 4.3 "
        "case studies against FDM-H/L, LBMPC and a hybrid force/position controller, heightmap paths and Table 4.6; "
        "writes DIR/results.json, DIR/report.md and DIR/report.html. A rerun continues where it stopped. Exit 0 when "
        "every stage finished (met and missed targets are in the report), 2 on bad input."))
    pbc.add_argument("--out", default="out/bench_contact", help="output folder (default: out/bench_contact)")
    pbc.add_argument("--quick", action="store_true", help="CI-sized run of the same code paths (minutes)")
    pbc.add_argument("--rl-episodes", type=int, default=None, help="case-1 training episodes (default 3000)")
    pbc.add_argument("--heightmap-episodes", type=int, default=None, help="case-2 training episodes (default 2000)")
    pbc.add_argument("--bounded-episodes", type=int, default=None, help="case-3 episodes per bound (default 900)")
    pbc.add_argument("--jobs", type=count_arg, default=None, help="training runs in parallel (default 2)")
    pbc.add_argument("--trials", type=int, default=None, help="Table 4.6 randomized trials (default 20)")
    pbc.add_argument("--lbmpc-samples", type=int, default=None, help="LBMPC training transitions (default 100000)")
    pbc.add_argument("--seed", type=int, default=None)
    pbc.add_argument("--stages", default=None, help="comma-separated subset of: throughput, demonstrations, "
                     "training, lbmpc, cases, heightmaps, bounded_trials")
    pbc.add_argument("--set", default=None, help="JSON object of further ContactBenchConfig fields")
    pbc.set_defaults(func=_cmd_bench_contact)

    pbr = bsub.add_parser("rl-throughput", help="AORLD training speed: env steps/s and updates/s per VecEnv size and "
                          "update ratio, and the sbx (JAX) backend", description=(
        "Trains each configuration shortly after its warm-up and writes DIR/rl_throughput.json and "
        "DIR/report.{md,html}. sbx is measured when installed (pip install sbx-rl). Exit 0, or 2 on bad input."))
    pbr.add_argument("--variant", default="hp", help="AORLD variant (default hp)")
    pbr.add_argument("--grid", nargs="+", default=None, metavar="N:R",
                     help="n_envs:gradient-steps-per-env-step pairs (default 1:1 4:1 4:0.5 4:0.25 8:0.25)")
    pbr.add_argument("--steps", type=int, default=4000, help="learning steps per configuration (default 4000)")
    pbr.add_argument("--no-sbx", action="store_true", help="skip the sbx comparison")
    pbr.add_argument("--out", type=Path, default=Path("out/bench_rl_throughput"),
                     help="output folder (default: out/bench_rl_throughput)")
    pbr.set_defaults(func=_cmd_bench_rl_throughput)
    pl = sub.add_parser("lolimot", help="LoLiMoT approximation of the HDVS law (thesis §2.3.3)",
                        description="Generate HDVS training data, fit LoLiMoT networks, evaluate them against anchors.")
    lsub = pl.add_subparsers(dest="lolimot")
    pg = lsub.add_parser("generate", help="sample feature errors and analytic HDVS velocities",
                         description="Writes an .npz with X_train, y_train, X_test, y_test (70/30) and metadata. "
                                     "Exit 0, or 2 on bad input.")
    pg.add_argument("--out", default="out/lolimot/hdvs_data.npz", help="output file (default: out/lolimot/hdvs_data.npz)")
    pg.add_argument("--samples", type=int, default=76_000, help="number of samples (thesis: 76000)")
    pg.add_argument("--noise-px", type=float, default=1.0, help="Gaussian input noise on the training split (px)")
    pg.add_argument("--test-noise-px", type=float, default=1.0,
                    help="noise of the noisy test copy, on which the analytic law's own noise floor is measured (px)")
    pg.add_argument("--tag-size", type=float, default=0.12, help="tag edge (m)")
    pg.add_argument("--desired", type=float, nargs=6, default=[0.0, 0.0, 0.4, 0.0, 0.0, 0.0],
                    metavar=("TX", "TY", "TZ", "TUX", "TUY", "TUZ"), help="desired pose cdMo (m, rad)")
    pg.add_argument("--depth", type=float, nargs=2, default=[0.25, 0.8], metavar=("MIN", "MAX"),
                    help="range of the tag depth (m)")
    pg.add_argument("--roll-max-deg", type=float, default=135.0, help="roll about the optical axis within ± this")
    pg.add_argument("--tilt-max-deg", type=float, default=30.0, help="tilts about x and y within ± this")
    pg.add_argument("--seed", type=int, default=0)
    pg.add_argument("--no-progress", action="store_true")
    pg.set_defaults(func=_cmd_lolimot_generate)
    pf = lsub.add_parser("fit", help="fit one LoLiMoT tree per output", description="Fit and save a model (.npz). Exit 0, or 2 on bad input (e.g. an unreadable --data).")
    pf.add_argument("--data", required=True)
    pf.add_argument("--out", default="out/lolimot/hdvs_lolimot.npz", help="output file (default: out/lolimot/hdvs_lolimot.npz)")
    pf.add_argument("--max-models", type=int, nargs="+", default=[10], help="one value, or one per output")
    pf.add_argument("--k-sigma", type=float, default=1.0 / 3.0)
    pf.add_argument("--premise", choices=["camera", "errors"], default="camera",
                    help="partition on the camera displacement L(s*)⁺e (ours) or on the raw errors (thesis)")
    pf.add_argument("--refit", choices=["global", "local"], default="global",
                    help="re-estimate all local models after each split (ours) or only the two new ones (Nelles)")
    pf.add_argument("--rmse-target", type=float, default=None, help="stop a tree at this training RMSE")
    pf.add_argument("--validation-fraction", type=float, default=0.0,
                    help="> 0: hold out this share of the training split and keep the best number of models")
    pf.add_argument("--jobs", type=count_arg, default=2, help="processes (one tree per output)")
    pf.add_argument("--no-progress", action="store_true")
    pf.set_defaults(func=_cmd_lolimot_fit)
    pe = lsub.add_parser("evaluate", help="RMSE curves, timings and scikit-learn anchors",
                         description="Writes DIR/lolimot.json, lolimot.md, lolimot.html and figures. Exit 0, or 2 on "
                                     "bad input.")
    pe.add_argument("--data", required=True)
    pe.add_argument("--model", required=True)
    pe.add_argument("--out", default="out/lolimot", help="output folder (default: out/lolimot)")
    pe.add_argument("--no-anchors", action="store_true", help="skip the MLP and gradient-boosting anchors")
    pe.set_defaults(func=_cmd_lolimot_evaluate)

    pt = sub.add_parser("train", help="train learning controllers", description="Reinforcement-learning training runs.")
    tsub = pt.add_subparsers(dest="train")
    ptv = tsub.add_parser("vs", help="AORLD TD3/DDPG on visuomotor/VisualServo-v0 (thesis ch. 3)", description=(
        "Trains one agent with progress bar, periodic checkpoints (model + replay buffer) and resume; writes "
        "DIR/monitor.csv, DIR/progress/progress.csv, DIR/model.zip and DIR/summary.json. Exit 0, or 2 on bad input."))
    ptv.add_argument("--algo", choices=["td3", "ddpg"], default=None, help="td3 (default) or ddpg (case 1)")
    ptv.add_argument("--variant", choices=RUN_VARIANTS, default=None,
                     help="none | cl | hl | hf | hp | filter (case-1 DDPG) | residual (residual TD3 on HDVS)")
    ptv.add_argument("--seed", type=int, default=None)
    ptv.add_argument("--steps", type=int, default=None, help="total environment steps (default 20000)")
    ptv.add_argument("--preset", choices=["fast", "thesis"], default=None,
                     help="fast (64-64, batch 128; default) or thesis (Tables 3.1/3.3, 400-300, batch 512)")
    ptv.add_argument("--threshold", type=float, default=None,
                     help="record when the periodic deterministic evaluation (every eval_every steps) reaches this "
                          "return; --set '{\"threshold_on\": \"train\"}' uses the training moving average instead")
    ptv.add_argument("--penalty-coef", type=float, default=None, help="β of the CL/HL actor penalty (default 2.5)")
    ptv.add_argument("--hp-mode", choices=["exact", "legacy_alg7"], default=None)
    ptv.add_argument("--relax", choices=["none", "margin", "boost", "free_prob"], default=None,
                     help="bound relaxation schedule: inflated hull/box (margin), boosted consensus vertex (boost) or a "
                          "share of free actions (free_prob), ramped from 10 %% to 70 %% of --steps (set relax_start/"
                          "relax_end with --set)")
    ptv.add_argument("--relax-max", type=float, default=None, help="final margin, boost or free probability")
    ptv.add_argument("--deploy", choices=["bounded", "free"], default=None,
                     help="action rule of the periodic evaluation and the saved policy's default (default bounded)")
    ptv.add_argument("--n-envs", type=int, default=None, help="environments stepped together (default 1)")
    ptv.add_argument("--checkpoint-every", type=int, default=None, help="steps between checkpoints (default 5000)")
    ptv.add_argument("--tensorboard", action="store_true", default=None, help="also log TensorBoard (if installed)")
    ptv.add_argument("--env", default=None, help="JSON object of VisualServoConfig overrides")
    ptv.add_argument("--set", default=None, help="JSON object of further TrainConfig fields, e.g. "
                     "'{\"her\": true, \"eval_every\": 5000, \"net_arch\": [256, 256]}'")
    ptv.add_argument("--out", default=None, help="run folder (default: out/train_vs/ALGO-VARIANT-sSEED)")
    ptv.add_argument("--no-resume", action="store_true", help="start over even if the folder holds a checkpoint")
    ptv.add_argument("--no-progress", action="store_true")
    ptv.set_defaults(func=_cmd_train_vs)

    ptc = tsub.add_parser("contact", help="TD3/DDPG on the contact path-following envs (thesis ch. 4)", description=(
        "Trains one agent on visuomotor/ContactPath-v0 (planar) or ContactPathHeightmap-v0 with the curriculum DR, "
        "progress bar, checkpoints and resume (the curriculum's episode counter resumes too); same outputs as "
        "'train vs'. Exit 0, or 2 on bad input."))
    ptc.add_argument("--surface", choices=["planar", "heightmap"], default="planar")
    ptc.add_argument("--algo", choices=["td3", "ddpg"], default=None)
    ptc.add_argument("--seed", type=int, default=None)
    ptc.add_argument("--steps", type=int, default=1_500_000, help="environment-step budget (default 1.5e6)")
    ptc.add_argument("--episodes", type=int, default=None, help="stop after this many episodes (thesis: 3000)")
    ptc.add_argument("--preset", choices=["contact_fast", "contact_thesis"], default="contact_fast",
                     help="contact_fast (256-256, 1 update / 4 steps; default) or contact_thesis (Tables 4.1/4.5)")
    ptc.add_argument("--reward", default=None, help="reward preset: eq4_9 | table4_4 | as_coded | tracking")
    ptc.add_argument("--dr", choices=["none", "uniform", "curriculum"], default=None, help="default curriculum")
    ptc.add_argument("--threshold", type=float, default=None, help="training moving-average return to record")
    ptc.add_argument("--eval-every", type=int, default=20_000, help="steps between periodic evaluations (0 = off)")
    ptc.add_argument("--checkpoint-every", type=int, default=None)
    ptc.add_argument("--tensorboard", action="store_true", default=None)
    ptc.add_argument("--env", default=None, help="JSON object of ContactPathConfig overrides")
    ptc.add_argument("--set", default=None, help="JSON object of further TrainConfig fields")
    ptc.add_argument("--out", default=None, help="run folder (default: out/train_contact/TASK-ALGO-sSEED)")
    ptc.add_argument("--no-resume", action="store_true")
    ptc.add_argument("--no-progress", action="store_true")
    ptc.set_defaults(func=_cmd_train_contact)

    pev = sub.add_parser("evaluate", help="evaluate controllers", description="Evaluation reports.")
    esub = pev.add_subparsers(dest="evaluate")
    pevs = esub.add_parser("vs", help="trained policies vs IBVS/PBVS/HDVS on the same starts (Table 3.2)",
                           description="Writes DIR/evaluation.json, DIR/report.md and DIR/report.html (--protocol table32: "
                                       "DIR/table32.json and its report). Exit 0 (table32: when the target is "
                                       "met), 1 when table32's target is missed, 2 on bad input.")
    pevs.add_argument("runs", nargs="*", help="training run folders")
    pevs.add_argument("--episodes", type=int, default=20)
    pevs.add_argument("--first-seed", type=int, default=100_000)
    pevs.add_argument("--env", default=None, help="JSON VisualServoConfig overrides for the experts")
    pevs.add_argument("--no-experts", action="store_true")
    pevs.add_argument("--protocol", choices=["starts", "table32"], default="starts", help=(
        "starts: --episodes seeded starts (default); table32: the thesis' protocol — --starts random start poses "
        "with all four features visible × --trials trials, runs grouped by configuration over their training "
        "seeds, each deployed as given by --deploy; writes DIR/table32.json and DIR/report.{md,html}; exit 1 when "
        "no group meets the target (≥ 10 %% more reward than the best expert in ≥ 4 seeds, no failure)"))
    pevs.add_argument("--starts", type=int, default=10, help="table32: start poses (default 10)")
    pevs.add_argument("--trials", type=int, default=5, help="table32: trials per start (default 5)")
    pevs.add_argument("--protocol-seed", type=int, default=0, help="table32: seed of the starts and trials")
    pevs.add_argument("--deploy", nargs="+", choices=["bounded", "free"], default=None,
                      help="deployment modes of every run (table32 default: both; starts default: the run's own)")
    pevs.add_argument("--quiet", action="store_true", help="table32: no per-method progress lines")
    pevs.add_argument("--out", default="out/evaluate_vs", help="output folder (default: out/evaluate_vs)")
    pevs.set_defaults(func=_cmd_evaluate_vs)

    psw = sub.add_parser("sweep", help="grids of training runs", description="Variant × seed grids with one report.")
    swsub = psw.add_subparsers(dest="sweep")
    _add_sweep_contact(swsub)
    psv = swsub.add_parser("vs", help="AORLD variants × seeds, steps-to-threshold (thesis ch. 3 headline)",
                           description="Writes DIR/sweep.json, DIR/report.md, DIR/report.html and DIR/runs/*. Exit 0 when "
                                       "every run finished, 2 on bad input.")
    psv.add_argument("--variants", nargs="+", default=None, help="default: none cl hl hf hp residual")
    psv.add_argument("--seeds", type=int, nargs="+", default=None, help="default: 0 1 2 3 4")
    psv.add_argument("--algo", choices=["td3", "ddpg"], default=None)
    psv.add_argument("--steps", type=int, default=None, help="environment steps per run (default 30000)")
    psv.add_argument("--preset", choices=["fast", "thesis"], default=None)
    psv.add_argument("--threshold", type=float, default=None,
                     help="default: the best expert's mean return on the runs' periodic-evaluation starts")
    psv.add_argument("--eval-episodes", type=int, default=None, help="evaluation starts (default 20)")
    psv.add_argument("--backend", choices=["sequential", "processes", "ray"], default=None,
                     help="sequential (default), processes (local pool) or ray")
    psv.add_argument("--workers", type=count_arg, default=None, help="parallel runs for processes/local ray (default 2)")
    psv.add_argument("--ray-address", default=None, help="existing Ray cluster (implies --backend ray)")
    psv.add_argument("--env", default=None, help="JSON VisualServoConfig overrides")
    psv.add_argument("--set", default=None, help="JSON TrainConfig fields for every run")
    psv.add_argument("--configs", default=None, help="JSON object of named configurations usable in --variants, e.g. "
                     "'{\"hp-boost3\": {\"variant\": \"hp\", \"relax\": \"boost\", \"relax_max\": 3}}'")
    psv.add_argument("--out", default="out/sweep_vs", help="output folder (default: out/sweep_vs)")
    psv.add_argument("--no-progress", action="store_true")
    psv.add_argument("--report-only", action="store_true",
                     help="re-read the run folders of DIR (e.g. after extending runs) and rewrite sweep.json and the report")
    psv.set_defaults(func=_cmd_sweep_vs)
