"""PNG plots of reports (matplotlib, an optional dependency: callers skip plots without it)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from radarpose_ros.core.skeleton import JOINT_NAMES, NUM_JOINTS


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_pje(pje_m, title: str, path: str | Path) -> Path:
    """Bar chart of the per-joint error (cm) in joint order."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.bar(range(NUM_JOINTS), np.asarray(pje_m) * 100)
    ax.set_xticks(range(NUM_JOINTS), [n.replace("_", "\n") for n in JOINT_NAMES], fontsize=7)
    ax.set_ylabel("PJE (cm)")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)


def plot_losses(history: dict, path: str | Path) -> Path:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(np.array(history["train_mae_m"]) * 100, label="train")
    ax.plot(np.array(history["validation_mae_m"]) * 100, label="validation")
    ax.set_xlabel("epoch")
    ax.set_ylabel("MAE (cm)")
    ax.legend()
    ax.set_title("loss curves")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)


def plot_skeletons(points_xyz: np.ndarray, predicted: np.ndarray | None, truth: np.ndarray | None, title: str,
                   path: str | Path) -> Path:
    """A point cloud with the predicted (green) and true (orange) skeletons, seen from the radar (y-z) and
    from the side (x-z), radar_link metres."""
    from radarpose_ros.core.skeleton import BONES

    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(9, 5))
    points_xyz = np.asarray(points_xyz, dtype=float).reshape(-1, 3)
    for ax, (h, name) in zip(axes, ((1, "y (m, left)"), (0, "x (m, from the radar)"))):
        ax.scatter(points_xyz[:, h], points_xyz[:, 2], s=3, c="tab:blue", alpha=0.4, label="points")
        for joints, colour, label in ((truth, "tab:orange", "truth"), (predicted, "tab:green", "estimate")):
            if joints is None:
                continue
            joints = np.asarray(joints, dtype=float)
            for k, (a, b) in enumerate(BONES):
                ax.plot(joints[[a, b], h], joints[[a, b], 2], color=colour, lw=2, label=label if k == 0 else None)
            ax.scatter(joints[:, h], joints[:, 2], color=colour, s=12)
        ax.set_xlabel(name)
        ax.set_ylabel("z (m, up)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0].invert_xaxis()  # as the radar sees it: +y (its left) on the left
    axes[0].legend(loc="upper right", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)
