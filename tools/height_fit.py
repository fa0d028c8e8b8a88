"""Fit a model's height adaptation (core.pose.height) on validation data and write it into the model's metadata.

    .venv/bin/python tools/height_fit.py --dataset D.npz [--dataset ...] [--test-group G ...] \
        [--alpha 0.01] MODEL.onnx --out ADAPTED.onnx

The datasets are split as `radarpose train` splits them; only the validation
part (the last 20 % in time of every group that is not a test group) is used:
never the test part. For every group (subject) the mean predicted body height
(head z minus the ankles' mean z) and the mean true one give one point; a
straight line through them, ``true = intercept + slope * predicted``, is the
fit. Prints the fit and the validation MPJPE without and with the adaptation
for a few values of ``alpha`` (in time order per group, as pose_inference
applies it), and writes the model with ``--alpha``'s adaptation to ``--out``
(the graph unchanged).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from heldout import height_adapted  # noqa: E402  (tools/heldout.py)

from radarpose_ros.core.pose.height import HeightAdaptation, body_height  # noqa: E402
from radarpose_ros.core.pose.metrics import mpjpe  # noqa: E402
from radarpose_ros.core.pose.model import PoseModel  # noqa: E402
from radarpose_ros.offline.dataset import Dataset  # noqa: E402
from radarpose_ros.training.train import split  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("model")
    parser.add_argument("--dataset", action="append", required=True)
    parser.add_argument("--test-group", type=int, action="append", default=[], help="never used (repeatable)")
    parser.add_argument("--alpha", type=float, default=0.01, help="the adaptation written to --out")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    import onnx

    from radarpose_ros.training.ensemble import with_metadata_changes

    data = Dataset.concatenate([Dataset.load(path) for path in args.dataset])
    _, validation, _ = split(data, test_groups=tuple(args.test_group))
    model = PoseModel(args.model)
    joints = model.predict_maps(data.features, data.origins, data.channels, which=validation,
                               earlier=data.earlier_windows(model.context_s))
    truth, valid = data.joints[validation], data.valid[validation]
    groups = data.groups[validation]
    predicted_height = np.array([body_height(joints[groups == g]).mean() for g in np.unique(groups)])
    true_height = np.array([body_height(truth[groups == g]).mean() for g in np.unique(groups)])
    slope, intercept = np.polyfit(predicted_height, true_height, 1)
    print(f"{len(predicted_height)} groups, {len(validation)} validation samples: true height = {intercept:.4f} m + "
          f"{slope:.4f} x predicted (residual {np.std(intercept + slope * predicted_height - true_height):.3f} m; "
          f"predicted alone {np.std(predicted_height - true_height):.3f} m)")
    print(f"validation MPJPE without adaptation: {100 * mpjpe(joints, truth, valid):.2f} cm")
    for alpha in sorted({0.1, 0.03, 0.01, 0.003, args.alpha}, reverse=True):
        result = height_adapted(data, validation, joints, HeightAdaptation(intercept, slope, alpha))
        print(f"  alpha {alpha:g}: {100 * mpjpe(result, truth, valid):.2f} cm")
    adaptation = HeightAdaptation(float(intercept), float(slope), args.alpha)
    proto = with_metadata_changes(onnx.load(args.model), height_adaptation={
        **adaptation.to_dict(), "fitted_on": {"groups": int(len(predicted_height)), "samples": int(len(validation)),
                                              "part": "validation"}})
    onnx.save(proto, args.out)
    PoseModel(args.out)  # loads, with its adaptation
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
