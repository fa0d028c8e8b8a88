"""Benchmark: how much slower code runs when it has not run for a while (the 30 frames/s penalty).

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. .venv/bin/python benchmarks/bench_idle.py [--json bench_out/idle.json]

Every node of the graph runs its code once per radar frame and waits about
33 ms in between. This script times single calls of a few workloads, from a
NumPy scalar addition to the whole DSP chain, right after a gap of 0 to 33 ms
since the previous call, the gap spent in one of two ways:

- ``sleep``: the thread sleeps (the CPU may idle, as a node's does between frames);
- ``spin``: the thread stays busy in a small Python loop of its own (the CPU never
  idles, but the workload's code and data are not touched).

If only ``sleep`` is slow, the cost is waking an idle CPU (C-states, frequency);
if ``spin`` is as slow, it is the workload's code and data leaving the caches
while other code (on a virtual machine: other guests too) runs. Medians over
``--repeats`` calls, one thread.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

GAPS_MS = (0.0, 0.1, 1.0, 5.0, 15.0, 33.0)


def workloads() -> dict:
    """name -> a callable doing one unit of work (everything it needs built beforehand)."""
    from bench_dsp import scene  # the DSP benchmark's frames: about 100 detections each

    from radarpose_ros.core.dsp.cfar import CfarParams
    from radarpose_ros.core.dsp.detections import RangeDopplerFrontEnd
    from radarpose_ros.core.dsp.mvdr import MvdrEstimator
    from radarpose_ros.core.dsp.pointcloud import points_from_angles
    from radarpose_ros.core.radar.adc import raw_to_cube
    from radarpose_ros.core.radar.config import load_cfg

    config = load_cfg(REPO / "config" / "awr1843_pose.cfg")
    raws = scene(config, 12)
    front = RangeDopplerFrontEnd(config, cfar=CfarParams(max_detections=100))
    estimator = MvdrEstimator(front.azimuth_index, front.elevation_index)
    state = {"k": 0}
    for k, raw in enumerate(raws[:9]):  # fill the snapshot history
        front.process(raw_to_cube(raw, config), k)

    def chain() -> None:
        k = state["k"] = state["k"] + 1
        det = front.process(raw_to_cube(raws[k % len(raws)], config), k)
        angles = estimator.estimate(det.snapshots)
        points_from_angles(det.range_m[angles.detection], det.velocity_m_s[angles.detection], angles.u, angles.w,
                           angles.power)

    small = np.ones(8)
    return {
        "Python: sum(range(100))": lambda: sum(range(100)),
        "NumPy: one scalar np.add": lambda: np.add(1.0, 2.0),
        "NumPy: x + x, 8 elements": lambda: small + small,
        "raw_to_cube (252 kB frame)": lambda: raw_to_cube(raws[0], config),
        "DSP chain (raw frame -> points)": chain,
    }


def time_after_gap(work, gap_s: float, mode: str, repeats: int) -> float:
    """Median ms of one call of ``work`` made ``gap_s`` after the previous one ended."""
    times = []
    for _ in range(repeats):
        if gap_s:
            if mode == "sleep":
                time.sleep(gap_s)
            else:
                start = time.perf_counter()
                while time.perf_counter() - start < gap_s:
                    pass
        t0 = time.perf_counter()
        work()
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=40)
    parser.add_argument("--json", default="")
    args = parser.parse_args()
    sys.path.insert(0, str(REPO / "benchmarks"))
    results: dict[str, dict[str, float]] = {}
    print("median ms per call after a gap of (ms), sleeping / spinning:")
    print(f"{'workload':34s}" + "".join(f"{g:>16g}" for g in GAPS_MS))
    for name, work in workloads().items():
        for _ in range(20):
            work()  # warm
        row = {}
        for gap in GAPS_MS:
            for mode in (("sleep", "spin") if gap else ("sleep",)):
                row[f"{mode} {gap:g}"] = time_after_gap(work, gap / 1e3, mode, args.repeats)
        results[name] = row
        cells = [f"{row['sleep 0']:.4f}"] + [f"{row[f'sleep {g:g}']:.4f}/{row[f'spin {g:g}']:.4f}"
                                              for g in GAPS_MS[1:]]
        print(f"{name:34s}" + "".join(f"{c:>16s}" for c in cells))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
