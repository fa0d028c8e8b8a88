"""The motion a session names: motion-capture clip files (core.sim.motion) and procedural clips
(core.sim.procedural), loaded in one call. No ROS import."""
from __future__ import annotations

from pathlib import Path

from radarpose_ros.core.sim.motion import MotionClip, MotionClipError
from radarpose_ros.core.sim.procedural import is_procedural, procedural_clip


def load_clips(paths, duration_s: float = 20.0, seed: int | None = 0) -> list[MotionClip]:
    """Every clip of ``paths`` (files, or folders whose ``*.npz`` are all taken, in name order); an entry
    ``procedural:KIND`` is a clip of core.sim.procedural made for ``duration_s`` and ``seed``."""
    clips: list[MotionClip] = []
    for path in paths:
        if is_procedural(path):
            try:
                clips.append(procedural_clip(path, duration_s, seed))
            except ValueError as error:
                raise MotionClipError(str(error)) from None
            continue
        path = Path(path)
        files = sorted(path.glob("*.npz")) if path.is_dir() else [path]
        if path.is_dir() and not files:
            raise MotionClipError(f"{path}: a folder without .npz clips")
        clips.extend(MotionClip.load(f) for f in files)
    return clips
