"""How still is each reflector? The slow-time phase coherence of the zero-Doppler bin, per range bin.

    PYTHONPATH=. .venv/bin/python tools/slow_time_coherence.py [--seed 9500] [--frames 75] [--window 15]

A simulated session of one person holding their first pose in the furnished default room with floor
multipath (benchmarks/bench_people.py's reference category), through the range-Doppler stage. For every
range bin among the strongest tenth, over windows of ``--window`` frames: |mean z| / mean |z| of the
zero-Doppler value z of each virtual channel, averaged over the channels. 1 is a reflector whose phase
does not move (furniture, walls, the board's leakage); a person's breathing and sway (core.sim.body
MicroMotion: millimetres, tens of radians at 77 GHz) bring it well below. A still person and a table look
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
from radarpose_ros.core.dsp.range_doppler import RangeDopplerProcessor  # noqa: E402
from radarpose_ros.core.radar.adc import raw_to_cube  # noqa: E402
from radarpose_ros.core.radar.config import load_cfg  # noqa: E402
from radarpose_ros.core.sim.scene import SceneSpec, SimulatedScene  # noqa: E402


def coherence(values: np.ndarray) -> np.ndarray:
    """[range] |mean z| / mean |z| over the frames of ``values`` [frames, channels, range], channel-averaged."""
    return (np.abs(values.mean(axis=0)) / np.maximum(np.abs(values).mean(axis=0), 1e-30)).mean(axis=0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seed", type=int, default=9500)
    parser.add_argument("--frames", type=int, default=75, help="frames simulated (the first pose lasts 2.5 s or more)")
    parser.add_argument("--window", type=int, default=15, help="frames per coherence window")
    args = parser.parse_args()
    config = load_cfg(REPO / "config" / "awr1843_pose.cfg", log=lambda _: None)
    scene = SimulatedScene(config, SceneSpec(seed=args.seed, **categories(10.0)["1 person, poses (reference)"]))
    front = RangeDopplerProcessor(config)
    zero = []
    truths = []
    for k in range(args.frames):
        words, truths = scene.frame(k)
        zero.append(front.process(raw_to_cube(words, config))[0][front.doppler_offset].copy())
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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
