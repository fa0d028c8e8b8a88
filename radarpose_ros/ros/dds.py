"""The graph's Fast DDS settings (config/fastdds_profiles.xml), applied before a process's first
participant exists.

A node killed mid-stream and started again resumed in 1-11 s with Fast DDS's defaults, 2 s at most
with this file (docs/reliability.md, "Restarts"). The file is used only when nobody chose otherwise:
``FASTRTPS_DEFAULT_PROFILES_FILE`` already set (the user's own profiles win), an RMW other than Fast
DDS, or ``RADARPOSE_FASTDDS_PROFILE=none``. ``RADARPOSE_FASTDDS_PROFILE=<path>`` uses another file.
"""
from __future__ import annotations

import os
from collections.abc import MutableMapping
from pathlib import Path

from radarpose_ros.paths import config_path

PROFILE_FILE = "fastdds_profiles.xml"
FASTDDS_PROFILES_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"  # Fast DDS 2.x, as in ROS 2 Jazzy
CHOICE_ENV = "RADARPOSE_FASTDDS_PROFILE"
_OFF = {"none", "off", "0", "false", "no"}


def use_graph_dds_profile(environ: MutableMapping[str, str] = os.environ) -> str | None:
    """Point Fast DDS at the graph's profile file unless the environment decided otherwise (module
    docstring). Returns the file now in use, None when this left the environment as it was. A
    ``RADARPOSE_FASTDDS_PROFILE`` naming a file that does not exist is a ValueError naming it."""
    choice = environ.get(CHOICE_ENV, "").strip()
    if choice.lower() in _OFF or environ.get(FASTDDS_PROFILES_ENV):
        return None
    if not environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp").startswith("rmw_fastrtps"):
        return None
    path = Path(choice) if choice else config_path(PROFILE_FILE)
    if not path.is_file():
        if choice:
            raise ValueError(f"{CHOICE_ENV}={choice}: no such file (a Fast DDS XML profile, or 'none')")
        return None  # an install without config/: Fast DDS's defaults
    environ[FASTDDS_PROFILES_ENV] = str(path)
    return str(path)
