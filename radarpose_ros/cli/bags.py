"""Commands on bags and captures: inspect, record, replay, repair, import-bin, import-hdf5, import-mars."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from radarpose_ros.cli.common import (
    CliError,
    add_bag_output_arguments,
    add_feature_arguments,
    check_dataset_path,
    feature_spec,
    non_negative,
    note,
    output_parent,
    positive,
    run_reporting,
    seconds,
)
from radarpose_ros.core.radar.config import ConfigError, format_summary, load_cfg
from radarpose_ros.topics import Topic


def _inspect(args: argparse.Namespace) -> int:

    if Path(args.file).is_dir() or args.file.endswith((".mcap", ".db3")):
        from radarpose_ros.offline.bags import BagError, bag_pauses, bag_topics

        topics = run_reporting("inspect", lambda: bag_topics(args.file), (BagError,))
        pauses = run_reporting("inspect", lambda: bag_pauses(args.file, PAUSE_S), (BagError,))
        if args.json:
            print(json.dumps({**topics, "_pauses": pauses} if pauses["pauses"] else topics, indent=2))
            return 0
        for topic, entry in sorted(topics.items()):
            print(f"{topic:<28} {entry['type']:<36} {entry['count']:>7} messages {entry['rate_hz']:8.2f} Hz")
        if pauses["pauses"]:
            longest = max(length for _, length in pauses["pauses"])
            print(f"{len(pauses['pauses'])} pauses longer than {PAUSE_S:g} s (the longest {longest:.1f} s; `replay` "
                  f"shortens them, --max-gap); {pauses['active_s']:.1f} s of messages, at:")
            for topic, rate in sorted(pauses["rate_hz"].items()):
                print(f"{topic:<28} {rate:8.2f} Hz between the pauses")
        return 0
    # What the parser notices (unknown commands, a .cfg that streams no LVDS data) is said, not logged away.
    config = run_reporting("inspect", lambda: load_cfg(args.file, log=note), (ConfigError,))
    print(json.dumps(config.summary(), indent=2) if args.json else format_summary(config))
    return 0


def _repair(args: argparse.Namespace) -> int:

    from radarpose_ros.offline.bags import BagError
    from radarpose_ros.offline.repair import repair_bag

    out = args.out or str(Path(args.bag.rstrip("/")).with_name(Path(args.bag.rstrip("/")).name + "_repaired"))
    output_parent(out, "--out")
    report = run_reporting("repair", lambda: repair_bag(args.bag, out), (BagError,))
    for cut in report.cut:
        print(f"cut short: {cut}")
    for topic, type_name in sorted(report.unknown_types.items()):
        print(f"left out {topic}: its type {type_name} is not one this installation knows")
    per_topic = ", ".join(f"{topic} {count}" for topic, count in sorted(report.messages.items()))
    print(f"wrote {report.total} messages ({per_topic or 'none'}) to {out}")
    return 0 if report.total else 1


def _record(args: argparse.Namespace) -> int:
    output_parent(args.out, "--out")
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

    check_dataset_path(args.dataset)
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

        data = run_reporting("record", lambda: Dataset.concatenate([
            dataset_from_bag(bag, feature_spec(args), max_slop_s=args.max_slop) for bag in holder[0].bags]),
            (BagError, ValueError))
        written = data.save(args.dataset)
        print(f"paired {len(data)} clouds with ground truth within {args.max_slop} s: {written}")
    return code


PAUSE_S = 5.0  # inspect lists pauses longer than this (replay's default --max-gap)


def _replay(args: argparse.Namespace) -> int:
    from radarpose_ros.offline.bags import BagError, bag_topics
    from radarpose_ros.ros.record_replay import Replayer
    from radarpose_ros.ros.spin import run_nodes

    bad_remap = [item for item in args.remap or [] if ":=" not in item or item.startswith(":=") or item.endswith(":=")]
    if bad_remap:
        raise CliError(f"--remap takes FROM:=TO, got '{bad_remap[0]}'")
    remap = dict(item.split(":=", 1) for item in args.remap or [])
    topics = run_reporting("replay", lambda: bag_topics(args.bag), (BagError,))
    missing = sorted(set(args.topics or ()) - set(topics))
    if missing:
        raise CliError(f"{args.bag} has no topic {', '.join(missing)}; it has {', '.join(sorted(topics))}")
    chosen = args.topics or list(topics)
    if not sum(int(topics[t]["count"]) for t in chosen):
        raise CliError(f"{args.bag} has no messages on {', '.join(chosen)}: nothing to replay")
    holder: list = []

    def make():
        holder.append(Replayer(args.bag, args.topics, rate=args.rate, loop=args.loop, remap=remap,
                               max_gap_s=args.max_gap))
        return holder[0]

    code = run_nodes([make], stop_when=lambda: bool(holder) and holder[0].finished.is_set())
    if holder:
        shortened = (f"; {holder[0].gaps_shortened} pauses longer than {args.max_gap:g} s shortened, "
                     f"{holder[0].skipped_s:.1f} s skipped" if holder[0].gaps_shortened else "")
        print(f"replayed {holder[0].published} messages from {args.bag}{shortened}")
        if holder[0].error:
            print(f"radarpose replay: {holder[0].error}", file=sys.stderr)
            return 1
    return code


def _import_bin(args: argparse.Namespace) -> int:
    output_parent(args.out, "--out")
    from radarpose_ros.core.radar.adc_bin import AdcBinError
    from radarpose_ros.offline.bags import BagError
    from radarpose_ros.offline.raw_import import import_bin

    def warn(line: str) -> None:
        print(f"radarpose import-bin: warning: {line}", file=sys.stderr)

    count = run_reporting("import-bin", lambda: import_bin(args.bin, args.cfg, args.out, frame_id=args.frame_id,
                                                            storage=args.storage, log=warn),
                           (ConfigError, AdcBinError, BagError))
    print(f"wrote {count} RadarFrame messages on /radar/adc to {args.out}")
    return 0


def _import_hdf5(args: argparse.Namespace) -> int:
    output_parent(args.out, "--out")
    from radarpose_ros.offline.bags import BagError
    from radarpose_ros.offline.raw_import import RawImportError, import_hdf5

    try:
        tx_order = tuple(int(t) for t in args.tx_order.split(",")) if args.tx_order else None
    except ValueError:
        raise CliError(f"--tx-order takes TX numbers separated by commas, e.g. 1,2,3; got {args.tx_order!r}") from None
    count = run_reporting("import-hdf5", lambda: import_hdf5(args.h5, args.out, tx_order=tx_order,
                                                              frame_id=args.frame_id, storage=args.storage),
                           (RawImportError, BagError))
    print(f"wrote {count} RadarFrame messages on /radar/adc to {args.out}")
    return 0


def _import_mars(args: argparse.Namespace) -> int:
    output_parent(args.out, "--out")
    from radarpose_ros.offline.bags import BagError
    from radarpose_ros.offline.mars import MarsError, import_mars

    if len(args.radar) != len(args.kinect):
        raise CliError("give one --kinect for every --radar")
    count = run_reporting("import-mars", lambda: import_mars(list(zip(args.radar, args.kinect)), args.out,
                                                              frame_id=args.frame_id, storage=args.storage),
                           (MarsError, BagError))
    print(f"wrote {count} frames (PointCloud2 on /radar/points, Skeleton on /ground_truth/skeleton) to {args.out}")
    return 0



def add_commands(commands) -> None:
    """This group's sub-commands on the ``radarpose`` parser."""
    inspect = commands.add_parser("inspect", help="a .cfg's derived radar parameters, or a bag's topics",
                                  description="For a TI mmWave SDK .cfg: its derived quantities (range and "
                                              "velocity resolution, timing, LVDS bytes per frame, virtual "
                                              "array). For a bag: its topics, types, counts and rates.")
    inspect.add_argument("file", help="a .cfg file or a bag (folder, .mcap or .db3)")
    inspect.add_argument("--json", action="store_true", help="print JSON instead of a table")
    inspect.set_defaults(func=_inspect)

    imp = commands.add_parser("import-bin", help="adc_data.bin (DCA1000 / mmWave Studio) -> bag of RadarFrame",
                              description="Turn a raw adc_data.bin capture and its .cfg into a rosbag2 of "
                                          "radarpose_msgs/RadarFrame on /radar/adc.")
    imp.add_argument("--bin", required=True, help="the adc_data.bin file")
    imp.add_argument("--cfg", required=True, help="the .cfg the radar ran during the capture")
    add_bag_output_arguments(imp)
    imp.set_defaults(func=_import_bin)

    h5 = commands.add_parser("import-hdf5", help="the study's HDF5 capture -> bag of RadarFrame (needs h5py)",
                             description="Turn an HDF5 capture in the study's layout (/Sensors/TI_Radar/...) "
                                         "into a rosbag2 of radarpose_msgs/RadarFrame on /radar/adc.")
    h5.add_argument("--h5", required=True, help="the HDF5 file")
    h5.add_argument("--tx-order", help="TX of each chirp slot, e.g. 1,2,3 (default from the channel count)")
    add_bag_output_arguments(h5)
    h5.set_defaults(func=_import_hdf5)

    mars = commands.add_parser("import-mars", help="MARS CSV (radar points + Kinect skeletons) -> bag",
                               description="Turn MARS recordings into a rosbag2 of PointCloud2 on /radar/points "
                                           "and Skeleton (13 joints, radar_link) on /ground_truth/skeleton.")
    mars.add_argument("--radar", action="append", required=True, help="subjectN_radar_*.csv (repeatable)")
    mars.add_argument("--kinect", action="append", required=True, help="the matching subjectN_kinect_*.csv")
    add_bag_output_arguments(mars)
    mars.set_defaults(func=_import_mars)

    fix = commands.add_parser("repair", help="recover the messages of a recording cut short into a new bag",
                              description="Read an MCAP bag (or .mcap file) whose recorder died (kill -9, a power "
                                          "cut, a full disk: no index, no metadata.yaml) record by record, and "
                                          "write every message up to the first damaged record into a new, "
                                          "complete bag.")
    fix.add_argument("bag", help="the damaged bag folder or .mcap file")
    fix.add_argument("--out", help="the new bag (default: BAG_repaired)")
    fix.set_defaults(func=_repair)

    rec = commands.add_parser("record", help="record topics to rosbag2 (MCAP) as raw CDR",
                              description="Subscribe to topics (best effort, raw CDR, no deserialisation) and "
                                          "write them to a rosbag2 with MCAP storage (or sqlite3).")
    rec.add_argument("topics", nargs="+", help="topics to record")
    rec.add_argument("--out", required=True, help="output bag folder (must not exist)")
    rec.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    rec.add_argument("--duration", type=seconds, default=0.0, help="stop after this many seconds (0: at Ctrl-C)")
    rec.add_argument("--split-size", dest="split_size_mb", type=float, default=0.0,
                     help="start a new bag (OUT_1, OUT_2, ...) when this many MB are written (0 = never)")
    rec.add_argument("--split-duration", type=float, default=0.0,
                     help="start a new bag after this many seconds (0 = never)")
    rec.add_argument("--dataset", help="afterwards, pair every /radar/points cloud with the /ground_truth/skeleton "
                                       "nearest in time and write a training dataset (.npz) too")
    add_feature_arguments(rec, "of --dataset")
    rec.add_argument("--max-slop", type=float, default=0.05, help="pairing tolerance of --dataset, s")
    rec.set_defaults(func=_record)

    rep = commands.add_parser("replay", help="publish a bag's topics with their original timing",
                              description="Publish a bag's messages as raw CDR with their original timing.")
    rep.add_argument("bag")
    rep.add_argument("--rate", type=positive, default=1.0, help="time factor (2 = twice as fast)")
    rep.add_argument("--loop", action="store_true")
    rep.add_argument("--max-gap", type=non_negative, default=5.0, metavar="S",
                     help="a pause longer than S seconds in the bag (a recording stopped and restarted) is "
                          "shortened to S (default 5; 0 = keep every pause)")
    rep.add_argument("--topics", nargs="+", help="only these topics")
    rep.add_argument("--remap", nargs="+", help="FROM:=TO topic renames")
    rep.set_defaults(func=_replay)

