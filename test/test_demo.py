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
    assert int(frames) >= 60 and float(rate) >= 25.0, output
    assert lost == "0" and incomplete == "0"
    assert float(range_m) == 2.0
    assert "DCA1000 FPGA 2.8 configured" in output
    assert re.search(r"clouds/s, \d+ points, centroid \(1\.9\d|clouds/s, \d+ points, centroid \(2\.0\d", output), output
    assert "skeletons/s" in output
    assert "Traceback" not in output
