"""The demo graph. For now the smoke demo of the foundation: a test-pattern
radar and a monitor, each its own process, exchanging RadarFrame over DDS."""
from __future__ import annotations

from radarpose_ros.launcher import Launcher, NodeFailure, NodeSpec


def run_smoke_demo(duration_s: float = 10.0) -> int:
    specs = [
        NodeSpec("adc_test_pattern", "radarpose_ros.nodes.adc_test_pattern", {"target_range_m": 2.0}),
        NodeSpec("adc_monitor", "radarpose_ros.nodes.adc_monitor"),
    ]
    launcher = Launcher(specs)
    print(f"radarpose demo: a test-pattern radar (target at 2.0 m) -> /radar/adc -> adc_monitor, "
          f"{'until Ctrl-C' if not duration_s else f'for {duration_s:g} s'}", flush=True)
    try:
        launcher.run(duration_s or None)
    except NodeFailure as failure:
        print(f"radarpose demo: {failure}; the other nodes were stopped")
        return 1
    return 0
