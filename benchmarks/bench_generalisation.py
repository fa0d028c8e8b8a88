"""Generalisation benchmark: pose models on people, motions, rooms and mountings they were not trained on.

Every session is simulated (core.sim.scene) and run through the nodes' pipeline in-process (core.dsp.pipeline:
RawChain and PoseStage, the stages of `radarpose evaluate` and of the node graph) against its exact ground
truth. Categories:

- held-out motion capture (../shared/data/mocap): the clips of the CMU persons never trained on
  (HELD_OUT_CLIPS: subjects 07, 06, 131, 02 and the pirouette dancer), one row per motion category;
- the study's five poses; everyday poses (arms down, T, arms forward, squat, a raised leg, seated on a
  chair; not the study's);
- the study's poses with floor multipath off and on;
- mountings: the radar 0.6, 1.0 and 1.5 m above the floor (MOUNTINGS: the highest pitched down 10 deg);
- a person holding poses 1 m to the left and 1 m to the right of boresight (SIDES; inside the default
  region of interest, y +-2 m).

Every session but the multipath-off one has floor multipath and a calibrated board's residual channel
error (3 deg, 0.3 dB rms). Each category is run for ``--people`` held-out people (new body sizes: seeds
9000+, never used for training data). Reports MPJPE and MAE per category, the mean over categories and
the worst, per model, side by side; and where each MPJPE comes from: the centre error (how far the
skeleton's centre is from the person's; and its rms along x, y, z) and the centred MPJPE (its posture once
put on the true centre; core.pose.metrics). ``--joints`` prints each joint's mean error per category too.
``--json`` writes them all. ``--seen`` adds clips that pose_motion.onnx was trained on (new people and
placements; not in the mean or the worst).

    PYTHONPATH=. .venv/bin/python benchmarks/bench_generalisation.py --model config/models/pose_sim.onnx \\
        --people 2 --seconds 8 --json gen.json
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

from radarpose_ros.core.dsp.pipeline import PipelineParams, PoseStage, RawChain  # noqa: E402
from radarpose_ros.core.pose.metrics import centre_error, centre_error_per_axis, centred_mpjpe, mae, mpjpe, pje  # noqa: E402
from radarpose_ros.core.pose.model import PoseModel  # noqa: E402
from radarpose_ros.core.pose.skeleton import JOINT_NAMES  # noqa: E402
from radarpose_ros.core.radar.adc import raw_to_cube  # noqa: E402
from radarpose_ros.core.radar.config import load_cfg  # noqa: E402
from radarpose_ros.core.sim.body import STUDY_POSES  # noqa: E402
from radarpose_ros.core.sim.scene import SceneSpec, SimulatedScene  # noqa: E402

MOCAP = REPO.parent / "shared" / "data" / "mocap" / "clips"
# Clips of the persons held out of every training set (split by person: see docs/models.md).
HELD_OUT_CLIPS = {
    "walk": ("cmu_07_01", "cmu_06_01_retarget"),
    "walk_stylized": ("cmu_131_01", "cmu_131_02"),
    "jump_hop": ("cmu_131_03",),
    "dance": ("cmu_pirouette",),
    "bend_pick_up": ("cmu_02_06_retarget",),
    "punch_boxing": ("cmu_02_05_retarget",),
    "jump": ("cmu_02_04_retarget",),
}
# With --seen, also clips the shipped pose_motion.onnx was trained on (tools/make_pose_motion_data.sh), for new
# people and placements: how much of the error is there for motion a model has seen. Not in the mean or worst.
SEEN_CLIPS = {"jump": ("cmu_01_01",), "dance": ("cmu_55_01",), "walk_stylized": ("cmu_zombie",)}
SEEN = "seen clip: "
EVERYDAY_POSES = ("neutral", "t_pose", "arms_forward", "squat", "star_leg_raised", "sit")
MOUNTINGS = {"mount 0.6 m": (0.6, 0.0), "mount 1.0 m": (1.0, 0.0), "mount 1.5 m, pitch -10": (1.5, -10.0)}
# A person holding poses 1 m to the side of boresight (about 20 deg off at 2.4 m), inside the default region of
# interest (y +-2 m; the study's y -1 to 2 m would cut a person 1 m to the right in half).
SIDES = {"poses 1 m left": 1.0, "poses 1 m right": -1.0}
RESIDUAL = {"channel_phase_deg": 3.0, "channel_gain_db": 0.3}


def categories(seconds: float, seen: bool = False) -> dict[str, list[dict]]:
    """Category -> SceneSpec keyword sets (one per session, before the person's seed)."""
    base = {"duration_s": seconds, "multipath": True, **RESIDUAL}
    out = {f"mocap: {name}": [{**base, "motions": (str(MOCAP / f"{clip}.npz"),)} for clip in clips]
           for name, clips in HELD_OUT_CLIPS.items()}
    if seen:
        out.update({f"{SEEN}{name}": [{**base, "motions": (str(MOCAP / f"{clip}.npz"),)} for clip in clips]
                    for name, clips in SEEN_CLIPS.items()})
    out["study poses"] = [{**base, "poses": STUDY_POSES}]
    out["everyday poses"] = [{**base, "poses": EVERYDAY_POSES}]
    out["study poses, multipath off"] = [{**base, "poses": STUDY_POSES, "multipath": False, "channel_phase_deg": 0.0,
                                          "channel_gain_db": 0.0}]
    out["study poses, multipath on"] = [{**base, "poses": STUDY_POSES, "channel_phase_deg": 0.0,
                                         "channel_gain_db": 0.0}]
    for name, (height, pitch) in MOUNTINGS.items():
        out[name] = [{**base, "poses": STUDY_POSES + EVERYDAY_POSES, "mount_height_m": height,
                      "mount_pitch_deg": pitch}]
    for name, side in SIDES.items():
        out[name] = [{**base, "poses": STUDY_POSES + EVERYDAY_POSES, "stand_y_m": side}]
    return out


def run_session(config, spec: SceneSpec, models: dict[str, PoseModel],
                base: PipelineParams | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{model: (estimates [n, 13, 3], truths [n, 13, 3])} of one session, through the nodes' pipeline (with
    the parameter values ``base``, else the defaults): the session is simulated and its clouds made once,
    and every model sees the same clouds."""
    scene = SimulatedScene(config, spec)
    params = (base or PipelineParams()).with_mounting(scene.mounting)
    chain = RawChain(params)
    stages = {path: PoseStage(model, params) for path, model in models.items()}
    period_ns = int(round(config.frame_period_s * 1e9))
    out: dict[str, tuple[list, list]] = {path: ([], []) for path in models}
    for index in range(scene.frames):
        words, truth = scene.frame(index)
        cloud = chain.cloud(raw_to_cube(words, config), config, index)
        for path, stage in stages.items():
            joints, _ = stage.push(index * period_ns, cloud)
            if joints is not None and index >= params.warm_up_frames:
                out[path][0].append(joints)
                out[path][1].append(truth[0].joints)
    return {path: (np.array(est), np.array(truths)) for path, (est, truths) in out.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--model", action="append", help="models to compare (default: the shipped pose_sim.onnx)")
    parser.add_argument("--people", type=int, default=2, help="held-out people per category")
    parser.add_argument("--seconds", type=float, default=8.0, help="length of each session")
    parser.add_argument("--only", action="append", help="run only categories whose name contains this")
    parser.add_argument("--seen", action="store_true", help="also clips pose_motion.onnx was trained on (SEEN_CLIPS), "
                                                             "for new people; left out of the mean and the worst")
    parser.add_argument("--params", help="ROS parameter file (as `radarpose evaluate --params`): the pipeline's "
                                         "values (default: the nodes' defaults)")
    parser.add_argument("--joints", action="store_true", help="also each joint's mean error per category (which "
                                                               "joints hold a category's error)")
    parser.add_argument("--json", help="write the results here")
    args = parser.parse_args()
    config = load_cfg(REPO / "config" / "awr1843_pose.cfg")
    base = PipelineParams.from_file(args.params) if args.params else PipelineParams()
    wanted = {name: sessions for name, sessions in categories(args.seconds, args.seen).items()
              if not args.only or any(word in name for word in args.only)}
    clips = sorted({clip for sessions in wanted.values() for spec in sessions for clip in spec.get("motions", ())})
    missing = [clip for clip in clips if not Path(clip).is_file()]
    if missing:
        sys.exit(f"bench_generalisation: {len(missing)} motion-capture clip(s) not found, e.g. {missing[0]} "
                 f"(the clips of ../shared/data/mocap beside the repository)")
    paths = args.model or [str(REPO / "config" / "models" / "pose_sim.onnx")]
    models = {path: PoseModel(path) for path in paths}
    results: dict[str, dict] = {path: {} for path in paths}
    started = time.perf_counter()
    for name, sessions in wanted.items():
        collected = {path: ([], []) for path in paths}
        for person in range(args.people):
            for k, spec_args in enumerate(sessions):
                spec = SceneSpec(seed=9000 + 100 * person + k, **spec_args)
                for path, (est, truth) in run_session(config, spec, models, base).items():
                    collected[path][0].append(est)
                    collected[path][1].append(truth)
        for path in paths:
            est, truth = np.concatenate(collected[path][0]), np.concatenate(collected[path][1])
            results[path][name] = {"mpjpe_m": mpjpe(est, truth), "mae_m": mae(est, truth), "frames": len(est),
                                   "centre_error_m": centre_error(est, truth),
                                   "centred_mpjpe_m": centred_mpjpe(est, truth),
                                   "centre_rms_xyz_m": centre_error_per_axis(est, truth).tolist(),
                                   "joint_error_m": dict(zip(JOINT_NAMES, pje(est, truth).tolist()))}
        print(f"{name:<34}" + "".join(f" {r['mpjpe_m'] * 100:6.2f} cm (centre {r['centre_error_m'] * 100:5.2f} = "
                                      + "/".join(f"{v * 100:.1f}" for v in r["centre_rms_xyz_m"]) + " xyz,"
                                      f" centred {r['centred_mpjpe_m'] * 100:5.2f})"
                                      for r in (results[p][name] for p in paths)), flush=True)
        if args.joints:
            for joint in JOINT_NAMES:
                print(f"  {joint:<32}" + "".join(f" {results[p][name]['joint_error_m'][joint] * 100:6.2f} cm"
                                                  for p in paths), flush=True)
    summary = {}
    for path in paths:
        rows = {name: row for name, row in results[path].items() if not name.startswith(SEEN)}
        worst = max(rows, key=lambda n: rows[n]["mpjpe_m"])
        summary[path] = {"mean_over_categories_m": float(np.mean([r["mpjpe_m"] for r in rows.values()])),
                         "worst_category": worst, "worst_mpjpe_m": rows[worst]["mpjpe_m"]}
        print(f"{Path(path).name}: mean over categories {summary[path]['mean_over_categories_m'] * 100:.2f} cm, "
              f"worst {worst} {rows[worst]['mpjpe_m'] * 100:.2f} cm")
    print(f"({time.perf_counter() - started:.0f} s)")
    if args.json:
        Path(args.json).write_text(json.dumps({"people": args.people, "seconds": args.seconds, "results": results,
                                               "summary": summary}, indent=2))


if __name__ == "__main__":
    main()
