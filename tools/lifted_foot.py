"""How far a model lifts a lifted foot: the frames of datasets with one foot well above the other.

    PYTHONPATH=. .venv/bin/python tools/lifted_foot.py MODEL.onnx DATASET.npz [DATASET.npz ...] \
        [--min-lift 0.15] [--first-part 0.8]

For each dataset (`radarpose simulate --dataset`, as tools/make_pose_motion_data.sh makes them), the
frames whose true ankles differ in height by ``--min-lift`` or more; in those frames:

- ``true lift``: the lifted ankle's height above the standing one;
- ``predicted``: the model's higher ankle above the true standing ankle (0 when it keeps both feet down,
  the true lift when it lifts as high as the person);
- ``lifted foot higher``: the share of the frames in which the model's higher ankle is the one the person lifted;
- ``lifted ankle off``: the distance of the model's lifted ankle (the one the person lifted) from the truth.

With several datasets, a last line ``all`` gives the same over all their frames; ``--by-turn`` also splits
them by how fast the person turns (the true hip line's heading, deg/s): whether the model lifts the foot
it sees, or the foot of a person who turns fast.

The network runs on the datasets' stored maps (``PoseModel.predict_maps``: no height adaptation, no
smoothing). ``--first-part 0.8`` scores only the first 80 % of every dataset, the part `radarpose train`
fits on when the dataset was one of its training sessions (the rest is validation): whether the
network has learnt the lifted feet it was trained on, against new sessions whether it carries them over
(docs/models.md, "Turns on one foot").
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from radarpose_ros.core.errors import RadarposeError  # noqa: E402
from radarpose_ros.core.pose.model import PoseModel  # noqa: E402
from radarpose_ros.core.pose.skeleton import JOINT_INDEX  # noqa: E402
from radarpose_ros.offline.dataset import Dataset  # noqa: E402

ANKLES = (JOINT_INDEX["right_ankle"], JOINT_INDEX["left_ankle"])


def lift_statistics(predicted: np.ndarray, truth: np.ndarray, min_lift: float = 0.15) -> dict | None:
    """The figures above for skeletons ``predicted`` and ``truth`` [N, 13, 3] (z up); None without a frame
    whose ankles differ in height by ``min_lift`` (m) or more."""
    right, left = ANKLES
    difference = truth[:, right, 2] - truth[:, left, 2]
    frames = np.flatnonzero(np.abs(difference) >= min_lift)
    if not len(frames):
        return None
    lifted = np.where(difference[frames] > 0, right, left)
    standing = np.where(difference[frames] > 0, left, right)
    floor = truth[frames, standing, 2]
    predicted_higher = np.where(predicted[frames, right, 2] >= predicted[frames, left, 2], right, left)
    return {
        "frames": len(truth),
        "lifted_frames": len(frames),
        "true_lift_m": float(np.mean(truth[frames, lifted, 2] - floor)),
        "predicted_lift_m": float(np.mean(predicted[frames, predicted_higher, 2] - floor)),
        "lifted_foot_share": float(np.mean(predicted_higher == lifted)),
        "lifted_ankle_error_m": float(np.mean(np.linalg.norm(predicted[frames, lifted] - truth[frames, lifted],
                                                             axis=1))),
    }


TURN_BANDS_DEG_S = ((0, 200), (200, 400), (400, 600), (600, None))


def turn_rate(truth: np.ndarray, stamps_ns: np.ndarray) -> np.ndarray:
    """[N] deg/s: how fast the heading of the true hip line (left hip minus right hip) turns."""
    across = truth[:, JOINT_INDEX["left_hip"], :2] - truth[:, JOINT_INDEX["right_hip"], :2]
    heading = np.unwrap(np.arctan2(across[:, 1], across[:, 0]))
    if len(heading) < 2:
        return np.zeros(len(heading))
    return np.abs(np.degrees(np.gradient(heading, stamps_ns.astype(np.float64) * 1e-9)))


def report(name: str, predicted: np.ndarray, truth: np.ndarray, min_lift: float) -> None:
    stats = lift_statistics(predicted, truth, min_lift)
    if stats is None:
        print(f"{name}: {len(truth)} frames, none with a foot {min_lift:.2f} m above the other")
        return
    print(f"{name}: {stats['lifted_frames']} of {stats['frames']} frames with a foot lifted; "
          f"true lift {stats['true_lift_m']:.3f} m, predicted {stats['predicted_lift_m']:.3f} m, "
          f"lifted foot higher {stats['lifted_foot_share'] * 100:.0f} %, "
          f"lifted ankle off {stats['lifted_ankle_error_m'] * 100:.1f} cm")


def report_by_turn(name: str, predicted: np.ndarray, truth: np.ndarray, rate: np.ndarray, min_lift: float) -> None:
    parts = []
    for low, high in TURN_BANDS_DEG_S:
        band = (rate >= low) & (rate < (np.inf if high is None else high))
        stats = lift_statistics(predicted[band], truth[band], min_lift) if band.any() else None
        label = f"{low}+" if high is None else f"{low}-{high}"
        parts.append(f"{label} deg/s: none" if stats is None else
                     f"{label} deg/s: {stats['lifted_frames']} frames, true {stats['true_lift_m']:.2f} m, "
                     f"predicted {stats['predicted_lift_m']:.2f} m")
    print(f"{name}, by turn rate: " + "; ".join(parts))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("model")
    parser.add_argument("datasets", nargs="+")
    parser.add_argument("--min-lift", type=float, default=0.15, help="m: ankles this far apart in height")
    parser.add_argument("--first-part", type=float, default=1.0,
                        help="score the first this fraction of every dataset (0.8: a training session's fitted part)")
    parser.add_argument("--by-turn", action="store_true", help="also split the lifted frames by turn rate")
    args = parser.parse_args()
    if not 0.0 < args.first_part <= 1.0:
        parser.error(f"--first-part must be in (0, 1], not {args.first_part}")
    predictions, truths, rates = [], [], []
    try:
        model = PoseModel(args.model)
        for path in args.datasets:
            dataset = Dataset.load(path)
            dataset = dataset.subset(np.arange(max(1, int(len(dataset) * args.first_part))))
            predicted = model.predict_maps(dataset.features, dataset.origins, dataset.channels)
            predictions.append(predicted)
            truths.append(dataset.joints)
            rates.append(turn_rate(dataset.joints, dataset.stamps_ns))
            report(Path(path).name, predicted, dataset.joints, args.min_lift)
            if args.by_turn:
                report_by_turn(Path(path).name, predicted, dataset.joints, rates[-1], args.min_lift)
        if len(args.datasets) > 1:
            report("all", np.concatenate(predictions), np.concatenate(truths), args.min_lift)
            if args.by_turn:
                report_by_turn("all", np.concatenate(predictions), np.concatenate(truths), np.concatenate(rates),
                               args.min_lift)
    except (RadarposeError, ValueError, OSError) as error:
        sys.stderr.write(f"lifted_foot: {error}\n")
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
