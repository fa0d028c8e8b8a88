"""Benchmark: pose inference per frame (feature map + normalisation + onnxruntime), one thread.

    PYTHONPATH=. .venv/bin/python benchmarks/bench_inference.py [--model config/models/pose_mars.onnx]

Runs the model on real MARS clouds (../shared/data/mars, subject 4) one frame at a
time, as the pose_inference node does, and prints the median and 99th percentile.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from radarpose_ros.mars import read_pair  # noqa: E402
from radarpose_ros.pose_model import PoseModel  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--model", default=str(REPO / "config" / "models" / "pose_mars.onnx"))
    parser.add_argument("--data", default=str(REPO.parent / "shared" / "data" / "mars"))
    args = parser.parse_args()
    _, clouds, _ = read_pair(Path(args.data) / "subject4_radar_validate.csv",
                             Path(args.data) / "subject4_kinect_validate.csv")
    model = PoseModel(args.model)
    for cloud in clouds[:50]:
        model.predict(cloud)
    features, total = [], []
    for cloud in clouds:
        t0 = time.perf_counter()
        f = model.features(cloud)
        t1 = time.perf_counter()
        model.predict_features(f[None])
        t2 = time.perf_counter()
        features.append((t1 - t0) * 1e3)
        total.append((t2 - t0) * 1e3)
    print(f"{len(clouds)} frames on {model.providers}: feature map median {statistics.median(features):.3f} ms; "
          f"total median {statistics.median(total):.3f} ms, p99 {np.percentile(total, 99):.3f} ms")


if __name__ == "__main__":
    main()
