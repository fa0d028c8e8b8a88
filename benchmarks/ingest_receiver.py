"""One receiver of a DCA1000 stream, for bench_ingest.py: prints its figures as one JSON line.

    python ingest_receiver.py --impl core|node|xwr|floor --port P --frames N --frame-bytes B

core:  our receive path without ROS (core.dca1000.receiver.StreamReceiver);
node:  the real dca1000_ingest node (receive thread, assembly, RadarFrame publish over DDS);
xwr:   the xwr package's DCA1000EVM.stream (its C recvmmsg path), run with xwr's own venv;
floor: only waking and taking the datagrams (poll, a sleep of --floor-gather-ms while they come,
       recvmmsg batches), nothing assembled: what any receiver of this stream pays on this machine.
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


def thread_cpu_s() -> dict[str, float]:
    """CPU seconds (user + system) of each thread of this process, by thread name (summed over equal names)."""
    import os

    ticks = os.sysconf("SC_CLK_TCK")
    totals: dict[str, float] = {}
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/stat") as f:
                stat = f.read()
        except OSError:
            continue
        name = stat[stat.index("(") + 1:stat.rindex(")")]
        fields = stat[stat.rindex(")") + 2:].split()
        totals[name] = totals.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / ticks
    return totals


def run_core(args) -> dict:
    """The node's receive path without ROS: batched recvmmsg + FrameAssembler.add_batch."""
    from radarpose_ros.core.dca1000.assembler import FrameAssembler
    from radarpose_ros.core.dca1000.receiver import StreamReceiver
    from radarpose_ros.core.dca1000.udp_batch import ipv4_word

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
    sock.bind((args.host, args.port))
    sock.setblocking(False)
    assembler = FrameAssembler(args.frame_bytes)
    receiver = StreamReceiver(sock, ipv4_word("127.0.0.2"), assembler, gather=not args.no_gather,
                              use_recvmmsg=not args.no_recvmmsg)
    frames = complete = 0
    print("ready", flush=True)
    start = cpu = None
    while frames < args.frames:
        wakeups = receiver.wakeups
        released = receiver.receive(args.timeout if start is not None else 60.0)
        if receiver.wakeups == wakeups:
            break  # the stream has ended
        if start is None:
            start, cpu, split = time.monotonic(), cpu_s(), user_sys()
        frames += len(released)
        complete += sum(frame.complete for frame in released)
    end, cpu_end = time.monotonic(), cpu_s()
    stats = assembler.stats
    user, system = user_sys()
    return {"frames": frames, "complete": complete, "lost_bytes": stats.lost_bytes,
            "missing_frames": stats.missing_frames, "wall_s": end - (start or end), "cpu_s": cpu_end - (cpu or cpu_end),
            "user_s": user - split[0], "sys_s": system - split[1], "wakeups": receiver.wakeups,
            "gathered_s": receiver.gathered_s}


def run_floor(args) -> dict:
    """Wake when data comes, sleep --floor-gather-ms while more comes, take all that is queued; repeat.
    Frames are counted by datagrams (the fake card sends ceil(frame / 1456) per frame)."""
    from radarpose_ros.core.dca1000.protocol import MAX_PAYLOAD_BYTES
    from radarpose_ros.core.dca1000.udp_batch import BatchReceiver

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
    sock.bind((args.host, args.port))
    sock.setblocking(False)
    receiver = BatchReceiver(sock)
    per_frame = -(-args.frame_bytes // MAX_PAYLOAD_BYTES)
    datagrams = wakeups = 0
    print("ready", flush=True)
    start = cpu = None
    while datagrams < args.frames * per_frame:
        n = receiver.receive(args.timeout if start is not None else 60.0)  # the first datagrams of a frame
        if n == 0:
            break  # the stream has ended
        if start is None:
            start, cpu = time.monotonic(), cpu_s()
        wakeups += 1
        datagrams += n
        time.sleep(args.floor_gather_ms / 1e3)
        while n:
            n = receiver.receive(0.0, expect_data=True)
            datagrams += n
    end, cpu_end = time.monotonic(), cpu_s()
    frames = datagrams / per_frame
    return {"frames": frames, "complete": None, "lost_bytes": None, "missing_frames": None,
            "wall_s": end - (start or end), "cpu_s": cpu_end - (cpu or cpu_end), "wakeups": wakeups}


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
    start, cpu, threads = time.monotonic(), cpu_s(), thread_cpu_s()
    last, last_change = -1, time.monotonic()
    while node.published_frames < args.frames and time.monotonic() - last_change < args.timeout:
        if node.published_frames != last:
            last, last_change = node.published_frames, time.monotonic()
        time.sleep(0.1)  # this watcher's own wake-ups count in the node's CPU: few of them
    end, cpu_end, threads_end = time.monotonic(), cpu_s(), thread_cpu_s()
    result = {"frames": node.published_frames, "complete": stats.complete_frames, "lost_bytes": stats.lost_bytes,
              "missing_frames": stats.missing_frames, "wall_s": end - start, "cpu_s": cpu_end - cpu,
              "kernel_drops": node.kernel_drops, "wakeups": node._receiver.wakeups,
              "thread_cpu_s": {name: round(t - threads.get(name, 0.0), 3) for name, t in threads_end.items()}}
    node.close()
    executor.shutdown()
    spinner.join(5.0)  # spin has returned: no thread is inside rclpy while it shuts down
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
    parser.add_argument("--impl", choices=("core", "node", "xwr", "floor"), required=True)
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--frames", type=int, required=True)
    parser.add_argument("--frame-bytes", type=int, required=True)
    parser.add_argument("--timeout", type=float, default=1.0)
    parser.add_argument("--no-gather", action="store_true", help="core: wake whenever data is ready")
    parser.add_argument("--no-recvmmsg", action="store_true", help="core: one recvfrom_into per datagram")
    parser.add_argument("--floor-gather-ms", type=float, default=4.0, help="floor: sleep after each wake-up")
    args = parser.parse_args()
    result = {"core": run_core, "node": run_node, "xwr": run_xwr, "floor": run_floor}[args.impl](args)
    print(json.dumps(result), flush=True)


if __name__ == "__main__":
    sys.exit(main())
