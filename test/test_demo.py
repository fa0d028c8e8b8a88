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
    # It streams (the frame rate itself is benchmarks/bench_graph.py's: on a loaded 2-core machine it dips below 20).
    assert int(frames) >= 60 and float(rate) >= 5.0, output
    assert lost == "0" and incomplete == "0", output  # the ingest's and the card's lines say where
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


def test_demo_with_two_people_tracks_each_and_records_their_skeletons(tmp_path):
    """`radarpose demo --subjects 2`: two simulated people, one tracked skeleton each on /radar/skeletons
    (recorded, with /radar/people), /radar/skeleton carries the most confident person with its track_id,
    and adc_monitor scores the people against the truth."""
    import collections

    from radarpose_ros.offline.bags import read_messages

    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "demo", "--duration", "14", "--subjects", "2",
                             "--out-dir", str(tmp_path)], capture_output=True, text=True, timeout=150)
    output = result.stdout + result.stderr
    assert result.returncode == 0, output
    assert "2 simulated people" in output
    people = re.findall(r"(\d+) people \(ids [^)]*\), found (\d+) %, false people in (\d+) % of frames, "
                        r"(\d+) id switches", output)
    assert any(count == "2" for count, *_ in people), output
    bag = next(p for p in tmp_path.iterdir() if p.is_dir())
    arrays = [msg for _, _, msg in read_messages(bag, ("/radar/skeletons",))]
    assert len(arrays) >= 60, (len(arrays), output[-3000:])
    late = arrays[len(arrays) // 2:]  # tracks confirmed
    # Two people tracked in most late frames. (How stable their ids are is measured where frames are not
    # lost to a busy machine: test_people_tracking.py, benchmarks/bench_people.py. Here, on a loaded CI
    # machine, a track has been lost and born again; the room's furniture is sometimes a third person.)
    assert sum(len(a.skeletons) >= 2 for a in late) >= 0.8 * len(late), [len(a.skeletons) for a in late]
    counts = collections.Counter(s.track_id for a in late for s in a.skeletons)
    assert all(track >= 0 for track in counts), counts
    singles = [msg for _, _, msg in read_messages(bag, ("/radar/skeleton",))]
    assert singles and {s.track_id for s in singles[len(singles) // 2:]} <= set(counts)
    assert sum(1 for _ in read_messages(bag, ("/radar/people",))) >= 60
    assert "Traceback" not in output, output[max(0, output.find("Traceback") - 2000):]


def test_demo_refuses_a_number_of_people_it_cannot_show(tmp_path):
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "demo", "--subjects", "5", "--out-dir",
                             str(tmp_path / "out")], capture_output=True, text=True, timeout=30)
    assert result.returncode == 2 and "--subjects must be 1 to 3" in result.stderr, result.stderr
    assert not (tmp_path / "out").exists() and "Traceback" not in result.stderr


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
                                                       config_port=config_port, dca_timeout_s=3.0,
                                                       dca_connect_wait_s=30.0)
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


def _start_demo(tmp_path):
    """`radarpose demo` in its own session (signals to it do not reach pytest); (process, the pids of its
    children, its output so far: a list that a thread keeps filling) once clouds and skeletons flow through
    the whole graph (adc_monitor reports them: the recorder, which listens too, has some by then)."""
    import threading
    import time

    process = subprocess.Popen([sys.executable, "-m", "radarpose_ros.cli", "demo", "--duration", "0", "--out-dir",
                                str(tmp_path / "out")], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                               start_new_session=True)
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(process.stdout), daemon=True).start()
    deadline = time.monotonic() + 90
    # Clouds and skeletons both reach the monitor (its snapshot PNG needs a skeleton; under load the first
    # clouds can come well before the first skeleton).
    report = re.compile(r"adc_monitor\]:\s+[\d.]+ frames/s.*[1-9]\d* points.*skeletons/s")
    while time.monotonic() < deadline and not any(report.search(line) for line in lines):
        time.sleep(0.2)
    time.sleep(1.0)  # a second more of clouds for the recorder
    output = "".join(lines)
    pids = [int(p) for p in re.findall(r"started \w+ \(pid (\d+)\)", output)]
    assert report.search(output) and len(pids) >= 8, output
    return process, pids, lines


def _gone(pids, timeout_s=15.0) -> list[int]:
    """The pids still alive after ``timeout_s``."""
    import os
    import time

    deadline = time.monotonic() + timeout_s
    alive = list(pids)
    while alive and time.monotonic() < deadline:
        time.sleep(0.2)
        still = []
        for pid in alive:
            try:
                os.kill(pid, 0)
                with open(f"/proc/{pid}/stat") as handle:
                    if handle.read().split(")")[-1].split()[0] == "Z":
                        continue  # exited, not yet reaped by its (dead) parent's successor
                still.append(pid)
            except (ProcessLookupError, FileNotFoundError):
                pass
        alive = still
    return alive


def test_sigterm_stops_the_demo_as_ctrl_c_does(tmp_path):
    """SIGTERM to the launcher: the graph stops cleanly (bag closed and readable, PNG written), exit 0, no
    process left; a second signal while it stops is noted, not a traceback."""
    import signal
    import time

    from radarpose_ros.offline.bags import bag_topics

    process, pids, output = _start_demo(tmp_path)
    process.send_signal(signal.SIGTERM)
    time.sleep(0.3)
    process.send_signal(signal.SIGINT)
    process.wait(60)
    output = "".join(output)
    assert process.returncode == 0, output
    assert "SIGTERM: stopping the graph" in output and "Traceback" not in output, output
    assert not _gone(pids)
    bags = list((tmp_path / "out").glob("demo_*"))
    assert bags and bag_topics(next(b for b in bags if b.is_dir()))["/radar/points"]["count"] > 0
    assert list((tmp_path / "out").glob("*.png"))


def test_sigkill_of_the_launcher_ends_its_children(tmp_path):
    """kill -9 of `radarpose demo`: no node outlives it (each asked the kernel for SIGTERM on its death)."""
    import signal

    process, pids, _ = _start_demo(tmp_path)
    process.send_signal(signal.SIGKILL)
    process.wait(10)
    left = _gone(pids)
    assert not left, f"orphaned: {left}"


def test_a_demo_stopped_while_its_processes_start_says_nothing_alarming(tmp_path):
    """Stopped 0.3 s after the start, while its children are still inside the Python interpreter's own start
    (site, .pth files): every process ends cleanly and quickly, no traceback, no "Fatal Python error"."""
    import time

    started = time.monotonic()
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "demo", "--duration", "0.3", "--out-dir",
                             str(tmp_path / "out")], capture_output=True, text=True, timeout=60)
    output = result.stdout + result.stderr
    assert result.returncode == 0, output
    assert "Traceback" not in output and "Fatal Python error" not in output, output
    assert "did not stop on SIGINT" not in output, output
    assert time.monotonic() - started < 20, output
    assert "no snapshot" in output  # nothing was drawn: said so, no path to a file that is not there


def test_demo_output_under_a_file_is_one_line(tmp_path):
    (tmp_path / "taken").write_text("")
    for out in ("taken", "taken/sub"):
        result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "demo", "--out-dir", str(tmp_path / out)],
                                capture_output=True, text=True, timeout=30)
        assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
        assert "--out-dir" in result.stderr and "Traceback" not in result.stderr


def test_the_demo_runs_while_the_cards_usual_ports_are_taken():
    """Something else (a live graph, another demo) holds the DCA1000's ports 4096 and 4098 on loopback: the
    demo's fake card and ingest node take free ports and stream anyway."""
    import socket

    held = []
    try:
        for ip, port in (("127.0.0.2", 4096), ("127.0.0.1", 4098)):
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                sock.bind((ip, port))
            except OSError:
                sock.close()  # already held by something else: the point of the test stands
                continue
            held.append(sock)
        result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "demo", "--duration", "8", "--no-output"],
                                capture_output=True, text=True, timeout=90)
    finally:
        for sock in held:
            sock.close()
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    frames = [int(n) for n in re.findall(r"frames/s, (\d+) frames", output)]
    assert frames and frames[-1] >= 30, output[-3000:]
