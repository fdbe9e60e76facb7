r"""Report of ``visuomotor bench contact``: ``DIR/report.md`` + ``DIR/report.html`` + ``DIR/figures/*.png``.

Built from ``results.json``, the saved traces and the training runs' monitor files; a stage that has not run only
drops its section. Thesis values are printed next to ours; no target is claimed that the numbers do not meet.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from visuomotor.reporting import Bullets, Cell, Heading, Image, Para, Table, fmt, render_html, render_markdown
from visuomotor.io import write_text_atomic

COLORS = {"rl": "tab:green", "lbmpc": "tab:purple", "fdm_h": "tab:red", "fdm_l": "tab:orange", "hybrid": "tab:blue",
          "admittance": "tab:gray"}


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _moving(r: np.ndarray, w: int) -> np.ndarray:
    c = np.cumsum(np.insert(r, 0, 0.0))
    out = np.empty(len(r))
    for i in range(len(r)):
        lo = max(0, i + 1 - w)
        out[i] = (c[i + 1] - c[lo]) / (i + 1 - lo)
    return out


def _save(fig: Any, out: Path, name: str) -> str:
    (out / "figures").mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out / "figures" / name, dpi=110)
    _plt().close(fig)
    return f"figures/{name}"


def _section_cases(out: Path, res: dict[str, Any]) -> list[Any]:
    from visuomotor.bench.contact_records import METHOD_NAMES, THESIS_RMSE_MM, THESIS_TIME_S, load_trace

    cases = res.get("cases")
    if not cases:
        return []
    names = list(cases)
    methods = [m for m in METHOD_NAMES if any(m in cases[c]["methods"] for c in names)]
    blocks: list[Any] = [Heading("Case 1: path following on a planar workpiece (Table 4.3, Figs. 4.4–4.7)"),
                         Para("Tracking error = distance of the TCP to the true surface-path point. 'from contact' "
                              "is the RMSE from the first contact on (the path-following phase); 'episode' includes "
                              "the approach from 5 mm above the surface. Cases 3 and 4 have frictions outside the "
                              "0.1–1.2 training range (deviation A12).")]
    rows = []
    for m in methods:
        row: list[Any] = [METHOD_NAMES[m]]
        for i, c in enumerate(names):
            r = cases[c]["methods"].get(m)
            if r is None:
                row += ["—", "—"]
                continue
            row.append(f"{fmt(r['rmse_tracking_mm'], '.3f')} / {fmt(r['rmse_mm'], '.2f')}")
            row.append(fmt(r["completion_s"], ".1f") if r["completion_s"] is not None else Cell("not reached", "bad"))
        rows.append(row)
    cols = ["method"]
    for c in names:
        tag = "" if cases[c]["in_distribution"] else " (OOD μ)"
        cols += [f"{c}{tag}: RMSE mm (from contact / episode)", f"{c}: time s"]
    blocks.append(Table(cols, rows, "Stiffness/friction: " + "; ".join(
        f"{c} k = {cases[c]['stiffness']:.3g} N/m, μ = {cases[c]['friction']:.3g}" for c in names)))
    th_rows = [[METHOD_NAMES[m]] + [f"{v:.2f} / {t} s" for v, t in zip(THESIS_RMSE_MM[m], THESIS_TIME_S[m])]
               for m in THESIS_RMSE_MM]
    blocks.append(Table(["thesis"] + names, th_rows, "Thesis Table 4.3 results (RMSE mm / completion time)."))
    force_rows = [[METHOD_NAMES[m]] + [
        (f"{fmt(cases[c]['methods'][m]['mean_force_n'], '.1f')} / {fmt(cases[c]['methods'][m]['max_force_n'], '.1f')}"
         f" ({cases[c]['methods'][m]['safety_steps']})") if m in cases[c]["methods"] else "—" for c in names]
        for m in methods]
    blocks.append(Table(["method"] + names, force_rows,
                        "Contact force mean / max (N) from the first contact, and steps where the safety layer acted."))
    peak = max(m["max_force_n"] for c in names for m in cases[c]["methods"].values())
    blocks.append(Para(f"Largest force in any case-study episode: {peak:.1f} N (safety limit 200 N).",
                       "good" if peak <= 200.0 + 1e-9 else "warn"))
    rl = [cases[c]["methods"].get("rl", {}).get("rmse_tracking_mm") for c in names]
    if all(v is not None for v in rl):
        ratios = []
        for m in ("lbmpc", "fdm_h", "fdm_l"):
            vals = [cases[c]["methods"].get(m, {}).get("rmse_tracking_mm") for c in names]
            if all(v is not None for v in vals):
                ratios.append(f"{METHOD_NAMES[m]}: {min(v / max(r, 1e-9) for v, r in zip(vals, rl)):.1f}–"
                              f"{max(v / max(r, 1e-9) for v, r in zip(vals, rl)):.1f}× the RL error")
        ok = max(rl) <= 1.0
        blocks.append(Para(f"RL RMSE from contact {min(rl):.3f}–{max(rl):.3f} mm over the four cases "
                           f"({'meets' if ok else 'misses'} the ≤ 1 mm goal). " + "; ".join(ratios) + ".",
                           "good" if ok else "warn"))
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    fig3 = plt.figure(figsize=(11, 8))
    for k, c in enumerate(names):
        ax = axes.flat[k]
        ax3 = fig3.add_subplot(2, 2, k + 1, projection="3d")
        for m in methods:
            tr = load_trace(out / "traces" / f"{c}_{m}.npz")
            if tr is None:
                continue
            t = np.arange(len(tr["tracking_error"])) * 0.02
            ax.semilogy(t, np.maximum(1e3 * tr["tracking_error"], 1e-4), color=COLORS[m], label=METHOD_NAMES[m], lw=1)
            P = tr["tcp"]
            ax3.plot(P[:, 0], P[:, 1], P[:, 2], color=COLORS[m], lw=1)
        ax.set_title(f"{c}: k = {cases[c]['stiffness']:.3g} N/m, μ = {cases[c]['friction']:.3g}", fontsize=9)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("‖error‖ (mm)")
        ax.grid(alpha=0.3)
        ax3.set_title(c, fontsize=9)
        ax3.set_xlabel("x (m)")
        ax3.set_ylabel("y (m)")
        ax3.set_zlabel("z (m)")
    axes.flat[0].legend(fontsize=7)
    blocks.append(Image(_save(fig, out, "cases_error.png"), "Error magnitude over time (cf. Figs. 4.4a–4.7a)."))
    blocks.append(Image(_save(fig3, out, "cases_paths.png"), "3-D TCP paths (cf. Figs. 4.4b–4.7b)."))
    return blocks


def _section_training(out: Path, res: dict[str, Any]) -> list[Any]:
    from visuomotor.rl.train import read_monitor

    tr = res.get("training")
    if not tr:
        return []
    plt = _plt()
    blocks: list[Any] = [Heading("Training (Figs. 4.3, 4.8) and its cost")]
    rows = []
    for name, s in tr.items():
        rows.append([name, str(s["episodes"]), str(s["timesteps"]), fmt(s["wall_s_this_session"] / 60, ".1f"),
                     fmt(s["final_moving_average"], ".1f")])
    blocks.append(Table(["run", "episodes", "steps", "wall (min, last session)", "final 20-episode average"], rows,
                        "A run resumed after an interruption shows the wall time of its last session only. "
                        "Hyper-parameters: preset " + str(res["config"]["preset"]) + ", reward preset "
                        + str(res["config"]["reward"]) + ". Thesis: 3000 episodes in 4.05e5 s (case 1), "
                        "2000 in 2.81e5 s (case 2)."))
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    for ax, name in zip(axes, ("rl_planar", "rl_heightmap")):
        eps = read_monitor(out / "runs" / name / "monitor.csv")
        if eps:
            r = np.array([e["r"] for e in eps])
            ax.plot(r, color="tab:blue", alpha=0.25, lw=0.6, label="episode")
            ax.plot(_moving(r, 20), color="tab:blue", label="20-episode average")
        ax.set_title(name)
        ax.set_xlabel("episode")
        ax.set_ylabel("return")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    blocks.append(Image(_save(fig, out, "training_curves.png"), "Training returns."))
    return blocks


def _section_heightmaps(out: Path, res: dict[str, Any]) -> list[Any]:
    from visuomotor.bench.contact_records import METHOD_NAMES, load_trace

    hm = res.get("heightmaps")
    if not hm:
        return []
    methods = sorted({m for v in hm.values() for m in v})
    rows = [[METHOD_NAMES.get(m, m)] + [
        f"{fmt(hm[i][m]['rmse_tracking_mm'], '.2f')} mm, max {fmt(hm[i][m]['max_force_n'], '.0f')} N"
        + ("" if hm[i][m]["success"] else " (not finished)") if m in hm[i] else "—" for i in hm] for m in methods]
    blocks: list[Any] = [Heading("Case 2: unknown heightmap surfaces (Fig. 4.9)"),
                         Table(["method"] + [f"heightmap {i}" for i in hm], rows, "RMSE from the first contact.")]
    plt = _plt()
    fig = plt.figure(figsize=(4 * len(hm), 3.8))
    for k, i in enumerate(hm):
        ax = fig.add_subplot(1, len(hm), k + 1, projection="3d")
        s = load_trace(out / "traces" / f"heightmap{i}_surface.npz")
        if s is not None:
            H = s["heights"]
            res_, (x0, y0) = float(s["resolution"]), s["origin"]
            xs, ys = x0 + res_ * np.arange(H.shape[1]), y0 + res_ * np.arange(H.shape[0])
            X, Y = np.meshgrid(xs, ys)
            sel = (np.abs(X - 0.41) < 0.06)
            Z = np.where(sel, H, np.nan)
            ax.plot_surface(X, Y, Z, cmap="viridis", alpha=0.5, linewidth=0)
        for m in methods:
            tr = load_trace(out / "traces" / f"heightmap{i}_{m}.npz")
            if tr is not None:
                P = tr["tcp"]
                ax.plot(P[:, 0], P[:, 1], P[:, 2] + 0.001, color=COLORS.get(m, "k"), lw=1.2, label=METHOD_NAMES.get(m, m))
        ax.set_title(f"heightmap {i}", fontsize=9)
    fig.axes[0].legend(fontsize=7)
    blocks.append(Image(_save(fig, out, "heightmap_paths.png"), "TCP paths on generated heightmaps (cf. Fig. 4.9)."))
    return blocks


def _num_or_none(x: Any) -> float | None:
    try:
        f = float(x)
    except (TypeError, ValueError):
        return None
    return f if np.isfinite(f) else None


def _section_workspace(out: Path, res: dict[str, Any]) -> list[Any]:
    from visuomotor.bench.contact_records import BOUNDED, THESIS_TABLE_4_6
    from visuomotor.rl.train import read_monitor

    demo = res.get("demonstrations")
    if not demo:
        return []
    v = demo["volumes"]
    blocks: list[Any] = [Heading("Case 3: demonstration-bounded workspaces (Figs. 4.10–4.12, Table 4.6)"),
                         Para(f"{demo['episodes']} human-like demonstrations (reaction delay 2–8 steps, under-damped "
                              f"hand response, command noise) on random heightmaps with random k and μ, "
                              f"{demo['points']} TCP points, stored in {demo['file']} (HDF5, "
                              "visuomotor.contact.demonstrations).")]
    rows = [["convex hull", fmt(v["hull"]["volume_m3"], ".3e"), "1.00", "—", "0.0016"]]
    for conv in ("matlab", "thesis"):
        for s, th in ((0.4, "0.0011"), (0.1, "0.00062")):
            r = v[f"{conv}_s{s}"]
            rows.append([f"boundary s = {s} ({conv} convention)", fmt(r["volume_m3"], ".3e"), fmt(r["ratio"], ".2f"),
                         fmt(r["alpha_radius_m"], ".3g"), th if conv == "thesis" else "—"])
    def order(conv: str) -> str:
        a, b = _num_or_none(v[f"{conv}_s0.1"]["volume_m3"]), _num_or_none(v[f"{conv}_s0.4"]["volume_m3"])
        if a is None or b is None:
            return "not measured"
        return "V(0.1) ≥ V(0.4)" if a >= b else "V(0.1) < V(0.4)"

    blocks.append(Table(["region", "volume (m³)", "÷ hull", "alpha radius (m)", "thesis (m³)"], rows,
                        "MATLAB semantics: s = 0 is the hull and a larger s is tighter. Measured here: "
                        f"{order('matlab')} with the MATLAB convention, {order('thesis')} with the 'thesis' "
                        "convention (s → 1 − s); the thesis prints V(0.1) < V(0.4) (deviation A11). The case-3 runs "
                        "below use the MATLAB convention."))
    plt = _plt()
    from visuomotor.contact.demonstrations import load_episodes

    path = out / demo["file"]
    if path.exists():
        eps, _ = load_episodes(path)
        fig = plt.figure(figsize=(6, 4.5))
        ax = fig.add_subplot(projection="3d")
        for e in eps:
            P = e["tcp"]
            ax.plot(P[:, 0], P[:, 1], P[:, 2], lw=0.8)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        blocks.append(Image(_save(fig, out, "demonstrations.png"), "Demonstrated TCP paths (cf. Fig. 4.10)."))
    fig, ax = plt.subplots(figsize=(8, 4))
    drawn = False
    for name in BOUNDED:
        eps_m = read_monitor(out / "runs" / f"bounded_{name}" / "monitor.csv")
        if eps_m:
            ax.plot(_moving(np.array([e["r"] for e in eps_m]), 20), label=name)
            drawn = True
    if drawn:
        ax.set_xlabel("episode")
        ax.set_ylabel("20-episode average return")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        blocks.append(Image(_save(fig, out, "bounded_training.png"), "Training progress per workspace bound (cf. Fig. 4.11)."))
    else:
        plt.close(fig)
    bt = res.get("bounded_trials")
    if bt:
        rows = []
        for name in BOUNDED:
            if name not in bt:
                continue
            t = bt[name]["reward_terms"]
            cf = t.get("contact", 0.0) + t.get("force", 0.0)
            rows.append([name, fmt(t.get("slicing"), ".2f"), fmt(t.get("deviation"), ".2f"), fmt(t.get("progress"), ".1f"),
                         fmt(cf, ".2f"), fmt(bt[name]["return"], ".1f"), fmt(bt[name]["success_rate"], ".2f"),
                         fmt(bt[name]["rmse_tracking_mm"], ".2f"),
                         " / ".join(f"{x:g}" for x in THESIS_TABLE_4_6[name])])
        blocks.append(Table(["bound", "slicing", "deviation", "progress", "contact/force", "overall return", "success",
                             "RMSE mm", "thesis (slicing / deviation / contact-force / overall)"], rows,
                            f"Mean cumulative reward terms over {res['config']['trials']} randomized trials (Table 4.6). "
                            "Our reward preset differs from the thesis' (see docs/contact.md), so only the ordering is "
                            "comparable."))
        fig, ax = plt.subplots(figsize=(8, 3.6))
        names = [n for n in BOUNDED if n in bt]
        x = np.arange(len(names))
        for j, (key, col) in enumerate((("slicing", "tab:blue"), ("deviation", "tab:red"), ("contact", "tab:gray"))):
            ax.bar(x + (j - 1) * 0.25, [bt[n]["reward_terms"].get(key, 0.0) for n in names], 0.25, color=col, label=key)
        ax.set_xticks(x, names)
        ax.set_ylabel("mean cumulative term")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, axis="y")
        blocks.append(Image(_save(fig, out, "table_4_6.png"), "Reward terms per bound (cf. Fig. 4.12)."))
    return blocks


def _section_lbmpc(res: dict[str, Any]) -> list[Any]:
    info = res.get("lbmpc")
    if not info:
        return []
    c = res["config"]
    fit = info.get("fit", {})
    return [Heading("LBMPC model"), Bullets([
        f"{info.get('samples', '?')} transitions in {info.get('episodes', '?')} episodes of admittance controllers "
        f"(force targets 1–15 N, gains, speeds and noise varied; thesis: 101,120 samples); collected in "
        f"{fmt(info.get('collect_s'), '.0f')} s.",
        f"LSTM, 1 layer × {c['lbmpc_hidden']} units, multi-step loss; best validation loss "
        f"{fmt(fit.get('best_loss'), '.4f')} at epoch {fit.get('best_epoch', '?')}, fit {fmt(fit.get('fit_time_s'), '.0f')} s.",
        f"CEM: horizon {c['cem_horizon']}, {c['cem_samples']} samples, {c['cem_iterations']} iterations, ‖u‖₁ ≤ 3, "
        "cost = −reward (eq. 4.8). Thesis-described; these parameters are ours (the thesis gives none)."])]


def _section_perf(res: dict[str, Any]) -> list[Any]:
    tp = res.get("throughput")
    if not tp:
        return []
    rows = [[k, fmt(v["steps_per_s"], ".0f"), fmt(v["us_per_step"], ".0f"),
             Cell("met" if v["steps_per_s"] >= 5000 else "missed", "good" if v["steps_per_s"] >= 5000 else "bad")]
            for k, v in tp.items()]
    return [Heading("Environment speed"), Table(["env", "steps/s", "µs/step", "≥ 5,000 steps/s"], rows,
                                                "Random actions, resets included, one process, no learning.")]


def write_contact_report(out: Path, results: dict[str, Any], cfg: Any) -> Path:
    blocks: list[Any] = [Heading("Contact-rich path following (thesis ch. 4)", 1),
                         Para("Simulator: quasi-static series-spring contact with stick–slip friction on a position-"
                              "controlled iiwa 14 at 50 Hz (visuomotor.contact). Command: increments on the measured "
                              "joints (deviation A15).")]
    blocks += _section_perf(results)
    blocks += _section_training(out, results)
    blocks += _section_lbmpc(results)
    blocks += _section_cases(out, results)
    blocks += _section_heightmaps(out, results)
    blocks += _section_workspace(out, results)
    write_text_atomic(out / "report.md", render_markdown(blocks))
    write_text_atomic(out / "report.html", render_html(blocks, "Contact-rich path following"))
    return out / "report.md"
