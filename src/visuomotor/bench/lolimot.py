"""``visuomotor lolimot evaluate``: LoLiMoT model selection (thesis Figs. 2.4–2.5) and anchors on the same data.

Writes ``DIR/lolimot.json`` and ``DIR/lolimot.md`` / ``DIR/lolimot.html`` with the train/test RMSE curves against
the number of local models per output, the chosen counts, timings, and the scikit-learn anchors
(``MLPRegressor``, ``HistGradientBoostingRegressor``) fitted on the same split.
"""

from __future__ import annotations

import html
import time
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from visuomotor.io import write_json_atomic, write_text_atomic  # noqa: E402
from visuomotor.learn import LolimotRegressor  # noqa: E402

OUTPUTS = ["vx", "vy", "vz", "ωx", "ωy", "ωz"]
THESIS_MODELS = [10, 9, 6, 8, 10, 9]
RMSE_TARGET = 0.01
FIT_TARGET_S = 60.0
PREDICT_TARGET_US = 20.0


def _latency(predict_one: Any, X: np.ndarray, n: int = 300) -> float:
    predict_one(X[0])
    t0 = time.perf_counter()
    for i in range(n):
        predict_one(X[i % len(X)])
    return (time.perf_counter() - t0) / n * 1e6


def _batch_us(predict: Any, X: np.ndarray) -> float:
    predict(X[:10])
    t0 = time.perf_counter()
    predict(X)
    return (time.perf_counter() - t0) / len(X) * 1e6


def _rmse(Y: np.ndarray, P: np.ndarray) -> list[float]:
    return np.sqrt(np.nanmean((Y - P) ** 2, axis=0)).tolist()


def describe(model: LolimotRegressor) -> str:
    """Short label of a LoLiMoT configuration: its premise and estimation."""
    premise = "camera premise L(s*)⁺e" if getattr(model, "premise_T_", None) is not None else "raw-error premise"
    return f"LoLiMoT ({premise}, {getattr(model, 'refit', 'local')} estimation)"


def _noisy(predict: Any, data: dict[str, Any]) -> list[float] | None:
    if "X_test_noisy" not in data:
        return None
    return _rmse(data["y_test"], predict(data["X_test_noisy"]))


def evaluate_anchors(data: dict[str, Any], seed: int = 0) -> dict[str, Any]:
    """Fit the two scikit-learn anchors on the same split; test RMSE per output and timings."""
    from sklearn.ensemble import HistGradientBoostingRegressor
    from sklearn.multioutput import MultiOutputRegressor
    from sklearn.neural_network import MLPRegressor
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    Xtr, Ytr, Xte, Yte = data["X_train"], data["y_train"], data["X_test"], data["y_test"]
    anchors = {
        "MLPRegressor (64-64, adam, early stopping)": make_pipeline(
            StandardScaler(), MLPRegressor(hidden_layer_sizes=(64, 64), early_stopping=True, max_iter=300,
                                           random_state=seed)),
        "HistGradientBoostingRegressor (per output)": MultiOutputRegressor(
            HistGradientBoostingRegressor(max_iter=300, random_state=seed)),
    }
    out = {}
    for name, model in anchors.items():
        t0 = time.perf_counter()
        model.fit(Xtr, Ytr)
        fit_s = time.perf_counter() - t0
        P = model.predict(Xte)
        out[name] = {
            "test_rmse": _rmse(Yte, P),
            "test_rmse_noisy_inputs": _noisy(model.predict, data),
            "fit_s": fit_s,
            "predict_us_per_sample": _batch_us(model.predict, Xte),
            "latency_us_per_call": _latency(lambda x, m=model: m.predict(x[None]), Xte, 100),
        }
    return out


def evaluate(model: LolimotRegressor, data: dict[str, Any], out: Path, anchors: bool = True,
             variants: dict[str, LolimotRegressor] | None = None) -> Path:
    """Write the report of a fitted (multi-output) model on its dataset; returns the HTML path.

    ``variants`` are other fitted LoLiMoT configurations (e.g. the thesis' raw-error premise) shown as rows of the
    comparison table. With a dataset that has a noisy test copy, every model is also scored on noisy inputs and
    the analytic HDVS's own error from the same noise is reported (the noise floor).
    """
    out.mkdir(parents=True, exist_ok=True)
    Xte, Yte = data["X_test"], data["y_test"]
    test_rmse = model.rmse(Xte, Yte)
    res: dict[str, Any] = {
        "model": describe(model),
        "n_train": int(data["X_train"].shape[0]), "n_test": int(Xte.shape[0]),
        "n_models": model.n_models_, "test_rmse": test_rmse.tolist(),
        "test_rmse_noisy_inputs": _noisy(model.predict, data),
        "analytic_noisy_rmse": (_rmse(Yte, data["y_test_analytic_noisy"]) if "y_test_analytic_noisy" in data else None),
        "train_rmse": model.rmse(data["X_train"], data["y_train"]).tolist(),
        "fit_s": getattr(model, "fit_time_s_", None),
        "predict_us_per_sample": _batch_us(model.predict, Xte),
        "latency_us_per_call": _latency(model.predict_one, Xte),
        "history": model.history_,
        "dataset": data["meta"],
    }
    res["variants"] = {
        name: {"test_rmse": m.rmse(Xte, Yte).tolist(), "test_rmse_noisy_inputs": _noisy(m.predict, data),
               "n_models": m.n_models_, "fit_s": getattr(m, "fit_time_s_", None),
               "predict_us_per_sample": _batch_us(m.predict, Xte), "latency_us_per_call": _latency(m.predict_one, Xte)}
        for name, m in (variants or {}).items()}
    res["anchors"] = evaluate_anchors(data) if anchors else {}
    figs = _figures(model, out)
    write_json_atomic(out / "lolimot.json", res)
    md = _markdown(res, figs)
    write_text_atomic(out / "lolimot.md", md)
    page = _html(md)
    return write_text_atomic(out / "lolimot.html", page)


def _figures(model: LolimotRegressor, out: Path) -> list[tuple[str, str]]:
    figs = []
    hist = model.history_
    if len(hist) != 6:
        return figs
    for name, idx, unit in (("translational", range(3), "m/s"), ("rotational", range(3, 6), "rad/s")):
        fig, axes = plt.subplots(1, 3, figsize=(12, 3.4), sharey=False)
        for ax, j in zip(axes, idx):
            h = hist[j]
            m = [e["n_models"] for e in h]
            ax.plot(m, [e["train_rmse"] for e in h], "o-", ms=3, label="train")
            if "test_rmse" in h[0]:
                ax.plot(m, [e["test_rmse"] for e in h], "s--", ms=3, label="test")
            ax.axhline(RMSE_TARGET, color="k", lw=0.8, ls=":", label="target 0.01")
            ax.axvline(THESIS_MODELS[j], color="r", lw=0.8, ls=":", label="thesis count")
            ax.set(title=OUTPUTS[j], xlabel="local models", ylabel=f"RMSE ({unit} per unit gain)")
            ax.set_yscale("log")
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=7)
        fig.tight_layout()
        fname = f"lolimot_rmse_{name}.png"
        fig.savefig(out / fname, dpi=110)
        plt.close(fig)
        figs.append((fname, f"Train/test RMSE against the number of local models, {name} outputs (Fig. 2.4/2.5 style)."))
    return figs


def _markdown(r: dict[str, Any], figs: list[tuple[str, str]]) -> str:
    lines = ["# LoLiMoT approximation of the analytic HDVS law (thesis §2.3.3)", ""]
    cfg = r["dataset"]["config"]
    lines += [f"Model: {r.get('model', 'LoLiMoT')}. Data: {cfg['n_samples']} samples ({r['n_train']} train / "
              f"{r['n_test']} test), σ = {cfg['noise_px']} px input noise on the training split, targets = HDVS "
              "direction d (camera velocity per unit gain). Test RMSE is on clean inputs (how well the network "
              "reproduces the analytic law).", ""]
    lines += ["| output | local models | train RMSE | test RMSE | thesis models | target ≤ 0.01 |", "|---|---|---|---|---|---|"]
    for j, name in enumerate(OUTPUTS[: len(r["test_rmse"])]):
        nm = r["n_models"][j] if len(r["n_models"]) > j else r["n_models"][0]
        ok = "met" if r["test_rmse"][j] <= RMSE_TARGET and nm <= 10 else "NOT met"
        lines.append(f"| {name} | {nm} | {r['train_rmse'][j]:.4f} | {r['test_rmse'][j]:.4f} | "
                     f"{THESIS_MODELS[j] if j < 6 else '—'} | {ok} |")
    if r.get("analytic_noisy_rmse") is not None and r.get("test_rmse_noisy_inputs") is not None:
        tn = cfg.get("test_noise_px", cfg["noise_px"])
        lines += ["", f"### With {tn} px noise on the test inputs (against the clean analytic values)", "",
                  "| | " + " | ".join(OUTPUTS) + " |", "|---|" + "---|" * 6,
                  "| analytic HDVS on the noisy points (its noise floor) | "
                  + " | ".join(f"{x:.4f}" for x in r["analytic_noisy_rmse"]) + " |",
                  "| this network on the noisy errors | " + " | ".join(f"{x:.4f}" for x in r["test_rmse_noisy_inputs"]) + " |",
                  "", "The first row is how far the analytic law itself moves from its clean values when fed "
                  "these noisy points: a floor a controller running on such features meets anyway. A network "
                  "trained on noisy inputs learns the noise-averaged law (an errors-in-variables fit), which is "
                  "why its clean-input RMSE stays above that of a fit on noise-free inputs."]
    fit = r["fit_s"] if r["fit_s"] is not None else float("nan")
    lines += ["", f"- Fit of all outputs: {fit:.1f} s (target ≤ {FIT_TARGET_S:.0f} s: {'met' if fit <= FIT_TARGET_S else 'NOT met'}).",
              f"- Prediction: {r['predict_us_per_sample']:.2f} µs per sample in a batch (target ≤ {PREDICT_TARGET_US:.0f} µs: "
              f"{'met' if r['predict_us_per_sample'] <= PREDICT_TARGET_US else 'NOT met'}); "
              f"{r['latency_us_per_call']:.1f} µs per single-sample call.", ""]
    for fname, cap in figs:
        lines += [f"![{cap}]({fname})", "", f"*{cap}*", ""]
    if r["anchors"] or r.get("variants"):
        lines += ["## LoLiMoT variants and anchors (same data, same split)", "",
                  "| model | " + " | ".join(f"test RMSE {o}" for o in OUTPUTS)
                  + " | mean, noisy inputs | fit s | µs/sample (batch) | µs/call |",
                  "|---|" + "---|" * 10]
        me = r.get("model", "LoLiMoT")
        rows = [(me, r["test_rmse"], r.get("test_rmse_noisy_inputs"), fit, r["predict_us_per_sample"],
                 r["latency_us_per_call"])]
        rows += [(k, v["test_rmse"], v.get("test_rmse_noisy_inputs"), v["fit_s"] or float("nan"),
                  v["predict_us_per_sample"], v["latency_us_per_call"])
                 for k, v in {**r.get("variants", {}), **r["anchors"]}.items()]
        for name, rm, rn, f, b, c in rows:
            noisy = f"{float(np.mean(rn)):.4f}" if rn is not None else "—"
            lines.append(f"| {name} | " + " | ".join(f"{x:.4f}" for x in rm) + f" | {noisy} | {f:.1f} | {b:.2f} | {c:.1f} |")
        best = min(rows, key=lambda row: float(np.mean(row[1])))
        lol = float(np.mean(r["test_rmse"]))
        lines += ["", f"Mean test RMSE: {me} {lol:.4f}; best overall: {best[0]} ({float(np.mean(best[1])):.4f}). "
                  + ("LoLiMoT is the most accurate here." if best[0].startswith("LoLiMoT") else
                     "LoLiMoT loses on accuracy here; compare the fit and prediction times in the table.")]
    return "\n".join(lines) + "\n"


def _html(md: str) -> str:
    body = []
    in_table = False
    for line in md.splitlines():
        if line.startswith("|"):
            cells = [html.escape(c.strip()) for c in line.strip("|").split("|")]
            if set("".join(cells)) <= set("-"):
                continue
            if not in_table:
                body.append("<table>")
                in_table = True
                body.append("<tr>" + "".join(f"<th>{c}</th>" for c in cells) + "</tr>")
            else:
                body.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
            continue
        if in_table:
            body.append("</table>")
            in_table = False
        if line.startswith("# "):
            body.append(f"<h1>{html.escape(line[2:])}</h1>")
        elif line.startswith("## "):
            body.append(f"<h2>{html.escape(line[3:])}</h2>")
        elif line.startswith("### "):
            body.append(f"<h3>{html.escape(line[4:])}</h3>")
        elif line.startswith("!["):
            src = line[line.index("(") + 1: line.rindex(")")]
            body.append(f'<img src="{html.escape(src)}" style="max-width:100%">')
        elif line.strip():
            body.append(f"<p>{html.escape(line)}</p>")
    if in_table:
        body.append("</table>")
    css = "body{font-family:sans-serif;max-width:1100px;margin:2em auto}table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px 8px}"
    return f"<!doctype html><html><head><meta charset='utf-8'><title>LoLiMoT</title><style>{css}</style></head><body>{''.join(body)}</body></html>"
