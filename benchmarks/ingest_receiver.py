"""One receiver of a DCA1000 stream, for bench_ingest.py: prints its figures as one JSON line.

    python ingest_receiver.py --impl core|node|xwr --port P --frames N --frame-bytes B

core: our receive loop (recvfrom_into + FrameAssembler), no ROS;
node: the real dca1000_ingest node (receive thread, assembly, RadarFrame publish over DDS);
xwr:  the xwr package's DCA1000EVM.stream (its C recvmmsg path), run with xwr's own venv.
"""
from __future__ import annotations

import argparse
import json
import resource
import socket
import sys
import time


def cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def user_sys() -> tuple[float, float]:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime, usage.ru_stime


def run_core(args) -> dict:
    """The node's receive path without ROS: batched recvmmsg + FrameAssembler.add_batch."""
    from radarpose_ros.core.dca1000 import data_packet_headers
    from radarpose_ros.core.frame_assembler import FrameAssembler
    from radarpose_ros.core.udp_batch import BatchReceiver

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
    sock.bind((args.host, args.port))
    sock.setblocking(False)
    receiver = BatchReceiver(sock, use_recvmmsg=not args.no_recvmmsg, gather_s=args.gather_ms / 1e3)
    assembler = FrameAssembler(args.frame_bytes)
    frames = complete = 0
    print("ready", flush=True)
    start = cpu = None
    while frames < args.frames:
        n = receiver.receive(args.timeout if start is not None else 60.0)
        if n == 0:
            break
        if start is None:
            start, cpu, split = time.monotonic(), cpu_s(), user_sys()
        data = receiver.data[:n]
        sequences, byte_counts = data_packet_headers(data)  # the node's parsing
        for frame in assembler.add_batch(data, receiver.lengths[:n] - 10, byte_counts, sequences, time.time()):
            frames += 1
            complete += frame.complete
    end, cpu_end = time.monotonic(), cpu_s()
    stats = assembler.stats
    user, system = user_sys()
    return {"frames": frames, "complete": complete, "lost_bytes": stats.lost_bytes,
            "missing_frames": stats.missing_frames, "wall_s": end - (start or end), "cpu_s": cpu_end - (cpu or cpu_end),
            "user_s": user - split[0], "sys_s": system - split[1]}


def run_node(args) -> dict:
    import threading

    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from radarpose_ros.nodes.dca1000_ingest import Dca1000IngestNode

    rclpy.init(args=["--ros-args", "-p", f"host_ip:={args.host}", "-p", "dca_ip:=127.0.0.2", "-p",
                     f"data_port:={args.port}", "-p", "configure_dca:=false"])
    node = Dca1000IngestNode()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    print("ready", flush=True)
    stats = node._assembler.stats
    while stats.packets == 0:
        time.sleep(0.001)
    start, cpu = time.monotonic(), cpu_s()
    last, last_change = -1, time.monotonic()
    while node.published_frames < args.frames and time.monotonic() - last_change < args.timeout:
        if node.published_frames != last:
            last, last_change = node.published_frames, time.monotonic()
        time.sleep(0.005)
    end, cpu_end = time.monotonic(), cpu_s()
    result = {"frames": node.published_frames, "complete": stats.complete_frames, "lost_bytes": stats.lost_bytes,
              "missing_frames": stats.missing_frames, "wall_s": end - start, "cpu_s": cpu_end - cpu,
              "kernel_drops": node.kernel_drops}
    node.close()
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return result


def run_xwr(args) -> dict:
    from xwr.capture.api import DCA1000EVM

    dca = DCA1000EVM(sys_ip=args.host, fpga_ip="127.0.0.2", data_port=args.port, config_port=args.port + 1,
                     timeout=args.timeout, socket_buffer=8 << 20)
    print("ready", flush=True)
    frames = complete = 0
    start = cpu = None
    for frame in dca.stream([args.frame_bytes // 2]):
        if start is None:
            start, cpu = time.monotonic(), cpu_s()
        frames += 1
        complete += frame.complete
        if frames >= args.frames:
            break
    end, cpu_end = time.monotonic(), cpu_s()
    return {"frames": frames, "complete": complete, "lost_bytes": None, "missing_frames": None,
            "wall_s": end - (start or end), "cpu_s": cpu_end - (cpu or cpu_end)}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--impl", choices=("core", "node", "xwr"), required=True)
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--frames", type=int, required=True)
    parser.add_argument("--frame-bytes", type=int, required=True)
    parser.add_argument("--timeout", type=float, default=1.0)
    parser.add_argument("--gather-ms", type=float, default=0.0, help="core: wait for a burst to gather")
    parser.add_argument("--no-recvmmsg", action="store_true", help="core: one recvfrom_into per datagram")
    args = parser.parse_args()
    result = {"core": run_core, "node": run_node, "xwr": run_xwr}[args.impl](args)
    print(json.dumps(result), flush=True)


if __name__ == "__main__":
    sys.exit(main())
