"""Camera ground truth: YOLO-pose decoding, deprojection, extrinsics, repairs, synchronisation, the node.

The scene is synthetic but physical: a known 3D skeleton (the simulator's body model) in radar_link, seen
by a pinhole camera with known intrinsics mounted beside the radar with a known, slightly rotated
extrinsic; the depth image is rendered from it (millimetres, 16UC1, zero where there is no depth), and a
small ONNX model built here emits the YOLO-pose tensor of that image's keypoints.
"""
from __future__ import annotations

import signal
import subprocess
import time

import numpy as np
import onnx
import pytest
import rclpy
from builtin_interfaces.msg import Time
from conftest import node_command
from onnx import TensorProto, helper, numpy_helper
from radarpose_msgs.msg import Skeleton
from rclpy.executors import SingleThreadedExecutor
from ros_helpers import spin_until
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Header

from radarpose_ros.core.camera.geometry import OPTICAL_TO_RADAR_UPRIGHT, Extrinsic, Intrinsics, lift_keypoints, repair
from radarpose_ros.core.camera.yolo_pose import (
    COCO_KEYPOINTS,
    STUDY13_FROM_COCO,
    KeypointModelError,
    YoloPoseDetector,
    decode,
    letterbox,
    study13_keypoints,
)
from radarpose_ros.core.pose.skeleton import JOINT_INDEX
from radarpose_ros.core.sim.body import POSES, BodyShape, Placement, kinematics
from radarpose_ros.core.timesync import ApproximateSync
from radarpose_ros.nodes.gt_labeller import CAMERA_QOS
from radarpose_ros.ros.conversions import array_from_skeleton
from radarpose_ros.ros.qos import RELIABLE_QOS

WIDTH, HEIGHT = 640, 480
INTRINSICS = Intrinsics(fx=610.0, fy=608.0, cx=322.0, cy=241.0, width=WIDTH, height=HEIGHT)


def _multiply(a, b):
    x1, y1, z1, w1 = a
    x2, y2, z2, w2 = b
    return (w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2)


def mounting(yaw_rad: float, pitch_down_rad: float):
    """The upright optical-to-radar rotation, tilted down by ``pitch_down_rad`` (about radar y), then turned
    by ``yaw_rad`` (about radar z)."""
    yaw = (0.0, 0.0, np.sin(yaw_rad / 2), np.cos(yaw_rad / 2))
    pitch = (0.0, np.sin(pitch_down_rad / 2), 0.0, np.cos(pitch_down_rad / 2))
    return _multiply(yaw, _multiply(pitch, OPTICAL_TO_RADAR_UPRIGHT))


# Beside and above the radar, turned 4 degrees and tilted 12 degrees down.
EXTRINSIC = Extrinsic(translation=(0.02, 0.12, 0.18), rotation=mounting(np.radians(4.0), np.radians(12.0)))


def scene(pose: str = "star"):
    """(true joints [13, 3] in radar_link, COCO keypoints [17, 3] in pixels, depth image uint16 mm)."""
    depth = np.full((HEIGHT, WIDTH), 5200, dtype=np.uint16)  # the back wall
    depth[::7, ::5] = 0  # holes, as RealSense has
    truth, coco = _person_view(2.6, 0.1, pose, depth)
    return truth, coco, depth


def yolo_output(coco: np.ndarray, image_shape, layout: str = "raw") -> np.ndarray:
    """The tensor a YOLO-pose export gives for one person with these keypoints (plus a duplicate box that
    NMS must remove and anchors below the score threshold)."""
    _, box = letterbox(np.zeros((*image_shape, 3), dtype=np.uint8))
    k = coco.copy()
    k[:, 0] = k[:, 0] * box.scale + box.pad_x
    k[:, 1] = k[:, 1] * box.scale + box.pad_y
    x1, y1 = k[:, :2].min(axis=0) - 20
    x2, y2 = k[:, :2].max(axis=0) + 20
    if layout == "raw":
        out = np.zeros((1, 56, 8400), dtype=np.float32)
        rng = np.random.default_rng(0)
        out[0, :4, :] = rng.uniform(0, 640, (4, 8400))
        out[0, 4, :] = rng.uniform(0, 0.2, 8400)  # background anchors under the threshold
        for anchor, score, shift in ((100, 0.92, 0.0), (101, 0.80, 3.0)):
            out[0, :5, anchor] = [(x1 + x2) / 2 + shift, (y1 + y2) / 2, x2 - x1, y2 - y1, score]
            out[0, 5:, anchor] = (k + [shift, 0, 0]).ravel()
        return out
    out = np.zeros((1, 300, 57), dtype=np.float32)
    out[0, 0, :6] = [x1, y1, x2, y2, 0.92, 0]
    out[0, 0, 6:] = k.ravel()
    return out


def constant_pose_model(path, output: np.ndarray, input_shape=(1, 3, 640, 640)) -> None:
    """An ONNX model whose output is ``output`` (plus 0 x the input's sum, so that the input is used)."""
    graph = helper.make_graph(
        [helper.make_node("ReduceSum", ["images"], ["total"], keepdims=0),
         helper.make_node("Constant", [], ["zero"], value=numpy_helper.from_array(np.zeros((), np.float32))),
         helper.make_node("Mul", ["total", "zero"], ["nothing"]),
         helper.make_node("Constant", [], ["pose"], value=numpy_helper.from_array(output.astype(np.float32))),
         helper.make_node("Add", ["pose", "nothing"], ["output0"])],
        "fake_yolo_pose",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, list(input_shape))],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, list(output.shape))])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    onnx.save(model, str(path))


@pytest.mark.parametrize("layout", ["raw", "end2end"])
def test_decoding_undoes_the_letterbox(layout):
    _, coco, _ = scene("left_arm_extension")
    people = decode(yolo_output(coco, (HEIGHT, WIDTH), layout), letterbox(np.zeros((HEIGHT, WIDTH, 3), np.uint8))[1])
    assert len(people) == 1  # NMS removed the duplicate, the threshold the background
    np.testing.assert_allclose(people[0].keypoints[:, :2], coco[:, :2], atol=1e-3)
    assert people[0].score == pytest.approx(0.92)


def test_letterbox_pads_with_114_and_keeps_the_aspect():
    tensor, box = letterbox(np.zeros((HEIGHT, WIDTH, 3), np.uint8))
    assert tensor.shape == (1, 3, 640, 640) and box.scale == 1.0 and box.pad_y == 80
    assert tensor[0, 0, 0, 0] == pytest.approx(114 / 255) and tensor[0, 0, 300, 300] == 0


def test_keypoints_lift_to_radar_link_within_2_cm():
    truth, coco, depth = scene("left_arm_extension")
    joints, confidence = lift_keypoints(study13_keypoints(coco), depth, 0.001, INTRINSICS, EXTRINSIC)
    assert np.all(confidence > 0)
    # The depth is of the surface the pixel sees, rounded to 1 mm: the joints come back within 2 cm.
    assert np.abs(joints - truth).max() < 0.02


def test_missing_depth_means_a_missing_joint():
    _, coco, depth = scene("left_arm_extension")
    u, v = coco[COCO_KEYPOINTS.index("left_ankle"), :2].round().astype(int)
    depth[v - 4:v + 5, u - 4:u + 5] = 0
    joints, confidence = lift_keypoints(study13_keypoints(coco), depth, 0.001, INTRINSICS, EXTRINSIC)
    assert confidence[JOINT_INDEX["left_ankle"]] == 0 and np.all(joints[JOINT_INDEX["left_ankle"]] == 0)
    assert (confidence > 0).sum() == 12


def test_the_study_repairs():
    truth, _, _ = scene("star")
    confidence = np.ones(13, np.float32)
    broken = truth.copy()
    confidence[JOINT_INDEX["right_ankle"]] = 0
    confidence[JOINT_INDEX["left_wrist"]] = 0
    joints, fixed, report = repair(broken, confidence)
    assert report.ankles_rebuilt == ["right"] and report.wrists_mirrored == ["left"] and not report.rejected
    assert np.all(fixed > 0)
    # A straight leg: the rebuilt ankle is where the real one is; the star pose is symmetric: so is the wrist.
    assert np.linalg.norm(joints[JOINT_INDEX["right_ankle"]] - truth[JOINT_INDEX["right_ankle"]]) < 0.02
    assert np.linalg.norm(joints[JOINT_INDEX["left_wrist"]] - truth[JOINT_INDEX["left_wrist"]]) < 0.05
    # Without the repairs nothing changes.
    untouched, same, report = repair(broken, confidence, ankles=False, wrists=False)
    assert not report.ankles_rebuilt and not report.wrists_mirrored and (same == 0).sum() == 2
    # Implausible: a 1.5 m forearm, or left and right swapped.
    long_arm = truth.copy()
    long_arm[JOINT_INDEX["right_wrist"], 2] += 1.5
    assert "right_elbow-right_wrist" in repair(long_arm, np.ones(13))[2].rejected
    swapped = truth.copy()  # every left joint labelled right and vice versa (a detector's mirror error)
    for part in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle"):
        right, left = JOINT_INDEX[f"right_{part}"], JOINT_INDEX[f"left_{part}"]
        swapped[[right, left]] = swapped[[left, right]]
    assert "swapped" in repair(swapped, np.ones(13), wrists=False)[2].rejected


def test_approximate_sync_with_jitter_and_drops():
    rng = np.random.default_rng(1)
    sync = ApproximateSync(3, max_slop_s=0.01)
    sets = []
    for k in range(200):
        base = k * 33_333_333
        for stream in rng.permutation(3):
            if rng.random() < 0.1:
                continue  # dropped
            sets += sync.add(int(stream), base + int(rng.uniform(-3e6, 3e6)), (k, int(stream)))
    frames = [tuple(k for k, _ in s) for s in sets]
    assert all(len(set(f)) == 1 for f in frames), "a set mixed frames"
    assert [s[i][1] for s in sets for i in range(3)] == [0, 1, 2] * len(sets)
    assert 0.6 * 200 < len(sets) <= 200  # about 0.9^3 of the frames are complete
    assert len({f[0] for f in frames}) == len(frames)


def test_wrong_models_are_refused(tmp_path):
    with pytest.raises(KeypointModelError, match="file not found"):
        YoloPoseDetector(str(tmp_path / "none.onnx"))
    (tmp_path / "junk.onnx").write_bytes(b"not a model")
    with pytest.raises(KeypointModelError, match="not a loadable ONNX model"):
        YoloPoseDetector(str(tmp_path / "junk.onnx"))
    constant_pose_model(tmp_path / "detector.onnx", np.zeros((1, 84, 8400), np.float32))
    with pytest.raises(KeypointModelError, match=r"\(1, 56, 8400\) or \(1, 300, 57\)"):
        YoloPoseDetector(str(tmp_path / "detector.onnx"))
    result = subprocess.run(node_command("radarpose_ros.nodes.gt_labeller", "-p", f"model:={tmp_path}/detector.onnx"),
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1 and "[FATAL]" in result.stderr and "(1, 84, 8400)" in result.stderr
    assert "Traceback" not in result.stderr


def _stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def test_node_labels_synchronised_frames_over_dds(ros_context, tmp_path):
    truth, coco, depth = scene("left_arm_extension")
    model = tmp_path / "pose.onnx"
    constant_pose_model(model, yolo_output(coco, (HEIGHT, WIDTH)))
    q = EXTRINSIC.rotation
    t = EXTRINSIC.translation
    labeller = subprocess.Popen(node_command(
        "radarpose_ros.nodes.gt_labeller", "-p", f"model:={model}", "-p",
        f"camera_to_radar_translation:=[{t[0]}, {t[1]}, {t[2]}]", "-p",
        f"camera_to_radar_rotation:=[{q[0]}, {q[1]}, {q[2]}, {q[3]}]", "-p", "max_slop_s:=0.01"),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    node = rclpy.create_node("camera_player", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    got: list[Skeleton] = []
    skeletons = node.create_subscription(Skeleton, "/ground_truth/skeleton", got.append, RELIABLE_QOS)
    # As realsense2_camera publishes by default: reliable.
    color_pub = node.create_publisher(Image, "/camera/camera/color/image_raw", CAMERA_QOS)
    depth_pub = node.create_publisher(Image, "/camera/camera/aligned_depth_to_color/image_raw", CAMERA_QOS)
    info_pub = node.create_publisher(CameraInfo, "/camera/camera/color/camera_info", CAMERA_QOS)
    try:
        # Every endpoint matched (not only discovered): reliable, volatile messages sent before
        # a match are not delivered, and a late match would look like the labeller losing frames.
        assert spin_until(executor, lambda: all(pub.get_subscription_count() > 0 for pub in
                                                (color_pub, depth_pub, info_pub))
                          and skeletons.get_publisher_count() > 0, 30.0), labeller.stderr.read()
        rgb = np.full((HEIGHT, WIDTH, 3), 90, np.uint8)

        def publish_set(stamps_ns, encoding: str = "bgr8", with_depth: bool = True) -> None:
            color = Image(header=Header(stamp=_stamp(stamps_ns[0]), frame_id="camera_color_optical_frame"),
                          height=HEIGHT, width=WIDTH, encoding=encoding, step=WIDTH * 3, data=rgb.tobytes())
            depth_msg = Image(header=Header(stamp=_stamp(stamps_ns[1])), height=HEIGHT, width=WIDTH,
                              encoding="16UC1", step=WIDTH * 2, data=depth.tobytes())
            info = CameraInfo(header=Header(stamp=_stamp(stamps_ns[2])), width=WIDTH, height=HEIGHT,
                              k=[INTRINSICS.fx, 0.0, INTRINSICS.cx, 0.0, INTRINSICS.fy, INTRINSICS.cy, 0.0, 0.0, 1.0])
            if with_depth:
                depth_pub.publish(depth_msg)
            color_pub.publish(color)
            info_pub.publish(info)

        # Matched on this side is not yet matched on the labeller's: sets until one skeleton comes back
        # (every endpoint matched both ways), then the sequence under test. The warm-up stamps (1-11 s)
        # all precede the sequence's (from 20 s): the labeller pairs sets in time order.
        warm_up = 0
        while not got and warm_up < 300:
            publish_set([1_000_000_000 + warm_up * 33_333_333] * 3)
            warm_up += 1
            spin_until(executor, lambda: bool(got), 0.1)
        assert got, "the labeller never answered a warm-up set"
        # Until the labeller has worked off the warm-up sets still queued (0.5 s without a skeleton).
        settle_deadline = time.monotonic() + 15.0
        while time.monotonic() < settle_deadline:
            before = len(got)
            spin_until(executor, lambda: False, 0.5)
            if len(got) == before:
                break
        got.clear()
        rng = np.random.default_rng(3)
        sent = 0
        for k in range(30):
            base = 20_000_000_000 + k * 33_333_333
            jitter = rng.integers(-4_000_000, 4_000_000, 3)
            # k == 5: a frame of the wrong encoding (counted, skipped, the node carries on); k % 7 == 3:
            # a depth frame that never arrives.
            publish_set([base + int(j) for j in jitter], "yuv422" if k == 5 else "bgr8", k % 7 != 3)
            expected = k % 7 != 3 and k != 5
            sent += expected
            # At the labeller's pace (a cold start in CI took longer than the camera's 33 ms per set and
            # lost sets to its queue): the skeleton of a complete set, or 40 ms for the others.
            if expected:
                spin_until(executor, lambda: len(got) >= sent, 2.0)
            else:
                spin_until(executor, lambda: False, 0.04)
        spin_until(executor, lambda: len(got) >= sent - 3, 10.0)
        if len(got) < sent - 3:
            labeller.send_signal(signal.SIGINT)
            print(labeller.communicate(timeout=10))
        assert len(got) >= sent - 3, f"{len(got)} of {sent} skeletons"
        for msg in got:
            joints, confidence = array_from_skeleton(msg)
            assert np.all(confidence > 0) and msg.header.frame_id == "radar_link"
            assert np.abs(joints - truth).max() < 0.02
        assert labeller.poll() is None
    finally:
        labeller.send_signal(signal.SIGINT)
        try:
            labeller.wait(10)
        except subprocess.TimeoutExpired:
            labeller.kill()
        executor.shutdown()
        node.destroy_node()
    assert "yuv422" in labeller.stderr.read()


def test_direct_capture_without_pyrealsense2_is_one_clear_error(tmp_path):
    _, coco, _ = scene("left_arm_extension")
    model = tmp_path / "pose.onnx"
    constant_pose_model(model, yolo_output(coco, (HEIGHT, WIDTH)))
    result = subprocess.run(node_command("radarpose_ros.nodes.gt_labeller", "-p", f"model:={model}", "-p",
                                         "source:=pyrealsense2"), capture_output=True, text=True, timeout=60)
    assert result.returncode == 1 and "[FATAL]" in result.stderr and "pyrealsense2" in result.stderr
    assert "Traceback" not in result.stderr


def _person_view(x: float, y: float, pose: str, depth: np.ndarray):
    """(true joints in radar_link, COCO keypoints in pixels) of a person at (x, y); draws it into ``depth``."""
    shape = BodyShape.average(1.72)
    truth = Placement(x=x, y=y, yaw=np.pi, floor_z=-1.0).to_radar(kinematics(shape, POSES[pose].array()).joints)
    optical = EXTRINSIC.to_optical(truth)
    pixels = INTRINSICS.project(optical)
    coco = np.zeros((17, 3))
    coco[:, 2] = 0.9
    coco[list(STUDY13_FROM_COCO), :2] = pixels
    nose = pixels[JOINT_INDEX["head"]]
    for name, dx in (("left_eye", -8), ("right_eye", 8), ("left_ear", -15), ("right_ear", 15)):
        coco[COCO_KEYPOINTS.index(name), :2] = nose + [dx, -6]
    yy, xx = np.mgrid[0:HEIGHT, 0:WIDTH]
    for (u, v), z in zip(pixels, optical[:, 2]):
        disc = (xx - u) ** 2 + (yy - v) ** 2 <= 7 ** 2
        depth[disc & (depth > 0)] = np.uint16(round(z * 1000))
    return truth, coco


class _Detections:
    """A stand-in for the keypoint model: the people of the current frame, in the order it is given."""

    def __init__(self):
        self.people = []

    def detect(self, rgb):
        return self.people


def test_the_labeller_labels_every_person_with_a_track_id_kept_over_frames():
    """Two people walking sideways (2.2 and 3.4 m away, apart in the image), the detector's order swapping
    at random: every person labelled in every frame, within 2 cm, each keeping one track_id; with the default
    max_people only the best-scored one. (Where one hides the other, the hidden one's joints take the
    front one's depth and the plausibility check drops it: that is test_the_study_repairs' matter.)"""
    from radarpose_ros.core.camera.labeller import CameraLabeller, LabellerParams
    from radarpose_ros.core.camera.yolo_pose import PersonDetection

    detector = _Detections()
    labeller = CameraLabeller(detector, EXTRINSIC, LabellerParams(max_people=3))
    single = CameraLabeller(detector, EXTRINSIC)
    rng = np.random.default_rng(4)
    ids = {0: set(), 1: set()}
    for k in range(40):
        depth = np.full((HEIGHT, WIDTH), 5200, dtype=np.uint16)
        depth[::7, ::5] = 0
        # The farther person is drawn first so that the nearer one hides it where they overlap.
        far_truth, far_coco = _person_view(3.4, 0.9 - 0.01 * k, "star", depth)
        near_truth, near_coco = _person_view(2.2, -0.45 + 0.01 * k, "arms_raised", depth)
        truths = [near_truth, far_truth]
        detections = [PersonDetection(np.zeros(4), 0.9, near_coco), PersonDetection(np.zeros(4), 0.8, far_coco)]
        order = rng.permutation(2)
        detector.people = [detections[i] for i in order]
        labelled = labeller.label(k / 30, np.zeros((HEIGHT, WIDTH, 3), np.uint8), depth, 0.001, INTRINSICS)
        assert labelled.detected == 2 and not labelled.rejected and len(labelled.people) == 2
        for person in labelled.people:
            hips = person.joints[[JOINT_INDEX["left_hip"], JOINT_INDEX["right_hip"]]].mean(axis=0)
            which = int(np.argmin([abs(hips[0] - t[:, 0].mean()) for t in truths]))
            visible = person.confidence > 0
            assert np.abs(person.joints[visible] - truths[which][visible]).max() < 0.02
            assert person.track_id >= 1
            ids[which].add(person.track_id)
        best = single.label(k / 30, np.zeros((HEIGHT, WIDTH, 3), np.uint8), depth, 0.001, INTRINSICS)
        assert len(best.people) == 1 and best.people[0].score == pytest.approx(detections[order[0]].score)
    assert all(len(v) == 1 for v in ids.values()) and ids[0] != ids[1], ids
    with pytest.raises(ValueError, match="max_people"):
        CameraLabeller(detector, EXTRINSIC, LabellerParams(max_people=0))
