"""MarkerArrays of skeletons for RViz / Foxglove: joints as spheres, bones as one line list."""
from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from radarpose_ros.core.pose.skeleton import BONES

# Distinct colours for track ids (a qualitative palette); id k takes colour k mod its length.
TRACK_COLOURS = ((0.12, 0.47, 0.71), (1.0, 0.5, 0.05), (0.17, 0.63, 0.17), (0.84, 0.15, 0.16),
                 (0.58, 0.4, 0.74), (0.55, 0.34, 0.29), (0.89, 0.47, 0.76), (0.74, 0.74, 0.13))


def track_colour(track_id: int) -> tuple[float, float, float]:
    return TRACK_COLOURS[int(track_id) % len(TRACK_COLOURS)]


def skeleton_markers(joints: np.ndarray, confidence: np.ndarray, header: Header, namespace: str = "skeleton",
                     color: tuple[float, float, float] = (0.1, 0.8, 0.2), lifetime_s: float = 0.5) -> MarkerArray:
    """Two markers: SPHERE_LIST of the present joints and LINE_LIST of the bones between present joints."""
    present = np.asarray(confidence) > 0
    rgba = ColorRGBA(r=color[0], g=color[1], b=color[2], a=1.0)
    lifetime = Duration(sec=int(lifetime_s), nanosec=int((lifetime_s % 1) * 1e9))
    spheres = Marker(header=header, ns=namespace, id=0, type=Marker.SPHERE_LIST, action=Marker.ADD,
                     lifetime=lifetime, color=rgba)
    spheres.pose.orientation.w = 1.0
    spheres.scale.x = spheres.scale.y = spheres.scale.z = 0.06
    spheres.points = [Point(x=float(x), y=float(y), z=float(z)) for (x, y, z), ok in zip(joints, present) if ok]
    bones = Marker(header=header, ns=namespace, id=1, type=Marker.LINE_LIST, action=Marker.ADD, lifetime=lifetime,
                   color=rgba)
    bones.pose.orientation.w = 1.0
    bones.scale.x = 0.02
    bones.points = [Point(x=float(joints[i][0]), y=float(joints[i][1]), z=float(joints[i][2]))
                    for a, b in BONES if present[a] and present[b] for i in (a, b)]
    return MarkerArray(markers=[spheres, bones])
