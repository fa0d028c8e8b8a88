"""`radarpose demo` (what `make demo` runs) works end to end and stops cleanly."""
from __future__ import annotations

import re
import subprocess
import sys


def test_demo_streams_frames_through_the_graph():
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "demo", "--duration", "12"],
                            capture_output=True, text=True, timeout=120)
    output = result.stdout + result.stderr
    assert result.returncode == 0, output
    reports = re.findall(r"adc_monitor\]:\s+([\d.]+) frames/s, (\d+) frames, (\d+) lost bytes, (\d+) incomplete, "
                         r"strongest range ([\d.]+) m", output)
    assert reports, output
    rate, frames, lost, incomplete, range_m = reports[-1]
    assert int(frames) >= 60 and float(rate) >= 20.0, output
    assert lost == "0" and incomplete == "0"
    assert "DCA1000 FPGA 2.8 configured" in output
    # The simulated person stands 1.6-3.2 m in front of the radar: so do the strongest echo and the cloud.
    assert 1.4 < float(range_m) < 3.4, output
    centroids = re.findall(r"clouds/s, \d+ points, centroid \(([-\d.]+), ([-\d.]+), ([-\d.]+)\) m", output)
    assert centroids and 1.4 < float(centroids[-1][0]) < 3.4, output
    assert "skeletons/s" in output
    # sim_ground_truth's true skeletons reach adc_monitor with the estimates' stamps: a live MPJPE.
    scores = re.findall(r"MPJPE ([\d.]+) cm \(last \d+\), ([\d.]+) cm over (\d+)", output)
    assert scores and int(scores[-1][2]) >= 60, output
    assert "Traceback" not in output
