"""What several people side by side cost each one: their cloud together, alone, thinned and superposed.

    PYTHONPATH=. .venv/bin/python tools/people_split.py [--model config/models/pose_motion.onnx] \
        [--category "3 people, poses"] [--seed 9500] [--seconds 10] [--params FILE]

A session of benchmarks/bench_people.py (by default its first three people holding poses 0.9 m apart),
run through the nodes' chain (core.dsp.pipeline.RawChain) once with everyone and once with each person
alone (SceneSpec.only_person: the same body, place, poses, room and noise). Each person's share of a
cloud is its points nearer to them than to anyone else (pelvis on the floor plane, the true one) and
within 0.7 m of them (core.pose.people.person_shares, as training data of several people are cut): the
best split any segmentation could make. The model's network then runs on the
share of four clouds per person and frame (its raw output: no height adaptation, no tracking):

- ``alone``: the cloud of the person alone;
- ``alone, thinned``: that cloud with points dropped at random down to the number of the together share;
- ``alone clouds superposed``: the alone clouds of everyone put together, so the share also holds the
  neighbours' points that reach into it, but no range-Doppler cell is shared;
- ``together``: the cloud of the session with everyone.

Thinned against alone is what fewer points cost, superposed against alone what the neighbours' points
cost, together against superposed what sharing the cells costs (docs/models.md, "Several people").
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchmarks.bench_people import WARM_UP, categories  # noqa: E402
from radarpose_ros.core.dsp.pipeline import PipelineParams, RawChain  # noqa: E402
from radarpose_ros.core.pose.metrics import mpjpe, pelvis_xy  # noqa: E402
from radarpose_ros.core.pose.model import PoseModel  # noqa: E402
from radarpose_ros.core.pose.people import person_shares  # noqa: E402
from radarpose_ros.core.radar.adc import raw_to_cube  # noqa: E402
from radarpose_ros.core.radar.config import load_cfg  # noqa: E402
from radarpose_ros.core.sim.scene import SceneSpec, SimulatedScene  # noqa: E402

VARIANTS = ("alone", "alone, thinned", "alone clouds superposed", "together")


def session_clouds(config, spec: SceneSpec, base: PipelineParams):
    """[(cloud, truths)] of every frame after the warm-up, and the pipeline's mounting."""
    scene = SimulatedScene(config, spec)
    params = base.with_mounting(scene.mounting)
    chain = RawChain(params)
    frames = []
    for k in range(scene.frames):
        words, truths = scene.frame(k)
        cloud = chain.cloud(raw_to_cube(words, config), config, k)
        if k >= WARM_UP:
            frames.append((cloud, truths))
    return frames, params.pose_mounting


def share(cloud: np.ndarray, pelvises: np.ndarray, person: int) -> np.ndarray:
    """``person``'s share of ``cloud`` (core.pose.people.person_shares about the true ``pelvises`` [P, 2])."""
    return cloud[person_shares(np.stack([cloud["x"], cloud["y"]], axis=1), pelvises)[person]]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--model", default=str(REPO / "config" / "models" / "pose_motion.onnx"))
    parser.add_argument("--category", default="3 people, poses")
    parser.add_argument("--seed", type=int, default=9500)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--params", help="ROS parameter file: the pipeline's values over the defaults")
    args = parser.parse_args()
    config = load_cfg(REPO / "config" / "awr1843_pose.cfg", log=lambda _: None)
    base = PipelineParams.from_file(args.params) if args.params else PipelineParams()
    spec = categories(args.seconds)[args.category]
    model = PoseModel(args.model)
    together, mounting = session_clouds(config, SceneSpec(seed=args.seed, **spec), base)
    alone = [session_clouds(config, SceneSpec(seed=args.seed, only_person=j, **spec), base)[0]
             for j in range(spec["subjects"])]
    rng = np.random.default_rng(0)
    errors = {name: [] for name in VARIANTS}
    points = {name: [] for name in VARIANTS}
    for f, (cloud, truths) in enumerate(together):
        pelvises = np.array([pelvis_xy(t.joints) for t in truths])
        superposed = np.concatenate([alone[j][f][0] for j in range(len(truths))])
        for j, truth in enumerate(truths):
            own = share(alone[j][f][0], pelvises, j)
            shared = share(cloud, pelvises, j)
            thinned = own[rng.choice(len(own), size=min(len(shared), len(own)), replace=False)]
            clouds = dict(zip(VARIANTS, (own, thinned, share(superposed, pelvises, j), shared)))
            encoded = [model.encode(mounting.cloud_to_canonical(c)) for c in clouds.values()]
            for name, c, joints in zip(VARIANTS, clouds.values(),
                                       model.predict_encoded(encoded, [None] * len(encoded), 64)):
                joints = mounting.canonical_to_radar(joints)
                errors[name].append(mpjpe(joints[None], truth.joints[None]))
                points[name].append(len(c))
    print(f"{args.category}, seed {args.seed}, {len(together)} frames x {spec['subjects']} people, "
          f"{Path(args.model).name} (network alone)")
    for name in VARIANTS:
        print(f"  {name:<26} MPJPE {np.mean(errors[name]) * 100:5.1f} cm   "
              f"points a window, median {np.median(points[name]):6.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
