"""`radarpose evaluate`: run the pipeline stages in-process over a bag, against its ground truth. No ROS import.

Deterministic and without DDS. It starts from whatever the bag holds on the
usual topics: raw frames (/radar/adc: range-Doppler, CFAR, MVDR, the 9-frame
window, then the CNN) or point clouds (/radar/points: the CNN only). Each
estimate is paired with the ground-truth skeleton (/ground_truth/skeleton)
nearest in time within ``max_slop_s``. Writes a JSON report (``mpjpe_m``,
``mae_m``, ``mae_axis_m``, ``pje_m`` in joint order, ``pje_per_label_m``,
``frames``, ``frames_per_s``), a Markdown summary with a per-pose table, and
PNGs: PJE per joint, example skeletons over their point clouds, and (from raw
frames) a range-Doppler map.

The stages are those of the nodes (core.dsp.pipeline: RawChain, PoseStage) with the
same parameters (``--params``, the file ``radarpose run`` takes; else the nodes'
defaults). Raw frames are split into ``workers`` consecutive parts processed in parallel.
Each part first runs the chain over the warm-up frames before it
(discarding them), which fills the snapshot history and the point window
exactly as a single pass would: the results do not depend on ``workers``.
The network runs on batches of clouds.

Several people: when the ground truth has more than one person in a frame
(``people`` None, the default) or ``people`` is True, the stream instead runs,
in one process and in order (tracks need every frame), through the nodes'
person stage (core.dsp.pipeline.PeopleStage: segmentation, tracking, the model per
person); true and estimated people are matched per frame (core.pose.metrics.PeopleScore:
Hungarian on pelvis distance, 0.5 m gate) after the warm-up (the chain's and
the tracks' confirmation), and the report adds ``people_missed_rate`` (of true
person-frames), ``false_people_rate`` (of frames), ``id_switches`` (a count) and
``found_rate``, with ``mpjpe_m`` and the other errors over the people found.
"""
from __future__ import annotations

import dataclasses
import json
import math
import multiprocessing
import os
import sys
import time
from pathlib import Path

import numpy as np

from radarpose_ros.core.dsp.pipeline import PeopleStage, PipelineParams, PoseStage, RawChain
from radarpose_ros.core.dsp.range_doppler import power_db
from radarpose_ros.core.errors import RadarposeError
from radarpose_ros.core.pose.features import CONTEXT_TOLERANCE, missing_frame_age
from radarpose_ros.core.pose.metrics import PeopleScore, mae, mae_per_axis, mpjpe, pje, pje_per_label
from radarpose_ros.core.pose.model import PoseModel
from radarpose_ros.core.pose.skeleton import JOINT_NAMES, NUM_JOINTS, skeleton_arrays
from radarpose_ros.core.radar.adc import raw_to_cube
from radarpose_ros.core.radar.frame_fields import config_from_frame
from radarpose_ros.core.timesync import nearest_in_time
from radarpose_ros.graph.launcher import BLAS_THREAD_VARIABLES
from radarpose_ros.offline.bags import bag_topics, read_messages, stamp_ns
from radarpose_ros.offline.dataset import cloud_from_message
from radarpose_ros.topics import Topic

ADC, POINTS, TRUTH = Topic.ADC, Topic.POINTS, Topic.TRUTH
EXAMPLES = 4  # example frames drawn in the report
BATCH = 64  # clouds per network run
MAX_FRAME_RATE_HZ = 100  # for the frames a worker reads before its part (temporal context): at most this rate
PARALLEL_MIN_FRAMES = 300  # shorter bags run in one process (starting workers costs about a second)


class EvaluationError(RadarposeError, RuntimeError):
    """A bag that cannot be evaluated; says why."""


@dataclasses.dataclass
class _Part:
    """What one worker returns for its frames [start, stop) of the source topic."""

    stamps: list[int]
    joints: np.ndarray  # [n, 13, 3] the network's, in the canonical frame (PoseStage.finish completes them)
    processed: int
    examples: dict[int, tuple[int, np.ndarray]]  # frame index -> (stamp, cloud xyz [P, 3])
    range_doppler_db: np.ndarray | None  # [doppler, range] of the part's first frame (raw source)
    range_bin_m: float = 0.0
    velocity_bin_m_s: float = 0.0
    dropped_points: int = 0  # points with a non-finite field (PoseStage)
    dropped_detections: int = 0  # detections with a non-finite value (raw source)


def _run_part(bag: str, source: str, model_path: str, params: PipelineParams, start: int, stop: int | None,
              examples: tuple[int, ...], counter=None) -> _Part:
    """Process frames [start, stop) of ``source``, after the warm-up frames before ``start``."""
    stage = PoseStage(PoseModel(model_path), params)
    chain = RawChain(params) if source == ADC else None
    warm_up = (params.warm_up_frames if chain else 0) + stage.window.frames - 1
    # a model with temporal context also needs the earlier windows of the part's first frames
    warm_up += math.ceil(stage.context_s * (1 + 2 * CONTEXT_TOLERANCE) * MAX_FRAME_RATE_HZ)
    first = max(0, start - warm_up)
    stamps, clouds, joints = [], [], []
    kept: dict[int, tuple[int, np.ndarray]] = {}
    rd_db, processed, rd_bins = None, 0, (0.0, 0.0)
    for index, (_, _, msg) in enumerate(read_messages(bag, (source,), start=first, stop=stop), start=first):
        if chain is not None:
            config = config_from_frame(msg)
            cloud = chain.cloud(raw_to_cube(np.asarray(msg.samples), config), config, int(msg.frame_number))
        else:
            cloud = cloud_from_message(msg)
        cloud = stage.windowed(cloud)
        if index < start:
            stage.remember(stamp_ns(msg.header), cloud)
            continue
        processed += 1
        if chain is not None and rd_db is None:
            rd_db = power_db(chain.front.power_map)
            rd_bins = (chain.front.processor.range_bin_m, chain.front.processor.velocity_bin_m_s)
        if index in examples:
            kept[index] = (stamp_ns(msg.header), np.stack([cloud["x"], cloud["y"], cloud["z"]], axis=1))
        if len(cloud) >= stage.min_points:
            stamps.append(stamp_ns(msg.header))
            clouds.append(cloud)
        if len(clouds) == BATCH:
            joints.append(stage.raw_predictions(clouds, BATCH, stamps[len(stamps) - len(clouds):]))
            clouds = []
        if counter is not None and processed % 50 == 0:
            with counter.get_lock():
                counter.value += 50
    joints.append(stage.raw_predictions(clouds, BATCH, stamps[len(stamps) - len(clouds):]))
    if counter is not None:
        with counter.get_lock():
            counter.value += processed % 50
    return _Part(stamps, np.concatenate(joints), processed, kept, rd_db, *rd_bins, dropped_points=stage.dropped_points,
                 dropped_detections=chain.clouds.dropped_detections if chain is not None else 0)


_COUNTER = None  # frames done, shared by the workers


def _pool_init(counter) -> None:
    global _COUNTER
    _COUNTER = counter


def _pool_part(arguments) -> _Part:
    return _run_part(*arguments, counter=_COUNTER)


def _run_parallel(jobs: list[tuple], total: int, progress: bool) -> list[_Part]:
    context = multiprocessing.get_context("spawn")  # no fork of a process that may hold onnxruntime threads
    counter = context.Value("i", 0)
    # One BLAS thread per worker (set before the workers import NumPy; the parent's own setting is kept).
    saved = {name: os.environ.get(name) for name in BLAS_THREAD_VARIABLES}
    os.environ.update({name: "1" for name in BLAS_THREAD_VARIABLES})
    try:
        with context.Pool(len(jobs), _pool_init, (counter,)) as pool:
            pending = pool.map_async(_pool_part, jobs)
            while not pending.ready():
                pending.wait(0.5)
                if progress:
                    sys.stderr.write(f"\r{counter.value}/{total} frames ...")
                    sys.stderr.flush()
            return pending.get()
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value



def default_workers() -> int:
    return max(1, min(len(os.sched_getaffinity(0)), 4))


def input_warnings(bag: str | Path, source: str, model: PoseModel) -> list[str]:
    """What in the recording the model cannot use as it was trained to (one line each)."""
    if source != POINTS or not model.spec.uses_frame_age:
        return []
    first = next(iter(read_messages(bag, (POINTS,), stop=1)), None)
    if first is None:
        return []
    missing = missing_frame_age(model.spec, {field.name for field in first[2].fields})
    return [f"{bag}: {POINTS} {missing}"] if missing else []


def evaluate(bag: str | Path, model_path: str | Path, max_slop_s: float = 0.05, progress: bool = True,
             workers: int = 0, smoothing: float = 0.0, height_adaptation: bool = True,
             params: PipelineParams | None = None, people: bool | None = None) -> dict:
    """Evaluate ``bag`` through the pipeline of the nodes (core.dsp.pipeline) with ``params`` (default: the
    nodes' defaults; ``PipelineParams.from_file`` reads the file ``radarpose run --params`` takes);
    ``workers`` processes for raw frames (0: one per core, up to 4). The skeletons are post-processed over
    the stream as pose_inference does: scaled to the estimated height when the model carries a height
    adaptation and ``height_adaptation`` is on (core.pose.height), then smoothed (core.pose.smoothing) with
    ``smoothing`` as the weight of the newest, 0: the parameters' (whose 0 is the model's own). ``people``:
    score several people (module docstring); None: when the ground truth has several in a frame."""
    params = params or PipelineParams()
    overrides = {}
    if smoothing:
        overrides["smoothing"] = smoothing
    if not height_adaptation:
        overrides["height_adaptation"] = False
    if overrides:
        params = dataclasses.replace(params, pose_inference={**params.pose_inference, **overrides})
    # A bad model is one clear error before anything runs.
    stage = PoseStage(PoseModel(model_path), params)
    weight, adaptation = stage.weight, stage.adaptation
    topics = bag_topics(bag)
    # Raw frames win when a bag has both: then the whole chain is evaluated.
    source = ADC if ADC in topics else POINTS if POINTS in topics else None
    if source is None:
        raise EvaluationError(f"{bag}: no {ADC} or {POINTS} messages to evaluate (it has {sorted(topics)})")
    if TRUTH not in topics:
        raise EvaluationError(f"{bag}: no ground truth on {TRUTH}")
    truths, nonfinite_truths = _read_truths(bag)
    warnings = input_warnings(bag, source, stage.model)
    if people is None:
        people = any(len(frame) > 1 for frame in truths.values())
    if people:
        report = _evaluate_people(bag, model_path, params, source, truths, nonfinite_truths, max_slop_s, progress,
                                  int(topics[source]["count"]))
        return {**report, "warnings": warnings}
    total = int(topics[source]["count"])
    if not workers:
        workers = default_workers() if total >= PARALLEL_MIN_FRAMES else 1
    workers = max(1, min(workers, total)) if source == ADC else 1
    bounds = np.linspace(0, total, workers + 1).round().astype(int)
    examples = tuple(int(i) for i in np.linspace(0, total - 1, EXAMPLES + 2)[1:-1].round())
    jobs = [(str(bag), source, str(model_path), params, int(bounds[k]),
             int(bounds[k + 1]) if k + 1 < workers else None, examples) for k in range(workers)]
    started = time.perf_counter()
    if workers == 1:
        parts = [_run_part(*jobs[0], counter=None)]
    else:
        parts = _run_parallel(jobs, total, progress)
    elapsed = time.perf_counter() - started
    processed = sum(p.processed for p in parts)
    if progress and processed:
        sys.stderr.write(f"\r{processed}/{total} frames\n")
    truth_stamps, truth_joints, truth_valid, truth_labels = [], [], [], []
    for stamp, frame in truths.items():
        for truth in frame:
            truth_stamps.append(stamp)
            truth_joints.append(truth.joints)
            truth_valid.append(truth.valid)
            truth_labels.append(truth.label)
    if not truth_stamps:
        raise EvaluationError(f"{bag}: no ground truth on {TRUTH}" +
                              (f" with finite joints ({nonfinite_truths} have NaN or inf)" if nonfinite_truths else ""))
    stamps = [stamp for p in parts for stamp in p.stamps]
    estimates = np.concatenate([p.joints for p in parts]) if stamps else np.zeros((0, NUM_JOINTS, 3))
    stamps, estimates = stage.keep_finite(stamps, estimates)
    if stage.nonfinite_outputs and not len(estimates):
        raise EvaluationError(f"{model_path}: the model's output is not finite (NaN or inf) for every one of "
                              f"{stage.nonfinite_outputs} clouds")
    # Over the whole stream in its order, after the parts are joined: the same for any number of workers.
    estimates = stage.finish(stamps, estimates)
    match = np.asarray(nearest_in_time(truth_stamps, stamps, max_slop_s), dtype=int)
    kept = np.flatnonzero(match >= 0)
    if not kept.size:
        raise EvaluationError(f"{bag}: no estimate has ground truth within {max_slop_s} s")
    predicted = estimates[kept]
    truth = np.array(truth_joints)[match[kept]]
    valid = np.array(truth_valid)[match[kept]]
    labels = [truth_labels[k] for k in match[kept]]
    by_stamp = dict(zip(stamps, estimates))
    example_rows = []
    for part in parts:
        for index, (stamp, xyz) in sorted(part.examples.items()):
            k = nearest_in_time(truth_stamps, [stamp], max_slop_s)[0]
            example_rows.append({"frame": index, "stamp_ns": stamp, "points": xyz,
                                 "predicted": by_stamp.get(stamp), "truth": truth_joints[k] if k >= 0 else None})
    rd = next((p for p in parts if p.range_doppler_db is not None), None)
    return {
        "bag": str(bag), "model": str(model_path), "smoothing": weight, "warnings": warnings,
        "mounting": {"height_m": stage.mounting.height_m, "pitch_deg": stage.mounting.pitch_deg},
        "height_adaptation": adaptation.to_dict() if adaptation else None, "source_topic": source,
        "frames_processed": processed, "frames_per_s": processed / max(elapsed, 1e-9), "workers": workers,
        # Non-finite values found and left out (each stage drops and counts them, as the nodes do).
        "dropped": {"points": sum(p.dropped_points for p in parts),
                    "detections": sum(p.dropped_detections for p in parts),
                    "nonfinite_estimates": stage.nonfinite_outputs, "nonfinite_truths": nonfinite_truths},
        **_errors(predicted, truth, valid, labels),
        "_examples": example_rows,
        "_range_doppler": None if rd is None else (rd.range_doppler_db, rd.range_bin_m, rd.velocity_bin_m_s),
    }


def _errors(predicted: np.ndarray, truth: np.ndarray, valid: np.ndarray, labels: list[str]) -> dict:
    """The report's error figures of paired skeletons [n, 13, 3] (``valid`` [n, 13], a pose label each)."""
    return {
        "frames": int(len(predicted)),
        "mpjpe_m": mpjpe(predicted, truth, valid), "mae_m": mae(predicted, truth, valid),
        "mae_axis_m": mae_per_axis(predicted, truth, valid).tolist(),
        "pje_m": np.nan_to_num(pje(predicted, truth, valid), nan=-1.0).tolist(),
        "pje_per_label_m": {label or "(none)": np.nan_to_num(values, nan=-1.0).tolist()
                            for label, values in pje_per_label(predicted, truth, labels, valid).items()},
        "frames_per_label": {label or "(none)": labels.count(label) for label in sorted(set(labels))},
        "joint_names": list(JOINT_NAMES),
    }


@dataclasses.dataclass
class _Truth:
    person: int  # the message's track_id
    joints: np.ndarray  # [13, 3]
    valid: np.ndarray  # [13] confidence > 0
    label: str


def _read_truths(bag: str | Path) -> tuple[dict[int, list[_Truth]], int]:
    """Ground truth by stamp (in the bag's order) and the number left out for a non-finite joint."""
    truths: dict[int, list[_Truth]] = {}
    nonfinite = 0
    for _, _, msg in read_messages(bag, (TRUTH,)):
        try:
            joints, confidence = skeleton_arrays(msg)
        except ValueError:
            continue  # not a skeleton of our layout
        if not np.all(np.isfinite(joints)):
            nonfinite += 1  # a truth that cannot score anything: counted, left out
            continue
        truths.setdefault(stamp_ns(msg.header), []).append(
            _Truth(int(msg.track_id), joints, confidence > 0, msg.pose_label))
    return truths, nonfinite


def _evaluate_people(bag: str | Path, model_path: str | Path, params: PipelineParams, source: str,
                     truths: dict[int, list[_Truth]], nonfinite_truths: int, max_slop_s: float, progress: bool,
                     total: int) -> dict:
    """Several people (module docstring): one pass through PeopleStage, matched per frame."""
    if not truths:
        raise EvaluationError(f"{bag}: no ground truth on {TRUTH}" +
                              (f" with finite joints ({nonfinite_truths} have NaN or inf)" if nonfinite_truths else ""))
    model = PoseModel(model_path)
    people = PeopleStage(model, params)
    chain = RawChain(params) if source == ADC else None
    warm_up = (params.warm_up_frames if chain else 0) + int(params.pose_inference["track_confirm_frames"])
    truth_stamps = sorted(truths)
    score = PeopleScore()
    predicted, paired, valid, labels, examples = [], [], [], [], []
    wanted = set(int(i) for i in np.linspace(0, total - 1, EXAMPLES + 2)[1:-1].round())
    processed, period_s, previous = 0, 0.0, None
    started = time.perf_counter()
    for index, (_, _, msg) in enumerate(read_messages(bag, (source,))):
        if chain is not None:
            config = config_from_frame(msg)
            cloud = chain.cloud(raw_to_cube(np.asarray(msg.samples), config), config, int(msg.frame_number))
        else:
            cloud = cloud_from_message(msg)
        stamp = stamp_ns(msg.header)
        estimates = people.push(stamp, cloud)
        processed += 1
        if previous is not None and stamp > previous:
            period_s = period_s or (stamp - previous) * 1e-9
        previous = stamp
        if progress and processed % 50 == 0:
            sys.stderr.write(f"\r{processed}/{total} frames ...")
            sys.stderr.flush()
        if index < warm_up:
            continue
        k = nearest_in_time(truth_stamps, [stamp], max_slop_s)[0]
        if k < 0:
            continue
        frame = truths[truth_stamps[k]]
        matches = score.add([(t.person, t.joints) for t in frame], [(e.track_id, e.joints) for e in estimates])
        for row, col in matches:
            predicted.append(estimates[col].joints)
            paired.append(frame[row].joints)
            valid.append(frame[row].valid)
            labels.append(frame[row].label)
        if index in wanted:
            xyz = np.stack([cloud["x"], cloud["y"], cloud["z"]], axis=1) if len(cloud) else np.zeros((0, 3))
            first = matches[0] if matches else None
            examples.append({"frame": index, "stamp_ns": stamp, "points": xyz,
                             "predicted": estimates[first[1]].joints if first else None,
                             "truth": frame[first[0]].joints if first else frame[0].joints})
    elapsed = time.perf_counter() - started
    if progress and processed:
        sys.stderr.write(f"\r{processed}/{total} frames\n")
    if not score.frames:
        raise EvaluationError(f"{bag}: no frame after the first {warm_up} has ground truth within {max_slop_s} s")
    if not predicted:
        raise EvaluationError(f"{bag}: no person was found in {score.frames} frames with ground truth")
    summary = score.summary(period_s)
    return {
        "bag": str(bag), "model": str(model_path), "people": True, "source_topic": source,
        "smoothing": people.weight, "height_adaptation": people.adaptation.to_dict() if people.adaptation else None,
        "mounting": {"height_m": people.mounting.height_m, "pitch_deg": people.mounting.pitch_deg},
        "frames_processed": processed, "frames_per_s": processed / max(elapsed, 1e-9), "workers": 1,
        "warm_up_frames": warm_up, "scored_frames": score.frames, "person_frames": score.person_frames,
        "found_rate": summary["found_rate"], "people_missed_rate": summary["people_missed_rate"],
        "false_people_rate": summary["false_people_rate"], "id_switches": summary["id_switches"],
        "id_switches_per_min": summary["id_switches_per_min"],
        "dropped": {"points": people.dropped_points,
                    "detections": chain.clouds.dropped_detections if chain is not None else 0,
                    "nonfinite_estimates": people.nonfinite_outputs, "nonfinite_truths": nonfinite_truths},
        **_errors(np.array(predicted), np.array(paired), np.array(valid), labels),
        "_examples": examples, "_range_doppler": None,
    }


def write_report(report: dict, json_path: str | Path) -> list[Path]:
    """The JSON, a Markdown summary with a per-pose table, and PNGs next to it: PJE per joint, example
    skeletons over their point clouds, and a range-Doppler map (raw frames). Returns the files written."""
    json_path = Path(json_path)
    json_path.write_text(json.dumps({k: v for k, v in report.items() if not k.startswith("_")}, indent=2))
    adaptation = report.get("height_adaptation")
    post = (f"- over the stream: height adaptation "
            f"{'alpha %g' % adaptation['alpha'] if adaptation else 'off'}, smoothing weight {report['smoothing']:g}")
    lines = [f"# Evaluation of {report['bag']}", "", f"- model: {report['model']}", post,
             f"- input: {report['source_topic']}, {report['frames_processed']} frames at "
             f"{report['frames_per_s']:.0f} frames/s ({report.get('workers', 1)} processes), "
             f"{report['frames']} with ground truth",
             f"- MPJPE {report['mpjpe_m'] * 100:.1f} cm, MAE {report['mae_m'] * 100:.1f} cm "
             f"(x {report['mae_axis_m'][0] * 100:.1f}, y {report['mae_axis_m'][1] * 100:.1f}, "
             f"z {report['mae_axis_m'][2] * 100:.1f} cm)"]
    if report.get("people"):
        lines += [f"- several people (after {report['warm_up_frames']} warm-up frames): found "
                  f"{report['found_rate'] * 100:.1f} % of {report['person_frames']} true person-frames, a false person "
                  f"in {report['false_people_rate'] * 100:.1f} % of {report['scored_frames']} frames, "
                  f"{report['id_switches']} identity switches; the errors are over the people found"]
    lines += ["", "| joint | PJE (cm) |", "|---|---|"]
    lines += [f"| {name} | {value * 100:.1f} |" for name, value in zip(report["joint_names"], report["pje_m"])]
    per_label = report.get("pje_per_label_m", {})
    if per_label:
        lines += ["", "Per pose (PJE in cm, joints in the order above; MPJPE is their mean):", "",
                  "| pose | frames | MPJPE | " + " | ".join(report["joint_names"]) + " |",
                  "|---|---|---|" + "---|" * len(report["joint_names"])]
        for label, values in per_label.items():
            known = [v for v in values if v >= 0]
            mean = f"{np.mean(known) * 100:.1f}" if known else "-"
            lines.append(f"| {label} | {report.get('frames_per_label', {}).get(label, '')} | {mean} | "
                         + " | ".join(f"{v * 100:.1f}" if v >= 0 else "-" for v in values) + " |")
    files = [json_path]
    try:
        from radarpose_ros.offline import plots
    except ImportError:  # matplotlib missing: the numbers still go out
        plots = None
    if plots is not None:
        files.append(plots.plot_pje(report["pje_m"], f"MPJPE {report['mpjpe_m'] * 100:.1f} cm over "
                                    f"{report['frames']} frames", json_path.with_suffix(".png")))
        examples = report.get("_examples") or []
        if examples:
            path = plots.plot_examples(examples, json_path.with_name(json_path.stem + "_examples.png"))
            files.append(path)
            lines += ["", f"Example skeletons over their point clouds: `{path.name}`"]
        if report.get("_range_doppler") is not None:
            rd_db, range_bin_m, velocity_bin_m_s = report["_range_doppler"]
            path = plots.plot_range_doppler(rd_db, range_bin_m, velocity_bin_m_s,
                                            json_path.with_name(json_path.stem + "_range_doppler.png"))
            files.append(path)
            lines += ["", f"Range-Doppler map of the first frame: `{path.name}`"]
    markdown = json_path.with_suffix(".md")
    markdown.write_text("\n".join(lines) + "\n")
    return files[:1] + [markdown] + files[1:]
