"""NumPy <-> message conversion: our clouds, other drivers' clouds, frames, skeletons."""
from __future__ import annotations

import numpy as np
import pytest
from radarpose_msgs.msg import RadarDetections, RadarFrame, Skeleton
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Header

from radarpose_ros.core.dsp.pointcloud import CLOUD_DTYPE
from radarpose_ros.core.pose.skeleton import JOINT_NAMES, NUM_JOINTS
from radarpose_ros.core.radar.adc import raw_to_cube
from radarpose_ros.core.radar.config import load_cfg
from radarpose_ros.core.radar.test_pattern import point_target_frame
from radarpose_ros.ros.conversions import (
    ConversionError,
    RadarFrameBuilder,
    array_from_pointcloud2,
    array_from_radar_frame,
    array_from_skeleton,
    detections_from_msg,
    pointcloud2_from_array,
    radar_config_from_frame,
    radar_frame_from_array,
    skeleton_from_array,
)


def random_cloud(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    cloud = np.zeros(n, dtype=CLOUD_DTYPE)
    for name in CLOUD_DTYPE.names:
        cloud[name] = rng.normal(size=n)
    return cloud


def test_cloud_round_trip():
    cloud = random_cloud(1000)
    msg = pointcloud2_from_array(cloud, Header(frame_id="radar_link"))
    assert [f.name for f in msg.fields] == ["x", "y", "z", "velocity", "intensity", "range"]
    assert all(f.datatype == PointField.FLOAT32 for f in msg.fields)
    assert msg.point_step == 24 and msg.width == 1000 and msg.height == 1 and msg.row_step == 24000
    back = array_from_pointcloud2(msg)
    np.testing.assert_array_equal(back, cloud)
    xyz = array_from_pointcloud2(msg, fields=("z", "x"))
    assert xyz.dtype.names == ("z", "x")
    np.testing.assert_array_equal(xyz["x"], cloud["x"])


def test_empty_cloud():
    msg = pointcloud2_from_array(np.zeros(0, dtype=CLOUD_DTYPE), Header())
    assert array_from_pointcloud2(msg).shape == (0,)


def other_driver_cloud(big_endian: bool = False, height: int = 1, row_pad: int = 0) -> tuple[PointCloud2, np.ndarray]:
    """A cloud laid out like a lidar driver's: padding after xyz, uint16 ring, point_step 32."""
    order = ">" if big_endian else "<"
    dtype = np.dtype({"names": ["x", "y", "z", "intensity", "ring", "time"],
                      "formats": [order + "f4"] * 3 + [order + "f4", order + "u2", order + "f8"],
                      "offsets": [0, 4, 8, 16, 20, 24], "itemsize": 32})
    width = 7
    points = np.zeros(height * width, dtype=dtype)
    points["x"] = np.arange(height * width)
    points["y"] = -np.arange(height * width)
    points["z"] = 0.5
    points["intensity"] = 100.0
    points["ring"] = np.arange(height * width) % 16
    points["time"] = 1e-3 * np.arange(height * width)
    rows = points.view(np.uint8).reshape(height, width * 32)
    data = np.concatenate([rows, np.full((height, row_pad), 0xAB, dtype=np.uint8)], axis=1).ravel()
    msg = PointCloud2(height=height, width=width, is_bigendian=big_endian, point_step=32,
                      row_step=width * 32 + row_pad, is_dense=True)
    msg.fields = [PointField(name="x", offset=0, datatype=PointField.FLOAT32, count=1),
                  PointField(name="y", offset=4, datatype=PointField.FLOAT32, count=1),
                  PointField(name="z", offset=8, datatype=PointField.FLOAT32, count=1),
                  PointField(name="intensity", offset=16, datatype=PointField.FLOAT32, count=1),
                  PointField(name="ring", offset=20, datatype=PointField.UINT16, count=1),
                  PointField(name="time", offset=24, datatype=PointField.FLOAT64, count=1)]
    msg.data = data.tobytes()
    return msg, points


@pytest.mark.parametrize("big_endian, height, row_pad", [(False, 1, 0), (True, 1, 0), (False, 3, 12), (True, 2, 4)])
def test_reading_clouds_of_other_drivers(big_endian, height, row_pad):
    msg, points = other_driver_cloud(big_endian, height, row_pad)
    out = array_from_pointcloud2(msg, fields=("x", "y", "z", "ring", "time"))
    assert out.shape == (height * 7,)
    np.testing.assert_array_equal(out["x"], points["x"])
    np.testing.assert_array_equal(out["y"], points["y"])
    np.testing.assert_array_equal(out["ring"], points["ring"])
    np.testing.assert_array_equal(out["time"], points["time"])
    assert out.dtype["x"].isnative


def test_bad_clouds_are_named():
    msg, _ = other_driver_cloud()
    with pytest.raises(ConversionError, match="no field"):
        array_from_pointcloud2(msg, fields=("x", "velocity"))
    msg.data = msg.data[:-40]
    with pytest.raises(ConversionError, match="fewer than"):
        array_from_pointcloud2(msg)
    msg, _ = other_driver_cloud()
    msg.fields[0].datatype = 99
    with pytest.raises(ConversionError, match="unknown PointField datatype 99"):
        array_from_pointcloud2(msg)
    with pytest.raises(ConversionError, match="structured"):
        pointcloud2_from_array(np.zeros((3, 3), dtype=np.float32), Header())


def test_radar_frame_round_trip(study_cfg_path):
    config = load_cfg(study_cfg_path)
    words = point_target_frame(config, 1.5)
    msg = radar_frame_from_array(words, config, Header(frame_id="radar_link"), frame_number=42, lost_bytes=1456)
    assert msg.frame_number == 42 and msg.lost_bytes == 1456 and not msg.complete
    assert list(msg.tx_order) == [0, 1, 2] and msg.rx_count == 4
    np.testing.assert_array_equal(array_from_radar_frame(msg), words)
    derived = radar_config_from_frame(msg)
    for name in ("range_resolution_m", "max_velocity_m_s", "bytes_per_frame", "num_virtual_channels",
                 "wavelength_m", "iq_order"):
        assert getattr(derived, name) == pytest.approx(getattr(config, name)), name
    np.testing.assert_array_equal(raw_to_cube(array_from_radar_frame(msg), derived), raw_to_cube(words, config))


def test_radar_frame_builder_matches_a_frame_built_from_scratch(study_cfg_path):
    """The ingest node's builder reuses one message: every field still comes out as a fresh one's."""
    config = load_cfg(study_cfg_path)
    builder = RadarFrameBuilder(config, "radar_link")
    for number, target in ((7, 1.5), (8, 2.5)):
        words = point_target_frame(config, target)
        stamp_ns, last_ns = 1_700_000_000_123_456_789 + number, 1_700_000_000_130_000_000 + number
        built = builder.build(words.view(np.uint8), number, 1456 * (number - 7), stamp_ns, last_ns)
        header = Header(frame_id="radar_link")
        header.stamp.sec, header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        fresh = radar_frame_from_array(words, config, header, number, 1456 * (number - 7))
        fresh.last_packet_stamp.sec, fresh.last_packet_stamp.nanosec = divmod(last_ns, 1_000_000_000)
        assert built == fresh
    with pytest.raises(ConversionError, match="bytes"):
        builder.build(np.zeros(10, dtype=np.uint8), 9, 0, 0, 0)


def test_radar_frame_errors(study_cfg_path):
    config = load_cfg(study_cfg_path)
    with pytest.raises(ConversionError, match="int16"):
        radar_frame_from_array(np.zeros(10, dtype=np.float32), config, Header(), 0)
    with pytest.raises(ConversionError, match="int16 words"):
        radar_frame_from_array(np.zeros(10, dtype=np.int16), config, Header(), 0)
    msg = radar_frame_from_array(point_target_frame(config, 1.0), config, Header(), 0)
    msg.samples = msg.samples[:-4]
    with pytest.raises(ConversionError, match="layout needs"):
        array_from_radar_frame(msg)
    msg.rx_count = 0
    with pytest.raises(ConversionError, match="empty layout"):
        radar_config_from_frame(msg)

    # A chirp shorter than its samples (found by test_fuzz: idle and ramp end times of 1e-45 s made the
    # velocity bins infinite): refused as load_cfg refuses such a .cfg.
    msg = radar_frame_from_array(point_target_frame(config, 1.0), config, Header(), 0)
    msg.idle_time_s = msg.ramp_end_time_s = 1e-45
    with pytest.raises(ConversionError, match="ramp_end_time_s .* the samples do not fit in the ramp"):
        radar_config_from_frame(msg)
    msg.ramp_end_time_s = config.profile.adc_start_time_s + config.sampling_time_s  # just fits
    assert np.isfinite(radar_config_from_frame(msg).velocity_resolution_m_s)


def test_skeleton_round_trip():
    joints = np.arange(NUM_JOINTS * 3, dtype=float).reshape(NUM_JOINTS, 3) / 10
    confidence = np.linspace(0, 1, NUM_JOINTS).astype(np.float32)
    msg = skeleton_from_array(joints, Header(frame_id="radar_link"), confidence, score=0.8, track_id=3,
                              pose_label="star")
    assert msg.layout == Skeleton.LAYOUT_STUDY13 and msg.track_id == 3 and msg.pose_label == "star"
    assert msg.joints[Skeleton.LEFT_WRIST].x == pytest.approx(joints[JOINT_NAMES.index("left_wrist"), 0])
    back, conf = array_from_skeleton(msg)
    np.testing.assert_array_equal(back, joints)
    np.testing.assert_array_equal(conf, confidence)


def test_skeleton_constants_match_the_core_joint_order():
    for index, name in enumerate(JOINT_NAMES):
        assert getattr(Skeleton, name.upper()) == index
    assert Skeleton.NUM_JOINTS_STUDY13 == NUM_JOINTS


def test_skeleton_errors():
    with pytest.raises(ConversionError, match="shape"):
        skeleton_from_array(np.zeros((12, 3)), Header())
    msg = skeleton_from_array(np.zeros((13, 3)), Header())
    msg.joints = msg.joints[:5]
    with pytest.raises(ConversionError, match="LAYOUT_STUDY13 needs 13"):
        array_from_skeleton(msg)
    msg.layout = 7
    with pytest.raises(ConversionError, match="layout 7"):
        array_from_skeleton(msg)


def test_radar_frame_builder_serialises_as_rclpy_does(study_cfg_path):
    """The ingest node publishes frames serialised by the builder: what rclpy makes of the same message
    (the same length, the same message back; padding bytes are the middleware's to leave unset), for
    complete and incomplete frames, and any frame_id."""
    from rclpy.serialization import deserialize_message, serialize_message

    config = load_cfg(study_cfg_path)
    for frame_id in ("radar_link", "r", "front_radar_link_2"):
        builder = RadarFrameBuilder(config, frame_id)
        for number, lost in ((0, 0), (2**40 + 3, 1456), (17, 0)):
            words = point_target_frame(config, 1.0 + number % 5)
            stamp_ns, last_ns = 1_700_000_000_000_000_001 + number, 1_800_000_000_999_999_999 - number
            raw = builder.serialize(words.view(np.uint8), number, lost, stamp_ns, last_ns)
            reference = serialize_message(builder.build(words, number, lost, stamp_ns, last_ns))
            msg = deserialize_message(raw, RadarFrame)
            assert len(raw) == len(reference) and msg == deserialize_message(reference, RadarFrame)
            assert (msg.frame_number, msg.lost_bytes, msg.complete) == (number, lost, lost == 0)
            assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == divmod(stamp_ns, 1_000_000_000)
            np.testing.assert_array_equal(array_from_radar_frame(msg), words)
    with pytest.raises(ConversionError, match="bytes"):
        builder.serialize(np.zeros(10, dtype=np.uint8), 9, 0, 0, 0)


def test_detections_errors_name_what_disagrees():
    """A RadarDetections whose arrays disagree is one ConversionError saying which, with both counts."""
    good = dict(snapshots=9, channels=12, channel_azimuth_index=list(range(12)), channel_elevation_index=[0] * 12)
    assert len(detections_from_msg(RadarDetections(**good)).range_bin) == 0
    with pytest.raises(ConversionError, match="12 azimuth and 11 elevation indices; 12 channels need 12 of each"):
        detections_from_msg(RadarDetections(**dict(good, channel_elevation_index=[0] * 11)))
    with pytest.raises(ConversionError, match="snapshots have 0 values; 2 detections x 9 snapshots x 12 channels"):
        detections_from_msg(RadarDetections(**dict(good, range_bin=[1, 2], doppler_bin=[0, 0], range_m=[1.0, 1.0],
                                                    velocity_m_s=[0.0, 0.0], snr_db=[9.0, 9.0], power_db=[0.0, 0.0])))
