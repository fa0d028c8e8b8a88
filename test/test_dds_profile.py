"""The graph's Fast DDS profile (config/fastdds_profiles.xml): used unless the environment chose
otherwise, and a wrong choice is one clear error."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

from radarpose_ros.paths import config_path
from radarpose_ros.ros.dds import CHOICE_ENV, FASTDDS_PROFILES_ENV, use_graph_dds_profile


def test_the_graph_profile_is_used_unless_someone_chose_otherwise(tmp_path):
    environ: dict[str, str] = {}
    assert use_graph_dds_profile(environ) == str(config_path("fastdds_profiles.xml"))
    assert environ == {FASTDDS_PROFILES_ENV: str(config_path("fastdds_profiles.xml"))}
    mine = {FASTDDS_PROFILES_ENV: "/etc/my_profiles.xml"}
    assert use_graph_dds_profile(mine) is None and mine == {FASTDDS_PROFILES_ENV: "/etc/my_profiles.xml"}
    cyclone = {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}
    assert use_graph_dds_profile(cyclone) is None and FASTDDS_PROFILES_ENV not in cyclone
    off = {CHOICE_ENV: "none"}
    assert use_graph_dds_profile(off) is None and FASTDDS_PROFILES_ENV not in off
    other = tmp_path / "other.xml"
    other.write_text("<profiles/>")
    chosen = {CHOICE_ENV: str(other), "RMW_IMPLEMENTATION": "rmw_fastrtps_dynamic_cpp"}
    assert use_graph_dds_profile(chosen) == str(other) and chosen[FASTDDS_PROFILES_ENV] == str(other)
    with pytest.raises(ValueError, match=f"{CHOICE_ENV}=/no/such.xml: no such file"):
        use_graph_dds_profile({CHOICE_ENV: "/no/such.xml"})


def test_the_profile_is_well_formed_and_names_the_graphs_topics():
    import xml.etree.ElementTree as ET

    root = ET.parse(config_path("fastdds_profiles.xml")).getroot()
    ns = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    readers = {r.get("profile_name") for r in root.findall("f:data_reader", ns)}
    assert readers == {"/radar/detections", "/radar/points", "/radar/skeleton"}
    period = root.find("f:participant/f:rtps/f:builtin/f:discovery_config/f:leaseAnnouncement", ns)
    assert period.find("f:sec", ns).text == "0" and period.find("f:nanosec", ns).text == "500000000"


def test_a_node_with_a_missing_profile_stops_with_one_clear_error():
    env = {k: v for k, v in os.environ.items() if k != FASTDDS_PROFILES_ENV}
    env[CHOICE_ENV] = "/no/such/profiles.xml"
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.nodes.pose_inference"], env=env,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert f"{CHOICE_ENV}=/no/such/profiles.xml: no such file" in result.stderr
    assert "Traceback" not in result.stderr
