"""MarkerArrays of skeletons for RViz / Foxglove: joints as spheres, bones as one line list."""
from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from radarpose_ros.core.skeleton import BONES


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
