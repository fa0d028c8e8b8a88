"""`radarpose evaluate`: run the pipeline stages in-process over a bag, against its ground truth. No ROS import.

Deterministic and without DDS. It starts from whatever the bag holds on the
usual topics: raw frames (/radar/adc: range-Doppler, CFAR, MVDR, the 9-frame
window, then the CNN) or point clouds (/radar/points: the CNN only). Each
estimate is paired with the ground-truth skeleton (/ground_truth/skeleton)
nearest in time within ``max_slop_s``. Writes a JSON report (``mpjpe_m``,
``mae_m``, ``mae_axis_m``, ``pje_m`` in joint order, ``pje_per_label_m``,
``frames``, ``frames_per_s``), a Markdown summary and a PNG of PJE per joint.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from radarpose_ros.bags import bag_topics, read_messages, stamp_ns
from radarpose_ros.core.adc import raw_to_cube
from radarpose_ros.core.detections import RangeDopplerFrontEnd
from radarpose_ros.core.frame_fields import config_from_frame
from radarpose_ros.core.metrics import mae, mae_per_axis, mpjpe, pje, pje_per_label
from radarpose_ros.core.pointcloud import PointCloudBuilder, SlidingWindow
from radarpose_ros.core.skeleton import JOINT_NAMES, NUM_JOINTS
from radarpose_ros.core.timesync import nearest_in_time
from radarpose_ros.dataset import cloud_from_message
from radarpose_ros.pose_model import PoseModel

ADC, POINTS, TRUTH = "/radar/adc", "/radar/points", "/ground_truth/skeleton"


class EvaluationError(RuntimeError):
    """A bag that cannot be evaluated; says why."""


class _RawChain:
    """RadarFrame -> cloud through the nodes' core stages with their default parameters."""

    def __init__(self):
        self.front = None
        self.clouds = PointCloudBuilder()

    def cloud(self, msg) -> np.ndarray:
        config = config_from_frame(msg)
        if self.front is None:
            self.front = RangeDopplerFrontEnd(config)
        return self.clouds.push(self.front.process(raw_to_cube(np.asarray(msg.samples), config),
                                                   int(msg.frame_number)))


def evaluate(bag: str | Path, model_path: str | Path, max_slop_s: float = 0.05, progress: bool = True) -> dict:
    model = PoseModel(model_path)
    truth_stamps, truth_joints, truth_valid, truth_labels = [], [], [], []
    estimates: list[tuple[int, np.ndarray]] = []
    raw_chain = _RawChain()
    window = SlidingWindow(model.metadata.window)
    topics = bag_topics(bag)
    # Raw frames win when a bag has both: then the whole chain is evaluated.
    source = ADC if ADC in topics else POINTS if POINTS in topics else None
    if source is None:
        raise EvaluationError(f"{bag}: no {ADC} or {POINTS} messages to evaluate (it has {sorted(topics)})")
    processed = 0
    started = time.perf_counter()
    for topic, _, msg in read_messages(bag, (source, TRUTH)):
        if topic == TRUTH:
            if len(msg.joints) == NUM_JOINTS:
                truth_stamps.append(stamp_ns(msg.header))
                truth_joints.append([(p.x, p.y, p.z) for p in msg.joints])
                truth_valid.append(np.asarray(msg.confidence) > 0)
                truth_labels.append(msg.pose_label)
            continue
        cloud = raw_chain.cloud(msg) if topic == ADC else window.push(cloud_from_message(msg))
        processed += 1
        if len(cloud):
            estimates.append((stamp_ns(msg.header), model.predict(cloud)))
        if progress and processed % 200 == 0:
            sys.stderr.write(f"\r{processed} frames ...")
            sys.stderr.flush()
    elapsed = time.perf_counter() - started
    if progress and processed:
        sys.stderr.write("\n")
    if not truth_stamps:
        raise EvaluationError(f"{bag}: no ground truth on {TRUTH}")
    match = nearest_in_time(truth_stamps, [stamp for stamp, _ in estimates], max_slop_s)
    kept = [(joints, k) for (_, joints), k in zip(estimates, match) if k >= 0]
    predicted = [joints for joints, _ in kept]
    truth = [truth_joints[k] for _, k in kept]
    valid = [truth_valid[k] for _, k in kept]
    labels = [truth_labels[k] for _, k in kept]
    if not predicted:
        raise EvaluationError(f"{bag}: no estimate has ground truth within {max_slop_s} s")
    predicted, truth, valid = np.array(predicted), np.array(truth), np.array(valid)
    return {
        "bag": str(bag), "model": str(model_path), "source_topic": source, "frames": int(len(predicted)),
        "frames_processed": processed, "frames_per_s": processed / max(elapsed, 1e-9),
        "mpjpe_m": mpjpe(predicted, truth, valid), "mae_m": mae(predicted, truth, valid),
        "mae_axis_m": mae_per_axis(predicted, truth, valid).tolist(),
        "pje_m": np.nan_to_num(pje(predicted, truth, valid), nan=-1.0).tolist(),
        "pje_per_label_m": {label or "(none)": np.nan_to_num(values, nan=-1.0).tolist()
                            for label, values in pje_per_label(predicted, truth, labels, valid).items()},
        "joint_names": list(JOINT_NAMES),
    }


def write_report(report: dict, json_path: str | Path) -> list[Path]:
    """The JSON, a Markdown summary and a PJE plot next to it; returns the files written."""
    json_path = Path(json_path)
    json_path.write_text(json.dumps(report, indent=2))
    lines = [f"# Evaluation of {report['bag']}", "", f"- model: {report['model']}",
             f"- input: {report['source_topic']}, {report['frames_processed']} frames at "
             f"{report['frames_per_s']:.0f} frames/s, {report['frames']} with ground truth",
             f"- MPJPE {report['mpjpe_m'] * 100:.1f} cm, MAE {report['mae_m'] * 100:.1f} cm "
             f"(x {report['mae_axis_m'][0] * 100:.1f}, y {report['mae_axis_m'][1] * 100:.1f}, "
             f"z {report['mae_axis_m'][2] * 100:.1f} cm)", "", "| joint | PJE (cm) |", "|---|---|"]
    lines += [f"| {name} | {value * 100:.1f} |" for name, value in zip(report["joint_names"], report["pje_m"])]
    markdown = json_path.with_suffix(".md")
    markdown.write_text("\n".join(lines) + "\n")
    files = [json_path, markdown]
    try:
        from radarpose_ros.plots import plot_pje

        png = plot_pje(report["pje_m"], f"MPJPE {report['mpjpe_m'] * 100:.1f} cm over {report['frames']} frames",
                       json_path.with_suffix(".png"))
    except ImportError:
        return files
    return files + [png]
