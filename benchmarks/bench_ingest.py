"""Benchmark: the DCA1000 ingest path on loopback at the study's frame size, next to xwr.

    .venv/bin/python benchmarks/bench_ingest.py [--xwr-python /path/to/venv-with-xwr/bin/python]

For each receiver (our core loop, the real dca1000_ingest node, and xwr's
DCA1000EVM.stream when an interpreter with xwr is given) and each frame rate,
a fake DCA1000 in its own process streams the study's 252,192-byte frames
(173.2 packets each) over UDP on loopback; the receiver, in its own process,
counts frames, lost bytes and its own CPU time. Sustained rate = the highest
rate at which every frame arrived complete. Results go to stdout as a
Markdown table and to bench_out/ingest.json.
"""
from __future__ import annotations

import argparse
import json
import socket
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from radarpose_ros.core.dca1000.fake_card import FakeDca1000  # noqa: E402
from radarpose_ros.core.radar.config import load_cfg  # noqa: E402
from radarpose_ros.core.radar.test_pattern import pattern_frame_source  # noqa: E402


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run(python: str, impl: str, rate: float, frames: int, frame_bytes: int, source, spread_s: float = 0.0,
        extra: tuple[str, ...] = ()) -> dict:
    port = free_port()
    receiver = subprocess.Popen([python, str(REPO / "benchmarks" / "ingest_receiver.py"), "--impl", impl, "--port",
                                 str(port), "--frames", str(frames), "--frame-bytes", str(frame_bytes), *extra],
                                stdout=subprocess.PIPE, text=True, cwd=REPO)
    assert receiver.stdout.readline().strip() == "ready"
    time.sleep(0.3)
    fake = FakeDca1000(source, 1.0 / rate, host_ip="127.0.0.1", host_data_port=port, bind_ip="127.0.0.2",
                       config_port=free_port(), max_frames=frames, autostart=True, frame_spread_s=spread_s)
    start = time.monotonic()
    fake.start()
    fake.wait_finished(frames / rate * 3 + 10)
    send_s = time.monotonic() - start
    out, _ = receiver.communicate(timeout=60)
    fake.close()
    result = json.loads(out.strip().splitlines()[-1])
    result.update(impl=impl, rate=rate, sent=frames, sender_rate=frames / send_s, spread_s=fake.frame_spread_s)
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--xwr-python", help="an interpreter with xwr==0.5.1 installed")
    parser.add_argument("--rates", default="30,100,300,500,800")
    parser.add_argument("--seconds", type=float, default=3.0, help="stream length per rate")
    parser.add_argument("--spread", choices=("burst", "active"), default="burst",
                        help="a frame's packets in one burst, or spread over the active frame time as the real "
                             "card sends them (at most 80 %% of the frame period)")
    parser.add_argument("--floor", action="store_true",
                        help="also a receiver that only wakes and takes the datagrams (ingest_receiver.py --impl "
                             "floor): what any receiver pays here; it sleeps 4 ms per wake-up on a burst, 2 ms on "
                             "the spread stream (about 1 and 3 wake-ups per frame, as the core path)")
    parser.add_argument("--out", default=str(REPO / "bench_out" / "ingest.json"))
    args = parser.parse_args()
    config = load_cfg(REPO / "config" / "awr1843_pose.cfg")
    source = pattern_frame_source(config, 2.0)
    impls = [(sys.executable, "core"), (sys.executable, "node")]
    if args.xwr_python:
        impls.append((args.xwr_python, "xwr"))
    if args.floor:
        impls.append((sys.executable, "floor"))
    results = []
    for rate in (float(r) for r in args.rates.split(",")):
        frames = max(60, int(rate * args.seconds))
        for python, impl in impls:
            extra = ("--floor-gather-ms", "2" if args.spread == "active" else "4") if impl == "floor" else ()
            result = run(python, impl, rate, frames, config.bytes_per_frame, source,
                         config.active_frame_time_s if args.spread == "active" else 0.0, extra)
            results.append(result)
            cpu_per_frame = result["cpu_s"] / max(result["frames"], 1) * 1e3
            complete = ("  (not assembled)" if result["complete"] is None
                        else f"{result['complete']:5d}/{frames} complete")
            print(f"{impl:5s} {rate:6.0f} fps (sent at {result['sender_rate']:6.1f}): {complete}, "
                  f"CPU {cpu_per_frame:.3f} ms/frame, "
                  f"{result['cpu_s'] / max(result['wall_s'], 1e-9) * 100:5.1f}% of a core", flush=True)
    out = Path(args.out)
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
