"""Where the package's shared files (config/, launch/) are, on any install."""
from __future__ import annotations

import sys
from pathlib import Path

PACKAGE = "radarpose_ros"
_SOURCE_ROOT = Path(__file__).resolve().parent.parent


def share_dir() -> Path:
    """share/radarpose_ros of the ament install, else of this venv, else the source tree."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            return Path(get_package_share_directory(PACKAGE))
        except (PackageNotFoundError, ValueError, LookupError, OSError):
            pass
    except ImportError:
        pass
    venv_share = Path(sys.prefix) / "share" / PACKAGE
    if (venv_share / "config").is_dir():
        return venv_share
    return _SOURCE_ROOT


def config_path(name: str) -> Path:
    """A file in config/, e.g. config_path('awr1843_pose.cfg')."""
    return share_dir() / "config" / name


DEFAULT_RADAR_CFG = "awr1843_pose.cfg"
# Trained on simulated sessions through our own raw-ADC chain: the model for our point clouds.
DEFAULT_POSE_MODEL = "pose_sim.onnx"
