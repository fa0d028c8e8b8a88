#!/usr/bin/env python3
"""How much of each frame's cloud lies on the body: simulated sessions through the nodes' raw-ADC chain, each
frame's newest points (``frame_age`` 0) against the true skeleton of that frame, under several sets of
pipeline parameters side by side on the same raw frames (docs/dsp.md, "Velocity disambiguation").

For every point the distance to the nearest bone of the true skeleton (core.pose.skeleton.BONES, as line
segments); printed per session and parameter set: the share of points within 15 cm and 30 cm of a bone, the
median distance, the share of detections whose velocity was disambiguated, and the points near the wrists
(within 15 cm of the forearm). ``--legs`` adds each shin's own points (within 15 cm of it and nearer to it than
to any other bone) in the frames where one foot is at least 15 cm higher than the other (the lifted shin, the
standing one) and in the others, and whether the cloud tells which foot is lifted: how often the legs'
points (within 30 cm of a leg bone) lie nearer the true legs than the legs mirrored and swapped (the other
foot lifted; 50 % would be no telling). The people are the generalisation benchmark's (seeds 9000+), in
the default room with floor multipath and a calibrated board's residual channel error.

    PYTHONPATH=. .venv/bin/python tools/cloud_on_body.py --motion cmu_pirouette --motion procedural:spin \\
        --set velocity_disambiguation=false --set velocity_disambiguation=true
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.bench_generalisation import MOCAP, RESIDUAL  # noqa: E402
from radarpose_ros.core.dsp.pipeline import PipelineParams, RawChain  # noqa: E402
from radarpose_ros.core.dsp.pointcloud import FRAME_AGE  # noqa: E402
from radarpose_ros.core.pose.skeleton import BONES, JOINT_INDEX, MIRRORED_JOINTS  # noqa: E402
from radarpose_ros.core.radar.adc import raw_to_cube  # noqa: E402
from radarpose_ros.core.radar.config import load_cfg  # noqa: E402
from radarpose_ros.core.sim.scene import SceneSpec, SimulatedScene  # noqa: E402


def _bone(a: str, b: str) -> int:
    return next(k for k, bone in enumerate(BONES) if set(bone) == {JOINT_INDEX[a], JOINT_INDEX[b]})


FOREARMS = (_bone("left_elbow", "left_wrist"), _bone("right_elbow", "right_wrist"))
SHINS = {"right": _bone("right_knee", "right_ankle"), "left": _bone("left_knee", "left_ankle")}
LIFTED_M = 0.15  # a foot this much higher than the other is lifted
LEGS = tuple(_bone(f"{side}_{a}", f"{side}_{b}") for side in ("right", "left") for a, b in (("hip", "knee"),
                                                                                           ("knee", "ankle")))
LEG_JOINTS = [JOINT_INDEX[f"{side}_{joint}"] for side in ("right", "left") for joint in ("hip", "knee", "ankle")]
LEG_POINT_M = 0.3  # a point this near a leg bone (of either skeleton) counts as the legs'


def bone_distances(points: np.ndarray, joints: np.ndarray) -> np.ndarray:
    """[points, bones] distance of every point to every bone (a segment between two joints)."""
    a = joints[[i for i, _ in BONES]]
    b = joints[[j for _, j in BONES]]
    ab = b - a
    t = np.clip(np.einsum("pbk,bk->pb", points[:, None, :] - a[None], ab) / np.maximum((ab ** 2).sum(1), 1e-9),
                0.0, 1.0)
    nearest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None, :] - nearest, axis=-1)


def legs_swapped(joints: np.ndarray) -> np.ndarray:
    """The skeleton with its legs mirrored across the body's midplane (through the hips' centre, normal to
    the horizontal hip axis) and swapped: the other foot lifted, the trunk and arms as they are."""
    right, left = joints[JOINT_INDEX["right_hip"]], joints[JOINT_INDEX["left_hip"]]
    axis = (left - right) * np.array([1.0, 1.0, 0.0])
    normal = axis / max(float(np.linalg.norm(axis)), 1e-9)
    mirrored = joints - 2.0 * ((joints - (left + right) / 2.0) @ normal)[:, None] * normal
    out = joints.copy()
    out[LEG_JOINTS] = mirrored[[MIRRORED_JOINTS[k] for k in LEG_JOINTS]]
    return out


def leg_side_fit(points: np.ndarray, joints: np.ndarray) -> tuple[float, float] | None:
    """(true, swapped): the mean distance of the legs' points to the legs of the true skeleton and to those
    of ``legs_swapped``; the legs' points are those within LEG_POINT_M of a leg bone of either (None if none).
    The true legs fit better where the cloud tells which foot is lifted."""
    true = bone_distances(points, joints)[:, LEGS].min(axis=1)
    swapped = bone_distances(points, legs_swapped(joints))[:, LEGS].min(axis=1)
    near = np.minimum(true, swapped) < LEG_POINT_M
    return (float(true[near].mean()), float(swapped[near].mean())) if near.any() else None


def parse_set(text: str) -> tuple[str, dict]:
    """'name=value[,name=value]' -> (label, {stage: {name: value}}) for the range_doppler / mvdr stages."""
    import yaml

    from radarpose_ros.core.dsp.pipeline import STAGE_PARAMETERS

    sections: dict[str, dict] = {}
    for item in filter(None, text.split(",")):
        name, _, value = item.partition("=")
        stage = next((s for s, params in STAGE_PARAMETERS.items() if any(p.name == name for p in params)), None)
        if stage is None:
            sys.exit(f"cloud_on_body: no pipeline parameter {name!r}")
        sections.setdefault(stage, {})[name] = yaml.safe_load(value)
    return text or "defaults", sections


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--motion", action="append", help="a clip name of ../shared/data/mocap/clips or "
                                                          "procedural:KIND (default: cmu_pirouette)")
    parser.add_argument("--set", action="append", help="a parameter set, 'name=value,...' (default: the defaults)")
    parser.add_argument("--people", type=int, default=1, help="people (seeds 9000, 9100, ...) per motion")
    parser.add_argument("--seconds", type=float, default=8.0)
    parser.add_argument("--legs", action="store_true", help="also the shins' own points, a foot lifted or not")
    parser.add_argument("--cfg", action="append", help="radar .cfg files to compare (default: config/awr1843_pose.cfg)")
    args = parser.parse_args()
    configs = {path: load_cfg(path) for path in args.cfg or [str(REPO / "config" / "awr1843_pose.cfg")]}
    sets = [parse_set(text) for text in (args.set or [""])]
    for (cfg_path, config), motion in ((c, m) for c in configs.items() for m in args.motion or ["cmu_pirouette"]):
        clip = motion if motion.startswith("procedural:") else str(MOCAP / f"{motion}.npz")
        for person in range(args.people):
            spec = SceneSpec(seed=9000 + 100 * person, duration_s=args.seconds, multipath=True, motions=(clip,),
                             **RESIDUAL)
            scene = SimulatedScene(config, spec)
            chains = []
            for _, sections in sets:
                params = PipelineParams.from_values(sections).with_mounting(scene.mounting)
                chains.append((params, RawChain(params)))
            stats = [{"near": [], "far": [], "median": [], "wrist": [], "lifted": [], "standing": [], "down": [],
                      "side": []}
                     for _ in sets]
            for index in range(scene.frames):
                words, truth = scene.frame(index)
                cube = raw_to_cube(words, config)
                for (params, chain), row in zip(chains, stats):
                    cloud = chain.cloud(cube, config, index)
                    if index < params.warm_up_frames:
                        continue
                    new = cloud[cloud[FRAME_AGE] == 0]
                    if not len(new):
                        continue
                    points = np.stack([new["x"], new["y"], new["z"]], axis=1).astype(np.float64)
                    d = bone_distances(points, truth[0].joints)  # both in radar_link
                    nearest = d.min(axis=1)
                    row["near"].append(np.mean(nearest < 0.15))
                    row["far"].append(np.mean(nearest < 0.30))
                    row["median"].append(np.median(nearest))
                    row["wrist"].append(np.sum(d[:, FOREARMS].min(axis=1) < 0.15))
                    own = np.bincount(np.argmin(d, axis=1)[nearest < 0.15], minlength=len(BONES))
                    right, left = (truth[0].joints[JOINT_INDEX[f"{side}_ankle"], 2] for side in ("right", "left"))
                    if abs(right - left) >= LIFTED_M:
                        up, down = ("right", "left") if right > left else ("left", "right")
                        row["lifted"].append(own[SHINS[up]])
                        row["standing"].append(own[SHINS[down]])
                        fit = leg_side_fit(points, truth[0].joints)
                        if fit is not None:
                            row["side"].append(fit)
                    else:
                        row["down"].extend(own[list(SHINS.values())])
            for (label, _), (_, chain), row in zip(sets, chains, stats):
                front = chain.front
                print(f"{Path(cfg_path).name}: {motion:<22} seed {spec.seed}  {label:<40} on the body within 15 cm "
                      f"{100 * np.mean(row['near']):5.1f} %, 30 cm {100 * np.mean(row['far']):5.1f} %, "
                      f"median {100 * np.mean(row['median']):5.1f} cm, near the forearms "
                      f"{np.mean(row['wrist']):6.1f} points a frame, disambiguated detections "
                      f"{front.unaliased_detections} ({scene.frames} frames)", flush=True)
                if args.legs:
                    print(f"  shins' own points a frame: a foot lifted ({len(row['lifted'])} frames) "
                          f"{np.mean(row['lifted']) if row['lifted'] else float('nan'):5.1f} on the lifted shin, "
                          f"{np.mean(row['standing']) if row['standing'] else float('nan'):5.1f} on the standing "
                          f"one; both feet down ({len(row['down']) // 2} frames) "
                          f"{np.mean(row['down']) if row['down'] else float('nan'):5.1f} a shin", flush=True)
                    if row["side"]:
                        fits = np.array(row["side"])
                        print(f"  the lifted side: the legs' points nearer the true legs than the legs swapped in "
                              f"{100 * np.mean(fits[:, 0] < fits[:, 1]):5.1f} % of {len(fits)} frames (mean "
                              f"{100 * fits[:, 0].mean():.1f} against {100 * fits[:, 1].mean():.1f} cm)", flush=True)


if __name__ == "__main__":
    main()
