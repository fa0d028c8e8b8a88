"""The demo graph, one process per node over DDS, with no radar attached.

Today: a fake DCA1000 streams the study's raw frames (a point-target test
pattern) over UDP on loopback -> dca1000_ingest (configures the fake card,
assembles frames by byte count) -> /radar/adc -> range_doppler (CFAR) ->
/radar/detections -> mvdr_pointcloud -> /radar/points -> pose_inference ->
/radar/skeleton; adc_monitor decodes the frames and the clouds and prints what
it sees. The scene is a point target, not a person, until the simulator
exists: the skeletons show the graph running, not pose accuracy.
"""
from __future__ import annotations

import sys

from radarpose_ros.launcher import Launcher, NodeFailure, NodeSpec, ProcessSpec

FAKE_DCA_IP = "127.0.0.2"
HOST_IP = "127.0.0.1"


def demo_specs(target_range_m: float = 2.0) -> list:
    return [
        ProcessSpec("fake_dca1000", [sys.executable, "-m", "radarpose_ros.cli", "fake-dca", "--host-ip", HOST_IP,
                                     "--bind-ip", FAKE_DCA_IP, "--range", str(target_range_m)]),
        NodeSpec("dca1000_ingest", "radarpose_ros.nodes.dca1000_ingest",
                 {"host_ip": HOST_IP, "dca_ip": FAKE_DCA_IP, "configure_dca": True, "dca_timeout_s": 3.0},
                 delay_s=1.0),
        NodeSpec("range_doppler", "radarpose_ros.nodes.range_doppler"),
        NodeSpec("mvdr_pointcloud", "radarpose_ros.nodes.mvdr_pointcloud"),
        NodeSpec("pose_inference", "radarpose_ros.nodes.pose_inference"),
        NodeSpec("adc_monitor", "radarpose_ros.nodes.adc_monitor"),
    ]


def run_demo(duration_s: float = 10.0) -> int:
    launcher = Launcher(demo_specs())
    print("radarpose demo: fake DCA1000 (target at 2.0 m) --UDP--> dca1000_ingest --/radar/adc--> range_doppler "
          "--/radar/detections--> mvdr_pointcloud --/radar/points--> pose_inference --/radar/skeleton--> "
          "adc_monitor, "
          f"{'until Ctrl-C' if not duration_s else f'for {duration_s:g} s'}", flush=True)
    try:
        launcher.run(duration_s or None)
    except NodeFailure as failure:
        print(f"radarpose demo: {failure}; the other nodes were stopped")
        return 1
    return 0
