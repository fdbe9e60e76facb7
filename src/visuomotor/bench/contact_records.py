"""What ``visuomotor bench contact`` and its report share: method names, the stages, the thesis' chapter-4
reference values and the per-episode traces (``DIR/traces/<case>_<method>.npz``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from visuomotor.io import load_npz, save_npz_atomic

METHODS = ("rl", "lbmpc", "fdm_h", "fdm_l", "hybrid", "admittance")
METHOD_NAMES = {"rl": "TD3 (curriculum DR)", "lbmpc": "LBMPC (LSTM + CEM)", "fdm_h": "FDM-H", "fdm_l": "FDM-L",
                "hybrid": "hybrid force/position (4–8 N)", "admittance": "admittance (6 N)"}
BOUNDED = ("hull", "s0.4", "s0.1", "none")
#: Table 4.3 results of the thesis: RMSE (mm) and completion time (s) per method and case
THESIS_RMSE_MM = {"rl": (0.56, 0.84, 0.34, 0.11), "lbmpc": (7.2, 10.4, 9.6, 7.6), "fdm_h": (9.0, 4.5, 9.7, 7.9),
                  "fdm_l": (9.6, 11.1, 10.8, 9.8)}
THESIS_TIME_S = {"rl": (10, 10, 10, 10), "lbmpc": (25, 23, 23, 15), "fdm_h": (6, 9, 12, 9), "fdm_l": (15, 15, 15, 15)}
THESIS_TABLE_4_6 = {"hull": (-0.0581, -0.0075, 0.0210, -0.0391), "s0.4": (-0.1993, -0.0091, 0.0062, -0.2335),
                    "s0.1": (-4.7807, -0.7230, -0.0089, -7.6126), "none": (-8.0741, -3.0414, -0.0782, -22.2341)}
#: the benchmark's stages, in the order they run
STAGES = ("throughput", "demonstrations", "training", "lbmpc", "cases", "heightmaps", "bounded_trials")


def save_trace(path: Path, ep: dict[str, Any]) -> None:
    """Keep the TCP path, tracking error and contact-force norm of episode ``ep`` in ``path`` (atomically)."""
    save_npz_atomic(path, {"tcp": ep["tcp"], "tracking_error": ep["tracking_error"], "force": ep["force_norm"]})


def load_trace(path: Path) -> dict[str, np.ndarray] | None:
    """The arrays :func:`save_trace` kept, or ``None`` when the episode has no trace."""
    return load_npz(path)
