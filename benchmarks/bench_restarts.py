#!/usr/bin/env python3
"""Benchmark: how long the graph takes to resume after one node is killed, with and without the graph's
Fast DDS profile (config/fastdds_profiles.xml), side by side in one run.

For each setting a fresh demo graph runs (fake DCA1000 streaming a simulated person, every node its own
process, started again by the launcher when it exits, as ``radarpose run --restart`` does). Each trial
kills one node with SIGKILL, waits one second, lets the launcher start it again and times, from that
start, the first /radar/skeleton that this script's own subscriber receives. Nodes are killed in turn,
``--trials`` times each. Results go into docs/reliability.md.

    .venv/bin/python benchmarks/bench_restarts.py --trials 5 --json bench_out/restarts.json
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

from radarpose_ros.topics import Topic

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

NODES = ("dca1000_ingest", "range_doppler", "mvdr_pointcloud", "pose_inference")
SETTINGS = ("profile", "none")  # the graph's profile; Fast DDS's defaults


def run_setting(setting: str, trials: int, nodes: list[str], domain: int) -> dict:
    """One graph, one setting (in this process: its own participant must be made under the setting)."""
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if setting == "none":
        os.environ["RADARPOSE_FASTDDS_PROFILE"] = "none"
        os.environ.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
    from radarpose_ros.ros.dds import use_graph_dds_profile

    use_graph_dds_profile()

    import rclpy
    from radarpose_msgs.msg import Skeleton
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from radarpose_ros.graph.demo import demo_specs
    from radarpose_ros.graph.launcher import Launcher
    from radarpose_ros.ros.qos import RELIABLE_QOS

    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("restart_bench", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    arrivals: list[float] = []
    node.create_subscription(Skeleton, Topic.SKELETON, lambda _: arrivals.append(time.monotonic()), RELIABLE_QOS)
    specs = demo_specs(scene_duration_s=10.0, monitor=False)
    for spec in specs:
        if spec.name in NODES:
            spec.on_failure = "restart"
    launcher = Launcher(specs, log=lambda _: None)

    def spin(seconds: float, until=lambda: False) -> bool:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            launcher.poll()
            executor.spin_once(timeout_sec=0.01)
            if until():
                return True
        return False

    resumes: dict[str, list[float | None]] = {name: [] for name in nodes}
    try:
        launcher.start()
        if not spin(90.0, lambda: len(arrivals) >= 30):
            raise RuntimeError(f"{setting}: the graph never produced skeletons")
        for _ in range(trials):
            for name in nodes:
                victim = launcher.processes[name]
                victim.send_signal(signal.SIGKILL)
                victim.wait(10)
                end = time.monotonic() + 1.0
                while time.monotonic() < end:  # the graph without it (the launcher is not polled)
                    executor.spin_once(timeout_sec=0.01)
                started = time.monotonic()
                launcher.poll()  # starts it again
                resumed = spin(30.0, lambda: bool(arrivals) and arrivals[-1] > started)
                resumes[name].append(round(arrivals[-1] - started, 3) if resumed else None)
                print(f"  {setting:7s} {name:16s} {resumes[name][-1]} s", flush=True)
                spin(2.0)
    finally:
        launcher.stop()
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
    return resumes


def summary(values: list[float | None], limit_s: float = 2.0) -> str:
    done = [v for v in values if v is not None]
    within = sum(v <= limit_s for v in done)
    text = f"{within}/{len(values)} within {limit_s:g} s"
    if done:
        text += f", median {statistics.median(done):.2f} s, max {max(done):.2f} s"
    if len(done) < len(values):
        text += f", {len(values) - len(done)} not resumed within 30 s"
    return text


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=5, help="kills of each node, per setting")
    parser.add_argument("--nodes", default=",".join(NODES), help="comma-separated nodes to kill in turn")
    parser.add_argument("--settings", default=",".join(SETTINGS),
                        help="profile (config/fastdds_profiles.xml) and/or none (Fast DDS's defaults)")
    parser.add_argument("--json", help="also write the results here")
    parser.add_argument("--setting", help=argparse.SUPPRESS)  # internal: run one setting in this process
    parser.add_argument("--domain", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    nodes = [n for n in args.nodes.split(",") if n]
    unknown = set(nodes) - set(NODES)
    if unknown:
        parser.error(f"unknown nodes {sorted(unknown)}; known: {', '.join(NODES)}")
    if args.setting:
        print(json.dumps(run_setting(args.setting, args.trials, nodes, args.domain)))
        return 0
    results = {}
    for i, setting in enumerate(s for s in args.settings.split(",") if s):
        if setting not in SETTINGS:
            parser.error(f"unknown setting {setting}; known: {', '.join(SETTINGS)}")
        domain = 150 + (os.getpid() + i) % 80
        done = subprocess.run([sys.executable, __file__, "--setting", setting, "--trials", str(args.trials),
                               "--nodes", ",".join(nodes), "--domain", str(domain)],
                              stdout=subprocess.PIPE, text=True)
        if done.returncode != 0:
            print(f"bench_restarts: the '{setting}' run failed", file=sys.stderr)
            return 1
        lines = done.stdout.strip().splitlines()
        print("\n".join(lines[:-1]))
        results[setting] = json.loads(lines[-1])
    print("resume after a restart (from the node's start to the first skeleton):")
    for setting, resumes in results.items():
        for name, values in resumes.items():
            print(f"  {setting:7s} {name:16s} {summary(values)}   {values}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
