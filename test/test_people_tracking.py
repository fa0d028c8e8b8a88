"""Several people: person candidates in a cloud (core.pose.people) and tracks over frames (core.pose.tracking),
on simulated clouds of two and three people through the nodes' pipeline, a real MARS cloud, and
synthetic walkers that cross and hide."""
from __future__ import annotations

import dataclasses

import numpy as np
import numpy.lib.recfunctions as rfn
import pytest
from conftest import REPO

from radarpose_ros.core.dsp.pipeline import PipelineParams, RawChain
from radarpose_ros.core.pose.people import SegmentParams, segment
from radarpose_ros.core.pose.skeleton import JOINT_INDEX
from radarpose_ros.core.pose.tracking import PersonTracker, TrackerParams
from radarpose_ros.core.radar.adc import raw_to_cube
from radarpose_ros.core.radar.config import load_cfg
from radarpose_ros.core.sim.scene import SceneSpec, SimulatedScene


@pytest.fixture(scope="module")
def config():
    return load_cfg(REPO / "config" / "awr1843_pose.cfg", log=lambda _: None)


def _chain(scene, **mvdr_pointcloud):
    """The raw chain for ``scene`` with these mvdr_pointcloud values over the defaults (whose region of
    interest, y +-2 m, holds people up to 0.9 m either side)."""
    return RawChain(PipelineParams.from_values({"mvdr_pointcloud": mvdr_pointcloud}).with_mounting(scene.mounting))


def _last_cloud(config, spec):
    scene = SimulatedScene(config, spec)
    chain = _chain(scene)
    for k in range(20):
        words, truths = scene.frame(k)
        cloud = chain.cloud(raw_to_cube(words, config), config, k)
    xyz = scene.mounting.radar_to_canonical(np.stack([cloud["x"], cloud["y"], cloud["z"]], axis=1))
    pelvises = [scene.mounting.radar_to_canonical(t.joints)[[JOINT_INDEX["left_hip"], JOINT_INDEX["right_hip"]]]
                .mean(axis=0)[:2] for t in truths]
    return xyz, cloud["intensity"], cloud["velocity"], np.array(pelvises)


@pytest.mark.parametrize("extra", [{"poses": ("neutral", "t_pose", "sit")},
                                   {"motions": (str(REPO.parent / "shared" / "data" / "mocap" / "clips" / "cmu_07_01.npz"),)}])
def test_one_person_of_several_alone_is_the_same_person_in_the_same_room(config, extra):
    """SceneSpec.only_person: the one person of the several, with the same body, place, poses or path and
    track id; the others are not simulated."""
    spec = SceneSpec(duration_s=2.0, seed=7, subjects=3, multipath=True, **extra)
    full = SimulatedScene(config, spec)
    alone = SimulatedScene(config, dataclasses.replace(spec, only_person=2))
    assert len(alone.people) == 1
    for index in (0, 30, 59):
        _, truths_full = full.paths(index)
        _, truths_alone = alone.paths(index)
        assert [t.track_id for t in truths_alone] == [2]
        np.testing.assert_array_equal(truths_alone[0].joints, truths_full[2].joints)
        assert truths_alone[0].pose_label == truths_full[2].pose_label
    with pytest.raises(ValueError, match="only_person must be one of the 3 subjects"):
        SimulatedScene(config, dataclasses.replace(spec, only_person=3))


def _cloud_points(config, spec, selection):
    """Median points of the windowed cloud (frames 10-19) with that angle selection."""
    scene = SimulatedScene(config, spec)
    chain = _chain(scene, angle_selection=selection)
    counts = []
    for k in range(20):
        words, _ = scene.frame(k)
        counts.append(len(chain.cloud(raw_to_cube(words, config), config, k)))
    return float(np.median(counts[10:]))


def test_three_people_side_by_side_keep_their_points_with_lobes(config):
    """Three people holding poses side by side at one range share their range-Doppler cells: the study's
    top_k angle selection shares each cell's K angles out among them, lobes gives each lobe its own K (core.dsp.mvdr),
    and each person alone gets (within 3 %: +1.7 to +2.4 %) the same cloud either way. The first 3-person session of
    benchmarks/bench_people.py (seed 9500: the three at 2.6-2.7 m, 0.9 m apart)."""
    spec = SceneSpec(duration_s=1.0, seed=9500, subjects=3, multipath=True, channel_phase_deg=3.0,
                     channel_gain_db=0.3, poses=("star", "arms_raised", "neutral", "t_pose"))
    together = {name: _cloud_points(config, spec, name) for name in ("top_k", "lobes")}
    assert together["lobes"] >= 1.2 * together["top_k"], together  # 4,410 against 3,460
    for person in range(3):
        alone = {name: _cloud_points(config, dataclasses.replace(spec, only_person=person), name)
                 for name in ("top_k", "lobes")}
        assert abs(alone["lobes"] / alone["top_k"] - 1) <= 0.03, (person, alone)


@pytest.mark.parametrize("subjects, multipath, seed", [(2, False, 3), (2, True, 4), (3, True, 5)])
def test_simulated_people_are_found_where_they_stand(config, subjects, multipath, seed):
    xyz, intensity, velocity, pelvises = _last_cloud(config, SceneSpec(duration_s=1.0, seed=seed,
                                                                       subjects=subjects, multipath=multipath))
    candidates = segment(xyz, intensity, velocity=velocity)
    assert len(candidates) == subjects, [(c.centre.round(2), c.points, round(c.power)) for c in candidates]
    centres = np.array([c.centre for c in candidates])
    for pelvis in pelvises:
        assert np.min(np.linalg.norm(centres - pelvis, axis=1)) < 0.3, (pelvis, centres)


def test_a_real_mars_cloud_is_one_person(shared_data):
    """MARS's recordings hold one person: one candidate, on the person (its clouds and the Kinect differ
    laterally by up to 0.45 m in places)."""
    from radarpose_ros.offline.mars import read_pair

    _, clouds, joints = read_pair(shared_data / "mars" / "subject4_radar_validate.csv",
                                  shared_data / "mars" / "subject4_kinect_validate.csv")
    found = 0
    for k in range(200, 1400, 100):
        window = np.concatenate(clouds[k - 8:k + 1])
        xyz = np.stack([window["x"], window["y"], window["z"]], axis=1)
        # MARS's clouds are sparse (an IWR1443, 20-60 points a frame): smaller candidates, and no splitting
        # at density peaks, which a sparse moving arm makes (the split is checked on three simulated people).
        candidates = segment(xyz, window["intensity"], SegmentParams(min_points=30, min_height_m=0.4,
                                                                     split_min_separation_m=np.inf),
                             velocity=window["velocity"])
        if candidates:
            pelvis = joints[k][[JOINT_INDEX["left_hip"], JOINT_INDEX["right_hip"]]].mean(axis=0)[:2]
            assert np.linalg.norm(candidates[0].centre - pelvis) < 0.5  # a sparse cloud (20-60 points a frame)
            found += 1
        assert len(candidates) <= 1
    assert found >= 10


def test_clutter_and_a_floor_patch_are_not_people():
    rng = np.random.default_rng(1)
    lone = rng.normal([2.0, 0.5, 0.0], 0.02, (20, 3))  # a small reflector: too few points
    floor = np.column_stack([rng.uniform(3, 3.6, 300), rng.uniform(-1, -0.4, 300), rng.normal(-1, 0.02, 300)])
    assert segment(np.concatenate([lone, floor])) == []
    # A cabinet: tall and large enough, a candidate, but still: its points in the Doppler bins next to zero (a
    # still target's leakage, +-0.27 m/s for this .cfg) are not moving; whether it is a person the tracker says.
    cabinet = np.column_stack([rng.uniform(3.6, 4.0, 300), rng.uniform(1.0, 1.4, 300), rng.uniform(-0.9, 0.1, 300)])
    (without_velocity,) = segment(cabinet)
    assert without_velocity.moving
    leakage = rng.choice([-0.27, 0.0, 0.27], 300)
    (still,) = segment(cabinet, velocity=leakage)
    assert not still.moving and still.moving_points == 0 and still.points == 300
    # Moving: min_moving_points (40) at 0.4 m/s or faster; a person's range sidelobes give a table fewer.
    sidelobes = np.where(np.arange(300) < 30, 1.2, leakage)
    arms = np.where(np.arange(300) < 40, -1.2, leakage)
    assert [segment(cabinet, velocity=v)[0].moving_points for v in (sidelobes, arms)] == [30, 40]
    assert [segment(cabinet, velocity=v)[0].moving for v in (sidelobes, arms)] == [False, True]


def test_a_new_person_must_have_moved_and_a_person_once_tracked_may_hold_still():
    """A still candidate (furniture) stays tentative for as long as it is seen, so it is never published;
    one that moves in confirm_moving_hits of its frames is confirmed and then keeps its track while still."""
    params = TrackerParams(confirm_hits=5, confirm_moving_hits=3)
    tracker = PersonTracker(params)
    table, person = [3.8, 1.3], [2.0, -0.5]
    for k in range(300):  # ten seconds of a still table
        assert tracker.update(k / 30, [table], [False]) == []
    assert len(tracker.tracks) == 1 and not tracker.tracks[0].confirmed
    moving = [False, True, False, True, False, False, True] + [False] * 300  # moves in three frames, then holds
    ids = []
    for k, moves in enumerate(moving, start=300):
        confirmed = tracker.update(k / 30, [table, person], [False, moves])
        ids.append([t.track_id for t in confirmed])
    assert ids[:6] == [[]] * 6  # five hits, but only two moving ones
    assert all(len(i) == 1 for i in ids[6:]) and len({i[0] for i in ids[6:]}) == 1
    assert np.allclose(tracker.tracks[[t.confirmed for t in tracker.tracks].index(True)].position, person, atol=0.01)
    # Without shares (or with confirm_moving_hits 0) every measurement counts as moving, as before.
    tracker = PersonTracker(params)
    assert [len(tracker.update(k / 30, [table])) for k in range(6)] == [0, 0, 0, 0, 1, 1]
    tracker = PersonTracker(dataclasses.replace(params, confirm_moving_hits=0))
    assert [len(tracker.update(k / 30, [table], [False])) for k in range(6)] == [0, 0, 0, 0, 1, 1]


def _walkers(frames: int, rng):
    """Two people crossing each other's path at 1 m/s, and their noisy centre measurements."""
    t = np.arange(frames) / 30.0
    a = np.column_stack([2.0 + 0.0 * t, -1.2 + 1.0 * t])
    b = np.column_stack([2.6 + 0.0 * t, 1.2 - 1.0 * t])
    return t, a, b, a + rng.normal(0, 0.05, a.shape), b + rng.normal(0, 0.05, b.shape)


def test_two_walkers_who_cross_keep_their_ids():
    rng = np.random.default_rng(2)
    t, a, b, ma, mb = _walkers(75, rng)
    tracker = PersonTracker()
    ids_a, ids_b = [], []
    for k in range(len(t)):
        tracks = tracker.update(t[k], np.stack([ma[k], mb[k]]))
        for track in tracks:
            if np.linalg.norm(track.position - a[k]) < 0.3:
                ids_a.append(track.track_id)
            elif np.linalg.norm(track.position - b[k]) < 0.3:
                ids_b.append(track.track_id)
    assert len(ids_a) >= 65 and len(ids_b) >= 65  # confirmed after 5 frames
    assert len(set(ids_a)) == 1 and len(set(ids_b)) == 1 and ids_a[0] != ids_b[0]


def test_a_person_hidden_for_most_of_a_second_keeps_the_id_and_noise_never_becomes_a_track():
    rng = np.random.default_rng(3)
    t, a, _, ma, _ = _walkers(120, rng)
    tracker = PersonTracker(TrackerParams(max_missed=30))
    seen_ids, confirmed_noise = set(), 0
    for k in range(len(t)):
        measurements = [] if 40 <= k < 65 else [ma[k]]  # hidden for 25 frames (0.83 s)
        if k % 7 == 0:  # a one-frame false candidate somewhere else
            measurements.append(rng.uniform([1.0, -2.0], [4.0, 2.0]))
        for track in tracker.update(t[k], np.array(measurements).reshape(-1, 2)):
            if np.linalg.norm(track.position - a[k]) < 0.5:
                seen_ids.add(track.track_id)
            else:
                confirmed_noise += 1
    assert len(seen_ids) == 1 and confirmed_noise == 0
    # Gone for longer than max_missed: the track ends, a return is a new person.
    tracker = PersonTracker(TrackerParams(max_missed=10))
    first = tracker.update(0.0, [[2, 0]])
    for k in range(1, 6):
        first = tracker.update(k / 30, [[2, 0]])
    for k in range(6, 30):
        tracker.update(k / 30, np.zeros((0, 2)))
    assert not tracker.tracks
    again = [tracker.update(k / 30, [[2, 0]]) for k in range(30, 36)][-1]
    assert again and again[0].track_id != first[0].track_id


def _session_clouds(config, spec, frames):
    scene = SimulatedScene(config, spec)
    chain = _chain(scene)
    period = int(config.frame_period_s * 1e9)
    for k in range(frames):
        words, truths = scene.frame(k)
        yield k * period, chain.cloud(raw_to_cube(words, config), config, k), truths


MOVERS = ("cmu_02_05_retarget", "cmu_55_02_lambada")


def _two_movers(shared_data, duration_s: float = 2.5) -> SceneSpec:
    """Two people in a furnished room who move from the start (real motion capture in lanes 0.8 m or more
    apart, boxing and dancing about where they stand): a new person is only reported once it has moved
    (core.pose.tracking)."""
    clips = tuple(str(shared_data / "mocap" / "clips" / f"{c}.npz") for c in MOVERS)
    return SceneSpec(duration_s=duration_s, seed=4, subjects=2, motions=clips)


def test_people_stage_gives_each_person_a_tracked_skeleton(config, shared_data):
    """Two people in a furnished room, 2 s through the nodes' pipeline and PeopleStage: from the time a track
    is confirmed, both people have a skeleton on them in every frame, with two stable track_ids."""
    from radarpose_ros.core.dsp.pipeline import PeopleStage
    from radarpose_ros.core.pose.model import PoseModel

    model = PoseModel(str(REPO / "config" / "models" / "pose_motion.onnx"))  # the model for people who move
    stage = PeopleStage(model, PipelineParams())
    ids: dict[int, set] = {0: set(), 1: set()}
    errors, found, frames = [], 0, 0
    for k, (stamp, cloud, truths) in enumerate(_session_clouds(config, _two_movers(shared_data), 60)):
        people = stage.push(stamp, cloud)
        if k < 20:  # the snapshot history, the cloud window and the confirmation fill
            continue
        frames += 1
        for person_index, truth in enumerate(truths):
            pelvis = truth.joints[[JOINT_INDEX["left_hip"], JOINT_INDEX["right_hip"]]].mean(axis=0)
            near = [p for p in people if np.linalg.norm(p.position[:2] - pelvis[:2]) < 0.4]
            if near:
                found += 1
                ids[person_index].add(near[0].track_id)
                errors.append(np.linalg.norm(near[0].joints - truth.joints, axis=1).mean())
        assert len(people) <= 2
    assert found == 2 * frames, (found, frames)
    assert all(len(v) == 1 for v in ids.values()) and ids[0] != ids[1]
    assert np.mean(errors) < 0.25, np.mean(errors)  # on the person (the shipped model, a short session)


def _feed_pose_inference(node_processes, node, executor, publisher, frames, output: str, enough) -> None:
    """Start pose_inference, publish the (stamp, cloud, truths) frames to it on /radar/points at about 30
    a second, spin until ``enough()`` and stop it (it must exit cleanly)."""
    from ros_helpers import spin_until
    from std_msgs.msg import Header

    from radarpose_ros.ros.conversions import pointcloud2_from_array

    process = node_processes.start("radarpose_ros.nodes.pose_inference")
    try:
        assert spin_until(executor, lambda: node.count_subscribers("/radar/points") > 0
                          and node.count_publishers(output) > 0, 30.0)
        spin_until(executor, lambda: False, 1.0)  # the node sees its subscribers
        for stamp, cloud, _ in frames:
            header = Header(frame_id="radar_link")
            header.stamp.sec, header.stamp.nanosec = 1000 + stamp // 10**9, stamp % 10**9
            publisher.publish(pointcloud2_from_array(cloud, header))
            spin_until(executor, lambda: False, 0.03)
        assert spin_until(executor, enough, 30.0)
    finally:
        code = node_processes.stop(process)
        node.destroy_node()
    assert code == 0


def test_pose_inference_publishes_one_tracked_skeleton_per_person(node_processes, ros_context, config, shared_data):
    """Over DDS: pose_inference fed two people's clouds publishes /radar/skeletons with two skeletons of two
    stable track_ids, /radar/people with their positions, markers in a colour per track; /radar/skeleton
    stays (one skeleton per cloud)."""

    from geometry_msgs.msg import PoseArray
    from radarpose_msgs.msg import SkeletonArray
    from ros_helpers import skeleton_listener
    from visualization_msgs.msg import MarkerArray

    from radarpose_ros.ros.qos import RELIABLE_QOS

    node, executor, skeletons, publisher = skeleton_listener(ros_context, "people_listener")
    arrays, people, markers = [], [], []
    node.create_subscription(SkeletonArray, "/radar/skeletons", arrays.append, RELIABLE_QOS)
    node.create_subscription(PoseArray, "/radar/people", people.append, RELIABLE_QOS)
    node.create_subscription(MarkerArray, "/radar/skeletons/markers", markers.append, RELIABLE_QOS)
    frames = list(_session_clouds(config, _two_movers(shared_data), 60))
    _feed_pose_inference(node_processes, node, executor, publisher, frames, "/radar/skeletons",
                         lambda: len(arrays) >= 50)
    late = arrays[-20:]
    assert all(len(a.skeletons) == 2 for a in late), [len(a.skeletons) for a in late]
    ids = {s.track_id for a in late for s in a.skeletons}
    assert len(ids) == 2 and all(i >= 0 for i in ids)
    truths = frames[-1][2]
    positions = np.array([[p.position.x, p.position.y] for p in people[-1].poses])
    for truth in truths:
        pelvis = truth.joints[[JOINT_INDEX["left_hip"], JOINT_INDEX["right_hip"]]].mean(axis=0)[:2]
        assert np.min(np.linalg.norm(positions - pelvis, axis=1)) < 0.4
    spaces = {m.ns for array in markers[-5:] for m in array.markers}
    assert spaces == {f"person_{i}" for i in ids}
    assert skeletons  # the single-person topic is still there


def test_pose_inference_finds_people_who_hold_still_by_the_clouds_micro_motion(node_processes, ros_context, config):
    """Over DDS: two people who hold their first pose from the start have no Doppler motion; the node must
    read the clouds' micro_motion (an optional field that its model does not need) to confirm them, as the
    offline pipeline does (test below: without the field they are never found in these frames)."""
    from geometry_msgs.msg import PoseArray
    from ros_helpers import skeleton_listener

    from radarpose_ros.ros.qos import RELIABLE_QOS

    node, executor, _, publisher = skeleton_listener(ros_context, "still_people_listener")
    people: list = []
    node.create_subscription(PoseArray, "/radar/people", people.append, RELIABLE_QOS)
    spec = SceneSpec(duration_s=1.5, seed=9500, subjects=2, multipath=True, channel_phase_deg=3.0,
                     poses=("star", "arms_raised", "neutral", "t_pose"))
    frames = list(_session_clouds(config, spec, 30))
    assert "micro_motion" in frames[0][1].dtype.names
    _feed_pose_inference(node_processes, node, executor, publisher, frames, "/radar/people",
                         lambda: len(people) >= 25)
    assert [len(p.poses) for p in people[-10:]] == [2] * 10, [len(p.poses) for p in people]


def _skeleton_at(x: float, y: float) -> np.ndarray:
    joints = np.zeros((13, 3))
    joints[:, 0], joints[:, 1] = x, y
    joints[:, 2] = np.linspace(0.7, -0.9, 13)
    return joints


def test_people_score_counts_found_missed_false_people_and_identity_switches():
    from radarpose_ros.core.pose.metrics import PeopleScore

    score = PeopleScore(gate_m=0.5)
    a, b = _skeleton_at(2.0, -0.5), _skeleton_at(2.5, 0.6)
    # Frame 1: both found (track 7 on a, 9 on b); a 10 cm off on every joint.
    assert score.add([(0, a), (1, b)], [(9, b), (7, a + [0.1, 0.0, 0.0])]) == [(0, 1), (1, 0)]
    # Frame 2: b missed, and a false person far from anyone.
    score.add([(0, a), (1, b)], [(7, a), (3, _skeleton_at(4.0, 1.5))])
    # Frame 3: a's track changes (an identity switch), b found again under its old id.
    score.add([(0, a), (1, b)], [(8, a), (9, b)])
    # Frame 4: nobody there, nothing estimated.
    score.add([], [])
    s = score.summary(frame_period_s=1.0)  # 4 frames = 1/15 min
    assert (s["frames"], s["person_frames"]) == (4, 6)
    assert s["found_rate"] == pytest.approx(5 / 6) and s["people_missed_rate"] == pytest.approx(1 / 6)
    assert s["false_people_rate"] == pytest.approx(1 / 4)
    assert s["id_switches"] == 1 and s["id_switches_per_min"] == pytest.approx(15.0)
    assert s["mpjpe_m"] == pytest.approx(0.1 / 5)


def test_a_match_beyond_the_gate_is_a_miss_and_a_false_person():
    from radarpose_ros.core.pose.metrics import PeopleScore

    score = PeopleScore(gate_m=0.5)
    assert score.add([(0, _skeleton_at(2.0, 0.0))], [(1, _skeleton_at(2.0, 0.6))]) == []
    s = score.summary(0.05)
    assert s["found_rate"] == 0.0 and s["false_people_rate"] == 1.0 and np.isnan(s["mpjpe_m"])


CLIPS = ("cmu_07_01", "cmu_131_02")


def test_crossing_people_walk_across_in_their_own_depth_bands_and_pass_each_other(config, shared_data):
    clips = tuple(str(shared_data / "mocap" / "clips" / f"{c}.npz") for c in CLIPS)
    scene = SimulatedScene(config, SceneSpec(duration_s=10.0, seed=3, subjects=2, motions=clips, crossing=True))
    times = np.arange(0.0, 10.0, 0.1)
    pelvis = np.array([[p.joints(t)[0][[JOINT_INDEX["left_hip"], JOINT_INDEX["right_hip"]]].mean(axis=0)
                        for t in times] for p in scene.people])  # [person, time, 3]
    depth_gap = np.abs(pelvis[1, :, 0] - pelvis[0, :, 0])
    assert depth_gap.min() >= 0.75, depth_gap.min()  # 0.8 m bands, a little sway
    for person in pelvis:  # each walks across most of the view
        assert np.ptp(person[:, 1]) > 1.5, np.ptp(person[:, 1])
    bearing = np.degrees(np.arctan2(pelvis[:, :, 1], pelvis[:, :, 0]))
    assert np.any(np.diff(np.sign(bearing[0] - bearing[1])) != 0)  # they pass on the same bearing
    with pytest.raises(ValueError, match="crossing needs motion clips"):
        SimulatedScene(config, SceneSpec(duration_s=1.0, subjects=2, crossing=True))
    with pytest.raises(ValueError, match="at most 3"):
        SimulatedScene(config, SceneSpec(duration_s=1.0, subjects=4, motions=clips, crossing=True))


def test_evaluate_scores_several_people_from_a_simulated_bag(tmp_path, shared_data):
    """`radarpose simulate --subjects 2` then `radarpose evaluate`: the bag's two people are scored as two
    (found, false people, identity switches in --json), not as one skeleton against a mix of both."""
    import json
    import subprocess
    import sys

    bag, report = tmp_path / "two", tmp_path / "two.json"
    run = [sys.executable, "-m", "radarpose_ros.cli"]
    clips = [str(shared_data / "mocap" / "clips" / f"{c}.npz") for c in MOVERS]
    subprocess.run(run + ["simulate", "--out", str(bag), "--duration", "3", "--subjects", "2", "--seed", "4",
                          "--motion", clips[0], "--motion", clips[1], "--no-progress"], check=True, capture_output=True)
    model = str(REPO / "config" / "models" / "pose_motion.onnx")
    done = subprocess.run(run + ["evaluate", str(bag), "--json", str(report),
                                 "--model", model, "--no-progress"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "people:" in done.stdout and "identity switches" in done.stdout
    r = json.loads(report.read_text())
    assert r["people"] is True and r["person_frames"] == 2 * r["scored_frames"] > 0
    assert r["found_rate"] >= 0.95 and r["people_missed_rate"] == pytest.approx(1 - r["found_rate"])
    assert r["false_people_rate"] <= 0.05 and r["id_switches"] == 0
    assert 0.0 < r["mpjpe_m"] < 0.25 and r["frames"] == round(r["found_rate"] * r["person_frames"])
    # Scored as one person, as a single-person bag is.
    single = subprocess.run(run + ["evaluate", str(bag), "--people", "no",
                                   "--no-progress"], capture_output=True, text=True)
    assert single.returncode == 0 and "people:" not in single.stdout


def test_people_score_counts_no_identity_switch_between_recordings():
    from radarpose_ros.core.pose.metrics import PeopleScore

    score = PeopleScore()
    a = _skeleton_at(2.0, 0.0)
    score.add([(0, a)], [(5, a)])
    score.new_stream()  # the next recording: person 0 is someone else, tracked as 9
    score.add([(0, a)], [(9, a)])
    score.add([(0, a)], [(9, a)])
    assert score.summary(1.0)["id_switches"] == 0
    score.add([(0, a)], [(11, a)])
    assert score.summary(1.0)["id_switches"] == 1


def test_tracked_people_who_hold_still_stay_found_and_still_clutter_is_never_born(config, shared_data):
    """Two people tracked for a second, then clouds in which nothing moves faster than one Doppler bin and no
    echo's phase moves (people as still as furniture: a still body leaks into the bins next to zero as a
    table does): both stay measured with their ids. A stage that only ever sees such clouds finds nobody."""
    from radarpose_ros.core.dsp.pipeline import PeopleStage
    from radarpose_ros.core.pose.model import PoseModel

    model = PoseModel(str(REPO / "config" / "models" / "pose_sim.onnx"))
    clouds = [(stamp, cloud) for stamp, cloud, _ in _session_clouds(config, _two_movers(shared_data), 70)]
    stage, fresh = PeopleStage(model, PipelineParams()), PeopleStage(model, PipelineParams())
    ids_moving, ids_still = set(), []
    for k, (stamp, cloud) in enumerate(clouds):
        if k >= 40:
            cloud = cloud.copy()
            cloud["velocity"] = np.clip(cloud["velocity"], -0.27, 0.27)  # at most the bins next to zero
            cloud["micro_motion"] = 0.0
            ids_still.append({p.track_id for p in stage.push(stamp, cloud)})
            assert fresh.push(stamp, cloud) == []
        else:
            people = stage.push(stamp, cloud)
            if k >= 30:
                ids_moving |= {p.track_id for p in people}
    assert len(ids_moving) == 2
    assert all(ids == ids_moving for ids in ids_still), ids_still


def test_people_holding_their_first_pose_are_found_by_their_breathing_and_the_table_never(config):
    """Two people who hold their first pose from the start (no Doppler motion for 2.5 s or more) in the
    furnished room with floor multipath: their still points' echoes move in phase (breathing, sway:
    micro_motion, core.dsp.pointcloud), the still clutter's never (a patch of floor near the radar makes a
    candidate of hundreds of points), so both people are found within the window and the confirmation,
    and nothing else. Without micro_motion (the Doppler bins alone) they are found later, if at all."""
    from radarpose_ros.core.dsp.pipeline import PeopleStage
    from radarpose_ros.core.pose.model import PoseModel

    model = PoseModel(str(REPO / "config" / "models" / "pose_sim.onnx"))
    params = PipelineParams()
    stage, doppler_only = PeopleStage(model, params), PeopleStage(model, params)
    spec = SceneSpec(duration_s=2.0, seed=9500, subjects=2, multipath=True, channel_phase_deg=3.0,
                     poses=("star", "arms_raised", "neutral", "t_pose"))
    found, found_by_doppler = [], []
    for k, (stamp, cloud, truths) in enumerate(_session_clouds(config, spec, 45)):
        people = stage.push(stamp, cloud)
        found_by_doppler.append(len(doppler_only.push(stamp, rfn.drop_fields(cloud, "micro_motion", usemask=False))))
        pelvises = [truth.joints[[JOINT_INDEX["left_hip"], JOINT_INDEX["right_hip"]]].mean(axis=0)[:2]
                    for truth in truths]
        for person in people:  # every person published stands on a true person, none on the table
            assert min(np.linalg.norm(person.position[:2] - p) for p in pelvises) < 0.4
        if k >= 20:
            found.append(len(people))
    assert found and all(n == 2 for n in found), found
    assert sum(found_by_doppler[20:]) < sum(found), found_by_doppler
    xyz = np.stack([cloud["x"], cloud["y"], cloud["z"]], axis=1)
    candidates = segment(xyz, cloud["intensity"], velocity=cloud["velocity"], micro_motion=cloud["micro_motion"])
    clutter = [c for c in candidates if min(np.linalg.norm(c.centre - p) for p in pelvises) > 0.5]
    assert clutter and not any(c.moving for c in clutter), [(c.centre, c.points, c.moving_points) for c in clutter]
    assert all(np.median(cloud["micro_motion"][c.indices]) < 0.05 for c in clutter)


def test_person_shares_split_a_cloud_between_the_nearest_people():
    """core.pose.people.person_shares: each point to the nearest person within the radius, nobody's beyond."""
    from radarpose_ros.core.pose.people import person_shares

    xy = np.array([[2.0, 0.1], [2.0, 0.4], [2.0, 0.6], [2.1, 1.0], [5.0, 0.0], [2.0, -0.69]])
    shares = person_shares(xy, np.array([[2.0, 0.0], [2.0, 0.9]]))
    assert [s.tolist() for s in shares] == [[0, 1, 5], [2, 3]]
    assert person_shares(xy, np.zeros((0, 2))) == []
    assert [len(s) for s in person_shares(np.zeros((0, 2)), np.array([[2.0, 0.0]]))] == [0]


def test_a_dataset_of_several_people_pairs_each_persons_share_with_their_skeleton(config, tmp_path):
    """simulate --randomise --subjects N --dataset: every frame gives one sample per person, their share of the
    cloud (the views centred on them) with their own skeleton; the first person's room, board and clothing are
    those of the one-person session of the seed; temporal context refuses such a dataset in one line."""
    import subprocess
    import sys

    from radarpose_ros.core.pose.features import FeatureSpec
    from radarpose_ros.core.sim.body import STUDY_POSES
    from radarpose_ros.core.sim.scene import randomised_spec
    from radarpose_ros.offline.dataset import Dataset, dataset_from_simulation

    spec = randomised_spec(31, 1.0, poses=STUDY_POSES, subjects=3)
    one = randomised_spec(31, 1.0, poses=STUDY_POSES)
    assert dataclasses.replace(spec, subjects=1, reflectivity_scale=spec.reflectivity_scale[:1]) == one
    assert len(spec.reflectivity_scale) == 3
    data = dataset_from_simulation(config, spec, FeatureSpec.views(), group=31)
    scene = SimulatedScene(config, spec)
    period_ns = int(round(config.frame_period_s * 1e9))
    frames = np.unique(data.stamps_ns) // period_ns
    assert len(frames) == scene.frames - 8 and len(data) == 3 * len(frames)  # every person has their share
    for frame in frames[::7]:
        _, truths = scene.paths(int(frame))
        rows = np.flatnonzero(data.stamps_ns == frame * period_ns)
        for row, truth in zip(rows, truths):
            joints = scene.mounting.radar_to_canonical(truth.joints)
            np.testing.assert_allclose(data.joints[row], joints, atol=1e-6)
            pelvis = joints[[JOINT_INDEX["left_hip"], JOINT_INDEX["right_hip"]], :2].mean(axis=0)
            assert np.linalg.norm(data.origins[row, :2] - pelvis) < 0.35  # the views are of this person
    with pytest.raises(ValueError, match="one sample per stamp"):
        data.earlier_windows(0.3)
    assert data.subset(np.arange(0, len(data), 3)).earlier_windows(0.3) is not None  # one person: fine

    out = tmp_path / "two.npz"
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "simulate", "--dataset", str(out),
                             "--duration", "1", "--seed", "8", "--randomise", "--subjects", "2", "--features",
                             "views", "--no-progress"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert len(Dataset.load(out)) == 2 * (30 - 8)
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "simulate", "--dataset", str(out),
                             "--randomise", "--subjects", "0", "--no-progress"], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode != 0 and "at least one of --subjects" in result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1
