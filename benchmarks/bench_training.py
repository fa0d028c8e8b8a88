"""Benchmark: training steps of the views network, the training layout against the plain one, interleaved.

    PYTHONPATH=. .venv/bin/python benchmarks/bench_training.py [--channels 5] [--batch 64] [--steps 120]

One training step (forward, MAE loss, backward, Adam) of ``ViewCnn`` on a batch of random views
[batch, C, 32, 64], as ``radarpose train`` runs it, for two layouts of the same network: training's
(``pooled_relu``: max pooling before the ReLU, weights and inputs stored channels last) and the plain
one (ReLU then pooling, NCHW, as the network was first written). Both compute the same function; the
benchmark checks that their outputs on the same weights agree, then alternates their steps so that the
shared machine's load falls on both alike, and prints the median step time and samples per second.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))


def main() -> None:
    import torch

    from radarpose_ros.training.train import ViewCnn, channels_last, relu_then_pool

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--channels", type=int, default=5)
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--steps", type=int, default=120)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.set_flush_denormal(True)
    torch.manual_seed(0)
    training = ViewCnn(args.channels, 32, 64)
    plain = relu_then_pool(ViewCnn(args.channels, 32, 64))
    plain.load_state_dict(training.state_dict())
    x = torch.randn(args.batch, args.channels, 32, 64)
    y = torch.randn(args.batch, 13, 3)
    training.eval(), plain.eval()
    with torch.no_grad():
        difference = float((training(x) - plain(x)).abs().max())
    print(f"largest output difference between the layouts (same weights): {difference:.2e}")
    training = training.to(memory_format=torch.channels_last).train()
    plain.train()
    runs = {"training layout (pool then ReLU, channels last)": (training, channels_last(x)),
            "plain layout (ReLU then pool, NCHW)": (plain, x)}
    optimisers = {name: torch.optim.Adam(model.parameters(), lr=5e-4, weight_decay=1e-4)
                  for name, (model, _) in runs.items()}
    times: dict[str, list[float]] = {name: [] for name in runs}
    for step in range(args.steps + 10):
        for name, (model, inputs) in runs.items():
            started = time.perf_counter()
            optimisers[name].zero_grad()
            (model(inputs) - y).abs().mean().backward()
            optimisers[name].step()
            if step >= 10:  # warm-up
                times[name].append(time.perf_counter() - started)
    print(f"ViewCnn, {args.channels} x 32 x 64 views, batch {args.batch}, {args.threads} threads, "
          f"{args.steps} steps each, interleaved")
    for name, values in times.items():
        median = statistics.median(values)
        print(f"  {name}: {1e3 * median:.1f} ms a step, {args.batch / median:.0f} samples/s")


if __name__ == "__main__":
    main()
