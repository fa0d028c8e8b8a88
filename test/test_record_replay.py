"""`radarpose replay` and `radarpose record` over real DDS, each its own process."""
from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from conftest import REPO
from radarpose_msgs.msg import Skeleton
from rclpy.executors import SingleThreadedExecutor
from ros_helpers import spin_until
from sensor_msgs.msg import PointCloud2

from radarpose_ros.offline.bags import read_messages, read_raw
from radarpose_ros.ros.conversions import array_from_pointcloud2
from radarpose_ros.ros.qos import RELIABLE_QOS, SENSOR_QOS

SAMPLE = REPO / "bags" / "mars_subject4_validate"


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "radarpose_ros.cli", *args]


def record_while_replaying(record_args: list[str], replay_args: tuple[str, ...] = (), **popen) -> tuple[int, str, str]:
    """`radarpose record ARGS` running while the sample bag replays at 300 times its rate, pauses and all; once stopped
    with SIGINT: (exit status, stdout, stderr)."""
    recorder = subprocess.Popen(cli("record", *record_args), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, **popen)
    time.sleep(3.0)  # let the recorder come up before the data flows
    # The bag's pauses kept (--max-gap 0): about 13 s of replay, time enough for discovery on a busy machine.
    replay = subprocess.run(cli("replay", str(SAMPLE), "--rate", "300", "--max-gap", "0", *replay_args),
                            capture_output=True, text=True, timeout=120)
    assert replay.returncode == 0, replay.stderr
    time.sleep(1.0)
    recorder.send_signal(2)
    stdout, stderr = recorder.communicate(timeout=30)
    return recorder.returncode, stdout, stderr


def test_replay_publishes_the_bag(ros_context):
    node = rclpy.create_node("replay_listener", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    clouds, skeletons = [], []
    node.create_subscription(PointCloud2, "/replayed/points", clouds.append, SENSOR_QOS)
    node.create_subscription(Skeleton, "/ground_truth/skeleton", skeletons.append, RELIABLE_QOS)
    process = subprocess.Popen(cli("replay", str(SAMPLE), "--rate", "1000", "--loop", "--remap",
                                   "/radar/points:=/replayed/points"), stdout=subprocess.PIPE, text=True)
    try:
        assert spin_until(executor, lambda: len(clouds) > 50 and len(skeletons) > 50, 60.0)
    finally:
        process.send_signal(2)
        process.wait(20)
        node.destroy_node()
    source = {bytes(data) for topic, _, _, data in read_raw(SAMPLE, ("/radar/points",))}
    assert len(source) > 1000
    points = array_from_pointcloud2(clouds[-1])
    assert len(points) > 0 and set(points.dtype.names) >= {"x", "y", "z", "intensity"}


def test_record_writes_what_was_published(tmp_path):
    out = tmp_path / "recorded"
    code, stdout, stderr = record_while_replaying(["/radar/points", "/ground_truth/skeleton", "--out", str(out),
                                                   "--dataset", str(tmp_path / "paired.npz")])
    assert code == 0, stderr
    assert "recorded to" in stdout
    recorded = list(read_raw(out))
    topics = {topic for topic, *_ in recorded}
    assert topics == {"/radar/points", "/ground_truth/skeleton"}
    assert len(recorded) > 200
    # The recorded clouds carry exactly the points the bag held (DDS may pad the CDR's tail differently).
    source = {bytes(msg.data) for topic, _, msg in read_messages(SAMPLE) if topic == "/radar/points"}
    got = [bytes(msg.data) for topic, _, msg in read_messages(out) if topic == "/radar/points"]
    assert got and all(data in source for data in got)
    skeleton = next(msg for topic, _, msg in read_messages(out) if topic == "/ground_truth/skeleton")
    assert len(skeleton.joints) == 13 and np.isfinite(skeleton.joints[0].x)
    # --dataset: every recorded cloud with its skeleton (same stamps in MARS), in the CNN dataset format.
    from radarpose_ros.offline.dataset import Dataset

    paired = Dataset.load(tmp_path / "paired.npz")
    pairs = min(len(got), sum(topic == "/ground_truth/skeleton" for topic, *_ in recorded))
    assert "paired" in stdout and pairs - 5 <= len(paired) <= len(got)
    assert paired.features.shape[1:] == (4, 8, 8) and paired.joints.shape[1:] == (13, 3)


def test_record_splits_by_size(tmp_path):
    out = tmp_path / "split"
    code, stdout, stderr = record_while_replaying(["/radar/points", "--out", str(out), "--split-size", "0.3"],
                                                  ("--topics", "/radar/points"))
    assert code == 0, stderr
    bags = [out] + sorted(tmp_path.glob("split_*"), key=lambda p: int(p.name.split("_")[1]))
    assert len(bags) >= 3 and f"{len(bags)} bags" in stdout
    total = 0
    for bag in bags:  # each a complete bag of its own, about 0.3 MB of messages
        sizes = [len(data) for *_, data in read_raw(bag)]
        assert sizes and sum(sizes) <= 300_000
        total += len(sizes)
    assert total > 1000


def test_record_that_cannot_write_is_one_clear_error(tmp_path):
    """A full disk, stood in for by a file size limit on the recorder's process (writes past it fail with
    EFBIG, which Python raises as OSError): one error naming the bag and the cause, exit status 1, and the
    recorder still drains DDS and stops cleanly."""
    import resource

    def limit_file_size():
        resource.setrlimit(resource.RLIMIT_FSIZE, (500_000, 500_000))  # the bag's first 1 MB chunk fails

    out = tmp_path / "full"
    code, _, stderr = record_while_replaying(["/radar/points", "--out", str(out)], ("--topics", "/radar/points"),
                                             preexec_fn=limit_file_size)
    assert code == 1, stderr
    assert f"radarpose record: writing {out} failed: [Errno 27] File too large" in stderr
    assert "messages were not recorded" in stderr and "Traceback" not in stderr


def test_commands_refuse_what_would_do_the_wrong_thing_quietly(tmp_path):
    """replay of a missing bag or topic, a zero/NaN rate, a bad remap; record, demo and run with a NaN or
    negative duration: each is exit 2 with a message naming the cause, nothing started."""
    import subprocess
    import sys

    from conftest import REPO

    sample = str(REPO / "bags" / "sim_study_poses")
    cases = [
        (["replay", str(tmp_path / "missing")], "no such bag"),
        (["replay", sample, "--topics", "/nope"], "has no topic /nope"),
        (["replay", sample, "--rate", "0"], "finite number above 0"),
        (["replay", sample, "--rate", "nan"], "finite number above 0"),
        (["replay", sample, "--remap", "foo"], "FROM:=TO"),
        (["record", "/x", "--out", str(tmp_path / "r"), "--duration", "nan"], "not a duration"),
        (["demo", "--duration", "-5"], "not a duration"),
        (["run", "--duration", "-1"], "not a duration"),
    ]
    for args, match in cases:
        result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", *args], capture_output=True, text=True,
                                timeout=60, cwd=REPO)
        assert result.returncode == 2 and match in result.stderr, (args, result.stderr)
        assert "Traceback" not in result.stderr
    assert not (tmp_path / "r").exists()


def test_a_recording_killed_mid_stream_is_recovered_by_repair(tmp_path):
    """kill -9 of `radarpose record` leaves an MCAP bag without index or metadata.yaml: inspect says so in one
    line, and `radarpose repair` writes every message that reached the file into a complete bag, in order,
    each one decodable and equal to a frame of the recording."""
    import signal
    import subprocess
    import sys
    import time

    from conftest import REPO

    from radarpose_ros.offline.bags import bag_topics, read_messages

    cli = [sys.executable, "-m", "radarpose_ros.cli"]
    sample = REPO / "bags" / "sim_study_poses"
    originals = {int(m.frame_number): bytes(m.samples.tobytes()) for _, _, m in read_messages(sample, ("/radar/adc",))}
    replay = subprocess.Popen(cli + ["replay", str(sample), "--loop"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, cwd=REPO)
    bag = tmp_path / "killed"
    record = subprocess.Popen(cli + ["record", "/radar/adc", "/ground_truth/skeleton", "--out", str(bag)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=REPO)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not (list(bag.glob("*.mcap")) and
                                                   list(bag.glob("*.mcap"))[0].stat().st_size > 20e6):
            time.sleep(0.2)
        record.send_signal(signal.SIGKILL)
        record.wait(10)
    finally:
        replay.send_signal(signal.SIGINT)
        replay.wait(20)
        if record.poll() is None:
            record.kill()
    assert not (bag / "metadata.yaml").exists()
    result = subprocess.run(cli + ["inspect", str(bag)], capture_output=True, text=True, cwd=REPO)
    assert result.returncode == 2 and "radarpose repair" in result.stderr and "Traceback" not in result.stderr
    result = subprocess.run(cli + ["repair", str(bag)], capture_output=True, text=True, cwd=REPO)
    assert result.returncode == 0, result.stderr
    repaired = tmp_path / "killed_repaired"
    topics = bag_topics(repaired)
    frames = [m for _, _, m in read_messages(repaired, ("/radar/adc",))]
    assert topics["/radar/adc"]["count"] == len(frames) >= 60  # 20 MB of 252 kB frames reached the file
    for frame in frames:
        assert bytes(frame.samples.tobytes()) == originals[int(frame.frame_number)]
    stamps = [t for _, t, _ in read_messages(repaired)]
    assert stamps == sorted(stamps)


def test_bags_say_jazzy_and_carry_the_type_hashes_rosbag2_reads(tmp_path):
    """Our bags' metadata.yaml names the distribution, and every MCAP channel carries `topic_type_hash`, the
    RIHS01 hash that rosbag2 Jazzy's MCAP storage reads: the same as the installed types' own."""
    import json

    import yaml
    from mcap.reader import make_reader

    bag = tmp_path / "sim"
    subprocess.run(cli("simulate", "--out", str(bag), "--duration", "0.3", "--no-progress"), check=True,
                   capture_output=True)
    assert yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["ros_distro"] == "jazzy"
    with open(next(bag.glob("*.mcap")), "rb") as stream:
        channels = make_reader(stream).get_summary().channels.values()
    seen = {}
    for channel in channels:
        schema = {"/radar/adc": "radarpose_msgs/msg/RadarFrame", "/ground_truth/skeleton": "radarpose_msgs/msg/Skeleton"}
        installed = json.loads((Path(sys.prefix) / "share" / f"{schema[channel.topic]}.json").read_text())
        assert channel.metadata["topic_type_hash"] == installed["type_hashes"][0]["hash_string"]
        assert channel.metadata["offered_qos_profiles"]
        seen[channel.topic] = True
    assert set(seen) == {"/radar/adc", "/ground_truth/skeleton"}
    assert len(list(read_messages(bag))) > 0  # still a bag we read


def test_inspect_and_replay_handle_a_bag_with_long_pauses():
    """The MARS sample bag's clock jumps between movements (8 pauses, up to 1,495 s): inspect lists them with
    the rate between them, and replay shortens each to --max-gap instead of going silent for minutes."""
    inspected = subprocess.run(cli("inspect", str(SAMPLE)), capture_output=True, text=True, timeout=60)
    assert inspected.returncode == 0, inspected.stderr
    assert "8 pauses longer than 5 s (the longest 1495.4 s" in inspected.stdout, inspected.stdout
    assert "9.77 Hz between the pauses" in inspected.stdout
    started = time.monotonic()
    replay = subprocess.run(cli("replay", str(SAMPLE), "--rate", "20", "--max-gap", "0.5", "--topics",
                                "/radar/points"), capture_output=True, text=True, timeout=120)
    assert replay.returncode == 0, replay.stderr
    assert "replayed 1536 messages" in replay.stdout and "8 pauses longer than 0.5 s shortened" in replay.stdout
    # 157 s of messages at 20 x and eight 0.5 s pauses at 20 x: seconds, not the hour the clock spans.
    assert time.monotonic() - started < 40
    bad = subprocess.run(cli("replay", str(SAMPLE), "--max-gap", "-1"), capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--max-gap" in bad.stderr
