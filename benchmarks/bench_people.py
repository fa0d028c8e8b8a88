"""Several people: found and false people, identity switches and per-person MPJPE (core.dsp.pipeline.PeopleStage).

Simulated held-out sessions (seeds 9500+, people never trained on) of 2 and 3 people, at least 0.8 m
apart: standing people changing poses (the study's and everyday ones), and people following held-out
motion-capture clips in lanes 0.8 m apart (walking, dancing), and two walkers crossing the view in depth
bands 0.8 m apart, passing each other on the same bearing (``SceneSpec.crossing``). Every session runs through the nodes'
pipeline in-process (core.dsp.pipeline: RawChain with the default region of interest, y +-2 m, then
PeopleStage) against its exact truth. Per frame, true and estimated people are matched by the Hungarian
method on pelvis distance within 0.5 m (core.pose.metrics.PeopleScore, as `radarpose evaluate` does). Reported per category, as `radarpose evaluate --json` would:
``found_rate`` (true person-frames with a match), ``false_people_rate`` (frames with an unmatched
estimate), ``id_switches`` (a true person's matched track_id changing) and their rate per minute,
``mpjpe_m`` over the matched people; after a warm-up of 25 frames (the snapshot history, the cloud
window and the track confirmation). A new person is only reported once they have moved, in Doppler or in
the phase of their echo (core.pose.tracking, core.dsp.pointcloud ``micro_motion``), so
``found_once_moved_rate`` also scores each true person only from the first frame in which one of their
joints moved at 0.5 m/s or faster (for clouds whose points do not say what moved in phase, people who
hold their first pose from the start are not found until then). ``--alone`` also runs every person of
the sessions of several people on their own (``SceneSpec.only_person``: the same body, place and poses or
path, room and noise, the others left out) and reports ``mpjpe_alone_m`` and ``alone_ratio`` (MPJPE with
the others over MPJPE alone): what the other people cost, apart from where each person stands.
``--model`` again scores several models side by side on the same sessions: each frame is simulated and
turned into a cloud once, and each model has its own PeopleStage (tracks, height adaptation, smoothing).

    PYTHONPATH=. .venv/bin/python benchmarks/bench_people.py --seconds 10 --sessions 2 --json people.json
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from radarpose_ros.core.dsp.pipeline import PeopleStage, PipelineParams, RawChain  # noqa: E402
from radarpose_ros.core.pose.metrics import PeopleScore, pelvis_xy  # noqa: E402
from radarpose_ros.core.pose.model import PoseModel  # noqa: E402
from radarpose_ros.core.radar.adc import raw_to_cube  # noqa: E402
from radarpose_ros.core.radar.config import load_cfg  # noqa: E402
from radarpose_ros.core.sim.body import STUDY_POSES  # noqa: E402
from radarpose_ros.core.sim.scene import SceneSpec, SimulatedScene  # noqa: E402

MOCAP = REPO.parent / "shared" / "data" / "mocap" / "clips"
HELD_OUT = ("cmu_07_01", "cmu_131_02", "cmu_pirouette")
EVERYDAY = ("neutral", "t_pose", "arms_forward", "squat", "sit")
WARM_UP = 25
MOVED_M_S = 0.5  # a true person has moved once one of their joints was this fast


def categories(seconds: float) -> dict[str, list[dict]]:
    base = {"duration_s": seconds, "multipath": True, "channel_phase_deg": 3.0, "channel_gain_db": 0.3}
    clips = tuple(str(MOCAP / f"{c}.npz") for c in HELD_OUT)
    return {
        "2 people, poses": {**base, "subjects": 2, "poses": STUDY_POSES + EVERYDAY[:4]},
        "3 people, poses": {**base, "subjects": 3, "poses": STUDY_POSES + EVERYDAY[:4]},
        "2 people, motion capture": {**base, "subjects": 2, "motions": clips},
        "2 people crossing (walking)": {**base, "subjects": 2, "motions": clips[:2], "crossing": True},
        "1 person, poses (reference)": {**base, "subjects": 1, "poses": STUDY_POSES + EVERYDAY[:4]},
    }


class Scores:
    """One model's scores of a category: every person-frame after the warm-up, and the people once moved."""

    def __init__(self):
        self.all, self.moved = PeopleScore(), PeopleScore()


def run_session(config, spec: SceneSpec, models: list[PoseModel], scores: list[Scores],
                base: PipelineParams | None = None) -> None:
    """Run one session through the pipeline once, each model through its own PeopleStage, scoring every
    frame after the warm-up into its ``Scores``: all true people, and those who have moved by then (with the
    estimates not on someone who has not)."""
    scene = SimulatedScene(config, spec)
    params = (base or PipelineParams()).with_mounting(scene.mounting)
    chain = RawChain(params)
    stages = [PeopleStage(model, params) for model in models]
    period_ns = int(round(config.frame_period_s * 1e9))
    for score in scores:
        score.all.new_stream()
        score.moved.new_stream()
    last: dict[int, np.ndarray] = {}
    moved: set[int] = set()
    for k in range(scene.frames):
        words, truths = scene.frame(k)
        cloud = chain.cloud(raw_to_cube(words, config), config, k)
        estimated = [stage.push(k * period_ns, cloud) for stage in stages]
        for t in truths:
            if t.track_id in last and (np.linalg.norm(t.joints - last[t.track_id], axis=1).max()
                                       >= MOVED_M_S * config.frame_period_s):
                moved.add(t.track_id)
            last[t.track_id] = t.joints
        if k < WARM_UP:
            continue
        still = [pelvis_xy(t.joints) for t in truths if t.track_id not in moved]
        for score, estimates in zip(scores, estimated):
            score.all.add([(t.track_id, t.joints) for t in truths], [(e.track_id, e.joints) for e in estimates])
            score.moved.add([(t.track_id, t.joints) for t in truths if t.track_id in moved],
                            [(e.track_id, e.joints) for e in estimates
                             if all(np.linalg.norm(pelvis_xy(e.joints) - p) > score.all.gate_m for p in still)])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--model", action="append",
                        help="models to compare on the same sessions (default: the shipped pose_sim.onnx)")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--sessions", type=int, default=2, help="sessions (new people) per category")
    parser.add_argument("--only", help="run only the categories whose name contains this")
    parser.add_argument("--alone", action="store_true",
                        help="also each person of the sessions of several people on their own (mpjpe_alone_m)")
    parser.add_argument("--params", help="ROS parameter file (as `radarpose evaluate --params`): the pipeline's "
                                         "values over the defaults")
    parser.add_argument("--json")
    args = parser.parse_args()
    config = load_cfg(REPO / "config" / "awr1843_pose.cfg", log=lambda _: None)
    base = PipelineParams.from_file(args.params) if args.params else PipelineParams()
    names = args.model or [str(REPO / "config" / "models" / "pose_sim.onnx")]
    models = [PoseModel(name) for name in names]
    started = time.time()
    results: dict[str, dict] = {name: {} for name in names}
    for category, spec in categories(args.seconds).items():
        if args.only and args.only not in category:
            continue
        several = args.alone and spec["subjects"] > 1
        scores, alone = [Scores() for _ in models], [Scores() for _ in models]
        for s in range(args.sessions):
            run_session(config, SceneSpec(seed=9500 + s, **spec), models, scores, base)
            for k in range(spec["subjects"] if several else 0):
                run_session(config, SceneSpec(seed=9500 + s, only_person=k, **spec), models, alone, base)
        for name, score, by_self in zip(names, scores, alone):
            r = results[name][category] = score.all.summary(config.frame_period_s)
            r["found_once_moved_rate"] = score.moved.summary(config.frame_period_s)["found_rate"]
            if several:
                r["mpjpe_alone_m"] = by_self.all.summary(config.frame_period_s)["mpjpe_m"]
                r["alone_ratio"] = r["mpjpe_m"] / r["mpjpe_alone_m"]
            print(f"{category:<30} found {r['found_rate'] * 100:5.1f} % (once moved {r['found_once_moved_rate'] * 100:5.1f} %)  false {r['false_people_rate'] * 100:5.1f} % of "
                  f"frames  id switches {r['id_switches']} ({r['id_switches_per_min']:.1f}/min)  MPJPE "
                  f"{r['mpjpe_m'] * 100:5.1f} cm  ({r['frames']} frames)"
                  + (f"  alone {r['mpjpe_alone_m'] * 100:5.1f} cm (x {r['alone_ratio']:.2f})" if several else "")
                  + (f"  [{Path(name).name}]" if len(names) > 1 else ""), flush=True)
    print(f"{time.time() - started:.0f} s")
    if args.json:
        runs = {"seconds": args.seconds, "sessions": args.sessions}
        out = ({"model": names[0], **runs, "results": results[names[0]]} if len(names) == 1 else
               {"models": names, **runs, "results": results})
        Path(args.json).write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
