"""`radarpose evaluate` and `radarpose inspect BAG` on a point-cloud bag and a raw-frame bag."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO

from radarpose_ros.core.radar.config import load_cfg
from radarpose_ros.core.radar.test_pattern import point_target_frame
from radarpose_ros.offline.bags import RELIABLE_QOS, BagWriter, bag_topics, skeleton_message
from radarpose_ros.offline.evaluate import EvaluationError, evaluate
from radarpose_ros.offline.mars import read_pair
from radarpose_ros.offline.raw_import import ADC_TOPIC, FRAME_TYPE, radar_frame_message

SAMPLE = REPO / "bags" / "mars_subject4_validate"
MODEL = REPO / "config" / "models" / "pose_mars.onnx"


def test_evaluate_a_point_cloud_bag(tmp_path, shared_data):
    out = tmp_path / "report.json"
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "evaluate", str(SAMPLE), "--model", str(MODEL),
                             "--json", str(out), "--no-progress"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    report = json.loads(out.read_text())
    for key in ("mpjpe_m", "mae_m", "pje_m", "frames", "frames_per_s"):
        assert key in report
    # 1536 clouds; the first holds fewer than min_points (10) points, which pose_inference skips too.
    assert report["frames"] == 1535 and len(report["pje_m"]) == 13
    assert (tmp_path / "report.md").is_file() and (tmp_path / "report.png").is_file()
    # The same numbers as computing the metric by hand from the CSV: predictions are deterministic.
    again = evaluate(SAMPLE, MODEL, progress=False)
    assert again["mpjpe_m"] == pytest.approx(report["mpjpe_m"], rel=1e-9)
    _, _, joints = read_pair(shared_data / "mars" / "subject4_radar_validate.csv",
                             shared_data / "mars" / "subject4_kinect_validate.csv")
    assert report["mpjpe_m"] < np.linalg.norm(joints - joints.mean(axis=0), axis=-1).mean()  # better than the mean pose


def test_evaluate_runs_the_whole_chain_from_raw_frames(tmp_path, study_cfg_path):
    config = load_cfg(study_cfg_path)
    bag = tmp_path / "raw"
    truth = np.zeros((13, 3))
    truth[:, 0] = 2.0
    with BagWriter(bag) as writer:
        writer.add_topic(ADC_TOPIC, FRAME_TYPE)
        writer.add_topic("/ground_truth/skeleton", "radarpose_msgs/msg/Skeleton", RELIABLE_QOS)
        for k in range(15):
            stamp = 1_000_000_000 + k * 33_333_333
            writer.write(ADC_TOPIC, stamp, radar_frame_message(point_target_frame(config, 2.0, frame_index=k), config,
                                                               stamp, k))
            writer.write("/ground_truth/skeleton", stamp, skeleton_message(truth, stamp, "radar_link"))
    report = evaluate(bag, MODEL, progress=False)
    assert report["source_topic"] == "/radar/adc" and report["frames"] == 15
    assert np.isfinite(report["mpjpe_m"])
    topics = bag_topics(bag)
    assert topics[ADC_TOPIC]["count"] == 15 and topics[ADC_TOPIC]["rate_hz"] == pytest.approx(30.0, rel=0.01)
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "inspect", str(bag)], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0 and "/radar/adc" in result.stdout and "30.00 Hz" in result.stdout


def test_bags_that_cannot_be_evaluated(tmp_path):
    bag = tmp_path / "empty"
    with BagWriter(bag) as writer:
        writer.add_topic("/ground_truth/skeleton", "radarpose_msgs/msg/Skeleton", RELIABLE_QOS)
        writer.write("/ground_truth/skeleton", 1, skeleton_message(np.zeros((13, 3)), 1, "radar_link"))
    with pytest.raises(EvaluationError, match="no /radar/adc or /radar/points messages"):
        evaluate(bag, MODEL, progress=False)
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "evaluate", str(tmp_path / "missing")],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "no such bag" in result.stderr and "Traceback" not in result.stderr


def test_evaluate_the_simulated_sample_bag_with_the_default_model(tmp_path):
    """bags/sim_study_poses (raw frames + truth) through the whole chain and the shipped pose_sim.onnx."""
    out = tmp_path / "sim.json"
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "evaluate", str(REPO / "bags" / "sim_study_poses"),
                             "--json", str(out), "--no-progress"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    report = json.loads(out.read_text())
    assert report["model"].endswith("pose_sim.onnx") and report["source_topic"] == "/radar/adc"
    assert report["frames"] == 15
    # Seed 1 is not among the training subjects; the shipped model's held-out MPJPE is about 18 cm.
    assert report["mpjpe_m"] < 0.35


def test_parallel_evaluation_gives_the_numbers_of_one_pass(tmp_path):
    """Three workers over a 60-frame simulated session: each part warms the chain up on the frames before
    it, so every estimate equals the single pass's to float precision (the network runs in batches of other
    sizes: on some CPUs onnxruntime's float32 sums then differ in the last bits); the report has its
    per-pose table and pictures."""
    from radarpose_ros.offline.evaluate import write_report

    bag = tmp_path / "sim"
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "simulate", "--out", str(bag), "--duration",
                             "2", "--seed", "3", "--no-progress"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    model = REPO / "config" / "models" / "pose_sim.onnx"
    one = evaluate(bag, model, progress=False, workers=1)
    three = evaluate(bag, model, progress=False, workers=3)
    assert one["workers"] == 1 and three["workers"] == 3 and one["frames"] == three["frames"] == 60
    assert three["mpjpe_m"] == pytest.approx(one["mpjpe_m"], rel=1e-6, abs=0)
    np.testing.assert_allclose(three["pje_m"], one["pje_m"], rtol=1e-6)
    # Smoothing over the stream runs on the joined parts: the same numbers for any number of workers.
    assert one["smoothing"] == 1.0  # the model's own: none
    smooth_one = evaluate(bag, model, progress=False, workers=1, smoothing=0.5)
    smooth_three = evaluate(bag, model, progress=False, workers=3, smoothing=0.5)
    assert smooth_one["smoothing"] == 0.5 and smooth_one["mpjpe_m"] != one["mpjpe_m"]
    assert smooth_three["mpjpe_m"] == pytest.approx(smooth_one["mpjpe_m"], rel=1e-6, abs=0)
    files = write_report(three, tmp_path / "report.json")
    names = {f.name for f in files}
    assert {"report.json", "report.md", "report.png", "report_examples.png", "report_range_doppler.png"} <= names
    markdown = (tmp_path / "report.md").read_text()
    assert "| pose | frames | MPJPE |" in markdown
    assert "_examples" not in json.loads((tmp_path / "report.json").read_text())


def test_a_model_reading_frame_ages_is_warned_of_clouds_without_them(tmp_path):
    """The MARS sample's clouds have no frame_age; a model with the recent/age channels still runs on them
    (every point counts as new), and evaluate says once why its figures are worse. The CLI prints it."""
    model = REPO / "config" / "models" / "pose_motion.onnx"  # views with recent and age
    report = evaluate(SAMPLE, model, progress=False)
    assert len(report["warnings"]) == 1 and "no 'frame_age' field" in report["warnings"][0]
    assert np.isfinite(report["mpjpe_m"]) and report["frames"] > 1000
    assert evaluate(SAMPLE, MODEL, progress=False)["warnings"] == []  # the MARS model reads no frame ages
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "evaluate", str(SAMPLE), "--model", str(model),
                             "--no-progress"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert result.stdout.count("warning: ") == 1 and "frame_age" in result.stdout and "Traceback" not in result.stderr
