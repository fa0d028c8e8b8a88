"""Every node's parameters are in its YAML file, and every YAML key is a declared parameter."""
from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parent.parent
NODE_FILES = {
    "adc_test_pattern": ("smoke.yaml", "adc_test_pattern.py"),
    "adc_monitor": ("smoke.yaml", "adc_monitor.py"),
    "dca1000_ingest": ("dca1000_ingest.yaml", "dca1000_ingest.py"),
    "range_doppler": ("range_doppler.yaml", "range_doppler.py"),
    "mvdr_pointcloud": ("mvdr_pointcloud.yaml", "mvdr_pointcloud.py"),
    "pose_inference": ("pose_inference.yaml", "pose_inference.py"),
    "sim_ground_truth": ("sim_ground_truth.yaml", "sim_ground_truth.py"),
}


def declared(module: str) -> set[str]:
    source = (REPO / "radarpose_ros" / "nodes" / module).read_text()
    return set(re.findall(r'\.declare\(\s*"(\w+)"', source))


@pytest.mark.parametrize("node", sorted(NODE_FILES))
def test_yaml_matches_declarations(node):
    yaml_name, module = NODE_FILES[node]
    params = yaml.safe_load((REPO / "config" / yaml_name).read_text())[node]["ros__parameters"]
    assert set(params) == declared(module)


def test_every_node_module_is_covered():
    modules = {p.name for p in (REPO / "radarpose_ros" / "nodes").glob("*.py") if p.name != "__init__.py"}
    assert modules == {module for _, module in NODE_FILES.values()}
