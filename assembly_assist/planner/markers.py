"""Plain-data markers of the workcell and of planned tool paths, for RViz and Foxglove.

Each Marker mirrors the fields of a visualization_msgs/Marker that the ROS shell fills in
(namespace, id, type, pose, scale, colour, points); all are in FRAME, metres, RGBA in [0, 1].
Plain Python: no ROS imports here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from assembly_assist.planner import kinematics
from assembly_assist.planner.kinematics import Arm
from assembly_assist.planner.trajectory import Trajectory
from assembly_assist.planner.workcell import Workcell

FRAME = 'j2n6s300_link_base'
KINDS = ('cube', 'cylinder', 'sphere', 'line_strip')
UNTURNED = (0.0, 0.0, 0.0, 1.0)

#: Colours (RGBA) by what is shown; the person's zone is translucent.
COLOURS = {
    'table': (0.55, 0.40, 0.25, 1.0),
    'obstacle': (0.50, 0.50, 0.55, 0.8),
    'person': (0.95, 0.80, 0.65, 0.4),
    'storage_slots': (0.20, 0.45, 0.85, 0.8),
    'tray_slots': (0.20, 0.70, 0.30, 0.8),
    'handover': (0.10, 0.80, 0.20, 1.0),
    'person_zone': (1.00, 0.85, 0.10, 0.2),
    'tool_path': (1.00, 0.50, 0.00, 1.0),
}
#: Size of the discs marking tray slots (m): a marker, not a part's size.
TRAY_SLOT_DISC = (0.06, 0.06, 0.004)
HANDOVER_BALL = 0.04  # m, diameter of the ball at the handover
PATH_WIDTH = 0.005  # m, line width of a tool path


@dataclass(frozen=True)
class Marker:
    """One marker: a shape at a pose (position, quaternion x y z w) or a line through points."""

    namespace: str
    id: int
    kind: str
    position: tuple
    orientation: tuple
    scale: tuple
    colour: tuple
    points: tuple = ()


def workcell_markers(workcell: Workcell, task: str | None = None) -> list:
    """Markers of the obstacles, the task's storage slots, the tray, handover and person zone.

    Obstacles are cubes in a namespace of their own name; storage slots show the part's box as
    it stands there; the person's zone is a translucent ball of the zone radius around the
    handover and around every tray slot. task: None for the workcell's default task.
    """
    task = task or workcell.default_task
    parts = workcell.tasks[task]
    markers = []
    for obstacle in workcell.safety.obstacles_of(task):
        colour = COLOURS.get(obstacle.name, COLOURS['obstacle'])
        markers.append(
            Marker(
                obstacle.name,
                0,
                'cube',
                _point(obstacle.centre),
                UNTURNED,
                _point(obstacle.size),
                colour,
            )
        )
    stored = [(part, slot) for part in parts.values() for slot in part.slots]
    for i, (part, slot) in enumerate(stored):
        centre = slot.position + np.array([0.0, 0.0, part.size[2] / 2.0])
        markers.append(
            Marker(
                'storage_slots',
                i,
                'cube',
                _point(centre),
                _yaw(slot.yaw),
                _point(part.size),
                COLOURS['storage_slots'],
            )
        )
    for i, slot in enumerate(workcell.tray):
        markers.append(
            Marker(
                'tray_slots',
                i,
                'cylinder',
                _point(slot.position),
                _yaw(slot.yaw),
                TRAY_SLOT_DISC,
                COLOURS['tray_slots'],
            )
        )
    handover = workcell.handover.pose[:3, 3]
    markers.append(
        Marker(
            'handover',
            0,
            'sphere',
            _point(handover),
            UNTURNED,
            (HANDOVER_BALL,) * 3,
            COLOURS['handover'],
        )
    )
    diameter = (2.0 * workcell.safety.person_radius,) * 3
    centres = [handover] + [slot.position for slot in workcell.tray]
    for i, centre in enumerate(centres):
        markers.append(
            Marker(
                'person_zone',
                i,
                'sphere',
                _point(centre),
                UNTURNED,
                diameter,
                COLOURS['person_zone'],
            )
        )
    return markers


def tool_path_marker(arm: Arm, trajectory: Trajectory, marker_id: int = 0) -> Marker:
    """A line through the tool positions of every sample of a trajectory (by forward kinematics).

    marker_id: the id in namespace 'tool_path' (one per planned fetch shown at once).
    """
    tool = kinematics.forward(arm, trajectory.positions)[:, :3, 3]
    return Marker(
        'tool_path',
        marker_id,
        'line_strip',
        (0.0, 0.0, 0.0),
        UNTURNED,
        (PATH_WIDTH, 0.0, 0.0),
        COLOURS['tool_path'],
        tuple(_point(p) for p in tool),
    )


def _point(values) -> tuple:
    """Three floats."""
    return tuple(float(v) for v in values[:3])


def _yaw(angle: float) -> tuple:
    """Quaternion (x, y, z, w) of a turn about z by angle (rad)."""
    return (0.0, 0.0, math.sin(angle / 2.0), math.cos(angle / 2.0))
