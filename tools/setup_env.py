#!/usr/bin/env python3
"""One-command development setup: ``make setup`` runs this with the system python3.

It makes ``.venv`` look like a ROS 2 Jazzy install prefix (``share/``, ``lib/``)
built from the PyPI wheels, then:

1. installs the pinned requirements (``requirements.txt``);
2. repairs the wheels' CMake exports, which name the wheel build host's Python
   (``/opt/python/cp3XX-cp3XX/...``) -- inside ``.venv`` only;
3. generates and builds the ``radarpose_msgs`` interface package (``msg_defs/``)
   with CMake into the ``.venv`` prefix;
4. installs radarpose_ros in editable mode (the ``radarpose`` command and one
   console script per node) and registers it in the ament resource index so
   that ``get_package_share_directory('radarpose_ros')`` finds ``config/``.

Every step is skipped when its inputs have not changed (hash stamps in
``.venv/.radarpose-stamps``), so a second run takes about a second. Problems a
user can fix (no cmake, no compiler, a Python the ROS wheels do not support)
are reported as one sentence, not as a CMake trace.
"""
from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# RADARPOSE_VENV: another venv folder (`make test-apt` sets up .venv-apt), RADARPOSE_PINS: a file of pins
# that replace requirements.txt's for the same packages (tools/ubuntu_noble_pins.txt: Ubuntu 24.04's).
VENV = ROOT / os.environ.get("RADARPOSE_VENV", ".venv")
PIN_OVERRIDES = Path(os.environ["RADARPOSE_PINS"]) if os.environ.get("RADARPOSE_PINS") else None
STAMPS = VENV / ".radarpose-stamps"
MSG_BUILD = VENV / "build" / "radarpose_msgs"
LOG_DIR = VENV / "log"
SUPPORTED_PYTHONS = ((3, 10), (3, 11), (3, 12))  # the ROS 2 Jazzy wheels are cp310-cp312

# The wheels were built under /opt/python/cp3XX-cp3XX (manylinux images).
WHEEL_BUILD_PYTHON = re.compile(r"/opt/python/cp3\d+-cp3\d+(?P<rest>/[^;\"\s)]*)?")


class SetupError(Exception):
    """A problem the user can fix; its message is the whole report."""


def venv_python() -> Path:
    return VENV / "bin" / "python"


def run(cmd: list[str], log_name: str, env: dict[str, str] | None = None, cwd: Path | None = None) -> None:
    """Run a command with its output in .venv/log/<log_name>.log; raise SetupError on failure."""
    LOG_DIR.mkdir(parents=True, exist_ok=True)
    log_path = LOG_DIR / f"{log_name}.log"
    with log_path.open("w") as log:
        result = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, env=env, cwd=cwd)
    if result.returncode != 0:
        tail = log_path.read_text(errors="replace").splitlines()[-25:]
        raise SetupError(
            f"step '{log_name}' failed (exit {result.returncode}); last lines of {log_path}:\n"
            + "\n".join("    " + line for line in tail)
        )


def digest(paths: list[Path]) -> str:
    h = hashlib.sha256()
    for path in sorted(paths):
        h.update(str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path).encode())
        h.update(path.read_bytes())
    h.update(sys.version.encode())
    return h.hexdigest()


def up_to_date(name: str, value: str) -> bool:
    stamp = STAMPS / name
    return stamp.exists() and stamp.read_text() == value


def mark_done(name: str, value: str) -> None:
    STAMPS.mkdir(parents=True, exist_ok=True)
    (STAMPS / name).write_text(value)


def check_prerequisites() -> None:
    if sys.version_info[:2] not in SUPPORTED_PYTHONS:
        supported = ", ".join(f"{a}.{b}" for a, b in SUPPORTED_PYTHONS)
        raise SetupError(
            f"Python {sys.version_info[0]}.{sys.version_info[1]} is not supported: the ROS 2 Jazzy "
            f"wheels exist for Python {supported}; run `make setup PYTHON=python3.X` with one of those."
        )
    if shutil.which("cmake") is None:
        raise SetupError("cmake was not found on PATH; install it (Debian: apt-get install cmake) and run make setup again.")
    for compiler in ("cc", "c++"):
        if shutil.which(compiler) is None and shutil.which({"cc": "gcc", "c++": "g++"}[compiler]) is None:
            raise SetupError(
                f"no {'C' if compiler == 'cc' else 'C++'} compiler was found ({compiler}); the message "
                "package needs one (Debian: apt-get install build-essential)."
            )


def create_venv() -> None:
    if venv_python().exists():
        return
    print(f"setup: creating {VENV.name}", flush=True)
    run([sys.executable, "-m", "venv", str(VENV)], "venv")


def pinned_requirements(requirements: str, overrides: str) -> str:
    """requirements.txt's text with the pins of the packages ``overrides`` names replaced by its pins."""
    def name(line: str) -> str:
        return re.split(r"[=<>!~\[; ]", line.strip(), maxsplit=1)[0].lower().replace("_", "-")

    pins = {name(line): line.strip() for line in overrides.splitlines() if line.strip() and not line.startswith("#")}
    lines = [pins.get(name(line), line) if line.strip() and not line.startswith("#") else line
             for line in requirements.splitlines()]
    return "\n".join(lines) + "\n"


def install_requirements() -> None:
    requirements = ROOT / "requirements.txt"
    key = digest([requirements] + ([PIN_OVERRIDES] if PIN_OVERRIDES else []))
    if up_to_date("requirements", key):
        return
    if PIN_OVERRIDES:
        resolved = VENV / "requirements-resolved.txt"
        resolved.write_text(pinned_requirements(requirements.read_text(), PIN_OVERRIDES.read_text()))
        requirements = resolved
    print(f"setup: installing pinned requirements into {VENV.name} (ROS 2 Jazzy wheels, numpy, scipy, ...)",
          flush=True)
    run([str(venv_python()), "-m", "pip", "install", "--disable-pip-version-check", "-r", str(requirements)], "pip")
    mark_done("requirements", key)
    # New wheels bring new CMake exports to repair and invalidate the message build.
    for stamp in ("cmake-fix", "msgs"):
        (STAMPS / stamp).unlink(missing_ok=True)


def venv_paths() -> dict[str, str]:
    code = (
        "import json, sys, sysconfig, numpy;"
        "print(json.dumps({'include': sysconfig.get_paths()['include'],"
        " 'numpy_include': numpy.get_include(), 'purelib': sysconfig.get_paths()['purelib'],"
        " 'base_prefix': sys.base_prefix}))"
    )
    out = subprocess.run([str(venv_python()), "-c", code], check=True, capture_output=True, text=True).stdout
    import json

    return json.loads(out.strip().splitlines()[-1])


def fix_build_host_paths(text: str, paths: dict[str, str]) -> str:
    """A CMake export of the wheels with the build host's Python paths (/opt/python/cp3X-cp3X/...) turned
    into this machine's (``paths``: venv_paths())."""

    def replacement(match: re.Match[str]) -> str:
        rest = match.group("rest") or ""
        if rest.startswith("/include/python"):
            return paths["include"]
        if re.search(r"/site-packages/numpy/_?core/include", rest):
            # The wheels were built against numpy 2 (numpy/_core/include); numpy 1.x (Ubuntu 24.04's
            # 1.26) keeps its headers in numpy/core/include: take this machine's numpy's own.
            return paths["numpy_include"] + rest.split("/include", 1)[1]
        if "/site-packages/" in rest:
            return paths["purelib"] + rest.split("/site-packages", 1)[1]
        return paths["base_prefix"] + rest

    return WHEEL_BUILD_PYTHON.sub(replacement, text)


def repair_wheel_cmake_exports() -> None:
    """Point the wheels' CMake exports at this machine's Python instead of the build host's."""
    if up_to_date("cmake-fix", "done"):
        return
    paths = venv_paths()
    fixed = 0
    for cmake_file in (VENV / "share").glob("*/cmake/*.cmake"):
        text = cmake_file.read_text()
        if "/opt/python/" not in text:
            continue
        cmake_file.write_text(fix_build_host_paths(text, paths))
        fixed += 1
    if fixed:
        print(f"setup: repaired the build-host Python paths in {fixed} CMake exports inside {VENV.name}", flush=True)
    mark_done("cmake-fix", "done")


def ros_env() -> dict[str, str]:
    env = dict(os.environ)
    prefix = str(VENV)
    env["AMENT_PREFIX_PATH"] = prefix
    env["CMAKE_PREFIX_PATH"] = prefix
    env["PATH"] = f"{VENV / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env["VIRTUAL_ENV"] = prefix
    return env


def build_messages() -> None:
    sources = [p for p in (ROOT / "msg_defs").rglob("*") if p.is_file()]
    key = digest(sources)
    if up_to_date("msgs", key):
        return
    print(f"setup: generating and building radarpose_msgs (msg_defs/) into {VENV.name}", flush=True)
    build_interface_package(ROOT / "msg_defs", MSG_BUILD, "msgs")
    mark_done("msgs", key)


def build_interface_package(source: Path, build: Path, log_name: str) -> None:
    """CMake-build an ament interface package into the .venv prefix (out of its source tree)."""
    if build.exists():
        shutil.rmtree(build)
    env = ros_env()
    run(
        [
            "cmake", "-S", str(source), "-B", str(build),
            f"-DCMAKE_INSTALL_PREFIX={VENV}", f"-DPython3_EXECUTABLE={venv_python()}",
            "-DBUILD_TESTING=OFF", "-DCMAKE_BUILD_TYPE=Release",
        ],
        f"{log_name}-configure", env=env,
    )
    run(["cmake", "--build", str(build), "-j", str(os.cpu_count() or 2)], f"{log_name}-build", env=env)
    run(["cmake", "--install", str(build)], f"{log_name}-install", env=env)


def install_package() -> None:
    key = digest([ROOT / "setup.py", ROOT / "setup.cfg", ROOT / "package.xml", *sorted((ROOT / "launch").glob("*.py"))])
    if up_to_date("package", key):
        return
    print("setup: installing radarpose_ros in editable mode", flush=True)
    run(
        [str(venv_python()), "-m", "pip", "install", "--disable-pip-version-check", "--no-deps",
         "--no-build-isolation", "-e", str(ROOT)],
        "pip-editable",
    )
    # setup.cfg puts the console scripts where `ros2 run` looks (lib/radarpose_ros);
    # link them into .venv/bin as well so that they are on the venv's PATH.
    for script in (VENV / "lib" / "radarpose_ros").glob("*"):
        link = VENV / "bin" / script.name
        if link.is_symlink() or link.exists():
            link.unlink()
        link.symlink_to(script)
    # Make the venv prefix answer ament index queries for radarpose_ros as an
    # installed package would: share/radarpose_ros -> config/, launch/, package.xml.
    # launch/ is a folder of links to the files: `ros2 launch` walks the share folder and does not
    # follow a linked folder.
    share = VENV / "share" / "radarpose_ros"
    share.mkdir(parents=True, exist_ok=True)
    for name in ("config", "launch", "package.xml"):
        link = share / name
        if link.is_symlink() or link.is_file():
            link.unlink()
        elif link.is_dir():
            shutil.rmtree(link)
        if name == "launch":
            link.mkdir()
            for launch_file in sorted((ROOT / "launch").glob("*.py")):
                (link / launch_file.name).symlink_to(launch_file)
        else:
            link.symlink_to(ROOT / name)
    marker = VENV / "share" / "ament_index" / "resource_index" / "packages" / "radarpose_ros"
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.touch()
    mark_done("package", key)


# The ROS 2 launch and command-line tools (not on PyPI): pure-Python packages from their Jazzy sources
# in ../shared/vendor/ros2-jazzy (its README), installed as dependencies: `ros2 launch`, `ros2 topic`,
# `ros2 param`, `ros2 node`, `ros2 run`, `ros2 interface` then work against the venv's graph.
def _vendor() -> Path:
    if os.environ.get("RADARPOSE_ROS2_VENDOR"):
        return Path(os.environ["RADARPOSE_ROS2_VENDOR"])
    beside = ROOT.parent / "shared" / "vendor" / "ros2-jazzy"
    return beside if beside.is_dir() else Path("/work/shared/vendor/ros2-jazzy")  # a clone elsewhere


VENDOR = _vendor()
ROS_TOOL_PACKAGES = (
    "launch/launch", "launch/launch_xml", "launch/launch_yaml", "launch_ros/launch_ros", "launch_ros/ros2launch",
    "ros2cli/ros2cli", "ros2cli/ros2topic", "ros2cli/ros2node", "ros2cli/ros2param", "ros2cli/ros2pkg",
    "ros2cli/ros2run", "ros2cli/ros2interface", "ros2cli/ros2service", "rosidl_runtime_py",
)


def install_ros_tools() -> None:
    sources = [VENDOR / name for name in ROS_TOOL_PACKAGES]
    missing = [str(path) for path in sources if not (path / "setup.py").exists()]
    if missing:
        print(f"setup: the ROS 2 launch and command-line tools are not installed ({missing[0]} is missing); "
              "the tests that run `ros2 launch` and `ros2 topic` will say so", flush=True)
        return
    interfaces = VENDOR / "rcl_interfaces" / "composition_interfaces"
    key = digest([path / "package.xml" for path in sources] + [interfaces / "package.xml",
                                                                 ROOT / "tools" / "setup_env.py"])
    if up_to_date("ros-tools", key):
        return
    print(f"setup: building composition_interfaces (launch_ros needs it) into {VENV.name}", flush=True)
    build_interface_package(interfaces, VENV / "build" / "composition_interfaces", "composition-interfaces")
    print("setup: installing ros2 launch / topic / param / node / run from ../shared/vendor/ros2-jazzy", flush=True)
    # Built from copies: the vendored sources stay untouched (pip builds local folders in place).
    scratch = VENV / "build" / "ros-tools"
    shutil.rmtree(scratch, ignore_errors=True)
    copies = []
    for path in sources:
        copy = scratch / path.name
        shutil.copytree(path, copy)
        copies.append(str(copy))
    run([str(venv_python()), "-m", "pip", "install", "--disable-pip-version-check", "--no-deps", *copies],
        "ros-tools")
    shutil.rmtree(scratch, ignore_errors=True)
    mark_done("ros-tools", key)


def verify() -> None:
    code = "import rclpy, radarpose_msgs.msg, radarpose_ros, sensor_msgs.msg, rosbags, onnxruntime"
    run([str(venv_python()), "-c", code], "verify", env=ros_env())


def main() -> int:
    try:
        check_prerequisites()
        create_venv()
        install_requirements()
        repair_wheel_cmake_exports()
        build_messages()
        install_package()
        install_ros_tools()
        verify()
    except SetupError as error:
        print(f"setup failed: {error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
