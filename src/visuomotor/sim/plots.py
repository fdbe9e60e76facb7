"""Figures of one run (what a reader of thesis ch. 2 expects): errors, image trajectories, 3-D path, twist."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from visuomotor.sim.result import RunResult  # noqa: E402


def plot_run(result: RunResult, out_dir: str | Path, stem: str = "run") -> list[Path]:
    """Write ``{stem}_errors.png``, ``{stem}_image.png``, ``{stem}_path3d.png`` (+ ``_manipulability``)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    sc = result.scenario
    title = f"{result.summary['method']} — {result.summary['status']} after {result.summary['iterations']} it."
    paths: list[Path] = []

    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    it = np.arange(result.error.shape[0])
    axes[0].plot(it, result.error, lw=1)
    axes[0].set(xlabel="iteration", ylabel="feature error s − s* (normalized)", title=title)
    axes[0].grid(alpha=0.3)
    axes[1].plot(it, result.twist[:, :3], lw=1)
    axes[1].plot(it, result.twist[:, 3:], lw=1, ls="--")
    axes[1].legend(["vx", "vy", "vz", "ωx", "ωy", "ωz"], ncol=2, fontsize=8)
    axes[1].set(xlabel="iteration", ylabel="camera twist (m/s, rad/s)")
    axes[1].grid(alpha=0.3)
    fig.tight_layout()
    paths.append(out / f"{stem}_errors.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5.6, 4.4))
    px = result.pixels
    for i in range(px.shape[1]):
        ax.plot(px[:, i, 0], px[:, i, 1], lw=1)
        ax.plot(px[0, i, 0], px[0, i, 1], "o", ms=4, color="k")
    ax.plot(result.desired_pixels[:, 0], result.desired_pixels[:, 1], "r+", ms=12, mew=2, label="desired")
    ax.set(xlim=(0, sc.camera.width), ylim=(sc.camera.height, 0), xlabel="u (px)", ylabel="v (px)",
           title="image trajectories (○ start, + desired)")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    paths.append(out / f"{stem}_image.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig = plt.figure(figsize=(5.6, 4.8))
    ax3 = fig.add_subplot(projection="3d")
    p = result.wMc[:, :3, 3]
    ax3.plot(p[:, 0], p[:, 1], p[:, 2], lw=1.5)
    ax3.scatter(*p[0], color="k", label="start")
    ax3.scatter(*p[-1], color="r", label="end")
    ax3.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title="camera path (world)")
    ax3.legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / f"{stem}_path3d.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    if result.manipulability is not None:
        fig, ax = plt.subplots(figsize=(5.6, 3.4))
        ax.plot(result.manipulability)
        ax.set(xlabel="iteration", ylabel="manipulability √det(JJᵀ)")
        ax.grid(alpha=0.3)
        fig.tight_layout()
        paths.append(out / f"{stem}_manipulability.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths
