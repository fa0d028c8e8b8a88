"""Benchmark: simulated raw frames per second on one core, by scatterer count and for whole scenes.

    OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_simulator.py

The study's configuration (37 loops x 12 virtual channels x 142 samples). A
frame is everything the fake DCA1000 streams: the paths' sum, the static part
(leakage, clutter), receiver noise and quantisation to int16 words. Scenes add
the body model (surface points, velocities, back-face culling) per frame.
Times are medians over ``--frames`` frames.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from radarpose_ros.core.radar.config import load_cfg  # noqa: E402
from radarpose_ros.core.sim.fmcw import FmcwSimulator, FrontEnd, Scatterers, direct_paths  # noqa: E402
from radarpose_ros.core.sim.scene import SceneSpec, SimulatedScene  # noqa: E402


def median_ms(call, frames: int) -> float:
    call(0)
    times = []
    for k in range(1, frames + 1):
        start = time.perf_counter()
        call(k)
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--json", help="also write the results here")
    args = parser.parse_args()
    config = load_cfg(REPO / "config" / "awr1843_pose.cfg", log=lambda _: None)
    rows = []
    rng = np.random.default_rng(0)
    simulator = FmcwSimulator(config, FrontEnd(), seed=0)
    for count in (500, 1000, 2000, 3000, 5000):
        scatterers = Scatterers(rng.uniform([1, -1.5, -1], [4.5, 1.5, 1], (count, 3)), rng.normal(0, 0.3, (count, 3)),
                                rng.uniform(0, 0.01, count))
        paths = direct_paths(scatterers, config, simulator.front_end)
        ms = median_ms(lambda k: simulator.frame_words(paths, k), args.frames)
        rows.append({"case": f"{count} moving scatterers", "paths": count, "ms_per_frame": ms})
    for name, spec in (("1 person, furnished room", SceneSpec(duration_s=60, seed=1)),
                       ("2 people, furnished room", SceneSpec(duration_s=60, seed=1, subjects=2)),
                       ("2 people, room, floor multipath", SceneSpec(duration_s=60, seed=1, subjects=2,
                                                                     multipath=True))):
        scene = SimulatedScene(config, spec)
        paths = len(scene.paths(0)[0])
        ms = median_ms(scene.frame, args.frames)
        rows.append({"case": name, "paths": paths, "static_scatterers": scene.clutter_count, "ms_per_frame": ms})
    print(f"{'case':<34} {'paths':>6} {'ms/frame':>9} {'frames/s':>9}")
    for row in rows:
        row["frames_per_s"] = 1e3 / row["ms_per_frame"]
        print(f"{row['case']:<34} {row['paths']:>6} {row['ms_per_frame']:9.2f} {row['frames_per_s']:9.1f}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
