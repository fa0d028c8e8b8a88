"""`radarpose process`: recorded raw frames through the pipeline into a new bag, for recordings without
ground truth: the sample bag, a bag of a real AWR1843 frame, unreadable frames and bad inputs."""
from __future__ import annotations

import shutil
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO

from radarpose_ros.core.pose.metrics import mpjpe
from radarpose_ros.core.radar.adc import cube_to_raw
from radarpose_ros.offline.bags import BagWriter, bag_topics, read_messages, stamp_ns
from radarpose_ros.offline.dataset import cloud_from_message
from radarpose_ros.offline.raw_import import ADC_TOPIC, FRAME_TYPE, radar_frame_message

CLI = [sys.executable, "-m", "radarpose_ros.cli"]
SAMPLE = REPO / "bags" / "sim_study_poses"


def _process(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(CLI + ["process", *args, "--no-progress"], capture_output=True, text=True, cwd=REPO,
                          timeout=300)


def test_process_the_sample_bag(tmp_path):
    out = tmp_path / "processed"
    result = _process(str(SAMPLE), "--out", str(out), "--detections")
    assert result.returncode == 0, result.stderr
    topics = bag_topics(out)
    assert topics["/radar/points"]["count"] == 15 and topics["/radar/detections"]["count"] == 15
    skeletons = [(stamp_ns(m.header), np.array([[p.x, p.y, p.z] for p in m.joints]))
                 for _, _, m in read_messages(out, ("/radar/skeleton",))]
    assert 0 < len(skeletons) <= 15 and f"{len(skeletons)} skeletons" in result.stdout
    truths = {stamp_ns(m.header): np.array([[p.x, p.y, p.z] for p in m.joints])
              for _, _, m in read_messages(SAMPLE, ("/ground_truth/skeleton",))}
    # The skeletons are those of the pipeline: on the person (the shipped model, a short warm-up).
    error = mpjpe(np.stack([j for _, j in skeletons]), np.stack([truths[s] for s, _ in skeletons]))
    assert error < 0.25, error
    for _, _, cloud in read_messages(out, ("/radar/points",)):
        points = cloud_from_message(cloud)
        assert cloud.header.frame_id == "radar_link" and np.all(np.isfinite(points["x"]))
        # The cloud's optional fields come back from the bag: who moved in phase, and each point's frame.
        assert points.dtype.names[-2:] == ("micro_motion", "frame_age") and points["frame_age"].max() <= 8


def test_process_a_real_awr1843_frame_with_an_unreadable_one_among_them(tmp_path, openradar_frame):
    """OpenRadar's doppler_example_1.npy (a real AWR1843 frame, Apache-2.0), repeated, with one frame whose
    layout is broken (no receivers): it is counted and skipped, the others are processed."""
    cube, config = openradar_frame
    words = cube_to_raw(cube, config)
    bag = tmp_path / "real"
    with BagWriter(bag) as writer:
        writer.add_topic(ADC_TOPIC, FRAME_TYPE)
        for k in range(12):
            msg = radar_frame_message(words, config, 10**9 + k * 10**8, k)
            if k == 5:
                msg.rx_count = 0
            writer.write(ADC_TOPIC, 10**9 + k * 10**8, msg)
    out = tmp_path / "processed"
    result = _process(str(bag), "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert "from 12 frames, 1 unreadable frames skipped" in result.stdout
    clouds = [cloud_from_message(m) for _, _, m in read_messages(out, ("/radar/points",))]
    assert len(clouds) == 11 and len(clouds[-1]) > 0  # the real frame has targets in the region of interest


def test_bad_inputs_are_one_line(tmp_path):
    shutil.copytree(SAMPLE, tmp_path / "exists")
    cases = [
        ([str(tmp_path / "missing"), "--out", str(tmp_path / "o1")], "missing"),
        ([str(SAMPLE), "--out", str(tmp_path / "exists")], "exists already"),
        ([str(SAMPLE), "--out", str(tmp_path / "o2"), "--model", str(SAMPLE / "metadata.yaml")], "metadata.yaml"),
        ([str(SAMPLE), "--out", str(tmp_path / "o3"), "--mount-height", "9"], "height"),
    ]
    for args, match in cases:
        result = _process(*args)
        assert result.returncode == 2, (args, result.stdout, result.stderr)
        assert match in result.stderr and "Traceback" not in result.stderr, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert not (tmp_path / "o1").exists() and not (tmp_path / "o2").exists()


@pytest.mark.parametrize("storage", ["sqlite3"])
def test_process_writes_sqlite3_too(tmp_path, storage):
    out = tmp_path / "processed"
    result = _process(str(SAMPLE), "--out", str(out), "--storage", storage)
    assert result.returncode == 0, result.stderr
    assert any(p.suffix == ".db3" for p in out.iterdir())
