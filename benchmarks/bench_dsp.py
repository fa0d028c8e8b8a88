"""Benchmark: the range-Doppler / CFAR / MVDR chain per frame, next to OpenRadar, in one process.

    python3 -m venv /tmp/orvenv && /tmp/orvenv/bin/pip install openradar==1.0.1 numpy scipy numba scikit-learn
    OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 PYTHONPATH=. /tmp/orvenv/bin/python benchmarks/bench_dsp.py

Our core modules need only NumPy and SciPy, so both chains run in the same
interpreter on the same frames: the study's configuration (37 loops x 12
virtual channels x 142 samples), a scene of point targets giving about 100
CFAR detections per frame, 9 frames of snapshots. Times are medians over
``--frames`` frames, one thread.
"""
from __future__ import annotations

import argparse
import itertools
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Iterator

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from radarpose_ros.core.dsp.cfar import CfarParams  # noqa: E402
from radarpose_ros.core.dsp.detections import RangeDopplerFrontEnd  # noqa: E402
from radarpose_ros.core.dsp.mvdr import SELECTIONS, MvdrEstimator, MvdrParams  # noqa: E402
from radarpose_ros.core.dsp.pointcloud import points_from_angles  # noqa: E402
from radarpose_ros.core.radar.adc import cube_to_raw, raw_to_cube  # noqa: E402
from radarpose_ros.core.radar.config import load_cfg  # noqa: E402
from radarpose_ros.core.radar.test_pattern import point_target_cube  # noqa: E402


def scene(config, frames: int, targets: int = 30, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    ranges = rng.uniform(1.0, 4.5, targets)
    azimuths = np.radians(rng.uniform(-50, 50, targets))
    elevations = np.radians(rng.uniform(-20, 20, targets))
    velocities = rng.uniform(-1.0, 1.0, targets)
    amplitudes = rng.uniform(100, 1000, targets)
    cubes = []
    for k in range(frames):
        cube = sum(point_target_cube(config, r, velocity_m_s=v, azimuth_rad=a, elevation_rad=e, amplitude=amp,
                                     frame_index=k * 1000 + i, noise_std=0.0)
                   for i, (r, v, a, e, amp) in enumerate(zip(ranges, velocities, azimuths, elevations, amplitudes)))
        cube += (rng.standard_normal(cube.shape) + 1j * rng.standard_normal(cube.shape)) * 7
        cubes.append(cube_to_raw(cube, config))
    return cubes


def run_ours(config, raws, detections_wanted: int, period_s: float = 0.0,
             mvdr: MvdrParams = MvdrParams()) -> Iterator[dict[str, float] | None]:
    """The node's code path: raw_to_cube, RangeDopplerFrontEnd.process, MvdrEstimator.estimate, points.
    Yields each frame's stage times (ms; None while the snapshot history fills).

    The range-Doppler and CFAR stages are timed again on their own (same input)
    for the breakdown; "snapshots" is the rest of the front end.
    """
    front = RangeDopplerFrontEnd(config, cfar=CfarParams(max_detections=detections_wanted))
    estimator = MvdrEstimator(front.azimuth_index, front.elevation_index, mvdr)
    for k, raw in enumerate(raws):
        if period_s:
            time.sleep(period_s)
        t0 = time.perf_counter()
        cube = raw_to_cube(raw, config)
        t1 = time.perf_counter()
        det = front.process(cube, k)
        t2 = time.perf_counter()
        angles = estimator.estimate(det.snapshots, det.snr_db)  # as mvdr_pointcloud calls it
        t3 = time.perf_counter()
        points_from_angles(det.range_m[angles.detection], det.velocity_m_s[angles.detection], angles.u, angles.w,
                           angles.power)
        t4 = time.perf_counter()
        if period_s:
            time.sleep(period_s)  # the breakdown, idle before it as the chain was
        s0 = time.perf_counter()
        _, power = front.processor.process(cube)
        s1 = time.perf_counter()
        front.cfar.detect(power, front.range_slice)
        s2 = time.perf_counter()
        if k < 9:  # the snapshot history is not full yet
            yield None
            continue
        stages = {"raw_to_cube": t1 - t0, "range_doppler": s1 - s0, "cfar": s2 - s1,
                  "snapshots": (t2 - t1) - (s2 - s0), "mvdr": t3 - t2, "points": t4 - t3, "total": t4 - t0}
        yield {**{name: value * 1e3 for name, value in stages.items()}, "detections": len(det)}


def run_openradar(config, raws, detections_wanted: int, period_s: float = 0.0) -> Iterator[dict[str, float] | None]:
    """OpenRadar's functions on the same frames; yields each frame's stage times as run_ours."""
    import mmwave.dsp as dsp
    from mmwave.dataloader import DCA1000
    from mmwave.dsp.utils import Window

    ula = config.azimuth_ula_channels()
    grid = np.radians(np.arange(-70, 71, 1.0))
    steering = np.exp(1j * np.pi * np.outer(np.arange(len(ula)), np.sin(grid))).T.astype(np.complex64)  # [G, 8]
    history = []
    for k, raw in enumerate(raws):
        if period_s:
            time.sleep(period_s)
        d0 = time.perf_counter()
        # OpenRadar's own LVDS decoding of the same words, timed on its own: it assumes I0 I1 Q0 Q1, so the
        # chain below is fed our decoding (the same data for both chains) and only the time counts.
        DCA1000.organize(raw, config.chirp_loops * config.num_tx_slots, config.rx_count, config.samples_per_chirp)
        decode_ms = (time.perf_counter() - d0) * 1e3
        cube = raw_to_cube(raw, config)  # [loops, channels, samples]
        # OpenRadar wants chirps in TX order along axis 0: [loops * slots, rx, samples].
        chirps = cube.reshape(config.chirp_loops, config.num_tx_slots, config.rx_count, -1).reshape(
            config.chirp_loops * config.num_tx_slots, config.rx_count, -1)
        if period_s:
            time.sleep(period_s)
        t0 = time.perf_counter()
        radar_cube = dsp.range_processing(chirps, window_type_1d=Window.HANNING)
        t1 = time.perf_counter()
        det_matrix, aoa_input = dsp.doppler_processing(radar_cube, num_tx_antennas=config.num_tx_slots,
                                                       clutter_removal_enabled=False, window_type_2d=Window.HANNING,
                                                       interleaved=True, accumulate=True)
        t2 = time.perf_counter()
        # OpenRadar's 2D CA-CFAR as in its examples: 1D CA-CFAR along each axis, both must fire.
        fft2d_sum = det_matrix.astype(np.float64)
        thresh_range, _ = np.apply_along_axis(func1d=dsp.ca_, axis=0, arr=fft2d_sum.T, l_bound=1.5, guard_len=4,
                                              noise_len=16)
        thresh_doppler, _ = np.apply_along_axis(func1d=dsp.ca_, axis=0, arr=fft2d_sum, l_bound=1.5, guard_len=1,
                                                noise_len=2)
        hits = (fft2d_sum > thresh_doppler) & (fft2d_sum.T > thresh_range).T
        rows, cols = np.nonzero(hits)
        strongest = np.argsort(-fft2d_sum[rows, cols])[:detections_wanted]
        rows, cols = rows[strongest], cols[strongest]  # rows: range bins, cols: Doppler bins
        t3 = time.perf_counter()
        history.append(aoa_input)
        history = history[-9:]
        for r, d in zip(rows, cols) if len(history) == 9 else ():
            x = np.stack([h[r, :, d] for h in history], axis=1)[ula]  # [8 channels, 9 snapshots]
            dsp.aoa_capon(x, steering)
        t4 = time.perf_counter()
        if k < 9:
            yield None
            continue
        stages = {"range": t1 - t0, "doppler": t2 - t1, "cfar": t3 - t2, "capon": t4 - t3, "total": t4 - t0}
        yield {**{name: value * 1e3 for name, value in stages.items()}, "detections": len(rows),
               "decode": decode_ms, "total_with_decode": decode_ms + (t4 - t0) * 1e3}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--detections", type=int, default=100)
    parser.add_argument("--skip-openradar", action="store_true")
    parser.add_argument("--block", type=int, default=10, help="frames per turn of each chain (they alternate)")
    parser.add_argument("--period", type=float, default=0.0,
                        help="sleep this long before each frame (0.033: as a live node idles between frames; on "
                             "a virtual machine a CPU that has idled runs the next frame several times slower)")
    parser.add_argument("--selection", action="append", choices=SELECTIONS,
                        help="MVDR angle selection of our chain (repeatable: one chain each, in the same turns; "
                             f"default: {MvdrParams().selection})")
    parser.add_argument("--out", default=str(REPO / "bench_out" / "dsp.json"))
    args = parser.parse_args()
    config = load_cfg(REPO / "config" / "awr1843_pose.cfg")
    raws = scene(config, args.frames + 9)
    selections = args.selection or [MvdrParams().selection]
    chains = {("ours" if len(selections) == 1 else f"ours ({name})"):
              run_ours(config, raws, args.detections, args.period, MvdrParams(selection=name)) for name in selections}
    if not args.skip_openradar:
        chains["openradar"] = run_openradar(config, raws, args.detections, args.period)
    # In turns of --block frames: within a turn a chain runs warm, frame after frame, as it would alone;
    # the turns alternate so that both see the machine's speed, which drifts on a shared machine.
    results: dict[str, dict[str, list[float]]] = {name: {} for name in chains}
    remaining = len(raws)
    while remaining > 0:
        for name, chain in chains.items():
            for stages in itertools.islice(chain, min(args.block, remaining)):
                for stage, value in (stages or {}).items():
                    results[name].setdefault(stage, []).append(value)
        remaining -= args.block
    summary = {impl: {stage: statistics.median(values) for stage, values in times.items()}
               for impl, times in results.items()}
    for impl, stages in summary.items():
        print(impl + ": " + ", ".join(f"{stage} {value:.3f}" + ("" if stage == "detections" else " ms")
                                      for stage, value in stages.items()))
    if "openradar" in summary:
        ours, theirs = summary[next(iter(chains))]["total"], summary["openradar"]
        print(f"ratio ours/openradar: {ours / theirs['total']:.3f} against its four stages (range, Doppler, CFAR, "
              f"Capon), {ours / theirs['total_with_decode']:.3f} against them and its LVDS decoding")
    out = Path(args.out)
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
