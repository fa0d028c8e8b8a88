"""PNG plots of reports (matplotlib, an optional dependency: callers skip plots without it)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from radarpose_ros.core.pose.skeleton import JOINT_NAMES, NUM_JOINTS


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


_VIEWS = ((1, "y (m, left)"), (0, "x (m, from the radar)"))  # (horizontal axis, label): front and side


def _draw_views(axes, points_xyz, predicted, truth, point_size: float, alpha: float, legend: bool = False) -> None:
    """A cloud with the predicted (green) and true (orange) skeletons on a pair of axes: seen from the
    radar (y-z, +y on the left as the radar sees it) and from the side (x-z), radar_link metres."""
    from radarpose_ros.core.pose.skeleton import BONES

    points_xyz = np.asarray(points_xyz, dtype=float).reshape(-1, 3)
    for ax, (h, name) in zip(axes, _VIEWS):
        ax.scatter(points_xyz[:, h], points_xyz[:, 2], s=point_size, c="tab:blue", alpha=alpha,
                   label="points" if legend else None)
        for joints, colour, label in ((truth, "tab:orange", "truth"), (predicted, "tab:green", "estimate")):
            if joints is None:
                continue
            joints = np.asarray(joints, dtype=float)
            for k, (a, b) in enumerate(BONES):
                ax.plot(joints[[a, b], h], joints[[a, b], 2], color=colour, lw=2,
                        label=label if legend and k == 0 else None)
            ax.scatter(joints[:, h], joints[:, 2], color=colour, s=12)
        ax.set_xlabel(name)
        ax.set_ylabel("z (m, up)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0].invert_xaxis()


def plot_skeletons(points_xyz: np.ndarray, predicted: np.ndarray | None, truth: np.ndarray | None, title: str,
                   path: str | Path) -> Path:
    """A point cloud with the predicted (green) and true (orange) skeletons, seen from the radar (y-z) and
    from the side (x-z), radar_link metres."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(9, 5))
    _draw_views(axes, points_xyz, predicted, truth, point_size=3, alpha=0.4, legend=True)
    axes[0].legend(loc="upper right", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)


def plot_examples(examples: list[dict], path: str | Path) -> Path:
    """A row per example frame, drawn as ``plot_skeletons`` draws one. ``examples``: dicts with points
    [P, 3], predicted and truth [13, 3] or None, frame."""
    plt = _pyplot()
    fig, axes = plt.subplots(len(examples), 2, figsize=(8, 3.6 * len(examples)), squeeze=False)
    for row, example in zip(axes, examples):
        _draw_views(row, example["points"], example.get("predicted"), example.get("truth"), point_size=2, alpha=0.3)
        for ax in row:
            ax.set_title(f"frame {example['frame']}", fontsize=9)
    fig.suptitle("estimate (green) and truth (orange) over the point cloud")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return Path(path)


def plot_range_doppler(power_db: np.ndarray, range_bin_m: float, velocity_bin_m_s: float, path: str | Path) -> Path:
    """The channel-summed range-Doppler power map [doppler, range] in dB."""
    plt = _pyplot()
    doppler_bins, range_bins = power_db.shape
    extent = (0.0, range_bins * range_bin_m, -(doppler_bins // 2) * velocity_bin_m_s,
              (doppler_bins - doppler_bins // 2) * velocity_bin_m_s)
    fig, ax = plt.subplots(figsize=(7, 4))
    image = ax.imshow(power_db, origin="lower", aspect="auto", extent=extent, cmap="viridis")
    fig.colorbar(image, ax=ax, label="power (dB)")
    ax.set_xlabel("range (m)")
    ax.set_ylabel("radial velocity (m/s, + away)")
    ax.set_title("range-Doppler map (sum over channels)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return Path(path)
