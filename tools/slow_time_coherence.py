"""How still is each reflector? The slow-time phase coherence of the zero-Doppler bin, and the clouds' micro_motion.

    PYTHONPATH=. .venv/bin/python tools/slow_time_coherence.py [--category "1 person, poses (reference)"] \
        [--seed 9500] [--frames 75] [--window 15]

A simulated session of benchmarks/bench_people.py (by default its reference: one person holding their
first pose in the furnished default room with floor multipath). First, through the range-Doppler stage:
for every range bin among the strongest tenth, over windows of ``--window`` frames, |mean z| / mean |z|
of the zero-Doppler value z of each virtual channel, averaged over the channels. 1 is a reflector whose
phase does not move (furniture, walls, the board's leakage); a person's breathing and sway (core.sim.body
MicroMotion: millimetres, tens of radians at 77 GHz) bring it well below. Then, through the nodes' chain:
the ``micro_motion`` field of the clouds' points (core.dsp.pointcloud) on the person candidates and on
the others (core.pose.people), frame by frame after the window fills. A still person and a table look
alike in the Doppler bins (docs/models.md, "Several people"); this is what tells them apart.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchmarks.bench_people import categories  # noqa: E402
from radarpose_ros.core.dsp.pipeline import PipelineParams, RawChain  # noqa: E402
from radarpose_ros.core.dsp.pointcloud import micro_motion  # noqa: E402
from radarpose_ros.core.dsp.range_doppler import RangeDopplerProcessor  # noqa: E402
from radarpose_ros.core.pose.metrics import pelvis_xy  # noqa: E402
from radarpose_ros.core.pose.people import segment  # noqa: E402
from radarpose_ros.core.radar.adc import raw_to_cube  # noqa: E402
from radarpose_ros.core.radar.config import load_cfg  # noqa: E402
from radarpose_ros.core.sim.scene import SceneSpec, SimulatedScene  # noqa: E402


def coherence(values: np.ndarray) -> np.ndarray:
    """[range] |mean z| / mean |z| over the frames of ``values`` [frames, channels, range], channel-averaged:
    1 - the clouds' micro_motion of every range bin's zero-Doppler cell."""
    cells = values.transpose(2, 0, 1)  # [range, frames, channels], as a detection's snapshots
    return 1.0 - micro_motion(cells, np.ones(len(cells), dtype=bool))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--category", default="1 person, poses (reference)", help="a bench_people.py category")
    parser.add_argument("--seed", type=int, default=9500)
    parser.add_argument("--frames", type=int, default=75, help="frames simulated (the first pose lasts 2.5 s or more)")
    parser.add_argument("--window", type=int, default=15, help="frames per coherence window")
    args = parser.parse_args()
    config = load_cfg(REPO / "config" / "awr1843_pose.cfg", log=lambda _: None)
    scene = SimulatedScene(config, SceneSpec(seed=args.seed, **categories(10.0)[args.category]))
    front = RangeDopplerProcessor(config)
    chain = RawChain(PipelineParams().with_mounting(scene.mounting))
    zero = []
    truths = []
    on: dict[str, list[tuple[int, float]]] = {"people": [], "others": []}
    for k in range(args.frames):
        words, truths = scene.frame(k)
        cube = raw_to_cube(words, config)
        zero.append(front.process(cube)[0][front.doppler_offset].copy())
        cloud = chain.cloud(cube, config, k)
        if k < 9:  # the window fills
            continue
        pelvises = np.array([pelvis_xy(t.joints) for t in truths])
        xyz = np.stack([cloud["x"], cloud["y"], cloud["z"]], axis=1)
        for candidate in segment(xyz, cloud["intensity"]):
            micro = cloud["micro_motion"][candidate.indices]
            still = cloud["velocity"][candidate.indices] == 0
            near = np.hypot(*(pelvises - candidate.centre).T).min() < 0.5
            on["people" if near else "others"].append((int((micro >= 0.3).sum()), float(np.median(micro[still]))))
    values = np.array(zero)  # [frames, channels, range]
    starts = range(0, len(values) - args.window + 1, max(1, args.window // 2))
    still = np.mean([coherence(values[s:s + args.window]) for s in starts], axis=0)
    power = (np.abs(values) ** 2).mean(axis=(0, 1))
    person = np.linalg.norm(truths[0].joints, axis=1)
    print(f"seed {args.seed}, {args.frames} frames, windows of {args.window}; the person spans "
          f"{person.min():.2f}-{person.max():.2f} m")
    for b in np.flatnonzero(power > np.percentile(power, 90)):
        r = b * front.range_bin_m
        what = "person" if person.min() - 0.1 <= r <= person.max() + 0.1 else ""
        print(f"  range {r:5.2f} m  power {10 * np.log10(power[b]):4.0f} dB  coherence {still[b]:.3f}  {what}")
    print("micro_motion of the clouds' candidates, frame by frame (frames 9 on):")
    for name, rows in on.items():
        if not rows:
            print(f"  {name}: none")
            continue
        counts, medians = np.array(rows).T
        print(f"  {name}: {len(rows)} candidate-frames; points at 0.3 or more: fewest {counts.min():.0f}, most {counts.max():.0f}, median "
              f"{np.median(counts):.0f}; median over the still points: 10/50/90th percentile "
              f"{np.percentile(medians, 10):.2f} / {np.median(medians):.2f} / {np.percentile(medians, 90):.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
