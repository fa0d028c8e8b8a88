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
    assert "Traceback" not in output, output[max(0, output.find("Traceback") - 2000):]


def test_run_starts_the_live_graph_from_one_parameter_file(tmp_path):
    """`radarpose run` with the shipped live file, pointed at a fake DCA1000 on loopback instead of the card."""
    import socket

    import yaml

    from conftest import REPO

    def free_port(ip):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.bind((ip, 0))
            return probe.getsockname()[1]

    data_port, config_port = free_port("127.0.0.1"), free_port("127.0.0.2")
    params = yaml.safe_load((REPO / "config" / "awr1843_live.yaml").read_text())
    params["dca1000_ingest"]["ros__parameters"].update(host_ip="127.0.0.1", dca_ip="127.0.0.2", data_port=data_port,
                                                       config_port=config_port, dca_timeout_s=3.0)
    live = tmp_path / "live.yaml"
    live.write_text(yaml.safe_dump(params))
    fake = subprocess.Popen([sys.executable, "-m", "radarpose_ros.cli", "fake-dca", "--host-ip", "127.0.0.1",
                             "--bind-ip", "127.0.0.2", "--data-port", str(data_port), "--config-port",
                             str(config_port)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "run", "--params", str(live),
                                 "--duration", "10"], capture_output=True, text=True, timeout=120)
    finally:
        fake.send_signal(2)
        fake.wait(10)
    output = result.stdout + result.stderr
    assert result.returncode == 0, output
    assert "DCA1000 FPGA 2.8 configured" in output
    assert re.search(r"adc_monitor\]:\s+[\d.]+ frames/s, \d{2,} frames, 0 lost bytes", output), output
    assert "skeletons/s" in output and "Traceback" not in output


def test_run_refuses_a_bad_parameter_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("dca1000_ingest:\n  ros__parameters: {}\nradar_driver:\n  ros__parameters: {}\n")
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "run", "--params", str(bad)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "unknown node section(s) ['radar_driver']" in result.stderr
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "run", "--params", str(tmp_path / "no.yaml")],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "no.yaml" in result.stderr and "Traceback" not in result.stderr
