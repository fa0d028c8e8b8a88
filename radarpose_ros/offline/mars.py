"""The MARS dataset (CSV) -> bags of PointCloud2 on /radar/points and Skeleton on /ground_truth/skeleton.

No ROS import. MARS (Sizhe An et al., MIT licence) pairs TI IWR1443 point clouds
with Kinect V2 skeletons. Its axes are TI's: X lateral (to the right, seen from
behind the radar), Y depth, Z height. In radar_link (REP 103) that is
``x = Y, y = -X, z = Z``; the same for the joints. (A subject facing the radar
then has its left shoulder at smaller y than its right one, which the tests check.)

- ``subjectN_radar_validate.csv``: ``Frame #, # Obj, X, Y, Z, Doppler, Intensity, Abs Time``,
  one row per point; consecutive rows with one frame number are one frame.
- ``subjectN_kinect_validate.csv``: one row per radar frame, in the same order:
  ``<Joint>_X`` for 25 Kinect joints, then the ``_Y``, then the ``_Z``.

Stamps: the CSV's absolute times carry only five significant digits, so frames
are stamped ``start + frame_number * frame_period`` (MARS records at 10 Hz).
"""
from __future__ import annotations

import csv
import warnings
from pathlib import Path

import numpy as np

from radarpose_ros.core.dsp.pointcloud import CLOUD_DTYPE
from radarpose_ros.core.errors import RadarposeError
from radarpose_ros.offline.bags import RELIABLE_QOS, SENSOR_QOS, BagWriter, pointcloud2_message, skeleton_message
from radarpose_ros.topics import Topic

KINECT_JOINTS = ("SpineBase", "SpineMid", "Neck", "Head", "ShoulderLeft", "ElbowLeft", "WristLeft", "HandLeft",
                 "ShoulderRight", "ElbowRight", "WristRight", "HandRight", "HipLeft", "KneeLeft", "AnkleLeft",
                 "FootLeft", "HipRight", "KneeRight", "AnkleRight", "FootRight", "SpineShoulder", "HandTipLeft",
                 "ThumbLeft", "HandTipRight", "ThumbRight")
# Our 13 joints from Kinect's 25 (the head for the head: Kinect has no nose).
STUDY13_FROM_KINECT = tuple(KINECT_JOINTS.index(name) for name in (
    "Head", "ShoulderRight", "ShoulderLeft", "ElbowRight", "ElbowLeft", "WristRight", "WristLeft", "HipRight",
    "HipLeft", "KneeRight", "KneeLeft", "AnkleRight", "AnkleLeft"))
MARS_FRAME_PERIOD_S = 0.1
RADAR_COLUMNS = ("Frame #", "# Obj", "X", "Y", "Z", "Doppler", "Intensity", "Abs Time")


class MarsError(RadarposeError, ValueError):
    """A MARS CSV that does not have the documented layout; names the file and the cause."""


def _mars_to_radar_link(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return y, -x, z


def read_radar_csv(path: str | Path) -> tuple[np.ndarray, list[np.ndarray]]:
    """(frame numbers [F], clouds: one CLOUD_DTYPE array per frame, in radar_link)."""
    path = Path(path)
    try:
        with path.open(newline="") as handle:
            header_row = next(csv.reader(handle))
    except (OSError, StopIteration) as error:
        raise MarsError(f"{path}: cannot read a header ({error})") from None
    if tuple(h.strip() for h in header_row) != RADAR_COLUMNS:
        raise MarsError(f"{path}: columns {header_row} are not MARS radar columns {list(RADAR_COLUMNS)}")
    try:
        with warnings.catch_warnings():  # an empty table is said below, in one line
            warnings.simplefilter("ignore", UserWarning)
            table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, comments=None)
    except ValueError as error:
        raise MarsError(f"{path}: {error}") from None
    _refuse_nonfinite(path, table)
    if not len(table):
        raise MarsError(f"{path}: no rows after the header")
    if np.any(table[:, 0] != np.round(table[:, 0])) or np.any(np.abs(table[:, 0]) >= 2 ** 31):
        raise MarsError(f"{path}: frame numbers must be integers below 2^31")
    frame = table[:, 0].astype(np.int64)
    starts = np.flatnonzero(np.concatenate(([True], frame[1:] != frame[:-1])))
    bounds = np.append(starts, len(frame))
    x, y, z = _mars_to_radar_link(table[:, 2], table[:, 3], table[:, 4])
    points = np.zeros(len(table), dtype=CLOUD_DTYPE)
    points["x"], points["y"], points["z"] = x, y, z
    points["velocity"] = table[:, 5]
    points["intensity"] = table[:, 6]
    points["range"] = np.sqrt(x ** 2 + y ** 2 + z ** 2)
    clouds = [points[a:b] for a, b in zip(bounds[:-1], bounds[1:])]
    return frame[starts], clouds


def read_kinect_csv(path: str | Path) -> np.ndarray:
    """[F, 13, 3] joints in radar_link, in our joint order."""
    path = Path(path)
    try:
        with path.open(newline="") as handle:
            header_row = [h.strip() for h in next(csv.reader(handle))]
    except (OSError, StopIteration) as error:
        raise MarsError(f"{path}: cannot read a header ({error})") from None
    expected = [f"{joint}_{axis}" for axis in "XYZ" for joint in KINECT_JOINTS]
    if header_row != expected:
        raise MarsError(f"{path}: the 75 columns are not <Joint>_X for 25 Kinect joints, then _Y, then _Z")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except ValueError as error:
        raise MarsError(f"{path}: {error}") from None
    _refuse_nonfinite(path, table)
    if not len(table):
        raise MarsError(f"{path}: no rows after the header")
    joints = table.reshape(len(table), 3, 25).transpose(0, 2, 1)[:, STUDY13_FROM_KINECT]  # [F, 13, (X, Y, Z)]
    x, y, z = _mars_to_radar_link(joints[..., 0], joints[..., 1], joints[..., 2])
    return np.stack([x, y, z], axis=-1)


def _refuse_nonfinite(path: Path, table: np.ndarray) -> None:
    bad = np.flatnonzero(~np.isfinite(table).all(axis=1))
    if bad.size:
        raise MarsError(f"{path}: {bad.size} row(s) hold NaN or inf, the first is line {bad[0] + 2}; "
                        "fix or remove them")


def read_pair(radar_csv: str | Path, kinect_csv: str | Path):
    """(frame numbers, clouds, joints [F, 13, 3]) of one recording; MarsError if they do not pair up."""
    frames, clouds = read_radar_csv(radar_csv)
    joints = read_kinect_csv(kinect_csv)
    if len(clouds) != len(joints):
        raise MarsError(f"{radar_csv} has {len(clouds)} frames but {kinect_csv} has {len(joints)} skeletons")
    return frames, clouds, joints


def import_mars(pairs: list[tuple[str | Path, str | Path]], out: str | Path, start_ns: int = 1_600_000_000 * 10**9,
                frame_id: str = "radar_link", storage: str = "mcap") -> int:
    """Write every (radar CSV, Kinect CSV) pair to one bag, one after the other; returns the frame count."""
    recordings = [read_pair(radar, kinect) for radar, kinect in pairs]  # validate all before writing
    period_ns = int(MARS_FRAME_PERIOD_S * 1e9)
    count = 0
    offset_ns = start_ns
    with BagWriter(out, storage=storage) as writer:
        writer.add_topic(Topic.POINTS, "sensor_msgs/msg/PointCloud2", SENSOR_QOS)
        writer.add_topic(Topic.TRUTH, "radarpose_msgs/msg/Skeleton", RELIABLE_QOS)
        for index, (frames, clouds, joints) in enumerate(recordings):
            first = int(frames[0])
            for frame, cloud, skeleton in zip(frames, clouds, joints):
                stamp_ns = offset_ns + (int(frame) - first) * period_ns
                writer.write(Topic.POINTS, stamp_ns, pointcloud2_message(cloud, stamp_ns, frame_id))
                writer.write(Topic.TRUTH, stamp_ns,
                             skeleton_message(skeleton, stamp_ns, frame_id, track_id=index))
                count += 1
            offset_ns += (int(frames[-1]) - first + 10) * period_ns  # the next recording starts 1 s later
    return count
