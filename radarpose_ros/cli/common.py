"""What the command groups share: the one CliError, argument types and the options several take."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from radarpose_ros.core.errors import RadarposeError


def check_dataset_path(path: str | None) -> None:
    """A --dataset / --save-dataset that cannot be written is one error before any work is done."""
    if path:
        from radarpose_ros.offline.dataset import dataset_path

        try:
            dataset_path(path)
        except ValueError as error:
            raise CliError(str(error)) from None


def _finite_number(text: str, low_ok, not_a_number: str, out_of_range: str) -> float:
    """An argparse value: a finite float for which ``low_ok(value)``, else the messages given."""
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(not_a_number.format(text=text)) from None
    if not (math.isfinite(value) and low_ok(value)):
        raise argparse.ArgumentTypeError(out_of_range.format(text=text))
    return value


def seconds(text: str) -> float:
    """argparse type: a finite duration in seconds, 0 or more."""
    return _finite_number(text, lambda v: v >= 0, "'{text}' is not a number of seconds",
                          "{text} is not a duration: give 0 or more seconds (0 = until Ctrl-C)")


def non_negative(text: str) -> float:
    """argparse type: a finite number, 0 or more."""
    return _finite_number(text, lambda v: v >= 0, "'{text}' is not a number", "{text} must be a finite number, 0 or more")


def positive(text: str) -> float:
    """argparse type: a finite number above 0."""
    return _finite_number(text, lambda v: v > 0, "'{text}' is not a number", "{text} must be a finite number above 0")


class CliError(RadarposeError):
    """A user's mistake or an input that cannot be used: ``main`` prints it as one line
    (``radarpose <command>: <message>``) and exits 2."""


def run_reporting(command: str, call, errors: tuple[type[Exception], ...]):
    """``call()``, with an expected error turned into a CliError (one line, exit 2)."""
    try:
        return call()
    except errors as error:
        raise CliError(str(error)) from None


def writable_folder(path: str, option: str) -> None:
    """Make the folder ``path`` (an output option's) or say in one line why it cannot be written to."""
    import tempfile

    folder = Path(path)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except FileExistsError:
        raise CliError(f"{option} {path}: a file, not a folder") from None
    except OSError as error:
        raise CliError(f"{option} {path}: cannot write there ({error.strerror})") from None


def output_parent(path: str, option: str) -> None:
    """The folder an output ``path`` goes into is made, or one line says why it cannot be written to."""
    writable_folder(str(Path(path).expanduser().parent), option)


def note(message: str) -> None:
    print(f"note: {message}", file=sys.stderr)


def add_pipeline_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--params", help="ROS parameter file with a section per node (as `radarpose run --params`; "
                                         "default: the nodes' defaults, config/*.yaml): the pipeline's parameters")
    parser.add_argument("--mount-height", type=float, default=None,
                        help="the radar's height above the floor, m (default: the parameter file's, else 1.0)")
    parser.add_argument("--mount-pitch", type=float, default=None,
                        help="the radar's pitch, deg, positive up (default: the parameter file's, else 0)")
    parser.add_argument("--calibration", default=None,
                        help="the board's channel calibration (a `radarpose calibrate` file or a TI .cfg; default: "
                             "the parameter file's range_doppler calibration, else none)")


def pipeline_params(args: argparse.Namespace):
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


def add_cpu_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--pipeline-cpus", metavar="LIST",
                        help="run dca1000_ingest, range_doppler, mvdr_pointcloud and pose_inference on these CPUs "
                             "(1, 0,2 or 2-3), e.g. away from other robot software (docs/benchmarks.md)")
    parser.add_argument("--other-cpus", metavar="LIST", help="run the graph's other processes on these CPUs")


def poses(text: str) -> tuple[str, ...]:
    from radarpose_ros.core.sim.body import POSE_NAMES

    poses = tuple(p.strip() for p in text.split(",") if p.strip())
    unknown = [p for p in poses if p not in POSE_NAMES]
    if unknown or not poses:
        raise argparse.ArgumentTypeError(f"unknown pose(s) {unknown or text!r}; known: {','.join(sorted(POSE_NAMES))}")
    return poses


def add_scene_arguments(parser: argparse.ArgumentParser, duration_help: str, duration_flag: str = "--duration") -> None:
    from radarpose_ros.core.sim.body import STUDY_POSES
    from radarpose_ros.core.sim.motion import MAX_TURN_DEG, MAX_VARY_DEG

    parser.add_argument(duration_flag, dest="scene_duration", type=float, default=20.0, help=duration_help)
    parser.add_argument("--subjects", type=int, default=1, help="people in the scene (0 = an empty room)")
    parser.add_argument("--poses", type=poses, default=STUDY_POSES,
                        help=f"poses to cycle through (default the study's: {','.join(STUDY_POSES)})")
    parser.add_argument("--multipath", action=argparse.BooleanOptionalAction, default=None,
                        help="first-order floor-bounce multipath (default: on with --randomise, else off)")
    parser.add_argument("--no-room", action="store_true", help="no walls, floor or furniture (free space)")
    parser.add_argument("--motion", action="append", default=[], metavar="CLIP",
                        help="a motion-capture clip (.npz in the format of ../shared/data/mocap), a folder of "
                             "them, or procedural:bend|crouch|turn|mixed|spin (bending, crouching, turning, a "
                             "dancer's turns; made for the session): person k follows clip k (repeatable; replaces --poses)")
    parser.add_argument("--motion-rate", type=float, default=1.0,
                        help="with --motion: play every clip this many times as fast (0.25-4; the same postures, "
                             "other speeds)")
    parser.add_argument("--motion-arms", action="append", default=[], metavar="CLIP",
                        help="with --motion: person k moves its arms (relative to its torso) as this clip k does, "
                             "its trunk, head and legs as its own clip (repeatable; clips as --motion)")
    parser.add_argument("--motion-vary", type=float, default=0.0, metavar="DEG",
                        help=f"with --motion: bend, lean and twist the trunk and turn the arms by smooth random "
                             f"amounts up to this (0-{MAX_VARY_DEG:g} deg; legs as captured): new motion from a clip")
    parser.add_argument("--motion-turn", type=float, default=0.0, metavar="DEG",
                        help=f"with --motion: turn the body and its path by smooth random amounts up to this either "
                             f"way (0-{MAX_TURN_DEG:g} deg)")
    parser.add_argument("--stand-y", type=float, default=0.0, metavar="M",
                        help="one person holding --poses stands this far to the side, m (radar_link y, positive to "
                             "the radar's left; default 0: on boresight)")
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
                             "clothing from the seed (core.sim.scene.randomised_spec; with --subjects, people side by "
                             "side): training data")


MAX_SCENE_DURATION_S = 3600.0


def scene_spec(args: argparse.Namespace, seed: int):
    import dataclasses
    import math

    from radarpose_ros.core.radar.mounting import Mounting
    from radarpose_ros.core.sim.clips import load_clips
    from radarpose_ros.core.sim.motion import MAX_MOTION_RATE, MAX_TURN_DEG, MAX_VARY_DEG, MIN_MOTION_RATE
    from radarpose_ros.core.sim.scene import MAX_STAND_Y_M, MAX_SUBJECTS, Room, SceneSpec, randomised_spec

    if not 0 <= args.subjects <= MAX_SUBJECTS:
        raise ValueError(f"--subjects must be 0 to {MAX_SUBJECTS}")
    if not (math.isfinite(args.scene_duration) and 0 < args.scene_duration <= MAX_SCENE_DURATION_S):
        raise ValueError(f"the session duration must be more than 0 and at most {MAX_SCENE_DURATION_S:g} s")
    for name in ("channel_phase_deg", "channel_gain_db"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"--{name.replace('_', '-')} must be 0 or more")
    motions = tuple(args.motion)
    load_clips(motions, 1.0)  # a bad clip is one error before anything is simulated
    if args.crossing and not motions:
        raise ValueError("--crossing needs --motion clips for the people to walk")
    if (args.motion_arms or args.motion_rate != 1.0 or args.motion_vary or args.motion_turn) and not motions:
        raise ValueError("--motion-rate, --motion-arms, --motion-vary and --motion-turn change --motion clips: "
                         "give --motion")
    if not (math.isfinite(args.motion_vary) and 0 <= args.motion_vary <= MAX_VARY_DEG):
        raise ValueError(f"--motion-vary must be 0 to {MAX_VARY_DEG:g} deg")
    if not (math.isfinite(args.motion_turn) and 0 <= args.motion_turn <= MAX_TURN_DEG):
        raise ValueError(f"--motion-turn must be 0 to {MAX_TURN_DEG:g} deg")
    if not (math.isfinite(args.motion_rate) and MIN_MOTION_RATE <= args.motion_rate <= MAX_MOTION_RATE):
        raise ValueError(f"--motion-rate must be {MIN_MOTION_RATE:g} to {MAX_MOTION_RATE:g}")
    load_clips(tuple(args.motion_arms), 1.0)
    if args.randomise:
        if args.subjects < 1 or args.no_room:
            raise ValueError("--randomise simulates people in a room: at least one of --subjects, no --no-room")
        spec = randomised_spec(seed, args.scene_duration, motions, args.poses, args.subjects)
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
    if args.motion_rate != 1.0:
        changes["motion_rate"] = float(args.motion_rate)
    if args.motion_arms:
        changes["motion_arms"] = tuple(args.motion_arms)
    if args.motion_vary:
        changes["motion_vary_deg"] = float(args.motion_vary)
    if args.motion_turn:
        changes["motion_turn_deg"] = float(args.motion_turn)
    if args.stand_y:
        if not (math.isfinite(args.stand_y) and abs(args.stand_y) <= MAX_STAND_Y_M):
            raise ValueError(f"--stand-y must be -{MAX_STAND_Y_M:g} to {MAX_STAND_Y_M:g} m")
        if args.subjects != 1 or motions:
            raise ValueError("--stand-y places one person holding --poses: not with --subjects or --motion")
        changes["stand_y_m"] = float(args.stand_y)
    if args.reflector_range:
        if not (math.isfinite(args.reflector_range) and 0.3 <= args.reflector_range <= 20.0):
            raise ValueError("--reflector-range must be 0.3 to 20 m")
        changes["reflector_range_m"] = args.reflector_range
    spec = dataclasses.replace(spec, **changes)
    Mounting(spec.mounting.height_m, spec.mounting.pitch_deg)  # out of range: one error here
    return spec


def add_feature_arguments(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument("--features", choices=("points", "views"), default="points",
                        help=f"CNN input {what}: the study's map of the strongest points, or front and side "
                             "views of the whole cloud (docs/models.md)")
    parser.add_argument("--channels", default="",
                        help="feature channels (points: x,y,z,intensity[,velocity], the default without velocity; "
                             "views: count,intensity,velocity, the default; recent,age: where the points of the newest "
                             "frames are; hidden: the coordinate each view projects out (depth in the front view, lateral "
                             "offset in the side view); and range: the centre's distance from the radar, which training adds to "
                             "stored views datasets; training takes the named stored channels of its datasets)")
    parser.add_argument("--points", type=int, default=64, help="points maps: strongest points per sample (a "
                                                                "square: 64 = the study's 8 x 8, 256 = 16 x 16)")


def feature_spec(args: argparse.Namespace):
    """The FeatureSpec of --features/--channels/--points (ValueError when they do not fit)."""
    from radarpose_ros.core.pose.features import VIEW_CHANNELS, FeatureSpec

    channels = tuple(c.strip() for c in args.channels.split(",") if c.strip())
    if args.features == "views":
        return FeatureSpec.views(channels or VIEW_CHANNELS)
    side = int(round(args.points ** 0.5))
    return FeatureSpec(points=args.points, side=side, channels=channels or FeatureSpec.channels)


def stored_channels(args: argparse.Namespace, spec, kind: str, stored: tuple[str, ...]) -> tuple[str, ...]:
    """The stored channels of the datasets that ``--channels`` asks for, in its order (all of them without
    --channels): training can leave stored channels out (e.g. views' ``recent`` and ``age``, to measure what
    they bring on the same data). ValueError for a channel neither stored nor derivable."""
    from radarpose_ros.core.pose.features import VIEW_DERIVED, stored_and_derived

    if not args.channels:
        return stored
    layout = stored_and_derived(spec.channels, stored)
    if kind != spec.kind or layout is None:
        raise ValueError(f"--channels {','.join(spec.channels)} does not fit the datasets' {kind} channels "
                         f"{','.join(stored)}: give stored ones, then any derived from the origin "
                         f"({', '.join(VIEW_DERIVED)})")
    return layout[0]


def derived_channels(args: argparse.Namespace, spec, dataset) -> tuple[str, ...]:
    """The channels ``--channels`` asks for beyond the dataset's own (its parts selected by
    ``stored_channels``, which checked the rest): those derived from each sample's origin (views' ``range``),
    which training builds per batch."""
    if not args.channels or not args.dataset:
        return ()
    return tuple(spec.channels)[len(dataset.channels):]


def add_bag_output_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, help="output bag folder (must not exist)")
    parser.add_argument("--frame-id", default="radar_link", help="frame_id of the messages")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="rosbag2 storage")


