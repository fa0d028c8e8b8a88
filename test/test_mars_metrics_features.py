"""MARS import on the real data, the study's metrics by hand, the feature map."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from radarpose_ros.core.dsp.pointcloud import CLOUD_DTYPE
from radarpose_ros.core.pose.features import (
    FeatureSpec,
    encode,
    feature_map,
    normalise,
    origin_channels,
    view_maps,
    views_centre,
)
from radarpose_ros.core.pose.metrics import (
    centre_error,
    centre_error_per_axis,
    centred_mpjpe,
    mae,
    mae_per_axis,
    mpjpe,
    pje,
    pje_per_label,
)
from radarpose_ros.core.pose.skeleton import JOINT_INDEX
from radarpose_ros.offline.bags import read_messages
from radarpose_ros.offline.mars import MarsError, read_pair


@pytest.fixture(scope="module")
def subject4(shared_data):
    """MARS (MIT licence, Sizhe An et al.), the validate split of subject 4."""
    return read_pair(shared_data / "mars" / "subject4_radar_validate.csv",
                     shared_data / "mars" / "subject4_kinect_validate.csv")


def test_mars_pairs_and_axes(subject4):
    frames, clouds, joints = subject4
    assert len(clouds) == len(joints) == 1536  # data/README.md
    sizes = np.array([len(c) for c in clouds])
    assert sizes.min() >= 1 and sizes.max() <= 64 and 20 <= np.median(sizes) <= 60
    # radar_link: x is depth (MARS Y, about 2 m), z up (head above ankles).
    assert 1.0 < np.median(joints[:, :, 0]) < 3.5
    head, l_ankle = JOINT_INDEX["head"], JOINT_INDEX["left_ankle"]
    assert np.all(joints[:, head, 2] > joints[:, l_ankle, 2])
    # Facing the radar, the subject's left side is on the radar's right: smaller y.
    left, right = JOINT_INDEX["left_shoulder"], JOINT_INDEX["right_shoulder"]
    assert np.mean(joints[:, left, 1] < joints[:, right, 1]) > 0.95
    # The points lie on the person: near the skeleton in depth and height.
    cloud = np.concatenate(clouds[:200])
    assert abs(np.median(cloud["x"]) - np.median(joints[:200, :, 0])) < 0.3
    assert abs(np.median(cloud["y"]) - np.median(joints[:200, :, 1])) < 0.3
    assert np.allclose(cloud["range"], np.sqrt(cloud["x"] ** 2 + cloud["y"] ** 2 + cloud["z"] ** 2), atol=1e-5)


def test_import_mars_writes_a_bag(shared_data, tmp_path):
    out = tmp_path / "mars"
    mars = shared_data / "mars"
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "import-mars",
                             "--radar", str(mars / "subject4_radar_validate.csv"),
                             "--kinect", str(mars / "subject4_kinect_validate.csv"), "--out", str(out)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    messages = list(read_messages(out))
    points = [m for t, _, m in messages if t == "/radar/points"]
    skeletons = [m for t, _, m in messages if t == "/ground_truth/skeleton"]
    assert len(points) == len(skeletons) == 1536
    first = skeletons[0]
    assert first.layout == 0 and len(first.joints) == 13 and first.header.frame_id == "radar_link"
    cloud = np.frombuffer(points[0].data.tobytes(), dtype=CLOUD_DTYPE)
    assert len(cloud) == points[0].width and [f.name for f in points[0].fields] == list(CLOUD_DTYPE.names)


def test_mismatched_mars_files_are_named(shared_data, tmp_path):
    mars = shared_data / "mars"
    with pytest.raises(MarsError, match="1536 frames but .* has 2365 skeletons"):
        read_pair(mars / "subject4_radar_validate.csv", mars / "subject1_kinect_validate.csv")
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b,c\n1,2,3\n")
    with pytest.raises(MarsError, match="not MARS radar columns"):
        read_pair(bad, mars / "subject1_kinect_validate.csv")


def test_metrics_against_hand_computed_values():
    truth = np.zeros((2, 13, 3))
    predicted = np.zeros((2, 13, 3))
    predicted[0, 0] = [3.0, 4.0, 0.0]  # frame 0, joint 0: error 5 (|dx|=3, |dy|=4)
    predicted[1, 0] = [0.0, 0.0, 1.0]  # frame 1, joint 0: error 1
    predicted[1, 5] = [0.0, 2.0, 0.0]  # frame 1, joint 5: error 2
    assert mpjpe(predicted, truth) == pytest.approx((5 + 1 + 2) / 26)
    assert mae(predicted, truth) == pytest.approx((3 + 4 + 1 + 2) / 78)
    np.testing.assert_allclose(mae_per_axis(predicted, truth), [3 / 26, 6 / 26, 1 / 26])
    errors = pje(predicted, truth)
    assert errors[0] == pytest.approx(3.0) and errors[5] == pytest.approx(1.0) and errors[1] == 0
    valid = np.ones((2, 13), dtype=bool)
    valid[0, 0] = False  # a missing ground-truth joint is left out
    assert pje(predicted, truth, valid)[0] == pytest.approx(1.0)
    assert mpjpe(predicted, truth, valid) == pytest.approx(3 / 25)
    per_label = pje_per_label(predicted, truth, ["star", "freeze"])
    assert per_label["star"][0] == pytest.approx(5.0) and per_label["freeze"][5] == pytest.approx(2.0)
    with pytest.raises(ValueError, match="frames, joints, 3"):
        mpjpe(np.zeros((2, 13, 2)), np.zeros((2, 13, 2)))


def test_centre_error_and_centred_mpjpe_split_where_from_what_shape(subject4):
    _, _, joints = subject4
    truth = joints[:50].astype(np.float64)
    moved = truth + np.array([0.3, -0.4, 0.0])  # the right skeleton 0.5 m away
    assert centre_error(moved, truth) == pytest.approx(0.5)
    np.testing.assert_allclose(centre_error_per_axis(moved, truth), [0.3, 0.4, 0.0], atol=1e-12)
    assert centred_mpjpe(moved, truth) == pytest.approx(0.0, abs=1e-12)
    # Half the frames 0.2 m too high, half right: 0.2 / sqrt(2) rms in height.
    lifted = truth.copy()
    lifted[::2, :, 2] += 0.2
    np.testing.assert_allclose(centre_error_per_axis(lifted, truth), [0.0, 0.0, 0.2 / np.sqrt(2)], atol=1e-12)
    assert mpjpe(moved, truth) == pytest.approx(0.5)
    # A wrong posture at the right place: an arm raised 0.26 m moves the centre by 0.02 m.
    raised = truth.copy()
    raised[:, JOINT_INDEX["left_wrist"], 2] += 0.26
    assert centre_error(raised, truth) == pytest.approx(0.02)
    assert centred_mpjpe(raised, truth) == pytest.approx((0.24 + 12 * 0.02) / 13)
    # Missing true joints are left out of both centres.
    valid = np.ones(truth.shape[:2], dtype=bool)
    valid[:, JOINT_INDEX["left_wrist"]] = False
    assert centre_error(raised, truth, valid) == pytest.approx(0.0, abs=1e-12)
    assert centred_mpjpe(raised, truth, valid) == pytest.approx(0.0, abs=1e-12)


def test_feature_map_is_the_studys_mapping():
    rng = np.random.default_rng(0)
    cloud = np.zeros(100, dtype=CLOUD_DTYPE)
    for name in ("x", "y", "z"):
        cloud[name] = rng.integers(0, 3, 100)  # ties, so that y and z break them
    cloud["intensity"] = rng.permutation(100)
    spec = FeatureSpec()
    fmap = feature_map(cloud, spec)
    assert fmap.shape == (4, 8, 8)
    flat = fmap.reshape(4, 64).T  # row-major cells
    # The 64 strongest points, ...
    assert sorted(flat[:, 3]) == list(range(36, 100))
    # ... in x, then y, then z order.
    keys = [tuple(row[:3]) for row in flat]
    assert keys == sorted(keys)
    sparse = feature_map(cloud[:10], FeatureSpec(channels=("x", "y", "z", "intensity", "velocity")))
    assert sparse.shape == (5, 8, 8) and np.all(sparse.reshape(5, 64)[:, 10:] == 0)
    assert feature_map(np.zeros(0, dtype=CLOUD_DTYPE)).sum() == 0
    mean, std = np.array([1, 1, 1, 50.0]), np.array([1, 1, 1, 10.0])
    assert normalise(fmap, mean, std)[3].max() == pytest.approx((99 - 50) / 10)
    with pytest.raises(ValueError, match="do not fill"):
        FeatureSpec(points=60)


def test_views_put_every_point_in_its_cells():
    """Front view: row from height, column from y relative to the centre; side view: column from x
    relative to the centre, after the front view's 32 columns. Cells are 2.3/32 m tall, 2/32 m wide (front)
    and 1.6/32 m wide (side)."""
    cloud = np.zeros(4, dtype=CLOUD_DTYPE)
    cloud["x"] = [2.0, 2.0, 2.0, 2.4]
    cloud["y"] = [0.0, 0.0, 0.5, 0.0]
    cloud["z"] = [0.0, 0.0, 1.0, 5.0]  # the last is above the views: dropped
    cloud["intensity"] = [40.0, 60.0, 30.0, 90.0]
    cloud["velocity"] = [1.0, -0.5, 0.0, 2.0]
    spec = FeatureSpec.views()
    origin = np.array([2.0, 0.0, 0.0], dtype=np.float32)
    maps = view_maps(cloud, spec, origin)
    assert maps.shape == (3, 32, 64)
    count, intensity, velocity = maps
    row0, row1 = int((0.0 + 1.0) / 2.3 * 32), int((1.0 + 1.0) / 2.3 * 32)  # 13, 27
    front0, front1 = 16, 16 + 8  # y = 0 and y = 0.5 relative
    side0 = 32 + 16  # x = 0 relative
    assert count[row0, front0] == pytest.approx(np.log1p(2)) and count[row1, front1] == pytest.approx(np.log1p(1))
    assert count[row0, side0] == pytest.approx(np.log1p(2)) and count[row1, side0] == pytest.approx(np.log1p(1))
    assert np.count_nonzero(count) == 4  # the point at z = 5 m is in no cell
    assert intensity[row0, front0] == pytest.approx((60 - 20) / 80)  # the strongest of the cell
    assert velocity[row0, side0] == pytest.approx(0.25)  # the mean of the cell
    # The centre: the mean x and y of the (at most 256) strongest points; z stays absolute.
    np.testing.assert_allclose(views_centre(cloud), [cloud["x"].mean(), cloud["y"].mean(), 0.0], rtol=1e-6)
    empty, origin = encode(np.zeros(0, dtype=CLOUD_DTYPE), spec)
    assert empty.shape == (3, 32, 64) and not empty.any() and not origin.any()
    with pytest.raises(ValueError, match="unknown feature channels"):
        FeatureSpec.views(("x", "count"))


def test_recent_and_age_channels_tell_the_newest_frames_points():
    """``recent`` counts a cell's points of the newest 3 frames, ``age`` is the mean frame age of its points;
    a cloud without frame_age (MARS's) counts as all new."""
    from radarpose_ros.core.dsp.pointcloud import BUILT_CLOUD_DTYPE

    cloud = np.zeros(5, dtype=BUILT_CLOUD_DTYPE)
    cloud["x"] = 2.0
    cloud["y"] = [0.0, 0.0, 0.0, 0.5, 0.5]
    cloud["frame_age"] = [0, 2, 8, 3, 6]  # the cell at y = 0: two new points, one old; at y = 0.5: none new
    spec = FeatureSpec.views(("count", "intensity", "velocity", "recent", "age"))
    origin = np.array([2.0, 0.0, 0.0], dtype=np.float32)
    count, _, _, recent, age = view_maps(cloud, spec, origin)
    row, front0, front1, side = int(1.0 / 2.3 * 32), 16, 24, 48
    assert recent[row, front0] == pytest.approx(np.log1p(2)) and recent[row, front1] == 0
    assert recent[row, side] == pytest.approx(np.log1p(2))  # the side view holds all five points
    assert age[row, front0] == pytest.approx(10 / 3) and age[row, front1] == pytest.approx(4.5)
    assert age[row, side] == pytest.approx(19 / 5) and np.count_nonzero(age) == 3
    old = view_maps(cloud[list(CLOUD_DTYPE.names)].astype(CLOUD_DTYPE), spec, origin)
    np.testing.assert_array_equal(old[3], count)
    assert not old[4].any()


def test_views_equal_a_point_by_point_reference_on_real_clouds(subject4):
    """The vectorised views against the plain definition, one point at a time, on 9-frame windows of real MARS
    clouds with frame ages stamped on (every cell of every channel)."""
    from radarpose_ros.core.dsp.pointcloud import BUILT_CLOUD_DTYPE, SlidingWindow

    _, clouds, _ = subject4
    window = SlidingWindow(9, stamp_age=True)
    spec = FeatureSpec.views(("count", "intensity", "velocity", "recent", "age", "hidden"))
    for k, frame in enumerate(clouds[:60]):
        built = np.zeros(len(frame), dtype=BUILT_CLOUD_DTYPE)
        for name in CLOUD_DTYPE.names:
            built[name] = frame[name]
        cloud = window.push(built)
        if k % 10 != 9:
            continue
        origin = views_centre(cloud)
        count, strongest, speed, recent, age, hidden = (np.zeros((32, 64)) for _ in range(6))
        for point in cloud:
            row = int(np.floor((point["z"] + 1.0) * 32 / 2.3))
            dy, dx = point["y"] - origin[1], point["x"] - origin[0]
            front = int(np.floor((dy + 1.0) * 32 / 2.0))
            side = int(np.floor((dx + 0.8) * 32 / 1.6))
            # the coordinate each view does not show, within the other view's extent
            for column, inside, unseen in ((front, 0 <= front < 32, min(max(dx, -0.8), 0.8)),
                                           (32 + side, 0 <= side < 32, min(max(dy, -1.0), 1.0))):
                if not (inside and 0 <= row < 32):
                    continue
                count[row, column] += 1
                strongest[row, column] = max(strongest[row, column], (point["intensity"] - 20.0) / 80.0)
                speed[row, column] += point["velocity"]
                age[row, column] += point["frame_age"]
                recent[row, column] += point["frame_age"] < 3
                hidden[row, column] += unseen
        cells = np.maximum(count, 1)
        expected = np.stack([np.log1p(count), strongest, speed / cells, np.log1p(recent), age / cells,
                             hidden / cells])
        np.testing.assert_allclose(view_maps(cloud, spec, origin), expected, rtol=1e-5, atol=1e-6)
        assert count.sum() > 100  # the window's points are in the views
        assert np.count_nonzero(hidden[:, :32]) > 10 and np.count_nonzero(hidden[:, 32:]) > 10


def test_the_views_of_a_mirrored_cloud_are_the_mirrored_views(subject4):
    """Mirroring a real cloud (y -> -y about its centre) reverses the front view's columns and changes the
    sign of the side view's ``hidden`` cells only (``mirror_signs``): what mirror augmentation and
    ``radarpose ensemble --mirror`` do to the maps. Clouds are placed so that no point sits on a cell edge."""
    from radarpose_ros.core.pose.features import mirror_signs

    _, clouds, _ = subject4
    spec = FeatureSpec.views(("count", "intensity", "velocity", "hidden"))
    signs = mirror_signs(spec.channels, spec.bins)
    assert (signs[3, :, 32:] == -1).all() and (signs[3, :, :32] == 1).all() and (signs[:3] == 1).all()
    compared = 0
    for cloud in clouds[:200:20]:
        origin = views_centre(cloud)
        mirrored = cloud.copy()
        mirrored["y"] = 2 * origin[1] - cloud["y"]
        maps = view_maps(cloud, spec, origin)
        front = maps[:, :, :32]
        # cells whose points all sit inside them both ways (none on a column edge)
        edge = np.abs(((cloud["y"] - origin[1] + 1.0) * 16) % 1.0) < 1e-3
        if edge.any():
            continue
        expected = np.concatenate([front[:, :, ::-1], maps[:, :, 32:]], axis=2) * signs
        np.testing.assert_allclose(view_maps(mirrored, spec, origin), expected, rtol=1e-5, atol=1e-6)
        compared += 1
    assert compared >= 5


def test_the_range_channel_is_the_centres_distance(subject4):
    """Every cell of the views' optional range channel holds the centre's horizontal distance from the radar,
    exactly what training derives per batch from a stored dataset's origins."""
    _, clouds, _ = subject4
    spec = FeatureSpec.views(("count", "intensity", "velocity", "range"))
    for cloud in clouds[:50:7]:
        maps, origin = encode(cloud, spec)
        assert maps.shape == (4, 32, 64)
        np.testing.assert_array_equal(maps[3], np.full((32, 64), np.hypot(origin[0], origin[1]), np.float32))
        assert maps[3, 0, 0] == origin_channels(origin[None], ("range",))[0, 0]
        plain, _ = encode(cloud, FeatureSpec.views())
        np.testing.assert_array_equal(maps[:3], plain)  # the other channels do not change
    with pytest.raises(ValueError, match="not a channel derived from the origin"):
        origin_channels(np.zeros((1, 3)), ("count",))


def test_nearest_in_time():
    from radarpose_ros.core.timesync import nearest_in_time

    reference = [300, 100, 200]  # unsorted on purpose
    got = nearest_in_time(reference, [90, 149, 151, 260, 1000, 210], max_slop_s=50e-9)
    assert got.tolist() == [1, 1, 2, 0, -1, 2]
    assert nearest_in_time([], [1, 2], 1.0).tolist() == [-1, -1]


@pytest.mark.parametrize("dtype", [np.float16, np.float32, np.float64])
def test_normalise_is_float32_leaves_its_input_and_divides_a_zero_std_by_one(dtype):
    maps = np.random.default_rng(3).normal(5.0, 2.0, size=(4, 3, 2, 2)).astype(dtype)
    before = maps.copy()
    mean, std = np.array([1.0, 5.0, -2.0]), np.array([2.0, 0.0, 0.5])
    out = normalise(maps, mean, std)
    assert out.dtype == np.float32 and out.shape == maps.shape
    np.testing.assert_array_equal(maps, before)
    expected = (maps.astype(np.float64) - mean[:, None, None]) / np.array([2.0, 1.0, 0.5])[:, None, None]
    np.testing.assert_allclose(out, expected, rtol=1e-6, atol=1e-6)
