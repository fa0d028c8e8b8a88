"""Held-out MPJPE and MAE of exported models on a stored dataset, split exactly as `radarpose train` splits it.

    .venv/bin/python tools/heldout.py --dataset D.npz [--dataset ...] [--test-group G ...] \
        [--test-fraction F --stretch-gap S --window W] [--smoothing 0.5] MODEL.onnx [MODEL.onnx ...]

For each model, and for the mean of their predictions when there are several
(what `radarpose ensemble` builds), prints MPJPE and MAE over the test part and
per group (subject), and the same for the validation part; after the first
model's height adaptation when it has one (core.pose.height); with ``--smoothing``
also after the product's smoothing over each recording in time order
(core.pose.smoothing, as pose_inference and evaluate apply it). The split's options
are those of `radarpose train` (the guard is ``window - 1`` samples, as there),
so that a choice made on the validation part can be checked on the test part
that no training or choice saw.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from radarpose_ros.core.pose.height import adapt_heights  # noqa: E402
from radarpose_ros.core.pose.metrics import mae, mpjpe  # noqa: E402
from radarpose_ros.core.pose.model import PoseModel  # noqa: E402
from radarpose_ros.core.pose.smoothing import smooth_skeletons  # noqa: E402
from radarpose_ros.offline.dataset import Dataset  # noqa: E402
from radarpose_ros.training.train import split  # noqa: E402


def over_streams(data: Dataset, index: np.ndarray, joints: np.ndarray, process) -> np.ndarray:
    """``joints`` of samples ``index`` after ``process(stamps_ns, joints)`` (a stream's post-processing: smoothing,
    height adaptation) run over each group in time order."""
    out = joints.copy()
    for group in np.unique(data.groups[index]):
        members = np.flatnonzero(data.groups[index] == group)
        members = members[np.argsort(data.stamps_ns[index][members], kind="stable")]
        out[members] = process(data.stamps_ns[index][members], joints[members])
    return out


def smoothed(data: Dataset, index: np.ndarray, joints: np.ndarray, weight: float) -> np.ndarray:
    return over_streams(data, index, joints, lambda stamps, x: smooth_skeletons(stamps, x, weight))


def height_adapted(data: Dataset, index: np.ndarray, joints: np.ndarray, adaptation) -> np.ndarray:
    return over_streams(data, index, joints, lambda stamps, x: adapt_heights(stamps, x, adaptation))


def scores(data: Dataset, index: np.ndarray, joints: np.ndarray) -> dict:
    """MPJPE and MAE (m) overall and per group."""
    truth, valid = data.joints[index], data.valid[index]
    out = {"frames": int(len(index)), "mpjpe_m": mpjpe(joints, truth, valid), "mae_m": mae(joints, truth, valid),
           "by_group": {}}
    for group in np.unique(data.groups[index]):
        k = data.groups[index] == group
        out["by_group"][str(int(group))] = {"frames": int(k.sum()), "mpjpe_m": mpjpe(joints[k], truth[k], valid[k]),
                                            "mae_m": mae(joints[k], truth[k], valid[k])}
    return out


def line(name: str, data: Dataset, index: np.ndarray, joints: np.ndarray) -> str:
    truth, valid = data.joints[index], data.valid[index]
    text = f"{name}: MPJPE {100 * mpjpe(joints, truth, valid):.2f} cm, MAE {100 * mae(joints, truth, valid):.2f} cm"
    groups = np.unique(data.groups[index])
    if len(groups) > 1:
        text += " (" + ", ".join(
            f"group {g}: {100 * mpjpe(joints[k], truth[k], valid[k]):.2f} / {100 * mae(joints[k], truth[k], valid[k]):.2f}"
            for g in groups for k in [data.groups[index] == g]) + ")"
    return text


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("models", nargs="+")
    parser.add_argument("--dataset", action="append", required=True)
    parser.add_argument("--test-group", type=int, action="append", default=[])
    parser.add_argument("--test-fraction", type=float, default=0.0)
    parser.add_argument("--stretch-gap", type=float, default=0.0)
    parser.add_argument("--window", type=int, default=1)
    parser.add_argument("--smoothing", type=float, action="append", default=[],
                        help="also after smoothing with this weight (repeatable)")
    parser.add_argument("--json", help="also write the figures here")
    args = parser.parse_args()
    data = Dataset.concatenate([Dataset.load(path) for path in args.dataset])
    _, validation, test = split(data, test_groups=tuple(args.test_group), test_fraction=args.test_fraction,
                                stretch_gap_s=args.stretch_gap, guard=max(args.window - 1, 0))
    models = [PoseModel(path) for path in args.models]
    report: dict = {"models": args.models, "split": {k: getattr(args, k) for k in (
        "test_group", "test_fraction", "stretch_gap", "window")}}
    for part, index in (("validation", validation), ("test", test)):
        if not len(index):
            continue
        print(f"{part} ({len(index)} samples)")
        joints = [model.predict_maps(data.features, data.origins, data.channels, which=index,
                                     earlier=data.earlier_windows(model.context_s))
                  for model in models]
        figures = report[part] = {}
        for path, prediction in zip(args.models, joints):
            print("  " + line(Path(path).name, data, index, prediction))
            figures[Path(path).name] = scores(data, index, prediction)
        mean = np.mean(joints, axis=0)
        if len(models) > 1:
            print("  " + line(f"mean of {len(models)}", data, index, mean))
            figures["mean"] = scores(data, index, mean)
        if models[0].height_adaptation is not None:  # the first model's, as pose_inference would apply it
            mean = height_adapted(data, index, mean, models[0].height_adaptation)
            print("  " + line("height-adapted", data, index, mean))
            figures["mean, height-adapted"] = scores(data, index, mean)
        for weight in args.smoothing:
            print("  " + line(f"smoothed {weight:g}", data, index, smoothed(data, index, mean, weight)))
            figures[f"mean, smoothed {weight:g}"] = scores(data, index, smoothed(data, index, mean, weight))
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
