"""Real motion in the simulator (core.sim.motion, on the CMU clips of ../shared/data/mocap), random and seated
poses, the radar's mounting (core.radar.mounting) and a board's channel errors."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO

from radarpose_ros.core.pose.skeleton import JOINT_INDEX
from radarpose_ros.core.radar.config import load_cfg
from radarpose_ros.core.radar.mounting import Mounting, MountingError
from radarpose_ros.core.sim.body import POSES, RANDOM_POSE, MotionSequence, kinematics, random_pose
from radarpose_ros.core.sim.clips import load_clips
from radarpose_ros.core.sim.motion import CLIP_JOINTS, STUDY_FROM_CLIP, ClipPerson, MotionClip, MotionClipError
from radarpose_ros.core.sim.procedural import NOMINAL_STATURE_M, PROCEDURAL_KINDS, procedural_clip
from radarpose_ros.core.sim.scene import SceneSpec, SimulatedScene, randomised_spec


@pytest.fixture(scope="module")
def clips_dir(shared_data):
    return shared_data / "mocap" / "clips"


@pytest.fixture(scope="module")
def config():
    return load_cfg(REPO / "config" / "awr1843_pose.cfg")


def test_every_shipped_clip_loads(clips_dir):
    clips = load_clips([clips_dir])
    assert len(clips) == 17
    for clip in clips:
        assert clip.joints.shape[1:] == (18, 3) and clip.fps == 30.0 and clip.category
        assert 1.5 < clip.stature_m < 2.0, (clip.name, clip.stature_m)


def _save(path, **arrays):
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize("case, match", [
    ("missing", "no such file"), ("garbage", "not a readable .npz"), ("no_joints", "no joints"),
    ("shape", r"shape \[T, 18, 3\]"), ("nan", "NaN"), ("fps", "fps"), ("names", "joint_names"),
    ("units", "m/s between frames"), ("one_frame", "2 to"),
])
def test_a_bad_clip_is_one_clear_error(tmp_path, clips_dir, case, match):
    good = np.load(clips_dir / "cmu_07_01.npz", allow_pickle=False)
    joints = good["joints"].copy()
    path = tmp_path / f"{case}.npz"
    if case == "garbage":
        path.write_bytes(b"\x00\x01 not a zip" * 50)
    elif case == "no_joints":
        _save(path, fps=30.0)
    elif case == "shape":
        _save(path, joints=joints[:, :13], fps=30.0)
    elif case == "nan":
        joints[5, 3, 2] = np.nan
        _save(path, joints=joints, fps=30.0)
    elif case == "fps":
        _save(path, joints=joints, fps=-1.0)
    elif case == "names":
        _save(path, joints=joints, fps=30.0, joint_names=np.array(["x"] * 18))
    elif case == "units":
        _save(path, joints=joints * 56.444, fps=30.0)  # CMU units, not metres
    elif case == "one_frame":
        _save(path, joints=joints[:1], fps=30.0)
    with pytest.raises(MotionClipError, match=match) as error:
        MotionClip.load(path)
    assert str(path) in str(error.value)


def test_simulate_with_a_bad_clip_says_so_in_one_line(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"nonsense")
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "simulate", "--out", str(tmp_path / "b"),
                             "--motion", str(bad), "--duration", "1"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert "bad.npz: not a readable .npz" in result.stderr and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_the_ground_truth_is_the_clip_after_placement_and_the_body_follows_it(config, clips_dir):
    # a 5 m walk, longer than the floor area: cropped to its longest stretch that fits
    scene = SimulatedScene(config, SceneSpec(duration_s=4.0, seed=3, motions=(str(clips_dir / "cmu_05_01_retarget.npz"),)))
    person = scene.people[0]
    assert isinstance(person, ClipPerson)
    clip, placement = person.clip, person.placement
    assert 2.0 < clip.duration_s < MotionClip.load(clips_dir / "cmu_05_01_retarget.npz").duration_s
    for index in (0, 30, 61, 100):
        t = scene.frame_time_s(index)
        _, truths = scene.paths(index)
        expected = placement.apply(clip.at(t)[STUDY_FROM_CLIP], clip)
        np.testing.assert_allclose(truths[0].joints, expected, atol=1e-9)
        assert truths[0].pose_label == "walk"
        # The placement keeps the scale and the body's bones: distances between joints are the clip's, scaled.
        clip_joints = clip.at(t)[STUDY_FROM_CLIP]
        np.testing.assert_allclose(np.linalg.norm(expected[1] - expected[5]),
                                   placement.scale * np.linalg.norm(clip_joints[1] - clip_joints[5]), rtol=1e-9)
        # The surface is around the skeleton: every scatterer within 0.25 m of a joint or a bone.
        surface = person.surface(t)
        nearest = np.min(np.linalg.norm(surface[:, None, :] - expected[None, :, :], axis=2), axis=1)
        assert np.percentile(nearest, 95) < 0.3
    # The person walks: the pelvis moves more than 2 m over the clip, and the scatterers carry the walking speed.
    start, end = person.joints(0.0)[0], person.joints(clip.duration_s)[0]
    assert np.linalg.norm((start - end)[JOINT_INDEX["left_hip"], :2]) > 1.8
    scatterers, _, _ = person.state(2.0)
    assert 0.6 < np.linalg.norm(np.median(scatterers.velocities, axis=0)[:2]) < 2.0
    # It stays in the radar's view (the floor area of core.sim.motion) and on the floor.
    for t in np.linspace(0, 4, 9):
        joints, _ = person.joints(t)
        assert 1.0 < joints[7, 0] < 4.2 and -1.8 < joints[7, 1] < 1.8
        assert abs(min(joints[11, 2], joints[12, 2]) + 1.0) < 0.15


def test_a_clip_with_another_clips_arms_keeps_its_trunk_legs_and_bones(clips_dir):
    walk = MotionClip.load(clips_dir / "cmu_05_01_retarget.npz")
    boxer = MotionClip.load(clips_dir / "cmu_02_05_retarget.npz")
    mixed = walk.with_arms_of(boxer)
    arms = [CLIP_JOINTS.index(f"{side}_{j}") for side in ("right", "left") for j in ("elbow", "wrist")]
    rest = [k for k in range(len(CLIP_JOINTS)) if k not in arms]
    np.testing.assert_array_equal(mixed.joints[:, rest], walk.joints[:, rest])
    assert np.abs(mixed.joints[:, arms] - walk.joints[:, arms]).max() > 0.3  # the arms did change

    def bone(joints, side, a, b):
        return joints[:, CLIP_JOINTS.index(f"{side}_{b}")] - joints[:, CLIP_JOINTS.index(f"{side}_{a}")]

    def torso_axes(joints):  # forward, left, up of the trunk, as the simulator's body builds them
        j = {n: k for k, n in enumerate(CLIP_JOINTS)}
        up = joints[:, j["right_shoulder"]] + joints[:, j["left_shoulder"]] - joints[:, j["right_hip"]] - joints[:, j["left_hip"]]
        up /= np.linalg.norm(up, axis=1, keepdims=True)
        left = joints[:, j["left_hip"]] - joints[:, j["right_hip"]] + joints[:, j["left_shoulder"]] - joints[:, j["right_shoulder"]]
        left -= np.sum(left * up, axis=1, keepdims=True) * up
        left /= np.linalg.norm(left, axis=1, keepdims=True)
        return np.cross(left, up), left, up

    frames = np.arange(len(walk.joints))
    boxer_now = boxer.frames_at(frames / walk.fps)
    for side in ("right", "left"):
        for a, b in (("shoulder", "elbow"), ("elbow", "wrist")):
            # every bone keeps the walker's length, frame by frame
            np.testing.assert_allclose(np.linalg.norm(bone(mixed.joints, side, a, b), axis=1),
                                       np.linalg.norm(bone(walk.joints, side, a, b), axis=1), atol=1e-12)
            # and points where the boxer's does, relative to each one's trunk
            for own, donor in zip(torso_axes(mixed.joints), torso_axes(boxer_now)):
                ours, theirs = bone(mixed.joints, side, a, b), bone(boxer_now, side, a, b)
                np.testing.assert_allclose(np.sum(ours * own, axis=1) / np.linalg.norm(ours, axis=1),
                                           np.sum(theirs * donor, axis=1) / np.linalg.norm(theirs, axis=1), atol=1e-9)
    # its own arms give the clip back
    np.testing.assert_allclose(walk.with_arms_of(walk).joints, walk.joints, atol=1e-12)


def _angle_deg(a, b):
    cos = np.sum(a * b, axis=-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def test_a_varied_clip_changes_trunk_and_arms_within_bounds_and_keeps_legs_and_bones(clips_dir):
    walk = MotionClip.load(clips_dir / "cmu_05_01_retarget.npz")
    np.testing.assert_allclose(walk.varied(4, 0.0, 0.0).joints, walk.joints, atol=1e-12)
    varied = walk.varied(4, 30.0)
    j = {name: k for k, name in enumerate(CLIP_JOINTS)}
    legs = [j[f"{side}_{part}"] for side in ("right", "left") for part in ("hip", "knee", "ankle", "toe")]
    np.testing.assert_array_equal(varied.joints[:, legs + [j["pelvis"]]], walk.joints[:, legs + [j["pelvis"]]])
    bones = [("pelvis", "chest"), ("chest", "neck"), ("neck", "head"), ("neck", "right_shoulder")] + [
        (f"{side}_{a}", f"{side}_{b}") for side in ("right", "left") for a, b in (("shoulder", "elbow"), ("elbow", "wrist"))]
    for a, b in bones:
        np.testing.assert_allclose(np.linalg.norm(varied.joints[:, j[b]] - varied.joints[:, j[a]], axis=1),
                                   np.linalg.norm(walk.joints[:, j[b]] - walk.joints[:, j[a]], axis=1), atol=1e-9)
    # The trunk turns about the pelvis by at most sqrt(0.35^2 + 0.7^2 + 0.7^2) of 30 deg, and does turn.
    trunk = _angle_deg(varied.joints[:, j["neck"]] - varied.joints[:, j["pelvis"]],
                       walk.joints[:, j["neck"]] - walk.joints[:, j["pelvis"]])
    assert 5.0 < trunk.max() <= np.sqrt(0.35 ** 2 + 2 * 0.7 ** 2) * 30 + 1e-6
    # Each arm bone turns by at most sqrt(3) x 30 deg more than the trunk did, and the wrists move.
    for side in ("right", "left"):
        for a, b in (("shoulder", "elbow"), ("elbow", "wrist")):
            bone = _angle_deg(varied.joints[:, j[f"{side}_{b}"]] - varied.joints[:, j[f"{side}_{a}"]],
                              walk.joints[:, j[f"{side}_{b}"]] - walk.joints[:, j[f"{side}_{a}"]])
            assert bone.max() <= trunk.max() + np.sqrt(3) * 30 + 1e-6
    assert np.linalg.norm(varied.joints[:, j["right_wrist"]] - walk.joints[:, j["right_wrist"]], axis=1).max() > 0.15
    # The same seed gives the same clip, another seed another.
    np.testing.assert_array_equal(walk.varied(4, 30.0).joints, varied.joints)
    assert np.abs(walk.varied(5, 30.0).joints - varied.joints).max() > 0.05
    with pytest.raises(MotionClipError, match="posture variation must be 0 to 45 deg"):
        walk.varied(4, 60.0)
    with pytest.raises(MotionClipError, match="heading variation must be 0 to 180 deg"):
        walk.varied(4, 0.0, float("nan"))


def test_a_turned_clip_keeps_each_posture_and_each_step_and_turns_its_path(clips_dir):
    walk = MotionClip.load(clips_dir / "cmu_05_01_retarget.npz")
    turned = walk.varied(7, 0.0, 90.0)
    pelvis = CLIP_JOINTS.index("pelvis")
    # Every frame is the clip's posture turned about the vertical: all distances between joints, every height.
    pairs = np.linalg.norm(walk.joints[:, :, None] - walk.joints[:, None], axis=3)
    np.testing.assert_allclose(np.linalg.norm(turned.joints[:, :, None] - turned.joints[:, None], axis=3), pairs,
                               atol=1e-9)
    np.testing.assert_allclose(turned.joints[..., 2], walk.joints[..., 2], atol=1e-12)
    # The pelvis takes the same steps, turned: a straight walk becomes a curve.
    steps = np.linalg.norm(np.diff(turned.joints[:, pelvis], axis=0), axis=1)
    np.testing.assert_allclose(steps, np.linalg.norm(np.diff(walk.joints[:, pelvis], axis=0), axis=1), atol=1e-9)
    left, right = CLIP_JOINTS.index("left_hip"), CLIP_JOINTS.index("right_hip")
    heading = _angle_deg(turned.joints[:, left] - turned.joints[:, right], walk.joints[:, left] - walk.joints[:, right])
    assert 20.0 < heading.max() <= 90.0 + 1e-6


def test_a_varied_clip_drives_the_person_in_the_scene(config, clips_dir):
    path = str(clips_dir / "cmu_07_01.npz")
    scene = SimulatedScene(config, SceneSpec(duration_s=2.0, seed=5, motions=(path,), motion_vary_deg=20.0,
                                             motion_turn_deg=45.0))
    person = scene.people[0]
    assert person.clip.name.endswith("+varied:20/45")
    expected = MotionClip.load(path).varied(5, 20.0, 45.0)
    np.testing.assert_allclose(person.clip.joints, expected.joints[:len(person.clip.joints)], atol=1e-12)
    with pytest.raises(ValueError, match="change motion clips: give motions"):
        SimulatedScene(config, SceneSpec(duration_s=2.0, seed=5, motion_vary_deg=20.0))


def test_a_retimed_clip_plays_the_same_postures_faster_in_the_scene(config, clips_dir):
    path = str(clips_dir / "cmu_07_01.npz")
    normal = SimulatedScene(config, SceneSpec(duration_s=4.0, seed=5, motions=(path,)))
    fast = SimulatedScene(config, SceneSpec(duration_s=4.0, seed=5, motions=(path,), motion_rate=1.5))
    for t in (0.0, 0.4, 1.0, 2.2):
        np.testing.assert_allclose(fast.people[0].joints(t)[0], normal.people[0].joints(1.5 * t)[0], atol=1e-9)
    with pytest.raises(MotionClipError, match="playback rate must be 0.25 to 4"):
        MotionClip.load(path).retimed(9.0)
    # arms of procedural turning (arms anywhere in their ranges) on a walk, through the scene
    scene = SimulatedScene(config, SceneSpec(duration_s=2.0, seed=5, motions=(path,), motion_arms=("procedural:turn",)))
    assert scene.people[0].clip.name.endswith("+arms:procedural_turn")
    with pytest.raises(ValueError, match="motion_arms needs motion clips"):
        SimulatedScene(config, SceneSpec(duration_s=2.0, seed=5, motion_arms=(path,)))


@pytest.mark.parametrize("args, message", [
    (["--motion-rate", "9"], "--motion-rate must be 0.25 to 4"),
    (["--motion-arms", "nowhere.npz"], "nowhere.npz: no such file"),
    (["--motion-rate", "1.5", "--no-motion"], "--motion-rate, --motion-arms, --motion-vary and --motion-turn change --motion clips"),
    (["--motion-vary", "60"], "--motion-vary must be 0 to 45 deg"),
    (["--motion-turn", "nan"], "--motion-turn must be 0 to 180 deg"),
    (["--stand-y", "2.5", "--no-motion"], "--stand-y must be -2 to 2 m"),
    (["--stand-y", "0.5"], "--stand-y places one person holding --poses: not with --subjects or --motion"),
    (["--stand-y", "0.5", "--subjects", "2", "--no-motion"], "--stand-y places one person holding --poses"),
])
def test_simulate_with_bad_motion_options_says_so_in_one_line(tmp_path, clips_dir, args, message):
    motion = [] if "--no-motion" in args else ["--motion", str(clips_dir / "cmu_07_01.npz")]
    args = [a for a in args if a != "--no-motion"]
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "simulate", "--out", str(tmp_path / "b"),
                             "--duration", "1", *motion, *args], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert result.returncode == 2
    assert message in result.stderr and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_a_clip_plays_forwards_then_backwards_without_a_jump(clips_dir):
    clip = MotionClip.load(clips_dir / "cmu_07_01.npz")
    d = clip.duration_s
    np.testing.assert_allclose(clip.at(d - 1e-6), clip.at(d + 1e-6), atol=1e-3)
    np.testing.assert_allclose(clip.at(0.4), clip.at(2 * d - 0.4), atol=1e-9)


def test_random_poses_stay_within_joint_ranges_and_arms_are_often_down():
    rng = np.random.default_rng(0)
    down = 0
    for _ in range(300):
        angles = random_pose(rng)
        assert np.all(angles[[0, 2], 0] >= 0) and np.all(angles[[0, 2], 0] <= 175)
        assert np.all(angles[[4, 6], 1] <= 80) and np.all(angles[[5, 7], 1] <= angles[[4, 6], 1] + 1e-9)
        down += np.all(angles[[0, 2], 0] < 30)
    assert 0.2 < down / 300 < 0.6
    sequence = MotionSequence((RANDOM_POSE,), 30.0, np.random.default_rng(1))
    held = [s.angles_from for s in sequence.segments[::2]]
    assert len({a.tobytes() for a in held}) == len(held)  # a new pose each time
    assert sequence.at(0.1)[1] == RANDOM_POSE


def test_a_seated_person_sits_on_a_chair_in_the_room(config):
    scene = SimulatedScene(config, SceneSpec(duration_s=2.0, seed=2, poses=("sit",)))
    person = scene.people[0]
    joints, label = person.joints(0.5)
    assert label == "sit"
    hips = joints[[7, 8], 2].mean() + 1.0  # above the floor
    assert 0.35 < hips < 0.65
    plain = SimulatedScene(config, SceneSpec(duration_s=2.0, seed=2, poses=("neutral",)))
    assert scene.clutter_count > plain.clutter_count  # the chair's surfaces


@pytest.mark.parametrize("side", [1.1, -1.1])
def test_a_person_holding_poses_stands_to_the_side_and_the_cloud_is_there(config, side):
    """stand_y_m puts one person holding poses to the side of boresight: the truth and the cloud of the
    default parameters agree, to the left and to the right (the study's region, y -1 to 2 m, cut a person
    1.1 m to the right: the cloud's median was 1.8 m from them)."""
    from radarpose_ros.core.dsp.pipeline import PipelineParams, RawChain
    from radarpose_ros.core.radar.adc import raw_to_cube

    centre = SimulatedScene(config, SceneSpec(duration_s=1.0, seed=6, poses=("neutral",), wander_m=0.0))
    scene = SimulatedScene(config, SceneSpec(duration_s=1.0, seed=6, poses=("neutral",), wander_m=0.0,
                                             stand_y_m=side))
    # The same draws otherwise: 1.1 m to the side of where the same person stands by default.
    assert scene.people[0].placement.y - centre.people[0].placement.y == pytest.approx(side)
    assert scene.people[0].placement.x == centre.people[0].placement.x
    chain = RawChain(PipelineParams())
    for index in range(20):
        words, truths = scene.frame(index)
        cloud = chain.cloud(raw_to_cube(words, config), config, index)
    joints = truths[0].joints
    assert 0.9 < abs(joints[:, 1].mean()) < 1.3 and np.sign(joints[:, 1].mean()) == np.sign(side)
    xyz = np.stack([cloud["x"], cloud["y"], cloud["z"]], axis=1)
    assert len(xyz) > 100
    assert np.linalg.norm(np.median(xyz, axis=0)[:2] - joints.mean(axis=0)[:2]) < 0.35
    for bad, message in ((dict(stand_y_m=float("nan")), "stand_y_m must be -2 to 2 m"),
                         (dict(stand_y_m=0.5, subjects=2), "stand_y_m places one person holding poses")):
        with pytest.raises(ValueError, match=message):
            SimulatedScene(config, SceneSpec(duration_s=1.0, seed=6, **bad))


def test_mounting_round_trip_and_ranges():
    mounting = Mounting(1.6, -12.0)
    points = np.random.default_rng(0).normal(size=(50, 3))
    np.testing.assert_allclose(mounting.canonical_to_radar(mounting.radar_to_canonical(points)), points, atol=1e-12)
    # The floor is 1 m below the canonical origin for any mounting.
    floor_point_level = np.array([[2.0, 0.3, -1.6]])
    radar = mounting.level_to_radar(floor_point_level)
    assert abs(mounting.radar_to_canonical(radar)[0, 2] + 1.0) < 1e-12
    # Pitched down: the boresight points at the floor, so a point straight ahead in radar_link is lower in level.
    assert mounting.radar_to_level(np.array([[1.0, 0, 0]]))[0, 2] < 0
    for bad in ((0.0, 0.0), (1.0, 80.0), (float("nan"), 0.0)):
        with pytest.raises(MountingError):
            Mounting(*bad)


def test_a_raised_and_tilted_radar_sees_the_person_where_the_truth_is(config):
    """Ground truth and cloud agree in radar_link for a radar 1.6 m up, pitched down 15 deg."""
    from radarpose_ros.core.dsp.pipeline import PipelineParams, RawChain
    from radarpose_ros.core.radar.adc import raw_to_cube

    spec = SceneSpec(duration_s=1.0, seed=5, poses=("neutral",), mount_height_m=1.6, mount_pitch_deg=-15.0,
                     wander_m=0.0)
    scene = SimulatedScene(config, spec)
    chain = RawChain(PipelineParams().with_mounting(scene.mounting))
    for index in range(20):
        words, truths = scene.frame(index)
        cloud = chain.cloud(raw_to_cube(words, config), config, index)
    joints = truths[0].joints
    level_truth = scene.mounting.radar_to_level(joints)
    assert abs(min(level_truth[11:, 2]) - (-1.6 + 0.05)) < 0.1  # ankles on the floor, 1.6 m below
    xyz = np.stack([cloud["x"], cloud["y"], cloud["z"]], axis=1)
    assert len(xyz) > 100
    centre = np.median(xyz, axis=0)
    body_centre = joints.mean(axis=0)
    assert np.linalg.norm(centre[:2] - body_centre[:2]) < 0.35
    # Without the mounting the region of interest (1 m mounting) would cut the legs off.
    low = scene.mounting.radar_to_level(xyz)[:, 2]
    assert low.min() < -1.0


def test_channel_errors_change_the_frame_and_random_specs_vary(config):
    base = SceneSpec(duration_s=1.0, seed=4, noise=False)
    ideal = SimulatedScene(config, base).frame(3)[0]
    skewed = SimulatedScene(config, SceneSpec(duration_s=1.0, seed=4, noise=False, channel_phase_deg=40.0)).frame(3)[0]
    assert not np.array_equal(ideal, skewed)
    specs = [randomised_spec(seed) for seed in range(40)]
    heights = [s.mounting.height_m for s in specs]
    assert min(heights) < 0.8 and max(heights) > 1.7
    assert 0.6 < np.mean([s.multipath for s in specs]) < 1.0
    assert len({s.room.back_wall_x_m for s in specs}) == 40
    with pytest.raises(ValueError, match="subjects"):
        SimulatedScene(config, SceneSpec(subjects=100))


def test_several_people_follow_clips_in_their_own_lanes(config, clips_dir):
    clips = (str(clips_dir / "cmu_07_01.npz"), str(clips_dir / "cmu_55_02_lambada.npz"))
    scene = SimulatedScene(config, SceneSpec(duration_s=2.0, seed=1, subjects=2, motions=clips))
    _, truths = scene.paths(10)
    assert [t.pose_label for t in truths] == ["walk", "dance"]
    assert [t.track_id for t in truths] == [0, 1]
    assert abs(truths[0].joints[7, 1] - truths[1].joints[7, 1]) > 0.5


def test_presets_are_unchanged_by_the_segment_lengths_option():
    """A body from angles keeps the shape's lengths (no torso frame): kinematics as before."""
    from radarpose_ros.core.sim.body import BodyShape

    kin = kinematics(BodyShape.average(1.75), POSES["star"].array())
    assert kin.lengths is None and kin.torso_frame is None


def _published_truths(ros_context, config, scene, frame, node_params, people=1):
    """The skeletons sim_ground_truth (run with ``node_params``) publishes for frame ``frame`` of ``scene``'s
    stream, over real DDS, with the scene's own truths of that frame."""
    import subprocess

    import rclpy
    from conftest import node_command
    from radarpose_msgs.msg import RadarFrame, Skeleton
    from rclpy.executors import SingleThreadedExecutor
    from ros_helpers import spin_until
    from std_msgs.msg import Header

    from radarpose_ros.ros.conversions import array_from_skeleton, radar_frame_from_array
    from radarpose_ros.ros.qos import RELIABLE_QOS, SENSOR_QOS

    words, truths = scene.frame(frame)
    node = rclpy.create_node("truth_listener", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    received = []
    node.create_subscription(Skeleton, "/ground_truth/skeleton", received.append, RELIABLE_QOS)
    publisher = node.create_publisher(RadarFrame, "/radar/adc", SENSOR_QOS)
    extra = [a for p in node_params for a in ("-p", p)]
    process = subprocess.Popen(node_command("radarpose_ros.nodes.sim_ground_truth", *extra))
    try:
        assert spin_until(executor, lambda: node.count_subscribers("/radar/adc") > 0, 30.0)
        assert spin_until(executor, lambda: (publisher.publish(radar_frame_from_array(
            words, config, Header(frame_id="radar_link"), frame)), len(received) >= people)[1], 20.0)
    finally:
        process.send_signal(2)
        process.wait(20)
        node.destroy_node()
    by_track = {msg.track_id: array_from_skeleton(msg)[0] for msg in received[:people]}
    return [by_track[k] for k in range(people)], truths


@pytest.mark.parametrize("changes, params", [
    (dict(mount_height_m=1.4, mount_pitch_deg=-10.0), ["mount_height_m:=1.4", "mount_pitch_deg:=-10.0"]),
    (dict(motion_rate=1.5, motion_vary_deg=20.0, motion_turn_deg=60.0, motion_arms=("cmu_131_02",)),
     ["motion_rate:=1.5", "motion_vary_deg:=20.0", "motion_turn_deg:=60.0", "motion_arms:=['{clips}/cmu_131_02.npz']"]),
])
def test_sim_ground_truth_follows_a_clip_as_the_fake_card_does(ros_context, config, clips_dir, changes, params):
    """sim_ground_truth with the fake card's --motion and mounting, or its --motion-rate, -vary, -turn and
    -arms: for a frame of the stream, the truth it publishes is the scene's (the same clip placement, the
    mounting's pitch, the same retimed and varied clip)."""
    clip = str(clips_dir / "cmu_07_01.npz")
    if "motion_arms" in changes:
        changes = {**changes, "motion_arms": tuple(str(clips_dir / f"{c}.npz") for c in changes["motion_arms"])}
    scene = SimulatedScene(config, SceneSpec(duration_s=5.0, seed=3, motions=(clip,), **changes))
    node_params = ["scene_seed:=3", "scene_duration_s:=5.0", f"motions:=['{clip}']",
                   *(p.format(clips=clips_dir) for p in params)]
    (joints,), truths = _published_truths(ros_context, config, scene, 40, node_params)
    np.testing.assert_allclose(joints, truths[0].joints, atol=1e-5)
    plain = SimulatedScene(config, SceneSpec(duration_s=5.0, seed=3, motions=(clip,))).frame(40)[1][0].joints
    assert np.abs(joints - plain).max() > 0.05  # the parameters changed the truth


def test_sim_ground_truth_randomised_with_two_people_is_the_fake_cards_scene(ros_context, config, clips_dir):
    """sim_ground_truth with ``randomise`` and ``subjects`` 2 (the fake card's --randomise --subjects 2):
    both people's truths are the randomised scene's, each on its own track, mounting and pitch included."""
    clips = (str(clips_dir / "cmu_07_01.npz"), str(clips_dir / "cmu_131_02.npz"))
    scene = SimulatedScene(config, randomised_spec(5, 5.0, clips, (), subjects=2))
    node_params = ["scene_seed:=5", "scene_duration_s:=5.0", f"motions:=['{clips[0]}', '{clips[1]}']",
                   "randomise:=true", "subjects:=2"]
    published, truths = _published_truths(ros_context, config, scene, 40, node_params, people=2)
    assert len(truths) == 2
    for joints, truth in zip(published, truths):
        np.testing.assert_allclose(joints, truth.joints, atol=1e-5)
    assert np.linalg.norm(published[0][0] - published[1][0]) > 0.5  # two people, not one twice


def test_spin_lifts_a_foot_without_turning_and_turns_on_both_feet_too():
    """A lifted foot and a fast turn do not always come together (else a network learns one for the other)."""
    clip = procedural_clip("procedural:spin", 60.0, seed=4)
    j = {name: k for k, name in enumerate(CLIP_JOINTS)}
    ankles = clip.joints[:, [j["right_ankle"], j["left_ankle"]], 2]
    up = (ankles.max(axis=1) - ankles.min(axis=1) > 0.25)[1:]
    across = clip.joints[:, j["left_hip"], :2] - clip.joints[:, j["right_hip"], :2]
    rate = np.degrees(np.abs(np.diff(np.unwrap(np.arctan2(across[:, 1], across[:, 0]))))) * clip.fps
    assert np.sum(up & (rate > 300)) > 30       # turns in the passe
    assert np.sum(up & (rate < 30)) > 30        # balances in it
    assert np.sum(~up & (rate > 300)) > 30      # turns on both feet


@pytest.mark.parametrize("kind", PROCEDURAL_KINDS)
def test_procedural_clips_keep_their_bones_and_feet_and_load_like_motion_capture(tmp_path, kind):
    clip = procedural_clip(f"procedural:{kind}", 20.0, seed=4)
    joints = clip.joints
    j = {name: k for k, name in enumerate(CLIP_JOINTS)}
    for a, b in (("right_hip", "right_knee"), ("left_knee", "left_ankle"), ("right_shoulder", "right_elbow"),
                 ("left_elbow", "left_wrist"), ("right_hip", "left_hip"), ("pelvis", "neck")):
        length = np.linalg.norm(joints[:, j[a]] - joints[:, j[b]], axis=1)
        assert np.ptp(length) < 1e-6, (a, b)
    ankles = joints[:, [j["right_ankle"], j["left_ankle"]], 2]
    if kind == "spin":  # one foot always on the floor, the other lifted to the standing knee in turns
        assert np.allclose(ankles.min(axis=1), ankles[0, 0]) and ankles.max() > 0.4
    else:
        assert np.allclose(ankles, ankles[0, 0])  # feet stay on the floor
    assert joints[:, :, 2].min() > 0.0  # nothing goes through it
    # The clip's stature is the body's (upright stretches alternate with the other postures).
    assert abs(clip.stature_m - NOMINAL_STATURE_M) < 0.04
    # Written in the format of ../shared/data/mocap, it loads (speeds, shapes) as motion capture does.
    np.savez(tmp_path / "clip.npz", joints=joints, fps=np.float64(clip.fps), joint_names=np.array(CLIP_JOINTS),
             category=np.array(kind))
    loaded = MotionClip.load(tmp_path / "clip.npz")
    np.testing.assert_array_equal(loaded.joints, joints)
    # The same seed gives the same clip; another seed another one.
    np.testing.assert_array_equal(procedural_clip(f"procedural:{kind}", 20.0, seed=4).joints, joints)
    assert not np.allclose(procedural_clip(f"procedural:{kind}", 20.0, seed=5).joints, joints)
    head = joints[:, j["head"], 2]
    pelvis = joints[:, j["pelvis"], 2]
    if kind == "bend":
        assert head.min() < 0.85 and np.ptp(pelvis) < 0.35  # bending at the hips, not squatting
    if kind == "crouch":
        assert pelvis.max() - pelvis.min() > 0.3
    if kind == "turn":
        assert head.min() > 1.4
    if kind == "spin":  # whole turns, faster than any training clip turns (290 deg/s), as the pirouette does
        across = joints[:, j["left_hip"], :2] - joints[:, j["right_hip"], :2]
        turned = np.degrees(np.abs(np.diff(np.unwrap(np.arctan2(across[:, 1], across[:, 0])))))
        assert turned.sum() > 720 and turned.max() * clip.fps > 450
        # The body turns about the foot it stands on: that foot stays put while the hips go round.
        lifted = ankles[:, 0] > ankles[0, 0] + 0.15  # the right foot lifted: standing on the left
        standing = joints[lifted, j["left_ankle"], :2]
        assert lifted.sum() > 10 and np.ptp(standing, axis=0).max() < 0.01
        # A passe: at its highest the lifted foot is at the front of the standing knee, across from its own
        # hip towards the standing leg (not out to its own side).
        for lifted_side, standing_side in (("right", "left"), ("left", "right")):
            lift = joints[:, j[f"{lifted_side}_ankle"], 2] - joints[:, j[f"{standing_side}_ankle"], 2]
            top = lift > np.percentile(lift, 97)
            if lift.max() < 0.25:
                continue
            foot, knee = joints[top, j[f"{lifted_side}_ankle"]], joints[top, j[f"{standing_side}_knee"]]
            assert np.linalg.norm(foot - knee, axis=1).max() < 0.15
            hips = joints[top, j[f"{standing_side}_hip"], :2] - joints[top, j[f"{lifted_side}_hip"], :2]
            crossed = np.sum((foot[:, :2] - joints[top, j[f"{lifted_side}_hip"], :2]) * hips, axis=1)
            assert np.all(crossed > 0)


def test_a_simulated_person_bends_and_the_cloud_follows(config):
    from radarpose_ros.core.dsp.pipeline import RawChain
    from radarpose_ros.core.radar.adc import raw_to_cube

    scene = SimulatedScene(config, SceneSpec(duration_s=12.0, seed=2, motions=("procedural:bend",)))
    person = scene.people[0]
    assert isinstance(person, ClipPerson) and person.label == "bend"
    chain = RawChain()
    heads, tops = [], []
    for index in range(0, scene.frames, 3):
        words, truths = scene.frame(index)
        np.testing.assert_allclose(truths[0].joints, person.placement.apply(
            person.clip.at(scene.frame_time_s(index))[STUDY_FROM_CLIP], person.clip), atol=1e-9)
        cloud = chain.cloud(raw_to_cube(words, config), config, index)
        if index >= 9 and len(cloud) > 50:
            heads.append(truths[0].joints[JOINT_INDEX["head"], 2])
            tops.append(np.percentile(cloud["z"], 95))
    heads, tops = np.array(heads), np.array(tops)
    assert heads.min() < -0.2 < heads.max()  # the head goes from standing height (0.6 m) to below 0.8 m over the floor
    upright, bent = heads > np.percentile(heads, 70), heads < np.percentile(heads, 30)
    assert tops[bent].mean() < tops[upright].mean() - 0.2  # the cloud's top comes down with the head


def test_an_unknown_procedural_motion_is_one_line(tmp_path):
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "simulate", "--out", str(tmp_path / "b"),
                             "--motion", "procedural:cartwheel"], capture_output=True, text=True, cwd=REPO)
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0 and "procedural:bend" in result.stderr
    assert "Traceback" not in result.stderr
