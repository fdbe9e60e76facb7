"""Markdown/HTML reports of AORLD sweeps and evaluations (with figures)."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np

from visuomotor.reporting import Bullets, Heading, Image, Para, Table, render_html, render_markdown
from visuomotor.io import write_text_atomic

COLORS = {"none": "#444444", "cl": "#1f77b4", "hl": "#d62728", "hf": "#2ca02c", "hp": "#9467bd",
          "filter": "#8c564b", "residual": "#ff7f0e", "ibvs": "#17becf", "pbvs": "#bcbd22", "hdvs": "#e377c2"}
NAMES = {"none": "TD3", "cl": "AORLD-CL", "hl": "AORLD-HL", "hf": "AORLD-HF", "hp": "AORLD-HP",
         "filter": "AORLD case-1 filter", "residual": "residual TD3 on HDVS", "ibvs": "IBVS", "pbvs": "PBVS",
         "hdvs": "HDVS"}
TABLE_METRICS = [("return", "avg. reward", ".1f"), ("rmse_2d_px", "2-D RMSE (px)", ".2f"),
                 ("error_range_px", "error range (px)", ".1f"), ("position_rmse_m", "pos. RMSE (m)", ".3f"),
                 ("orientation_rmse_rad", "orient. RMSE (rad)", ".3f"), ("final_position_error_m", "final dist. (m)", ".4f"),
                 ("manipulability_mean", "manip. mean", ".4f"), ("manipulability_min", "manip. min", ".4f"),
                 ("manipulability_max", "manip. max", ".4f"), ("iterations", "iterations (<2 px)", ".0f")]


def _fmt(v: Any, spec: str) -> str:
    return "—" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, spec)


def metrics_table(summaries: dict[str, dict[str, Any]], caption: str) -> Table:
    rows = []
    for name, s in summaries.items():
        row = [NAMES.get(name, name), f"{s['episodes'] - s['failures']}/{s['episodes']}", f"{s['converged']}/{s['episodes']}"]
        row += [_fmt(s[k]["mean"], spec) for k, _, spec in TABLE_METRICS]
        rows.append(row)
    return Table(["method", "no failure", "converged"] + [c for _, c, _ in TABLE_METRICS], rows, caption)


def _moving(r: np.ndarray, w: int) -> np.ndarray:
    c = np.cumsum(np.insert(r, 0, 0.0))
    out = np.empty_like(r)
    for i in range(len(r)):
        j = max(0, i - w + 1)
        out[i] = (c[i + 1] - c[j]) / (i + 1 - j)
    return out


def _curves(out: Path, data: dict[str, Any]) -> dict[str, list[tuple[np.ndarray, np.ndarray]]]:
    from visuomotor.rl.train import read_monitor

    curves: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    w = data["config"]["window"]
    for name, res in data["runs"].items():
        eps = read_monitor(out / "runs" / name / "monitor.csv")
        if not eps:
            continue
        steps = np.array([e["steps"] for e in eps])
        r = np.array([e["r"] for e in eps])
        curves.setdefault(res.get("label", res["summary"]["variant"]), []).append((steps, _moving(r, w)))
    return curves


def write_sweep_report(data: dict[str, Any], out: str | Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    cfg, agg = data["config"], data["aggregate"]
    thr, thr_eval = agg["threshold_train"], agg["threshold_eval"]
    budget = max(max(d["budget_steps"]) for d in agg["variants"].values())
    curves = _curves(out, data)
    # training curves
    fig, ax = plt.subplots(figsize=(8, 4.5))
    grid = np.linspace(0, budget, 200)
    for v, cs in curves.items():
        ys = []
        for steps, ma in cs:
            y = np.interp(grid, steps, ma, left=np.nan, right=ma[-1])
            y[grid < steps[0]] = np.nan
            ys.append(y)
        Y = np.array(ys)
        with warnings.catch_warnings():  # grid points before any seed's first episode are all-NaN: left blank
            warnings.simplefilter("ignore", RuntimeWarning)
            med, lo_y, hi_y = np.nanmedian(Y, axis=0), np.nanmin(Y, axis=0), np.nanmax(Y, axis=0)
        ax.plot(grid, med, color=COLORS.get(v), label=f"{NAMES.get(v, v)} (median of {len(cs)})")
        ax.fill_between(grid, lo_y, hi_y, color=COLORS.get(v), alpha=0.12)
    ax.axhline(thr, color="k", ls="--", lw=1, label=f"threshold {thr:.0f} (best expert)")
    ax.set_xlabel("environment steps")
    ax.set_ylabel(f"moving-average episode return ({cfg['window']} episodes)")
    lo = min([thr] + [float(np.nanpercentile(np.concatenate([c[1] for c in cs]), 5)) for cs in curves.values()] or [thr])
    ax.set_ylim(lo - 0.05 * abs(lo), max(0.0, thr + 0.3 * abs(thr)))
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(fig_dir / "training_curves.png", dpi=110)
    plt.close(fig)
    # periodic deterministic evaluation
    from visuomotor.rl.train import read_evaluations

    fig, ax = plt.subplots(figsize=(8, 4.5))
    drawn = False
    for v in cfg["variants"]:
        ys = []
        for name, res in data["runs"].items():
            if res["summary"]["variant"] != v:
                continue
            rows = read_evaluations(out / "runs" / name / "evaluations.csv")
            if rows:
                ys.append(np.interp(grid, [r["timesteps"] for r in rows], [r["mean_return"] for r in rows]))
        if ys:
            Y = np.array(ys)
            ax.plot(grid, np.median(Y, axis=0), color=COLORS.get(v), label=f"{NAMES.get(v, v)} (median of {len(ys)})")
            ax.fill_between(grid, Y.min(axis=0), Y.max(axis=0), color=COLORS.get(v), alpha=0.12)
            drawn = True
    for k, r in data.get("expert_threshold_returns", {}).items():
        ax.axhline(r, color=COLORS.get(k), ls=":", lw=1, label=f"{NAMES.get(k, k)} (same starts)")
    ax.axhline(thr_eval, color="k", ls="--", lw=1, label=f"threshold {thr_eval:.0f}")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("deterministic evaluation return")
    ax.set_ylim(min(thr_eval * 4, thr_eval - 500) if thr_eval < 0 else None, max(0.0, thr_eval + 0.5 * abs(thr_eval)))
    ax.grid(alpha=0.3)
    if drawn:
        ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(fig_dir / "eval_curves.png", dpi=110)
    plt.close(fig)
    # steps to threshold (both definitions)
    fig, axes = plt.subplots(1, 2, figsize=(12, 3.6), sharey=True)
    for ax, kind, title in zip(axes, ("train", "eval"), ("training moving average (headline)", "periodic evaluation")):
        for i, v in enumerate(cfg["variants"]):
            d = agg["variants"][v]
            s_ = np.array(d[kind]["steps"], dtype=float)
            hit = np.isfinite(s_)
            x = np.full(s_.shape, i) + np.linspace(-0.15, 0.15, max(len(s_), 1))[: len(s_)]
            ax.scatter(x[hit], s_[hit], color=COLORS.get(v), zorder=3)
            ax.scatter(x[~hit], np.array(d["budget_steps"])[~hit], marker="^", facecolors="none",
                       edgecolors=COLORS.get(v), zorder=3)
            m = d[kind]["median_steps"]
            if m is not None and np.isfinite(m):
                ax.hlines(m, i - 0.3, i + 0.3, color="k")
        ax.set_xticks(range(len(cfg["variants"])), [NAMES.get(v, v) for v in cfg["variants"]], rotation=20, fontsize=8)
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    axes[0].set_ylabel("steps to threshold (△ = not reached; at the run's budget)")
    fig.tight_layout()
    fig.savefig(fig_dir / "steps_to_threshold.png", dpi=110)
    plt.close(fig)
    # evaluation comparison
    eval_sum = {**data["experts"]}
    for v in cfg["variants"]:
        runs = [r for r in data["runs"].values() if r["summary"]["variant"] == v]
        if runs:
            eval_sum[v] = _pool([r["eval"] for r in runs])
    fig, axes = plt.subplots(1, 4, figsize=(13, 3.4))
    names = list(eval_sum)
    for ax, (k, title) in zip(axes, [("return", "average reward"), ("rmse_2d_px", "2-D RMSE (px)"),
                                     ("manipulability_mean", "mean manipulability"), ("position_rmse_m", "position RMSE (m)")]):
        vals = [eval_sum[n][k]["mean"] or 0.0 for n in names]
        ax.bar(range(len(names)), vals, color=[COLORS.get(n, "#999") for n in names])
        ax.set_xticks(range(len(names)), [NAMES.get(n, n) for n in names], rotation=60, fontsize=7)
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(fig_dir / "evaluation.png", dpi=110)
    plt.close(fig)

    def _med(st: dict[str, Any]) -> tuple[str, str]:
        m, (lo_ci, hi_ci) = st["median_steps"], st["ci95"]
        med = "not reached" if m is None or not np.isfinite(m) else f"{m:.0f}"
        if lo_ci is None:
            return med, "—"
        f = lambda x: f"{x:.0f}" if np.isfinite(x) else "∞"  # noqa: E731
        return med, f"[{f(lo_ci)}, {f(hi_ci)}]"

    rows = []
    for v in cfg["variants"]:
        d = agg["variants"][v]
        mt, ct = _med(d["train"])
        me, ce = _med(d["eval"])
        budgets = sorted(set(d["budget_steps"]))
        rows.append([NAMES.get(v, v), "/".join(map(str, budgets)), f"{d['train']['reached']}/{d['runs']}", mt, ct,
                     f"{d['eval']['reached']}/{d['runs']}", me, ce, _fmt(d["eval_return_mean"], ".1f"),
                     "yes" if d.get("beats_hdvs_on_eval") else "no", str(d["eval_failures"]), _fmt(d["wall_s_mean"], ".0f")])
    hp = data["runs"][next(iter(data["runs"]))]["summary"]["hyperparameters"] if data["runs"] else {}
    blocks = [
        Heading("AORLD sweep: expert-bounded TD3 on VisualServo-v0", 1),
        Para(f"{len(cfg['variants'])} variants × {len(cfg['seeds'])} seeds, {cfg['total_timesteps']} environment steps "
             f"each (budgets per variant in the table), algorithm {cfg['algo'].upper()}, preset `{cfg['preset']}`; final "
             f"evaluation on {len(cfg['eval_seeds'])} fixed starts. **Headline threshold** {thr:.1f} = the best expert's "
             f"({agg['best_expert'].upper()}) mean return on those starts; a run reaches it when the moving average of "
             f"{cfg['window']} training-episode returns first does (exploration noise included). **Stricter check**: the "
             f"periodic deterministic evaluation (every {cfg['train'].get('eval_every', 2000)} steps on "
             f"{len(data.get('periodic_eval_seeds', []))} fixed starts) first reaching {thr_eval:.1f}, the best expert on "
             f"those starts ({', '.join(f'{k.upper()} {v:.1f}' for k, v in data.get('expert_threshold_returns', {}).items())}). "
             f"Runs that never reach a threshold count as +∞ (medians and bootstrap 95 % intervals over seeds). "
             f"Sweep wall time {data['wall_s']:.0f} s with backend `{cfg['backend']}` (2 runs at a time)."),
        Heading("Headline: steps to threshold"),
        Table(["variant", "budget", "reached (train)", "median", "95 % CI", "reached (eval)", "median", "95 % CI",
               "final eval. avg. reward", "beats HDVS", "eval. failures", "wall s/run"], rows),
        Para(agg.get("train_reduction_note", ""), "note"),
        Para("Stricter check: " + agg.get("eval_reduction_note", ""), "note"),
        Image("figures/steps_to_threshold.png", "Steps to threshold per seed; △ = not reached within the budget."),
        Heading("Learning curves"),
        Image("figures/eval_curves.png", "Periodic deterministic evaluation (deployed action rule, no exploration "
              "noise) on fixed starts; the experts' returns on the same starts are dotted. Median over seeds, band = "
              "min–max."),
        Image("figures/training_curves.png", "Moving-average training return (exploration noise included; median over "
              "seeds, band = min–max)."),
        Heading("Evaluation against the experts (Table 3.2, Figs. 3.13–3.15)"),
        metrics_table(eval_sum, "Means over the evaluation starts (trained variants: pooled over seeds)."),
        Image("figures/evaluation.png", ""),
        Heading("Settings (identical for every variant)"),
        Bullets([f"`{k}` = {v}" for k, v in hp.items()] + [f"env overrides: {cfg['env'] or 'none'}",
                                                          f"extra train settings: {cfg['train'] or 'none'}"]),
    ]
    write_text_atomic(out / "report.md", render_markdown(blocks))
    write_text_atomic(out / "report.html", render_html(blocks, "AORLD sweep"))


def _pool(evals: list[dict[str, Any]]) -> dict[str, Any]:
    """Pool per-run evaluation summaries (means weighted by their counts)."""
    out: dict[str, Any] = {"episodes": sum(e["episodes"] for e in evals), "failures": sum(e["failures"] for e in evals),
                           "converged": sum(e["converged"] for e in evals)}
    for k in evals[0]:
        if isinstance(evals[0][k], dict) and "mean" in evals[0][k]:
            num = sum((e[k]["mean"] or 0.0) * e[k]["n"] for e in evals)
            n = sum(e[k]["n"] for e in evals)
            out[k] = {"mean": num / n if n else None, "n": n}
    return out


def write_eval_report(results: dict[str, Any], out: str | Path, title: str = "Visual-servoing evaluation",
                      runs: dict[str, str | Path] | None = None, window: int = 20) -> None:
    """Table 3.2-style metrics of every method, the first start's error/manipulability traces and, for trained
    runs (``runs``: name → run folder), their training curves (Fig. 3.8/3.12 style)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    summaries = {k: v["summary"] for k, v in results.items()}
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
    for name, res in results.items():
        tr = res["episodes"][0].get("trace")
        if tr:
            axes[0].semilogy(np.maximum(tr["rms_px"], 1e-3), label=NAMES.get(name, name), color=COLORS.get(name))
            axes[1].plot(tr["manipulability"], color=COLORS.get(name))
    axes[0].set_xlabel("step")
    axes[0].set_ylabel("RMS corner error (px)")
    axes[0].legend(fontsize=7)
    axes[1].set_xlabel("step")
    axes[1].set_ylabel("manipulability")
    for a in axes:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "figures" / "first_start.png", dpi=110)
    plt.close(fig)
    n = next(iter(summaries.values()))["episodes"]
    blocks = [Heading(title, 1), Para(f"{n} evaluation starts, identical for every method."),
              metrics_table(summaries, "Means over the starts."),
              Image("figures/first_start.png", "First start: image error and manipulability (cf. Figs. 3.9, 3.11).")]
    if runs:
        from visuomotor.rl.train import read_monitor

        fig, ax = plt.subplots(figsize=(8, 4))
        drawn = False
        for name, folder in runs.items():
            eps = read_monitor(Path(folder) / "monitor.csv")
            if eps:
                ax.plot([e["steps"] for e in eps], _moving(np.array([e["r"] for e in eps]), window), label=name)
                drawn = True
        best = max(summaries[k]["return"]["mean"] for k in summaries if k in NAMES and k in ("ibvs", "pbvs", "hdvs")) \
            if any(k in summaries for k in ("ibvs", "pbvs", "hdvs")) else None
        if best is not None:
            ax.axhline(best, color="k", ls="--", lw=1, label="best expert (evaluation)")
        ax.set_xlabel("environment steps")
        ax.set_ylabel(f"moving-average return ({window} episodes)")
        ax.grid(alpha=0.3)
        if drawn:
            ax.legend(fontsize=7)
            fig.tight_layout()
            fig.savefig(out / "figures" / "training_curves.png", dpi=110)
            blocks += [Heading("Training curves"), Image("figures/training_curves.png", "")]
        plt.close(fig)
    write_text_atomic(out / "report.md", render_markdown(blocks))
    write_text_atomic(out / "report.html", render_html(blocks, title))


def write_table32_report(res: dict[str, Any], out: str | Path) -> None:
    """Report of :func:`visuomotor.rl.table32.evaluate_protocol`: our Table 3.2 beside the thesis', the average
    reward with its intervals and the improvement over the best expert per training seed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from visuomotor.rl.table32 import THESIS_TABLE32

    out = Path(out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    cfg = res["config"]
    best = res["best_expert"]
    rows_src = [(NAMES.get(k, k.upper()), v["summary"], v["summary"]["return"]) for k, v in res["experts"].items()]
    rows_src += [(k, v["summary"], v["summary"]["return_seed_mean"]) for k, v in res["groups"].items()]

    def row(name: str, s: dict[str, Any], ret: float, ci: list[Any]) -> list[str]:
        ci_txt = f" [{ci[0]:.1f}, {ci[1]:.1f}]" if ci and ci[0] is not None else ""
        f = s["failures"]
        return [name, f"{ret:.1f}{ci_txt}", f"{(ret - best['return']) / abs(best['return']):+.1%}",
                f"{f['k']}/{f['n']}", _fmt(s["rmse_2d_norm"], ".4f"),
                f"[{_fmt(s['error_min_norm'], '.2f')}, {_fmt(s['error_max_norm'], '.2f')}]",
                _fmt(s["position_rmse_m"], ".3f"), _fmt(s["orientation_rmse_deg"], ".2f"), _fmt(s["camera_path_m"], ".3f"),
                _fmt(s["manipulability_mean"], ".4f"),
                f"[{_fmt(s['manipulability_min'], '.3f')}, {_fmt(s['manipulability_max'], '.3f')}]",
                _fmt(s["iterations"], ".0f")]

    header = ["method", "avg. reward [95 % CI]", "vs best expert", "failures", "RMSE 2-D (norm.)", "feature error range",
              "RMSE pos. (m)", "RMSE orient. (°)", "camera path (m)", "manip. mean", "manip. min/max (mean)",
              "iterations (< 2 px)"]
    ours = [row(n, s, r, s.get("return_ci95", [None, None])) for n, s, r in rows_src]
    ref = THESIS_TABLE32["HDVS"]["return"]
    thesis = [[k, f"{v['return']:.2f}", f"{(v['return'] - ref) / abs(ref):+.1%} vs HDVS", "—", f"{v['rmse_2d_norm']:.4f}",
               f"[{v['error_range'][0]:.2f}, {v['error_range'][1]:.2f}]", f"{v['position_rmse_m']:.3f}",
               f"{v['orientation_rmse_deg']:.2f}", f"{v['camera_path_m']:.3f}", f"{v['manipulability_mean']:.4f}",
               f"[{v['manipulability_range'][0]:.3f}, {v['manipulability_range'][1]:.3f}]", str(v["iterations"])]
              for k, v in THESIS_TABLE32.items()]
    # figure 1: average reward with intervals
    fig, ax = plt.subplots(figsize=(9, 0.45 * len(rows_src) + 1.2))
    ys = np.arange(len(rows_src))[::-1]
    for y, (name, s, r) in zip(ys, rows_src):
        ci = s.get("return_ci95") or [None, None]
        err = None if ci[0] is None else [[r - ci[0]], [ci[1] - r]]
        ax.barh(y, r, color="#9467bd" if name not in ("IBVS", "PBVS", "HDVS") else "#17becf", xerr=err, capsize=3)
    ax.axvline(best["return"], color="k", lw=1, ls="--", label=f"best expert ({NAMES.get(best['name'], best['name'])})")
    ax.axvline(best["return"] + cfg["target_improvement"] * abs(best["return"]), color="g", lw=1, ls=":",
               label=f"target (+{cfg['target_improvement']:.0%})")
    ax.set_yticks(ys, [n for n, _, _ in rows_src], fontsize=7)
    ax.set_xlabel("average reward (mean episode return)")
    ax.legend(fontsize=7, loc="lower left")
    ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    fig.savefig(out / "figures" / "average_reward.png", dpi=110)
    plt.close(fig)
    # figure 2: improvement per seed
    blocks: list[Any] = []
    if res["groups"]:
        fig, ax = plt.subplots(figsize=(9, 0.45 * len(res["groups"]) + 1.2))
        labels = list(res["groups"])
        for y, k in zip(np.arange(len(labels))[::-1], labels):
            imp = list(res["groups"][k]["summary"]["improvement_per_seed"].values())
            ax.scatter(np.array(imp) * 100, np.full(len(imp), y), color="#9467bd")
        ax.axvline(cfg["target_improvement"] * 100, color="g", ls=":", lw=1)
        ax.axvline(0, color="k", ls="--", lw=1)
        ax.set_yticks(np.arange(len(labels))[::-1], labels, fontsize=7)
        ax.set_xlabel("improvement over the best expert per training seed (%)")
        ax.grid(alpha=0.3, axis="x")
        fig.tight_layout()
        fig.savefig(out / "figures" / "improvement_per_seed.png", dpi=110)
        plt.close(fig)
    v = res["verdict"]
    met = v["groups_meeting_target"]
    verdict = (f"Target (≥ {cfg['target_improvement']:.0%} more average reward than the best expert in ≥ {cfg['min_seeds']} "
               f"seeds, no failure): **{'met' if met else 'missed'}**"
               + (f" by {', '.join(met)}." if met else "."))
    if res["groups"]:
        g = res["groups"][v["best_group"]]["summary"]
        verdict += (f" Best group: {v['best_group']}, {g['return_seed_mean']:.1f} ({g['improvement']:+.1%}), "
                    f"{g['seeds_meeting']}/{g['seeds']} seeds at the target, {g['failures']['k']} failures.")
    seed_rows = []
    for k, grp in res["groups"].items():
        for sd, rec in grp["seeds"].items():
            s = rec["summary"]
            seed_rows.append([k, sd, f"{s['return']:.1f}", f"{s['improvement']:+.1%}", f"{s['failures']['k']}/{s['failures']['n']}",
                              ", ".join(f"{c} {n}" for c, n in s["failure_causes"].items()) or "—"])
    blocks += [Heading("Thesis Table 3.2 protocol", 1),
               Para(f"{cfg['starts']} random start poses with all four features visible × {cfg['trials']} trials "
                    f"(miscalibration and pixel noise redrawn per trial, identical for every method); protocol seed "
                    f"{cfg['seed']}. Expert intervals: bootstrap over the {cfg['starts'] * cfg['trials']} episodes; "
                    "trained groups: the mean over training seeds with a bootstrap interval over seeds. "
                    "[bounded] = the action rule the run trained under, [free] = the actor's own action."),
               Para(verdict),
               Table(header, ours, "Ours (means over the episodes; a group pools its seeds)."),
               Table(header, thesis, "Thesis Table 3.2 as printed (50 trials; its reward scale is its own)."),
               Image("figures/average_reward.png", "Average reward with 95 % intervals.")]
    if res["groups"]:
        blocks += [Image("figures/improvement_per_seed.png", "Improvement over the best expert, one dot per seed."),
                   Table(["group", "seed", "avg. reward", "vs best expert", "failures", "causes"], seed_rows,
                         "Per training seed.")]
    write_text_atomic(out / "report.md", render_markdown(blocks))
    write_text_atomic(out / "report.html", render_html(blocks, "Table 3.2 protocol"))
