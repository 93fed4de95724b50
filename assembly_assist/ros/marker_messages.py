"""visualization_msgs/MarkerArray of the plain markers of ``assembly_assist.planner.markers``.

Translation only: which markers there are, where and in which colour is the planner layer's.
"""

from __future__ import annotations

from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from assembly_assist.planner.markers import FRAME

TYPES = {
    'cube': Marker.CUBE,
    'cylinder': Marker.CYLINDER,
    'sphere': Marker.SPHERE,
    'line_strip': Marker.LINE_STRIP,
}


def to_marker(marker, stamp) -> Marker:
    """The Marker message of one plain marker (frame FRAME, action ADD, forever)."""
    message = Marker()
    message.header.frame_id = FRAME
    message.header.stamp = stamp
    message.ns = marker.namespace
    message.id = marker.id
    message.type = TYPES[marker.kind]
    message.action = Marker.ADD
    message.pose = Pose(
        position=Point(x=marker.position[0], y=marker.position[1], z=marker.position[2]),
        orientation=Quaternion(
            x=marker.orientation[0],
            y=marker.orientation[1],
            z=marker.orientation[2],
            w=marker.orientation[3],
        ),
    )
    message.scale = Vector3(x=marker.scale[0], y=marker.scale[1], z=marker.scale[2])
    message.color = ColorRGBA(
        r=marker.colour[0], g=marker.colour[1], b=marker.colour[2], a=marker.colour[3]
    )
    message.points = [Point(x=p[0], y=p[1], z=p[2]) for p in marker.points]
    return message


def to_marker_array(markers, stamp) -> MarkerArray:
    """The MarkerArray of plain markers, all stamped ``stamp``."""
    return MarkerArray(markers=[to_marker(m, stamp) for m in markers])
