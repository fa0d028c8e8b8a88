"""Commands that run node graphs or a fake card: demo, run, fake-dca."""
from __future__ import annotations

import argparse

from radarpose_ros.cli.common import (
    CliError,
    add_cpu_arguments,
    add_scene_arguments,
    scene_spec,
    seconds,
    writable_folder,
)
from radarpose_ros.core.radar.config import ConfigError, load_cfg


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
        writable_folder(args.out_dir, "--out-dir")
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

            scene = SimulatedScene(config, scene_spec(args, args.scene_seed))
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
    # Ctrl-C and SIGTERM stop the card cleanly, also when started in the background (SIGINT ignored then);
    # a second one does not interrupt the clean-up.
    from radarpose_ros.graph.signals import interrupt_once, on_signals

    with on_signals(interrupt_once):
        _run_fake_card(fake, args, config, period)
        unsent = (f" ({fake.send_failures} of them refused by the network stack: {fake.last_send_error})"
                  if fake.send_failures else "")
        print(f"fake DCA1000: sent {fake.frames_sent} frames, {fake.packets_sent} packets{unsent}", flush=True)
        if args.print_commands:
            print("commands: " + " ".join(f"0x{code:02X}" for code in fake.commands), flush=True)
    return 0


def _run_fake_card(fake, args: argparse.Namespace, config, period: float) -> None:
    import time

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



def add_commands(commands) -> None:
    """This group's sub-commands on the ``radarpose`` parser."""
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
    add_scene_arguments(fake, duration_help="length of the simulated session before it loops, s",
                         duration_flag="--scene-duration")
    fake.add_argument("--ledger", help="write the packets really sent to this JSON file at exit")
    fake.add_argument("--print-commands", action="store_true", help="list the commands received at exit")
    fake.set_defaults(func=_fake_dca)

    run = commands.add_parser("run", help="the live graph with a real AWR1843 + DCA1000",
                              description="Start dca1000_ingest, range_doppler, mvdr_pointcloud, pose_inference "
                                          "and adc_monitor, one process each, with one ROS parameter file "
                                          "holding every node's section (default config/awr1843_live.yaml).")
    run.add_argument("--params", help="ROS parameter file with a section per node")
    run.add_argument("--uart-port", help="the radar's CLI port (overrides the file), e.g. /dev/ttyACM0")
    run.add_argument("--restart", action="store_true", help="restart a node that fails instead of stopping all")
    run.add_argument("--duration", type=seconds, default=0.0, help="stop after this many seconds (0 = at Ctrl-C)")
    add_cpu_arguments(run)
    run.set_defaults(func=_run)

    demo = commands.add_parser("demo", help="run the live demo graph (no radar needed)",
                               description="Start the demo node graph, one process per node over DDS, and "
                                           "print what it sees; stops after --duration or on Ctrl-C.")
    demo.add_argument("--duration", type=seconds, default=10.0, help="seconds to run (default 10; 0 = until Ctrl-C)")
    demo.add_argument("--out-dir", default="demo_output",
                      help="where the demo writes its MCAP recording and PNG snapshot (default ./demo_output)")
    demo.add_argument("--no-output", action="store_true", help="record nothing, write no snapshot")
    demo.add_argument("--record-raw", action="store_true", help="also record /radar/adc (7.6 MB/s)")
    demo.add_argument("--subjects", type=int, default=1,
                      help="people in the simulated room (1-3; with more than one: one tracked skeleton each on "
                           "/radar/skeletons, recorded and scored)")
    add_cpu_arguments(demo)
    demo.set_defaults(func=_demo)

