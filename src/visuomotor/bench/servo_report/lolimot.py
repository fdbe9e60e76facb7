"""The LoLiMoT (HDVS-NN) section."""

from __future__ import annotations

import numpy as np

from visuomotor.reporting import Block, Heading, Image, Para, Table, _num, fmt
from visuomotor.bench.servo_report.common import _Ctx
from visuomotor.bench.servo_report.perf import _met


def _section_lolimot(ctx: _Ctx) -> list[Block]:
    """Learned HDVS (issue 3): LoLiMoT fit report written by ``visuomotor.bench.lolimot.evaluate``."""
    path = ctx.out / "lolimot" / "lolimot.json"
    if not path.is_file():
        return []
    import json as _json

    r = _json.loads(path.read_text())
    outputs = ["vx", "vy", "vz", "ωx", "ωy", "ωz"]
    n_models = r.get("n_models") or []
    rows = []
    for j, name in enumerate(outputs[: len(r.get("test_rmse") or [])]):
        rm = _num(r["test_rmse"][j])
        nm = n_models[j] if j < len(n_models) else None
        rows.append([name, fmt(nm, ".0f"), fmt(_num(r["train_rmse"][j]), ".4f"), fmt(rm, ".4f"),
                     _met(None if rm is None or nm is None else (rm <= 0.01 and nm <= 10))])
    blocks: list[Block] = [
        Heading("Learned HDVS: LoLiMoT approximation (thesis §2.3.3)", 2, "lolimot"),
        Para(f"{r.get('model', 'LoLiMoT')}: {r.get('n_train')} training / {r.get('n_test')} test samples of the "
             "analytic HDVS direction for the randomized suite's goal (calibrated camera, 1 px input noise on the "
             "training split, clean test inputs). Full report: `lolimot/lolimot.html`."),
        Table(["output", "local models", "train RMSE", "test RMSE", "target ≤ 0.01 with ≤ 10 models"], rows,
              "LoLiMoT per output (RMSE of the camera velocity per unit gain, m/s or rad/s)."),
        Para(f"Fit of all six outputs {fmt(_num(r.get('fit_s')), '.1f')} s (target ≤ 60 s); prediction "
             f"{fmt(_num(r.get('predict_us_per_sample')), '.2f')} µs per sample in a batch (target ≤ 20 µs), "
             f"{fmt(_num(r.get('latency_us_per_call')), '.1f')} µs per single call."),
    ]
    if r.get("analytic_noisy_rmse") and r.get("test_rmse_noisy_inputs"):
        blocks.append(Table(["", *outputs], [
            ["analytic HDVS on 1 px-noisy points", *(fmt(_num(x), ".4f") for x in r["analytic_noisy_rmse"])],
            ["network on the same noisy errors", *(fmt(_num(x), ".4f") for x in r["test_rmse_noisy_inputs"])]],
            "Error against the clean analytic law when the features carry 1 px noise: the analytic law's own "
            "noise floor beside the network's."))
    anchors = {**(r.get("variants") or {}), **(r.get("anchors") or {})}
    if anchors:
        arows = [[r.get("model", "LoLiMoT"), fmt(float(np.mean(r["test_rmse"])), ".4f"), fmt(_num(r.get("fit_s")), ".1f"),
                  fmt(_num(r.get("predict_us_per_sample")), ".2f"), fmt(_num(r.get("latency_us_per_call")), ".1f")]]
        for name, a in anchors.items():
            arows.append([name, fmt(float(np.mean(a["test_rmse"])), ".4f"), fmt(_num(a.get("fit_s")), ".1f"),
                          fmt(_num(a.get("predict_us_per_sample")), ".2f"), fmt(_num(a.get("latency_us_per_call")), ".1f")])
        blocks.append(Table(["model", "mean test RMSE", "fit s", "µs/sample (batch)", "µs/call"], arows,
                            "LoLiMoT configurations and anchors on the same data and split."))
    for fname in ("lolimot_rmse_translational.png", "lolimot_rmse_rotational.png"):
        if (ctx.out / "lolimot" / fname).is_file():
            blocks.append(Image(f"lolimot/{fname}", "Train/test RMSE against the number of local models "
                                                    "(thesis Figs. 2.4–2.5 style)."))
    blocks.append(Para("The closed-loop learned laws (`hdvs_nn`: the thesis' raw network; `hdvs_nn_zeroed`: its output "
                       "at e = 0 subtracted; `hdvs_nn_camera`: our camera-premise network, zeroed; "
                       "`hdvs_nn_camera30`: the same with 30 local models per output) are in the randomized suite "
                       "above, beside the analytic laws."))
    return blocks
