"""End to end for 60 s: fake DCA1000 (a simulated person) -> every node its own process over real DDS ->
skeletons on /radar/skeleton at the radar's frame rate, against the simulator's truth, no frame lost.

Runs benchmarks/bench_graph.py (the script whose longer runs give docs/benchmarks.md and
docs/reliability.md their latency, CPU and memory figures); this test checks its counts and accuracy,
not its timings.
"""
from __future__ import annotations

import json
import subprocess
import sys

from conftest import REPO

DURATION_S = 60.0


def test_sixty_seconds_end_to_end(tmp_path):
    out = tmp_path / "graph.json"
    result = subprocess.run([sys.executable, str(REPO / "benchmarks" / "bench_graph.py"), "--duration",
                             str(DURATION_S), "--json", str(out)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads(out.read_text())
    print(result.stdout)
    # The graph needs a few seconds to start (processes, DDS discovery, the card's configuration).
    assert report["frames"] >= 0.85 * 30 * DURATION_S, result.stdout
    # No frame lost by the graph: the ingest node's own counters (its last /diagnostics, up to 1 s old).
    # A frame with a few lost packets is kept, zero-filled and flagged; the kernel caps the receive buffer at
    # 4 MB on these shared machines, so one may happen when both cores are busy (none in the 10-minute run of
    # docs/reliability.md). At most two, never a missing frame.
    ingest = report["ingest"]
    assert ingest["missing_frames"] == "0" and int(ingest["incomplete_frames"]) <= 2, result.stdout
    # This listener is one more best-effort subscriber of 252 kB frames on a busy 2-core machine: it may miss
    # a few itself (counted, reported), which says nothing about the nodes.
    assert report["frames_missing"] <= 0.02 * report["frames"], result.stdout
    # A skeleton for every frame once the graph is connected: from the first skeleton on, every frame this
    # listener saw has its skeleton. (At start-up DDS discovery matches the five processes' endpoints in its
    # own time, 1-3 s on these machines, and frames before that have no skeleton: not a loss of the graph.)
    assert report["skeletons_since_first_skeleton"] >= 0.99 * report["frames_since_first_skeleton"], result.stdout
    assert report["skeletons"] >= 0.9 * report["frames"], result.stdout
    assert report["scored_skeletons"] >= 0.9 * report["skeletons"], result.stdout
    # The shipped pose_sim.onnx on a subject it never saw (the demo's scene seed), through the raw-ADC chain
    # live, within the CNN issue's target of 6 cm: 5.2 cm in the graph runs of docs/benchmarks.md
    # (its held-out MPJPE over 20 subjects is 5.87 cm, docs/models.md).
    assert report["mpjpe_m"] < 0.06, result.stdout
    for name in ("dca1000_ingest", "range_doppler", "mvdr_pointcloud", "pose_inference"):
        assert name in report["nodes"], report["nodes"]
