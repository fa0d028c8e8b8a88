"""The ``radarpose`` command: one entry point for the project's tools."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from radarpose_ros.core.errors import RadarposeError
from radarpose_ros.core.radar.config import ConfigError, format_summary, load_cfg
from radarpose_ros.topics import Topic
from radarpose_ros.training import LR_SCHEDULES


def _check_dataset_path(path: str | None) -> None:
    """A --dataset / --save-dataset that cannot be written is one error before any work is done."""
    if path:
        from radarpose_ros.offline.dataset import dataset_path

        try:
            dataset_path(path)
        except ValueError as error:
            raise CliError(str(error)) from None


def _seconds(text: str) -> float:
    """argparse type: a finite duration in seconds, 0 or more."""
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number of seconds") from None
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"{text} is not a duration: give 0 or more seconds (0 = until Ctrl-C)")
    return value


def _positive(text: str) -> float:
    """argparse type: a finite number above 0."""
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text} must be a finite number above 0")
    return value


class CliError(RadarposeError):
    """A user's mistake or an input that cannot be used: ``main`` prints it as one line
    (``radarpose <command>: <message>``) and exits 2."""


def _run_reporting(command: str, call, errors: tuple[type[Exception], ...]):
    """``call()``, with an expected error turned into a CliError (one line, exit 2)."""
    try:
        return call()
    except errors as error:
        raise CliError(str(error)) from None


def _writable_folder(path: str, option: str) -> None:
    """Make the folder ``path`` (an output option's) or say in one line why it cannot be written to."""
    import tempfile
    from pathlib import Path

    folder = Path(path)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except FileExistsError:
        raise CliError(f"{option} {path}: a file, not a folder") from None
    except OSError as error:
        raise CliError(f"{option} {path}: cannot write there ({error.strerror})") from None


def _note(message: str) -> None:
    print(f"note: {message}", file=sys.stderr)


def _inspect(args: argparse.Namespace) -> int:
    from pathlib import Path

    if Path(args.file).is_dir() or args.file.endswith((".mcap", ".db3")):
        from radarpose_ros.offline.bags import BagError, bag_topics

        topics = _run_reporting("inspect", lambda: bag_topics(args.file), (BagError,))
        if args.json:
            print(json.dumps(topics, indent=2))
        else:
            for topic, entry in sorted(topics.items()):
                print(f"{topic:<28} {entry['type']:<36} {entry['count']:>7} messages {entry['rate_hz']:8.2f} Hz")
        return 0
    # What the parser notices (unknown commands, a .cfg that streams no LVDS data) is said, not logged away.
    config = _run_reporting("inspect", lambda: load_cfg(args.file, log=_note), (ConfigError,))
    print(json.dumps(config.summary(), indent=2) if args.json else format_summary(config))
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from radarpose_ros.core.pose.model import ModelError
    from radarpose_ros.offline.bags import BagError
    from radarpose_ros.offline.evaluate import EvaluationError, evaluate, write_report
    from radarpose_ros.paths import DEFAULT_POSE_MODEL, config_path

    model = args.model or str(config_path(f"models/{DEFAULT_POSE_MODEL}"))
    if args.workers < 0:
        raise CliError("--workers must be 0 (one per core) or more")
    if not 0.0 <= args.smoothing <= 1.0:
        raise CliError(f"--smoothing must be in [0, 1] (0: the model's own), got {args.smoothing}")
    from radarpose_ros.core.dsp.pipeline import PipelineParamError
    from radarpose_ros.core.radar.mounting import MountingError

    def run():
        params = _pipeline_params(args)
        return evaluate(args.bag, model, progress=not args.no_progress, workers=args.workers,
                        smoothing=args.smoothing, height_adaptation=not args.no_height_adaptation, params=params,
                        people={"auto": None, "yes": True, "no": False}[args.people])

    from radarpose_ros.core.dsp.calibration import CalibrationError

    report = _run_reporting("evaluate", run, (EvaluationError, BagError, ModelError, PipelineParamError,
                                              MountingError, CalibrationError))
    if args.json:
        write_report(report, args.json)
    print(f"{report['bag']}: MPJPE {report['mpjpe_m'] * 100:.1f} cm, MAE {report['mae_m'] * 100:.1f} cm over "
          f"{report['frames']} {'people found' if report.get('people') else 'frames'} ({report['source_topic']}, "
          f"{report['frames_per_s']:.0f} frames/s)")
    if report.get("people"):
        print(f"people: {report['found_rate'] * 100:.1f} % of {report['person_frames']} found, a false person in "
              f"{report['false_people_rate'] * 100:.1f} % of {report['scored_frames']} frames, "
              f"{report['id_switches']} identity switches")
    dropped = {name: count for name, count in report["dropped"].items() if count}
    if dropped:
        print("left out as not finite (NaN or inf): " + ", ".join(f"{count} {name.replace('_', ' ')}"
                                                                   for name, count in dropped.items()))
    return 0


def _process(args: argparse.Namespace) -> int:
    from radarpose_ros.core.dsp.calibration import CalibrationError
    from radarpose_ros.core.dsp.pipeline import PipelineParamError
    from radarpose_ros.core.pose.model import ModelError, PoseModel
    from radarpose_ros.core.radar.mounting import MountingError
    from radarpose_ros.offline.bags import BagError
    from radarpose_ros.offline.process import process_bag
    from radarpose_ros.paths import DEFAULT_POSE_MODEL, config_path

    def progress(done: int) -> None:
        if not args.no_progress:
            sys.stderr.write(f"\rprocessed {done} frames")
            sys.stderr.flush()

    def run():
        params = _pipeline_params(args)
        model = PoseModel(args.model or str(config_path(f"models/{DEFAULT_POSE_MODEL}")))
        return process_bag(args.bag, args.out, model, params, storage=args.storage, detections=args.detections,
                           progress=progress)

    try:
        report = _run_reporting("process", run, (BagError, ModelError, PipelineParamError, MountingError,
                                                 CalibrationError))
    finally:
        if not args.no_progress:
            sys.stderr.write("\n")
    for warning in report.warnings:
        print(f"warning: {warning}")
    bad = f", {report.bad_frames} unreadable frames skipped" if report.bad_frames else ""
    print(f"wrote {report.clouds} clouds (/radar/points) and {report.skeletons} skeletons (/radar/skeleton)"
          f"{' with their detections' if args.detections else ''} from {report.frames} frames{bad} to {args.out}")
    if report.stopped:
        print(f"radarpose process: the input ended early, what came before is written: {report.stopped}",
              file=sys.stderr)
        return 1
    return 0


def _repair(args: argparse.Namespace) -> int:
    from pathlib import Path

    from radarpose_ros.offline.bags import BagError
    from radarpose_ros.offline.repair import repair_bag

    out = args.out or str(Path(args.bag.rstrip("/")).with_name(Path(args.bag.rstrip("/")).name + "_repaired"))
    report = _run_reporting("repair", lambda: repair_bag(args.bag, out), (BagError,))
    for cut in report.cut:
        print(f"cut short: {cut}")
    for topic, type_name in sorted(report.unknown_types.items()):
        print(f"left out {topic}: its type {type_name} is not one this installation knows")
    per_topic = ", ".join(f"{topic} {count}" for topic, count in sorted(report.messages.items()))
    print(f"wrote {report.total} messages ({per_topic or 'none'}) to {out}")
    return 0 if report.total else 1


def _calibrate(args: argparse.Namespace) -> int:
    from pathlib import Path

    from radarpose_ros.core.dsp.calibration import CalibrationError
    from radarpose_ros.offline.bags import BagError
    from radarpose_ros.offline.calibrate import calibrate_bag

    out = Path(args.out)
    result = _run_reporting("calibrate", lambda: calibrate_bag(args.bag, args.reflector_range, args.search,
                                                               args.topic, args.frames),
                            (CalibrationError, BagError))
    measured, skipped = result
    c = measured.calibration
    try:
        c.save(out, note=f"{args.bag}, reflector at {args.reflector_range} m, {measured.frames} frames")
    except OSError as error:
        raise CliError(f"cannot write {out}: {error.strerror}")
    print(f"reflector at {measured.peak_range_m:.3f} m ({measured.snr_db:.0f} dB over the floor, "
          f"{measured.frames} frames{f', {skipped} incomplete skipped' if skipped else ''}): range bias "
          f"{c.range_bias_m * 100:.1f} cm")
    print("channel phases corrected (deg, tx1_rx1 .. tx3_rx4): " + " ".join(f"{v:.0f}" for v in c.phases_deg() + 0))
    if measured.phase_spread_deg > 5:
        print(f"warning: a channel's phase varies by {measured.phase_spread_deg:.1f} deg rms over the frames: "
              "is the reflector still, and alone at that range?")
    print(f"wrote {out}; use it with range_doppler's calibration parameter, or put this line in the radar's .cfg:")
    print(c.ti_line())
    return 0


def _add_pipeline_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--params", help="ROS parameter file with a section per node (as `radarpose run --params`; "
                                         "default: the nodes' defaults, config/*.yaml): the pipeline's parameters")
    parser.add_argument("--mount-height", type=float, default=None,
                        help="the radar's height above the floor, m (default: the parameter file's, else 1.0)")
    parser.add_argument("--mount-pitch", type=float, default=None,
                        help="the radar's pitch, deg, positive up (default: the parameter file's, else 0)")
    parser.add_argument("--calibration", default=None,
                        help="the board's channel calibration (a `radarpose calibrate` file or a TI .cfg; default: "
                             "the parameter file's range_doppler calibration, else none)")


def _pipeline_params(args: argparse.Namespace):
    """The PipelineParams of --params, --mount-height, --mount-pitch and --calibration."""
    import dataclasses

    from radarpose_ros.core.dsp.pipeline import PipelineParams
    from radarpose_ros.core.radar.mounting import Mounting

    params = PipelineParams.from_file(args.params) if args.params else PipelineParams()
    if getattr(args, "calibration", None) is not None:
        params = dataclasses.replace(params, range_doppler={**params.range_doppler, "calibration": args.calibration})
    if args.mount_height is not None or args.mount_pitch is not None:
        current = params.pose_mounting
        params = params.with_mounting(Mounting(
            args.mount_height if args.mount_height is not None else current.height_m,
            args.mount_pitch if args.mount_pitch is not None else current.pitch_deg))
    return params


def _add_cpu_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--pipeline-cpus", metavar="LIST",
                        help="run dca1000_ingest, range_doppler, mvdr_pointcloud and pose_inference on these CPUs "
                             "(1, 0,2 or 2-3), e.g. away from other robot software (docs/benchmarks.md)")
    parser.add_argument("--other-cpus", metavar="LIST", help="run the graph's other processes on these CPUs")


def _demo(args: argparse.Namespace) -> int:
    from radarpose_ros.graph.demo import run_demo
    from radarpose_ros.graph.launcher import parse_cpus

    try:
        pipeline, other = parse_cpus(args.pipeline_cpus), parse_cpus(args.other_cpus)
    except ValueError as error:
        raise CliError(str(error)) from None
    from radarpose_ros.graph.demo import MAX_DEMO_SUBJECTS

    if not 1 <= args.subjects <= MAX_DEMO_SUBJECTS:
        raise CliError(f"--subjects must be 1 to {MAX_DEMO_SUBJECTS}, got {args.subjects}")
    if not args.no_output:
        _writable_folder(args.out_dir, "--out-dir")
    return run_demo(duration_s=args.duration, out_dir=None if args.no_output else args.out_dir,
                    record_raw=args.record_raw, pipeline_cpus=pipeline, other_cpus=other, subjects=args.subjects)


def _run(args: argparse.Namespace) -> int:
    from radarpose_ros.graph.demo import RunError, run_live
    from radarpose_ros.graph.launcher import parse_cpus
    from radarpose_ros.paths import config_path

    params = args.params or str(config_path("awr1843_live.yaml"))
    try:
        pipeline, other = parse_cpus(args.pipeline_cpus), parse_cpus(args.other_cpus)
        return run_live(params, uart_port=args.uart_port, restart=args.restart, duration_s=args.duration,
                        pipeline_cpus=pipeline, other_cpus=other)
    except (RunError, ValueError) as error:
        raise CliError(str(error)) from None


def _fake_dca(args: argparse.Namespace) -> int:
    import time

    from radarpose_ros.core.dca1000.fake_card import FakeDca1000, Impairments
    from radarpose_ros.core.radar.adc_bin import AdcBinError, bin_file_source
    from radarpose_ros.core.radar.test_pattern import pattern_frame_source
    from radarpose_ros.paths import DEFAULT_RADAR_CFG, config_path

    for name in ("data_port", "config_port"):
        if not 1 <= getattr(args, name) <= 65535:
            raise CliError(f"--{name.replace('_', '-')} must be a UDP port, 1 to 65535; got {getattr(args, name)}")
    for name in ("loss", "burst_probability", "duplicate"):
        if not 0.0 <= getattr(args, name) <= 1.0:
            raise CliError(f"--{name.replace('_', '-')} is a probability, 0 to 1; got {getattr(args, name)}")
    for name in ("reorder", "burst_packets"):
        if getattr(args, name) < 0:
            raise CliError(f"--{name.replace('_', '-')} must be 0 or more; got {getattr(args, name)}")
    if args.frame_rate < 0 or args.duration < 0 or (args.frames is not None and args.frames < 0):
        raise CliError("--frame-rate, --duration and --frames must be 0 or more")
    try:
        config = load_cfg(args.cfg or config_path(DEFAULT_RADAR_CFG))
        if args.source == "bin":
            if not args.bin:
                raise AdcBinError("--source bin needs --bin FILE")
            source = bin_file_source(args.bin, config)
        elif args.source == "simulate":
            from radarpose_ros.core.sim.scene import SimulatedScene

            scene = SimulatedScene(config, _scene_spec(args, args.scene_seed))
            source = scene.frame_source(prerender=args.prerender)
        else:
            source = pattern_frame_source(config, args.range, noise_std=args.noise)
    except (ConfigError, AdcBinError, ValueError) as error:
        raise CliError(str(error)) from None
    impairments = Impairments(loss=args.loss, burst_probability=args.burst_probability,
                              burst_packets=args.burst_packets, duplicate=args.duplicate, reorder=args.reorder,
                              pause_at_frame=args.pause_at, pause_s=args.pause_s, restart_at_frame=args.restart_at,
                              seed=args.seed)
    period = 1.0 / args.frame_rate if args.frame_rate else config.frame_period_s
    try:
        fake = FakeDca1000(source, period, host_ip=args.host_ip, host_data_port=args.data_port,
                           bind_ip=args.bind_ip, config_port=args.config_port, impairments=impairments,
                           max_frames=args.frames, autostart=args.autostart, keep_ledger=bool(args.ledger),
                           frame_spread_s=config.active_frame_time_s if args.spread == "active" else 0.0)
    except OSError as error:
        raise CliError(f"cannot bind {args.bind_ip}:{args.config_port}: {error.strerror}")
    # Ctrl-C and SIGTERM stop the card cleanly, also when started in the background (SIGINT ignored then).
    import signal

    def interrupt(signum, frame):
        for sig in (signal.SIGINT, signal.SIGTERM):  # one stop is enough: a second signal must not
            signal.signal(sig, signal.SIG_IGN)       # interrupt the clean-up below
        raise KeyboardInterrupt

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, interrupt)
    fake.start()
    print(f"fake DCA1000 on {args.bind_ip}:{args.config_port}, streaming {config.bytes_per_frame} bytes/frame at "
          f"{1 / period:.2f} frames/s to {args.host_ip}:{args.data_port} "
          f"({'now' if args.autostart else 'after RECORD_START'})", flush=True)
    deadline = time.monotonic() + args.duration if args.duration else None
    try:
        while deadline is None or time.monotonic() < deadline:
            if fake.wait_finished(0.2):
                break
    except KeyboardInterrupt:
        pass
    finally:
        fake.close()
        if args.ledger:
            fake.write_ledger(args.ledger)
    print(f"fake DCA1000: sent {fake.frames_sent} frames, {fake.packets_sent} packets", flush=True)
    if args.print_commands:
        print("commands: " + " ".join(f"0x{code:02X}" for code in fake.commands), flush=True)
    return 0


def _import_bin(args: argparse.Namespace) -> int:
    from radarpose_ros.core.radar.adc_bin import AdcBinError
    from radarpose_ros.offline.bags import BagError
    from radarpose_ros.offline.raw_import import import_bin

    def warn(line: str) -> None:
        print(f"radarpose import-bin: warning: {line}", file=sys.stderr)

    count = _run_reporting("import-bin", lambda: import_bin(args.bin, args.cfg, args.out, frame_id=args.frame_id,
                                                            storage=args.storage, log=warn),
                           (ConfigError, AdcBinError, BagError))
    print(f"wrote {count} RadarFrame messages on /radar/adc to {args.out}")
    return 0


def _import_hdf5(args: argparse.Namespace) -> int:
    from radarpose_ros.offline.bags import BagError
    from radarpose_ros.offline.raw_import import RawImportError, import_hdf5

    try:
        tx_order = tuple(int(t) for t in args.tx_order.split(",")) if args.tx_order else None
    except ValueError:
        raise CliError(f"--tx-order takes TX numbers separated by commas, e.g. 1,2,3; got {args.tx_order!r}") from None
    count = _run_reporting("import-hdf5", lambda: import_hdf5(args.h5, args.out, tx_order=tx_order,
                                                              frame_id=args.frame_id, storage=args.storage),
                           (RawImportError, BagError))
    print(f"wrote {count} RadarFrame messages on /radar/adc to {args.out}")
    return 0


def _poses(text: str) -> tuple[str, ...]:
    from radarpose_ros.core.sim.body import POSE_NAMES

    poses = tuple(p.strip() for p in text.split(",") if p.strip())
    unknown = [p for p in poses if p not in POSE_NAMES]
    if unknown or not poses:
        raise argparse.ArgumentTypeError(f"unknown pose(s) {unknown or text!r}; known: {','.join(sorted(POSE_NAMES))}")
    return poses


def _add_scene_arguments(parser: argparse.ArgumentParser, duration_help: str, duration_flag: str = "--duration") -> None:
    from radarpose_ros.core.sim.body import STUDY_POSES

    parser.add_argument(duration_flag, dest="scene_duration", type=float, default=20.0, help=duration_help)
    parser.add_argument("--subjects", type=int, default=1, help="people in the scene (0 = an empty room)")
    parser.add_argument("--poses", type=_poses, default=STUDY_POSES,
                        help=f"poses to cycle through (default the study's: {','.join(STUDY_POSES)})")
    parser.add_argument("--multipath", action=argparse.BooleanOptionalAction, default=None,
                        help="first-order floor-bounce multipath (default: on with --randomise, else off)")
    parser.add_argument("--no-room", action="store_true", help="no walls, floor or furniture (free space)")
    parser.add_argument("--motion", action="append", default=[], metavar="CLIP",
                        help="a motion-capture clip (.npz in the format of ../shared/data/mocap) or a folder of "
                             "them: person k follows clip k (repeatable; replaces --poses)")
    parser.add_argument("--crossing", action="store_true",
                        help="with --motion: the people (up to 3) walk across the view in depth bands 0.8 m apart, "
                             "in alternate directions, passing each other (tracking tests)")
    parser.add_argument("--mount-height", type=float, default=None, help="the radar's height above the floor, m "
                                                                          "(default 1.0)")
    parser.add_argument("--mount-pitch", type=float, default=None, help="the radar's pitch, deg, positive up "
                                                                         "(default 0)")
    parser.add_argument("--channel-phase-deg", type=float, default=0.0,
                        help="rms of a random phase error per virtual channel (an uncalibrated board: 30-180)")
    parser.add_argument("--channel-gain-db", type=float, default=0.0,
                        help="rms of a random gain error per virtual channel, dB")
    parser.add_argument("--reflector-range", type=float, default=0.0,
                        help="also a corner reflector on boresight this far away, m (a recording for `radarpose "
                             "calibrate`; default none)")
    parser.add_argument("--randomise", action="store_true",
                        help="draw the room, furniture, materials, multipath, mounting, channel errors, noise and "
                             "clothing from the seed (core.sim.scene.randomised_spec; one subject): training data")


MAX_SCENE_DURATION_S = 3600.0


def _scene_spec(args: argparse.Namespace, seed: int):
    import dataclasses
    import math

    from radarpose_ros.core.radar.mounting import Mounting
    from radarpose_ros.core.sim.motion import load_clips
    from radarpose_ros.core.sim.scene import MAX_SUBJECTS, Room, SceneSpec, randomised_spec

    if not 0 <= args.subjects <= MAX_SUBJECTS:
        raise ValueError(f"--subjects must be 0 to {MAX_SUBJECTS}")
    if not (math.isfinite(args.scene_duration) and 0 < args.scene_duration <= MAX_SCENE_DURATION_S):
        raise ValueError(f"the session duration must be more than 0 and at most {MAX_SCENE_DURATION_S:g} s")
    for name in ("channel_phase_deg", "channel_gain_db"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"--{name.replace('_', '-')} must be 0 or more")
    motions = tuple(args.motion)
    load_clips(motions)  # a bad clip is one error before anything is simulated
    if args.crossing and not motions:
        raise ValueError("--crossing needs --motion clips for the people to walk")
    if args.randomise:
        if args.subjects != 1 or args.no_room:
            raise ValueError("--randomise simulates one person in a room: no --subjects or --no-room with it")
        spec = randomised_spec(seed, args.scene_duration, motions, args.poses)
    else:
        spec = SceneSpec(duration_s=args.scene_duration, seed=seed, subjects=args.subjects, poses=args.poses,
                         room=None if args.no_room else Room(), multipath=bool(args.multipath), motions=motions,
                         channel_phase_deg=args.channel_phase_deg, channel_gain_db=args.channel_gain_db)
    changes = {}
    if args.multipath is not None:
        changes["multipath"] = args.multipath
    if args.mount_height is not None:
        changes["mount_height_m"] = args.mount_height
    if args.mount_pitch is not None:
        changes["mount_pitch_deg"] = args.mount_pitch
    if args.crossing:
        changes["crossing"] = True
    if args.reflector_range:
        if not (math.isfinite(args.reflector_range) and 0.3 <= args.reflector_range <= 20.0):
            raise ValueError("--reflector-range must be 0.3 to 20 m")
        changes["reflector_range_m"] = args.reflector_range
    spec = dataclasses.replace(spec, **changes)
    Mounting(spec.mounting.height_m, spec.mounting.pitch_deg)  # out of range: one error here
    return spec


def _add_feature_arguments(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument("--features", choices=("points", "views"), default="points",
                        help=f"CNN input {what}: the study's map of the strongest points, or front and side "
                             "views of the whole cloud (docs/models.md)")
    parser.add_argument("--channels", default="",
                        help="feature channels (points: x,y,z,intensity[,velocity], the default without velocity; "
                             "views: count,intensity,velocity, the default, and range: the centre's distance "
                             "from the radar, which training adds to stored views datasets)")
    parser.add_argument("--points", type=int, default=64, help="points maps: strongest points per sample (a "
                                                                "square: 64 = the study's 8 x 8, 256 = 16 x 16)")


def _feature_spec(args: argparse.Namespace):
    """The FeatureSpec of --features/--channels/--points (ValueError when they do not fit)."""
    from radarpose_ros.core.pose.features import VIEW_CHANNELS, FeatureSpec

    channels = tuple(c.strip() for c in args.channels.split(",") if c.strip())
    if args.features == "views":
        return FeatureSpec.views(channels or VIEW_CHANNELS)
    side = int(round(args.points ** 0.5))
    return FeatureSpec(points=args.points, side=side, channels=channels or FeatureSpec.channels)


def _derived_channels(args: argparse.Namespace, spec, dataset) -> tuple[str, ...]:
    """The channels ``--channels`` asks for beyond a dataset's own that are derived from each sample's
    origin (views' ``range``): training builds them per batch. ValueError for any other difference."""
    from radarpose_ros.core.pose.features import VIEW_DERIVED

    if not args.channels or not args.dataset:
        return ()
    wanted, stored = tuple(spec.channels), tuple(dataset.channels)
    extra = wanted[len(stored):]
    if dataset.kind != spec.kind or wanted[:len(stored)] != stored or any(c not in VIEW_DERIVED for c in extra):
        raise ValueError(f"--channels {','.join(wanted)} does not fit the datasets' {dataset.kind} channels "
                         f"{','.join(stored)}: only channels derived from the origin ({', '.join(VIEW_DERIVED)}) "
                         "can be added, after the stored ones")
    return extra


def _simulate(args: argparse.Namespace) -> int:
    from radarpose_ros.offline.bags import BagError
    from radarpose_ros.offline.simulate import simulate_bag
    from radarpose_ros.paths import DEFAULT_RADAR_CFG, config_path

    if not args.out and not args.dataset:
        raise CliError("give --out BAG, --dataset NPZ or both")
    _check_dataset_path(args.dataset)

    def progress(done: int, total: int) -> None:
        if not args.no_progress:
            sys.stderr.write(f"\rsimulated {done}/{total} frames")
            sys.stderr.flush()

    def run() -> list[str]:
        from radarpose_ros.offline.dataset import dataset_from_simulation

        config = load_cfg(args.cfg or config_path(DEFAULT_RADAR_CFG))
        spec = _scene_spec(args, args.seed)
        done = []
        if args.out:
            count = simulate_bag(args.out, config, spec, storage=args.storage, frame_id=args.frame_id,
                                 progress=not args.no_progress)
            done.append(f"wrote {count} frames (RadarFrame on /radar/adc, Skeleton on /ground_truth/skeleton) "
                        f"to {args.out}")
        if args.dataset:
            features = _feature_spec(args)
            data = dataset_from_simulation(config, spec, features, group=args.group, progress=progress)
            written = data.save(args.dataset)
            done.append(f"wrote a dataset of {len(data)} samples (group {args.group}) to {written}")
        return done

    lines = _run_reporting("simulate", run, (ConfigError, BagError, ValueError, OSError))
    if args.dataset and not args.no_progress:
        sys.stderr.write("\n")
    print("\n".join(lines))
    return 0


def _import_mars(args: argparse.Namespace) -> int:
    from radarpose_ros.offline.bags import BagError
    from radarpose_ros.offline.mars import MarsError, import_mars

    if len(args.radar) != len(args.kinect):
        raise CliError("give one --kinect for every --radar")
    count = _run_reporting("import-mars", lambda: import_mars(list(zip(args.radar, args.kinect)), args.out,
                                                              frame_id=args.frame_id, storage=args.storage),
                           (MarsError, BagError))
    print(f"wrote {count} frames (PointCloud2 on /radar/points, Skeleton on /ground_truth/skeleton) to {args.out}")
    return 0


def _train(args: argparse.Namespace) -> int:
    try:
        from radarpose_ros.training.train import TrainParams, train
    except ImportError as error:
        raise CliError(f"needs PyTorch and onnx (pip install torch==2.13.0 onnx): {error}") from None
    from radarpose_ros.offline.bags import BagError
    from radarpose_ros.offline.dataset import Dataset, dataset_from_bag

    try:
        # Before the data are read and the hours of training: an --out that cannot be written fails now.
        _writable_folder(str(Path(args.out).parent), "--out")
        _check_dataset_path(args.save_dataset)
        spec = _feature_spec(args)
        parts = [dataset_from_bag(bag, spec, group=i, max_slop_s=args.max_slop, window=args.window)
                 for i, bag in enumerate(args.bag or [])]
        parts += [Dataset.load(path) for path in args.dataset or []]
        if not parts:
            raise ValueError("give at least one --bag or --dataset")
        dataset = Dataset.concatenate(parts)
        del parts  # the parts' arrays are copied into the dataset: free them before training
        extra = _derived_channels(args, spec, dataset)
    except (BagError, ValueError, OSError) as error:
        raise CliError(str(error)) from None
    if args.save_dataset:
        dataset.save(args.save_dataset)
    params = TrainParams(epochs=args.epochs, seed=args.seed, progress=not args.no_progress,
                         augment_shift_m=args.augment_shift, augment_mirror=args.augment_mirror, centre=args.centre,
                         time_limit_s=args.time_limit * 60.0, lr_schedule=args.lr_schedule, extra_channels=extra)
    try:
        report = train(dataset, args.out, params, test_groups=tuple(args.test_group or ()),
                       description=args.description, window=args.window, k_folds=args.folds,
                       test_fraction=args.test_fraction, stretch_gap_s=args.stretch_gap)
    except ValueError as error:
        raise CliError(str(error)) from None
    held = report["test"] or report["validation"]
    print(f"wrote {args.out}: {'test' if report['test'] else 'validation'} MPJPE {held['mpjpe_m'] * 100:.1f} cm, "
          f"MAE {held['mae_m'] * 100:.1f} cm over {held['frames']} frames ({report['epochs_run']} epochs)")
    if report.get("compaction"):
        from radarpose_ros.training.compact import CompactionReport

        print(f"compacted at export: {CompactionReport(**report['compaction']).summary()}")
    if "cross_validation" in report:
        cv = report["cross_validation"]
        print(f"{len(cv['folds'])}-fold cross-validation: MPJPE {cv['mpjpe_m_mean'] * 100:.1f} "
              f"+- {cv['mpjpe_m_std'] * 100:.1f} cm")
    return 0


def _ensemble(args: argparse.Namespace) -> int:
    try:
        import onnx

        from radarpose_ros.training.ensemble import combine
    except ImportError as error:
        raise CliError(f"needs onnx (pip install onnx): {error}") from None
    members = []
    for path in args.models:
        try:
            members.append(onnx.load(path))
        except Exception as error:  # onnx raises OSError, DecodeError and its own types
            raise CliError(f"{path}: not a loadable ONNX model ({error})")
    try:
        mirror = False if args.mirror is None else (args.mirror or True)
        combined = combine(members, mirror=mirror, description=args.description, smoothing=args.smoothing)
    except ValueError as error:
        raise CliError(str(error)) from None
    try:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        onnx.save(combined, args.out)
    except OSError as error:
        raise CliError(f"cannot write {args.out}: {error}")
    print(f"wrote {args.out}: {combined.doc_string.split(': ', 1)[1]}")
    return 0


def _record(args: argparse.Namespace) -> int:
    import time

    from radarpose_ros.offline.bags import BagError
    from radarpose_ros.ros.record_replay import Recorder
    from radarpose_ros.ros.spin import run_nodes

    deadline = time.monotonic() + args.duration if args.duration else None
    holder: list = []

    def make():
        try:
            holder.append(Recorder(args.out, args.topics, storage=args.storage,
                                   split_bytes=int(args.split_size_mb * 1e6), split_duration_s=args.split_duration))
        except BagError as error:
            from radarpose_ros.ros.spin import NodeStartError

            raise NodeStartError(str(error)) from None
        return holder[0]

    _check_dataset_path(args.dataset)
    if args.dataset and not {Topic.POINTS, Topic.TRUTH} <= set(args.topics):
        raise CliError("--dataset needs /radar/points and /ground_truth/skeleton among the topics")
    code = run_nodes([make], stop_when=(lambda: time.monotonic() > deadline) if deadline else None)
    if holder:
        counts = ", ".join(f"{topic} {n}" for topic, n in holder[0].counts.items()) or "nothing"
        bags = holder[0].bags
        print(f"recorded to {args.out}: {counts}" + (f" ({len(bags)} bags: {', '.join(map(str, bags))})"
                                                       if len(bags) > 1 else ""))
        if holder[0].failure:
            print(f"radarpose record: {holder[0].failure}; {holder[0].dropped} messages were not "
                  "recorded", file=sys.stderr)
            return 1
    if code == 0 and args.dataset:
        from radarpose_ros.offline.dataset import Dataset, dataset_from_bag

        data = _run_reporting("record", lambda: Dataset.concatenate([
            dataset_from_bag(bag, _feature_spec(args), max_slop_s=args.max_slop) for bag in holder[0].bags]),
            (BagError, ValueError))
        written = data.save(args.dataset)
        print(f"paired {len(data)} clouds with ground truth within {args.max_slop} s: {written}")
    return code


def _replay(args: argparse.Namespace) -> int:
    from radarpose_ros.offline.bags import BagError, bag_topics
    from radarpose_ros.ros.record_replay import Replayer
    from radarpose_ros.ros.spin import run_nodes

    bad_remap = [item for item in args.remap or [] if ":=" not in item or item.startswith(":=") or item.endswith(":=")]
    if bad_remap:
        raise CliError(f"--remap takes FROM:=TO, got '{bad_remap[0]}'")
    remap = dict(item.split(":=", 1) for item in args.remap or [])
    topics = _run_reporting("replay", lambda: bag_topics(args.bag), (BagError,))
    missing = sorted(set(args.topics or ()) - set(topics))
    if missing:
        raise CliError(f"{args.bag} has no topic {', '.join(missing)}; it has {', '.join(sorted(topics))}")
    chosen = args.topics or list(topics)
    if not sum(int(topics[t]["count"]) for t in chosen):
        raise CliError(f"{args.bag} has no messages on {', '.join(chosen)}: nothing to replay")
    holder: list = []

    def make():
        holder.append(Replayer(args.bag, args.topics, rate=args.rate, loop=args.loop, remap=remap))
        return holder[0]

    code = run_nodes([make], stop_when=lambda: bool(holder) and holder[0].finished.is_set())
    if holder:
        print(f"replayed {holder[0].published} messages from {args.bag}")
        if holder[0].error:
            print(f"radarpose replay: {holder[0].error}", file=sys.stderr)
            return 1
    return code


def _add_bag_output_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, help="output bag folder (must not exist)")
    parser.add_argument("--frame-id", default="radar_link", help="frame_id of the messages")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="rosbag2 storage")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="radarpose",
        description="Human pose estimation from TI AWR1843 mmWave radar on ROS 2 Jazzy.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    inspect = commands.add_parser("inspect", help="a .cfg's derived radar parameters, or a bag's topics",
                                  description="For a TI mmWave SDK .cfg: its derived quantities (range and "
                                              "velocity resolution, timing, LVDS bytes per frame, virtual "
                                              "array). For a bag: its topics, types, counts and rates.")
    inspect.add_argument("file", help="a .cfg file or a bag (folder, .mcap or .db3)")
    inspect.add_argument("--json", action="store_true", help="print JSON instead of a table")
    inspect.set_defaults(func=_inspect)

    fake = commands.add_parser("fake-dca", help="run a fake DCA1000EVM on UDP (commands and data stream)",
                               description="Answer the DCA1000 command protocol and stream raw ADC frames as "
                                           "data packets, with injectable loss, duplication and reordering.")
    fake.add_argument("--cfg", help="radar .cfg of the streamed frames (default config/awr1843_pose.cfg)")
    fake.add_argument("--source", choices=("pattern", "bin", "simulate"), default="pattern",
                      help="frames: a point-target test pattern, an adc_data.bin file (--bin), or a simulated "
                           "session of people (looped; see --subjects, --poses, --scene-seed)")
    fake.add_argument("--bin", help="adc_data.bin to replay in a loop (with --source bin)")
    fake.add_argument("--range", type=float, default=2.0, help="test-pattern target range, m")
    fake.add_argument("--noise", type=float, default=10.0, help="test-pattern noise, ADC counts")
    fake.add_argument("--host-ip", default="127.0.0.1", help="where the data goes (the ingest node's host_ip)")
    fake.add_argument("--data-port", type=int, default=4098)
    fake.add_argument("--bind-ip", default="127.0.0.2", help="the fake card's own address (the node's dca_ip)")
    fake.add_argument("--config-port", type=int, default=4096)
    fake.add_argument("--frame-rate", type=float, default=0.0, help="frames/s (default: the .cfg's)")
    fake.add_argument("--spread", choices=("active", "burst"), default="active",
                      help="send each frame's packets spread over the .cfg's active frame time, as the real card "
                           "streams while the radar chirps (default), or in one burst")
    fake.add_argument("--frames", type=int, default=None, help="stop after this many frames")
    fake.add_argument("--duration", type=float, default=0.0, help="stop after this many seconds (0 = never)")
    fake.add_argument("--autostart", action="store_true", help="stream without waiting for RECORD_START")
    fake.add_argument("--loss", type=float, default=0.0, help="packet loss probability")
    fake.add_argument("--burst-probability", type=float, default=0.0, help="probability a loss burst starts")
    fake.add_argument("--burst-packets", type=int, default=20, help="packets lost per burst")
    fake.add_argument("--duplicate", type=float, default=0.0, help="packet duplication probability")
    fake.add_argument("--reorder", type=int, default=0, help="displace packets by up to this many positions")
    fake.add_argument("--pause-at", type=int, default=None, help="pause before this frame ...")
    fake.add_argument("--pause-s", type=float, default=0.0, help="... for this many seconds")
    fake.add_argument("--restart-at", type=int, default=None, help="restart the stream at this frame")
    fake.add_argument("--seed", type=int, default=0, help="seed of the impairments")
    fake.add_argument("--scene-seed", type=int, default=0, help="seed of the simulated scene (--source simulate)")
    fake.add_argument("--prerender", action="store_true",
                      help="simulate the whole session before streaming (memory: 0.25 MB per frame), so that the "
                           "simulation takes no CPU while the graph runs (benchmarks)")
    _add_scene_arguments(fake, duration_help="length of the simulated session before it loops, s",
                         duration_flag="--scene-duration")
    fake.add_argument("--ledger", help="write the packets really sent to this JSON file at exit")
    fake.add_argument("--print-commands", action="store_true", help="list the commands received at exit")
    fake.set_defaults(func=_fake_dca)

    imp = commands.add_parser("import-bin", help="adc_data.bin (DCA1000 / mmWave Studio) -> bag of RadarFrame",
                              description="Turn a raw adc_data.bin capture and its .cfg into a rosbag2 of "
                                          "radarpose_msgs/RadarFrame on /radar/adc.")
    imp.add_argument("--bin", required=True, help="the adc_data.bin file")
    imp.add_argument("--cfg", required=True, help="the .cfg the radar ran during the capture")
    _add_bag_output_arguments(imp)
    imp.set_defaults(func=_import_bin)

    h5 = commands.add_parser("import-hdf5", help="the study's HDF5 capture -> bag of RadarFrame (needs h5py)",
                             description="Turn an HDF5 capture in the study's layout (/Sensors/TI_Radar/...) "
                                         "into a rosbag2 of radarpose_msgs/RadarFrame on /radar/adc.")
    h5.add_argument("--h5", required=True, help="the HDF5 file")
    h5.add_argument("--tx-order", help="TX of each chirp slot, e.g. 1,2,3 (default from the channel count)")
    _add_bag_output_arguments(h5)
    h5.set_defaults(func=_import_hdf5)

    mars = commands.add_parser("import-mars", help="MARS CSV (radar points + Kinect skeletons) -> bag",
                               description="Turn MARS recordings into a rosbag2 of PointCloud2 on /radar/points "
                                           "and Skeleton (13 joints, radar_link) on /ground_truth/skeleton.")
    mars.add_argument("--radar", action="append", required=True, help="subjectN_radar_*.csv (repeatable)")
    mars.add_argument("--kinect", action="append", required=True, help="the matching subjectN_kinect_*.csv")
    _add_bag_output_arguments(mars)
    mars.set_defaults(func=_import_mars)

    sim = commands.add_parser("simulate", help="simulate people in front of the radar -> bag of raw frames + truth",
                              description="Simulate an AWR1843 + DCA1000 session of people holding and changing "
                                          "poses in a furnished room (FMCW physics, see docs/simulator.md) and "
                                          "write RadarFrame on /radar/adc and the true 13-joint Skeleton with its "
                                          "pose label on /ground_truth/skeleton.")
    sim.add_argument("--cfg", help="radar .cfg (default config/awr1843_pose.cfg)")
    sim.add_argument("--seed", type=int, default=0, help="seed of the whole session (people, room, noise)")
    _add_scene_arguments(sim, duration_help="seconds to simulate (default 20)")
    sim.add_argument("--no-progress", action="store_true")
    sim.add_argument("--out", help="output bag folder (must not exist)")
    sim.add_argument("--frame-id", default="radar_link", help="frame_id of the messages")
    sim.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="rosbag2 storage")
    sim.add_argument("--dataset", help="also (or instead) run the default DSP chain on the frames and write a "
                                       "training dataset (.npz) pairing each cloud with its exact ground truth")
    _add_feature_arguments(sim, "of --dataset")
    sim.add_argument("--group", type=int, default=0, help="group (subject) number of the --dataset samples")
    sim.set_defaults(func=_simulate)

    tr = commands.add_parser("train", help="train the skeleton CNN to an ONNX model (needs PyTorch)",
                             description="Train the study's CNN on bags (clouds + ground-truth skeletons) or "
                                         "datasets (.npz), export ONNX with metadata and a training report.")
    tr.add_argument("--bag", action="append", help="a bag with /radar/points and /ground_truth/skeleton; each is "
                                                   "one group (recording)")
    tr.add_argument("--dataset", action="append", help="a dataset .npz (radarpose_ros.offline.dataset)")
    tr.add_argument("--out", required=True, help="the .onnx to write (report: <out>_report.json, plots)")
    tr.add_argument("--epochs", type=int, default=150)
    tr.add_argument("--test-group", type=int, action="append", help="hold this group out as the test set")
    tr.add_argument("--test-fraction", type=float, default=0.0,
                    help="also hold out the last fraction in time of every recording (or stretch) as test")
    tr.add_argument("--stretch-gap", type=float, default=0.0, metavar="SECONDS",
                    help="a recording whose stamps jump by more than this is separate stretches (MARS: its "
                         "movements); the held-out fractions then come from the end of every stretch")
    _add_feature_arguments(tr, "made from --bag clouds")
    tr.add_argument("--max-slop", type=float, default=0.05, help="cloud-to-skeleton pairing tolerance, s")
    tr.add_argument("--save-dataset", help="also write the paired dataset as .npz")
    tr.add_argument("--folds", type=int, default=0, help="also run k-fold cross-validation (by group or time)")
    tr.add_argument("--window", type=int, default=1, help="superimpose this many consecutive clouds per sample")
    tr.add_argument("--augment-shift", type=float, default=0.0, help="random translation of samples, up to m")
    tr.add_argument("--time-limit", type=float, default=0.0,
                    help="minutes: stop after the epoch that passes this (the best epoch is exported)")
    tr.add_argument("--lr-schedule", default="plateau", choices=LR_SCHEDULES,
                    help="plateau: the study's (halve the rate when validation stops improving); cosine: anneal "
                         "it to 2 %% over --epochs or --time-limit, whichever ends first")
    tr.add_argument("--augment-mirror", action="store_true",
                    help="views: mirror half of every batch left-right (front view, joints y -> -y, left <-> right)")
    tr.add_argument("--centre", default="", choices=("", "xy", "xyz"),
                    help="these coordinates and the joints relative to each sample's mean point (the model stores "
                         "it and inference adds it back): xy keeps heights absolute")
    tr.add_argument("--description", default="", help="stored in the model's metadata")
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--no-progress", action="store_true")
    tr.set_defaults(func=_train)

    ens = commands.add_parser("ensemble", help="average trained models (and their mirror images) in one ONNX model",
                              description="Combine models of `radarpose train` that share their input (features, "
                                          "normalisation) into one ONNX model whose output is the mean of the "
                                          "members' predictions, with --mirror also on the mirrored views "
                                          "(test-time augmentation). pose_inference and evaluate run it as any "
                                          "model.")
    ens.add_argument("models", nargs="+", help="member models (.onnx of radarpose train)")
    ens.add_argument("--out", required=True, help="the combined .onnx to write")
    ens.add_argument("--mirror", nargs="*", type=int, metavar="K",
                     help="views models: also average the predictions on the mirrored views, of every member, "
                          "or of members K ... only (0 is the first)")
    ens.add_argument("--description", default="", help="stored in the model's metadata")
    ens.add_argument("--smoothing", type=float, default=0.0,
                     help="the weight of the newest skeleton in the average over the stream that the model "
                          "recommends to pose_inference and evaluate (1: none; default: the members')")
    ens.set_defaults(func=_ensemble)

    ev = commands.add_parser("evaluate", help="run the pipeline over a bag against its ground truth",
                             description="Deterministic offline evaluation without DDS: from raw frames "
                                         "(/radar/adc) or point clouds (/radar/points) to skeletons, against "
                                         "/ground_truth/skeleton: MPJPE, MAE, PJE per joint and per pose label.")
    ev.add_argument("bag", help="the bag to evaluate")
    ev.add_argument("--model", help="skeleton model (default: the shipped config/models/pose_sim.onnx)")
    ev.add_argument("--json", help="write the report here (+ .md and .png beside it)")
    ev.add_argument("--workers", type=int, default=0,
                    help="processes for raw frames (0: one per core up to 4, for bags of 300 frames or more); "
                         "the results do not depend on it")
    ev.add_argument("--smoothing", type=float, default=0.0,
                    help="weight of the newest skeleton in the average over the stream, as pose_inference's "
                         "parameter (1: none; default 0: the model's own)")
    ev.add_argument("--no-height-adaptation", action="store_true",
                    help="score the skeletons without the model's height adaptation (core.pose.height), as "
                         "pose_inference with height_adaptation:=false")
    ev.add_argument("--people", choices=("auto", "yes", "no"), default="auto",
                    help="score several people (the nodes' person stage: found, missed and false people, identity "
                         "switches, MPJPE of those found); auto: when the ground truth has several in a frame")
    _add_pipeline_arguments(ev)
    ev.add_argument("--no-progress", action="store_true")
    ev.set_defaults(func=_evaluate)

    proc = commands.add_parser("process", help="run the pipeline over a bag's raw frames into a new bag",
                               description="Every RadarFrame of /radar/adc through the nodes' stages (the same "
                                           "parameter file as `radarpose run --params`) without DDS; the new bag "
                                           "holds /radar/points and /radar/skeleton (and /radar/detections), for "
                                           "recordings without ground truth.")
    proc.add_argument("bag", help="a bag with /radar/adc")
    proc.add_argument("--out", required=True, help="output bag folder (must not exist)")
    proc.add_argument("--model", help="skeleton model (default: the shipped config/models/pose_sim.onnx)")
    proc.add_argument("--detections", action="store_true", help="also write /radar/detections (large)")
    proc.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    _add_pipeline_arguments(proc)
    proc.add_argument("--no-progress", action="store_true")
    proc.set_defaults(func=_process)

    fix = commands.add_parser("repair", help="recover the messages of a recording cut short into a new bag",
                              description="Read an MCAP bag (or .mcap file) whose recorder died (kill -9, a power "
                                          "cut, a full disk: no index, no metadata.yaml) record by record, and "
                                          "write every message up to the first damaged record into a new, "
                                          "complete bag.")
    fix.add_argument("bag", help="the damaged bag folder or .mcap file")
    fix.add_argument("--out", help="the new bag (default: BAG_repaired)")
    fix.set_defaults(func=_repair)

    cal = commands.add_parser("calibrate", help="a board's channel calibration from a bag of a corner reflector",
                              description="From raw frames (/radar/adc) of a corner reflector on boresight at a "
                                          "known range: each virtual channel's complex correction and the range "
                                          "bias, written as a file for range_doppler's calibration parameter, and "
                                          "as TI's compRangeBiasAndRxChanPhase line (docs/calibration.md).")
    cal.add_argument("bag", help="a recording of /radar/adc with the reflector in front of the radar")
    cal.add_argument("--reflector-range", type=float, required=True,
                     help="the reflector's true distance from the radar, m (measure it)")
    cal.add_argument("--search", type=float, default=0.3,
                     help="look for the reflector within this of --reflector-range, m (default 0.3)")
    cal.add_argument("--out", default="calibration.yaml", help="the file to write (default ./calibration.yaml)")
    cal.add_argument("--topic", default=Topic.ADC, help="the raw-frame topic (default /radar/adc)")
    cal.add_argument("--frames", type=int, default=300, help="whole frames to average (default 300)")
    cal.set_defaults(func=_calibrate)

    rec = commands.add_parser("record", help="record topics to rosbag2 (MCAP) as raw CDR",
                              description="Subscribe to topics (best effort, raw CDR, no deserialisation) and "
                                          "write them to a rosbag2 with MCAP storage (or sqlite3).")
    rec.add_argument("topics", nargs="+", help="topics to record")
    rec.add_argument("--out", required=True, help="output bag folder (must not exist)")
    rec.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    rec.add_argument("--duration", type=_seconds, default=0.0, help="stop after this many seconds (0: at Ctrl-C)")
    rec.add_argument("--split-size", dest="split_size_mb", type=float, default=0.0,
                     help="start a new bag (OUT_1, OUT_2, ...) when this many MB are written (0 = never)")
    rec.add_argument("--split-duration", type=float, default=0.0,
                     help="start a new bag after this many seconds (0 = never)")
    rec.add_argument("--dataset", help="afterwards, pair every /radar/points cloud with the /ground_truth/skeleton "
                                       "nearest in time and write a training dataset (.npz) too")
    _add_feature_arguments(rec, "of --dataset")
    rec.add_argument("--max-slop", type=float, default=0.05, help="pairing tolerance of --dataset, s")
    rec.set_defaults(func=_record)

    rep = commands.add_parser("replay", help="publish a bag's topics with their original timing",
                              description="Publish a bag's messages as raw CDR with their original timing.")
    rep.add_argument("bag")
    rep.add_argument("--rate", type=_positive, default=1.0, help="time factor (2 = twice as fast)")
    rep.add_argument("--loop", action="store_true")
    rep.add_argument("--topics", nargs="+", help="only these topics")
    rep.add_argument("--remap", nargs="+", help="FROM:=TO topic renames")
    rep.set_defaults(func=_replay)

    run = commands.add_parser("run", help="the live graph with a real AWR1843 + DCA1000",
                              description="Start dca1000_ingest, range_doppler, mvdr_pointcloud, pose_inference "
                                          "and adc_monitor, one process each, with one ROS parameter file "
                                          "holding every node's section (default config/awr1843_live.yaml).")
    run.add_argument("--params", help="ROS parameter file with a section per node")
    run.add_argument("--uart-port", help="the radar's CLI port (overrides the file), e.g. /dev/ttyACM0")
    run.add_argument("--restart", action="store_true", help="restart a node that fails instead of stopping all")
    run.add_argument("--duration", type=_seconds, default=0.0, help="stop after this many seconds (0 = at Ctrl-C)")
    _add_cpu_arguments(run)
    run.set_defaults(func=_run)

    demo = commands.add_parser("demo", help="run the live demo graph (no radar needed)",
                               description="Start the demo node graph, one process per node over DDS, and "
                                           "print what it sees; stops after --duration or on Ctrl-C.")
    demo.add_argument("--duration", type=_seconds, default=10.0, help="seconds to run (default 10; 0 = until Ctrl-C)")
    demo.add_argument("--out-dir", default="demo_output",
                      help="where the demo writes its MCAP recording and PNG snapshot (default ./demo_output)")
    demo.add_argument("--no-output", action="store_true", help="record nothing, write no snapshot")
    demo.add_argument("--record-raw", action="store_true", help="also record /radar/adc (7.6 MB/s)")
    demo.add_argument("--subjects", type=int, default=1,
                      help="people in the simulated room (1-3; with more than one: one tracked skeleton each on "
                           "/radar/skeletons, recorded and scored)")
    _add_cpu_arguments(demo)
    demo.set_defaults(func=_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except RadarposeError as error:  # CliError, and any input error a command did not report itself
        print(f"radarpose {args.command}: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C outside a command's own handling (while starting, say): no traceback
        print("radarpose: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
