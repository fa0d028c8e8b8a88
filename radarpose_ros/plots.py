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
