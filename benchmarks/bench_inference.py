"""Benchmark: pose inference per frame (feature map + normalisation + onnxruntime), one thread.

    PYTHONPATH=. .venv/bin/python benchmarks/bench_inference.py [--model config/models/pose_sim.onnx] [--clouds sim]
    PYTHONPATH=. .venv/bin/python benchmarks/bench_inference.py --model config/models/pose_mars.onnx --clouds mars
    PYTHONPATH=. .venv/bin/python benchmarks/bench_inference.py --model A.onnx --model B.onnx --repeat 3

Runs the model one frame at a time, as the pose_inference node does, and prints
the median and 99th percentile; then the same clouds in one batch, as
offline evaluation does. With several ``--model``, every frame goes through each
model in turn, so that the shared machine's load falls on all of them alike.
Clouds: ``sim`` runs 10 s of a simulated person (held-out
subject 28, seed 228) through the default raw-ADC chain (what /radar/points carries:
9 frames, about 3,000 points); ``mars`` takes the real MARS clouds of subject 4
(../shared/data/mars, in windows of as many frames as the model's metadata says: 9 for pose_mars).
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

from radarpose_ros.core.dsp.pipeline import PipelineParams, PoseStage  # noqa: E402
from radarpose_ros.core.dsp.pointcloud import SlidingWindow  # noqa: E402
from radarpose_ros.core.pose.model import PoseModel  # noqa: E402
from radarpose_ros.offline.mars import read_pair  # noqa: E402


def simulated_clouds(seconds: float = 10.0, seed: int = 228) -> list[np.ndarray]:
    from radarpose_ros.core.dsp.pipeline import PipelineParams, RawChain
    from radarpose_ros.core.radar.adc import raw_to_cube
    from radarpose_ros.core.radar.config import load_cfg
    from radarpose_ros.core.sim.scene import SceneSpec, SimulatedScene
    from radarpose_ros.paths import DEFAULT_RADAR_CFG, config_path

    config = load_cfg(config_path(DEFAULT_RADAR_CFG))
    scene = SimulatedScene(config, SceneSpec(duration_s=seconds, seed=seed))
    chain = RawChain(PipelineParams.from_file(config_path("awr1843_live.yaml")))
    clouds = []
    for index in range(scene.frames):
        words, _ = scene.frame(index)
        clouds.append(chain.cloud(raw_to_cube(words, config), config, index))
    return clouds[chain.clouds.window.frames:]


def mars_clouds(data: Path, window: int) -> list[np.ndarray]:
    _, clouds, _ = read_pair(data / "subject4_radar_validate.csv", data / "subject4_kinect_validate.csv")
    frames = SlidingWindow(window)
    return [frames.push(cloud) for cloud in clouds]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--model", action="append",
                        help="a model (repeat to compare: each frame goes through every model in turn)")
    parser.add_argument("--clouds", choices=("sim", "mars"), default="sim")
    parser.add_argument("--data", default=str(REPO.parent / "shared" / "data" / "mars"))
    parser.add_argument("--repeat", type=int, default=1, help="passes over the clouds")
    args = parser.parse_args()
    paths = args.model or [str(REPO / "config" / "models" / "pose_sim.onnx")]
    models = [PoseModel(path) for path in paths]
    windows = {model.metadata.window for model in models}
    if args.clouds == "mars" and len(windows) > 1:
        parser.error(f"models to compare on MARS clouds need the same window; these have {sorted(windows)}")
    clouds = simulated_clouds() if args.clouds == "sim" else mars_clouds(Path(args.data), windows.pop())
    period_ns = 100_000_000 if args.clouds == "mars" else 33_333_333  # MARS records at 10 Hz, ours at 30
    for model in models:
        for cloud in clouds[:50]:
            model.predict(cloud)
    # A model with temporal context also keeps the stream's recent windows and takes the earlier one's views,
    # as PoseStage does for the node (None for a model without).
    stages = [PoseStage(model, PipelineParams()) for model in models]
    features: list[list[float]] = [[] for _ in models]
    total: list[list[float]] = [[] for _ in models]
    earlier: list[list] = [[] for _ in models]
    for repeat in range(args.repeat):
        for k, cloud in enumerate(clouds):
            stamp_ns = (repeat * len(clouds) + k) * period_ns
            for m, (model, stage) in enumerate(zip(models, stages)):
                t0 = time.perf_counter()
                f = model.encode(cloud)
                before = stage.earlier(stamp_ns, f)
                t1 = time.perf_counter()
                model.predict_encoded([f], [before])
                t2 = time.perf_counter()
                features[m].append((t1 - t0) * 1e3)
                total[m].append((t2 - t0) * 1e3)
                if repeat == 0:
                    earlier[m].append(before)
    points = statistics.median(len(c) for c in clouds)
    for m, (path, model) in enumerate(zip(paths, models)):
        t0 = time.perf_counter()
        model.predict_encoded([model.encode(cloud) for cloud in clouds], earlier[m])
        batched = (time.perf_counter() - t0) * 1e3 / len(clouds)
        print(f"{Path(path).name}, {len(clouds)} {args.clouds} clouds (median {points:.0f} points) on "
              f"{model.providers}: feature map median {statistics.median(features[m]):.3f} ms; one frame at a "
              f"time: median {statistics.median(total[m]):.3f} ms, p99 {np.percentile(total[m], 99):.3f} ms; "
              f"in one batch: {batched:.3f} ms per frame")


if __name__ == "__main__":
    main()
