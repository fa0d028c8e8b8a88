"""`make setup` explains missing prerequisites in one sentence, before touching anything; rosdep resolves
every key of the packages for a real ROS install."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO, load_tool


def run_setup(path_dirs: list[Path]) -> subprocess.CompletedProcess:
    env = dict(os.environ, PATH=os.pathsep.join(str(p) for p in path_dirs))
    return subprocess.run([sys.executable, str(REPO / "tools" / "setup_env.py")], env=env,
                          capture_output=True, text=True, timeout=60)


def test_missing_cmake_is_one_sentence(tmp_path):
    result = run_setup([tmp_path])
    assert result.returncode == 1
    assert result.stderr.strip().splitlines() == [
        "setup failed: cmake was not found on PATH; install it (Debian: apt-get install cmake) and run make setup again."
    ]


def test_missing_compiler_is_one_sentence(tmp_path):
    (tmp_path / "cmake").symlink_to(shutil.which("cmake"))
    result = run_setup([tmp_path])
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "no C compiler was found" in lines[0]


def test_second_setup_is_quick_and_changes_nothing():
    stamps = Path(sys.prefix) / ".radarpose-stamps"
    before = {p.name: p.read_text() for p in stamps.iterdir()}
    result = subprocess.run([sys.executable, str(REPO / "tools" / "setup_env.py")], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout == ""  # every step was up to date
    assert {p.name: p.read_text() for p in stamps.iterdir()} == before


def test_every_rosdep_key_of_both_packages_resolves_for_jazzy_on_noble(tmp_path):
    """`rosdep install` on Ubuntu 24.04 / Jazzy (the Jetson's container, an apt install): every key of
    package.xml and msg_defs/package.xml resolves, against the offline rosdistro rules in ../shared/vendor."""
    rules = REPO.parent / "shared" / "vendor" / "rosdistro"
    if not rules.is_dir():  # a clone that is not beside shared/
        rules = Path("/work/shared/vendor/rosdistro")
    rosdep = Path(sys.prefix) / "bin" / "rosdep"
    if not (rules / "index-v4.yaml").exists() or not rosdep.exists():
        pytest.skip("the offline rosdistro rules or rosdep are not installed")
    (tmp_path / "sources").mkdir()
    (tmp_path / "sources" / "10-offline.list").write_text(
        f"yaml file://{rules}/rosdep/base.yaml\nyaml file://{rules}/rosdep/python.yaml\n")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("AMENT_", "ROS_", "CMAKE_PREFIX"))}
    env = dict(env, ROSDISTRO_INDEX_URL=f"file://{rules}/index-v4.yaml", ROS_DISTRO="jazzy",
               ROSDEP_SOURCE_PATH=str(tmp_path / "sources"), ROS_HOME=str(tmp_path / "home"))
    update = subprocess.run([str(rosdep), "update", "--rosdistro", "jazzy"], capture_output=True, text=True,
                            env=env, timeout=120)
    assert update.returncode == 0, update.stdout + update.stderr
    # Every key resolved on its own (`rosdep install --simulate` would leave out what this machine has).
    keys = subprocess.run([str(rosdep), "keys", "--from-paths", str(REPO), str(REPO / "msg_defs")],
                          capture_output=True, text=True, env=env, timeout=120)
    assert keys.returncode == 0, keys.stdout + keys.stderr
    ours = {"radarpose_msgs", "radarpose_ros"}
    wanted = sorted(set(keys.stdout.split()) - ours)
    assert {"rclpy", "python3-onnxruntime-pip", "python3-rosbags-pip", "launch_ros"} <= set(wanted), wanted
    result = subprocess.run([str(rosdep), "resolve", *wanted, "--os=ubuntu:noble", "--rosdistro", "jazzy"],
                            capture_output=True, text=True, env=env, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "ERROR" not in result.stdout + result.stderr
    assert "ros-jazzy-rclpy" in result.stdout and "onnxruntime" in result.stdout and "rosbags" in result.stdout


def test_the_wheels_cmake_paths_are_this_machines_for_numpy_2_and_numpy_1():
    """The ROS wheels' CMake exports name the build host's Python (/opt/python/cp311-cp311/...) and numpy 2's
    header folder; setup points them at this machine's, also when its numpy is 1.x (Ubuntu 24.04: 1.26,
    headers in numpy/core/include)."""
    setup_env = load_tool("setup_env")
    text = ('INTERFACE_INCLUDE_DIRECTORIES "/opt/python/cp311-cp311/include/python3.11;'
            '/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"\n'
            'set(_IMPORT_PREFIX "/opt/python/cp311-cp311/lib/python3.11/site-packages/rclpy")')
    for numpy_include in ("/v/lib/python3.12/site-packages/numpy/_core/include",
                          "/v/lib/python3.12/site-packages/numpy/core/include"):
        paths = {"include": "/usr/include/python3.12", "numpy_include": numpy_include,
                 "purelib": "/v/lib/python3.12/site-packages", "base_prefix": "/usr"}
        fixed = setup_env.fix_build_host_paths(text, paths)
        assert "/opt/python" not in fixed
        assert f"/usr/include/python3.12;{numpy_include}\"" in fixed, fixed
        assert "/v/lib/python3.12/site-packages/rclpy" in fixed
