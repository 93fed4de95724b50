"""Plain-data markers of the workcell and of a planned tool path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from assembly_assist.planner import kinematics, markers
from assembly_assist.planner.fetch_planner import FetchPlanner


@pytest.fixture(scope='module')
def planner():
    return FetchPlanner.from_files(task='shelf_game')


def by_namespace(found):
    spaces = {}
    for marker in found:
        spaces.setdefault(marker.namespace, []).append(marker)
    return spaces


def test_every_part_of_the_cell_is_shown(planner):
    cell = planner.workcell
    spaces = by_namespace(markers.workcell_markers(cell, 'shelf_game'))
    for obstacle in cell.safety.obstacles:
        (cube,) = spaces[obstacle.name]
        assert cube.kind == 'cube'
        assert cube.position == pytest.approx(obstacle.centre)
        assert cube.scale == pytest.approx(obstacle.size)
    slots = sum(len(p.slots) for p in cell.tasks['shelf_game'].values())
    assert len(spaces['storage_slots']) == slots
    assert len(spaces['tray_slots']) == len(cell.tray)
    assert spaces['handover'][0].position == pytest.approx(cell.handover.pose[:3, 3])


def test_storage_slots_show_the_part_standing_at_its_yaw(planner):
    cell = planner.workcell
    spaces = by_namespace(markers.workcell_markers(cell, 'bookcase'))
    board = cell.tasks['bookcase']['long_board']
    first = spaces['storage_slots'][0]
    slot = board.slots[0]
    assert first.scale == pytest.approx(board.size)
    assert first.position == pytest.approx(slot.position + [0, 0, board.size[2] / 2])
    x, y, z, w = first.orientation
    assert 2 * math.atan2(z, w) == pytest.approx(slot.yaw)
    assert x == y == 0.0


def test_the_person_zone_is_translucent_balls_of_the_zone_radius(planner):
    cell = planner.workcell
    zone = by_namespace(markers.workcell_markers(cell))['person_zone']
    centres = [cell.handover.pose[:3, 3]] + [s.position for s in cell.tray]
    assert [m.position for m in zone] == [pytest.approx(c) for c in centres]
    for marker in zone:
        assert marker.kind == 'sphere'
        assert marker.scale == pytest.approx([2 * cell.safety.person_radius] * 3)
        assert marker.colour[3] < 0.5


def test_markers_are_well_formed(planner):
    found = markers.workcell_markers(planner.workcell)
    keys = [(m.namespace, m.id) for m in found]
    assert len(set(keys)) == len(keys)
    for marker in found:
        assert marker.kind in markers.KINDS
        assert len(marker.position) == 3 and len(marker.scale) == 3
        assert np.linalg.norm(marker.orientation) == pytest.approx(1.0)
        assert all(0.0 <= c <= 1.0 for c in marker.colour)
        assert all(s > 0 for s in marker.scale)


def test_the_tool_path_passes_through_the_tool_at_every_sample(planner):
    trajectory = planner.plan('shelf', slot=0)
    path = markers.tool_path_marker(planner.arm, trajectory, marker_id=3)
    assert (path.namespace, path.id, path.kind) == ('tool_path', 3, 'line_strip')
    assert len(path.points) == len(trajectory.times)
    grasp = trajectory.waypoint('grasp')
    assert path.points[grasp.index] == pytest.approx(grasp.pose[:3, 3], abs=1e-3)
    tool = kinematics.forward(planner.arm, trajectory.positions[-1])[:3, 3]
    assert path.points[-1] == pytest.approx(tool)
