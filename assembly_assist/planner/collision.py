"""Collision checks of a fetch with FCL: the arm's links, the carried part, the workcell's boxes.

The arm's shapes are the `<collision>` cylinders and spheres of the URDF, placed by our own
forward kinematics of its joint tree (the fingers at FINGER_ANGLE); the obstacles are the
workcell's boxes, the parts left in storage (every slot's part as it stands there, but the
grasped one and those of its type taken before it in turn) and the parts staged on the tray
(a fetch's ``staged``: each part's box as it was put down); the part to be grasped stands in
its slot until the 'grasp' waypoint, an obstacle of its own (`to_grasp`); the carried part is
its bounding box, held by the tool from the 'grasp' to the 'release' waypoint as it stood in
its slot, and from the release on an obstacle where it was put down (the person holds it there
at the handover). Every checked pair keeps ``safety.clearance``.

Not every sample is checked. Between two checked samples a and b, no point of a shape moves
farther than its *sweep bound*, sum_j V_j R_j: V_j is joint j's travel from a to b (the summed
|dq_j| of the samples between), R_j the farthest the shape gets from joint j's axis meanwhile
(its distance at a plus its bounding radius plus what the joints after j add, and never more
than the joint offsets along the chain plus that radius). A joint moving both shapes of a pair
leaves their distance unchanged and is left out. So a pair whose distance at a exceeds its
clearance plus the two shapes' bounds is clear on [a, b]; otherwise the interval is cut into
PARTS pieces at newly checked samples, down to neighbouring samples. The result is exact at
every sample: no collision is missed, and a pair keeping the clearance at every sample is never
reported. Cheap lower and upper bounds in numpy (bounding balls, then the distance between
segments inside the shapes) spare FCL the pairs they settle. A check of a range of samples
(`check_range`, as the planner checks a fetch's free segment and its fixed part apart) cuts
every pair's segments to the range and starts its checked samples at the range's first.

Allowed contacts (not checked, or checked at zero clearance):
- links on either side of a joint, and the pairs Kinova's MoveIt configuration of the j2n6s300
  disables (kinova-ros j2n6s300_moveit_config/config/j2n6s300.srdf: adjacent or never in
  collision): of the arm's own pairs only SELF_PAIRS are checked;
- shapes that no arm joint moves (the base, mounted on the table) against obstacles, and the
  fingers among themselves (fixed here);
- the carried part against the hand and the fingers holding it, and the part to be grasped
  against them after the waypoint before the grasp (they close around it). Their shapes
  are coarser than the hand: link 6's cylinder encloses the finger region, so at the grasp
  the long column's top, 50 mm above the tool point, is 11 mm inside it, and the open
  fingertips reach 1.1 mm into a board's edge; a finer hand model would let these pairs be
  checked at zero clearance instead;
- the carried part against its supports, the workcell's obstacles and the parts in storage
  (never a staged part) within the clearance of it at the grasp (it stands on or in them) from
  the grasp to the next waypoint (the lift), and those within the clearance of it at the
  release from the waypoint before the release to the release (a part put down), as MoveIt
  Task Constructor allows the object and its support surface during the lift;
- the hand and fingers against those supports, from the waypoint before the grasp to the one
  after it (and likewise around the release): they may come closer than the clearance, but
  must not touch;
- the hand and fingers against the part put down, from the release to the next waypoint (the
  withdraw's end): they slide straight up off it (the planner's withdraw, a line within 2 mm),
  so that a part reaching into the open hand is not dragged; the other links keep the
  clearance from it from the release on.
Plain Python: no ROS imports here.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import fcl
import numpy as np

from assembly_assist.io.resources import ARM_URDF, bundled_path
from assembly_assist.planner import kinematics
from assembly_assist.planner.errors import PlanningError
from assembly_assist.planner.kinematics import JOINT_NAMES, TOOL_LINK, Arm
from assembly_assist.planner.trajectory import Trajectory  # a FetchTrajectory (its part, task)
from assembly_assist.planner.workcell import PartType, Workcell, WorkcellError

#: Finger joint angle of the collision model (rad): 0 is open in kinova-ros.
FINGER_ANGLE = 0.0
#: Samples between checked samples before any cut (0.25 s at 100 Hz). Against 50, alternating
#: on the bundled fetches: a whole fetch's check as fast, a free segment's 10-15 % faster (it
#: ends next to the stored parts, where pairs are cut down to neighbouring samples).
STEP = 25
#: Pieces an unsettled interval is cut into.
PARTS = 4
#: Points along a shape's spine for the lower bound of its distance to an obstacle box.
SPINE_POINTS = 9
#: A box's corners in units of its half sizes.
CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
#: Added to a body's computed distance from a joint axis (m): more than the rounding of the
#: expanded form (`axis_distances`; measured below 1e-13 m, at worst the square root of a few
#: ulps of the squared terms, some 3e-8 m, for a centre next to an axis).
AXIS_ROUNDING = 1e-6
#: How the carried part's body is named: this, then its part type.
CARRIED = 'carried '
#: Links the carried part is never checked against: they hold it.
HOLDING_LINKS = ('j2n6s300_link_6', 'j2n6s300_end_effector') + tuple(
    f'j2n6s300_link_finger{tip}_{i}' for tip in ('', '_tip') for i in (1, 2, 3)
)
#: The tool axis in the tool frame (it points down at a top-down grasp).
AXIS_Z = np.array([0.0, 0.0, 1.0])
#: Link pairs of the arm that are checked against each other: those the kinova-ros SRDF of the
#: j2n6s300 leaves enabled (upper arm against wrist, hand and fingers).
SELF_PAIRS = tuple(
    (f'j2n6s300_{a}', f'j2n6s300_{b}')
    for a, others in (
        ('link_base', ('link_4', 'link_5', 'link_6')),
        ('link_1', ('link_5', 'link_6')),
        ('link_2', ('link_5', 'link_6')),
    )
    for b in others + tuple(f'link_finger{tip}_{i}' for tip in ('', '_tip') for i in (1, 2, 3))
)


class CollisionError(PlanningError):
    """A trajectory brings a link, or the carried part, within the clearance of something.

    ``body`` is the link name or 'carried <part>', ``obstacle`` the obstacle's (or link's) name,
    ``time`` the sample's time (s) and ``distance`` the distance there (m, <= 0: touching).
    """

    def __init__(self, body: str, obstacle: str, time: float, distance: float, clearance: float):
        self.body, self.obstacle, self.time, self.distance = body, obstacle, time, distance
        what = 'touches' if distance <= 0.0 else f'comes within {distance * 1e3:.1f} mm of'
        super().__init__(
            f'collision: {body} {what} {obstacle} at t = {time:.2f} s '
            f'(clearance {clearance * 1e3:.0f} mm)'
        )


@dataclass(frozen=True)
class Shape:
    """A primitive: 'box' (size x, y, z), 'cylinder' (radius, length along z) or 'sphere'.

    ``origin`` places its centre in its frame (link, tool or base frame; 4x4).
    """

    name: str
    kind: str
    dimensions: tuple
    origin: np.ndarray

    @cached_property
    def bounding_radius(self) -> float:
        """Radius of the smallest ball about the centre that holds the shape (m)."""
        if self.kind == 'sphere':
            return self.dimensions[0]
        if self.kind == 'cylinder':
            return math.hypot(self.dimensions[0], self.dimensions[1] / 2.0)
        return 0.5 * math.sqrt(sum(d * d for d in self.dimensions))

    @cached_property
    def spine(self) -> tuple:
        """Half of a segment (3,) in the shape's frame, and a radius about it that holds it."""
        if self.kind == 'sphere':
            return np.zeros(3), self.dimensions[0]
        if self.kind == 'cylinder':
            return np.array([0.0, 0.0, self.dimensions[1] / 2.0]), self.dimensions[0]
        size = np.array(self.dimensions)
        longest = int(np.argmax(size))
        return np.eye(3)[longest] * size[longest] / 2.0, 0.5 * float(
            np.hypot(*np.delete(size, longest))
        )

    def extent_along(self, pose: np.ndarray, direction: np.ndarray) -> float:
        """Farthest any point of the shape gets along a unit direction, placed at pose (m)."""
        rotation, centre = pose[:3, :3], pose[:3, 3]
        local = rotation.T @ direction  # the direction in the shape's frame
        reach = float(centre @ direction)
        if self.kind == 'sphere':
            return reach + self.dimensions[0]
        if self.kind == 'cylinder':
            radius, length = self.dimensions
            along = min(abs(float(local[2])), 1.0)
            return reach + length / 2.0 * along + radius * math.sqrt(1.0 - along**2)
        return reach + 0.5 * float(np.abs(local) @ np.array(self.dimensions))

    def geometry(self):
        """The FCL geometry of the shape."""
        if self.kind == 'sphere':
            return fcl.Sphere(*self.dimensions)
        if self.kind == 'cylinder':
            return fcl.Cylinder(*self.dimensions)
        return fcl.Box(*self.dimensions)


@dataclass(frozen=True)
class Joint:
    """A URDF joint: 'fixed' or movable about axis (unit, child frame), origin (4x4) in parent."""

    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray


@dataclass(frozen=True)
class ArmModel:
    """The URDF's joint tree (joints in order from the root) and collision shapes per link."""

    root: str
    joints: tuple
    shapes: tuple  # (link name, Shape) pairs

    def link_poses(self, q) -> dict:
        """Poses (M, 4, 4) in the base frame of every link for arm joints q (M, 6)."""
        frames = self.arm_frames(q)
        return {link: frames[:, frame] @ pose for link, (frame, pose) in self.placements.items()}

    @cached_property
    def placements(self) -> dict:
        """Per link, (frame, pose): its pose is pose in frame k of arm_frames.

        Frame 0 is the root, frame k the link that arm joint k (JOINT_NAMES, from 1) turns;
        the fixed joints and the fingers (at FINGER_ANGLE) in between give the constant pose.
        """
        arm_index = {name: i for i, name in enumerate(JOINT_NAMES)}
        found = {self.root: (0, np.eye(4))}
        for joint in self.joints:
            frame, pose = found[joint.parent]
            if joint.name in arm_index:
                found[joint.child] = (arm_index[joint.name] + 1, np.eye(4))
            elif joint.kind != 'fixed':
                turned = _turn(joint.axis, np.array([FINGER_ANGLE]))[0]
                found[joint.child] = (frame, pose @ joint.origin @ turned)
            else:
                found[joint.child] = (frame, pose @ joint.origin)
        return found

    @cached_property
    def _arm_steps(self) -> tuple:
        """Per arm joint: the frame above it and P, P K, P K^2 (see arm_frames).

        P is the constant pose from that frame to the joint, K the cross-product matrix of
        its axis (4x4, zero outside the rotation block).
        """
        by_name = {joint.name: joint for joint in self.joints}
        steps = []
        for name in JOINT_NAMES:
            joint = by_name[name]
            frame, pose = self.placements[joint.parent]
            pose = pose @ joint.origin
            cross = np.zeros((4, 4))
            cross[:3, :3] = _cross_matrix(joint.axis)
            steps.append((frame, pose, pose @ cross, pose @ cross @ cross))
        return tuple(steps)

    def arm_frames(self, q) -> np.ndarray:
        """Poses (M, 7, 4, 4) of the root and of the links each arm joint turns, at q (M, 6).

        One pass over the arm's joints; every other link is a constant pose in one of these
        frames (placements). Joint j's link is P R(q_j) in the frame above it, and by
        Rodrigues' formula P R(q) = P + sin(q) P K + (1 - cos(q)) P K^2 (`_arm_steps`).
        """
        q = np.asarray(q, dtype=np.float64)
        frames = np.empty((len(q), len(JOINT_NAMES) + 1, 4, 4))
        frames[:, 0] = np.eye(4)
        sine, versine = np.sin(q)[:, :, None, None], (1.0 - np.cos(q))[:, :, None, None]
        for j, (frame, pose, once, twice) in enumerate(self._arm_steps):
            turned = pose + sine[:, j] * once + versine[:, j] * twice
            frames[:, j + 1] = frames[:, frame] @ turned
        return frames

    def chain_to(self, link: str) -> list:
        """The joints from the root down to link, in order."""
        by_child = {joint.child: joint for joint in self.joints}
        path = []
        while link in by_child:
            path.append(by_child[link])
            link = by_child[link].parent
        return path[::-1]

    def reach(self, link: str, extent: float) -> np.ndarray:
        """Bound (6,) on the distance from each arm joint's axis of points of link.

        extent: how far those points are from the link frame's origin at most. The bound for
        joint j sums the joint offsets from j's frame down to link, plus extent; 0 for joints
        that do not move link.
        """
        bound = np.zeros(len(JOINT_NAMES))
        path = self.chain_to(link)
        offsets = [math.hypot(*joint.origin[:3, 3]) for joint in path] + [0.0]
        below = np.cumsum(offsets[::-1])[::-1]  # below[i]: the offsets from joint i on
        for i, joint in enumerate(path):
            if joint.name in JOINT_NAMES:
                bound[JOINT_NAMES.index(joint.name)] = below[i + 1] + extent
        return bound


def load_arm_model(urdf: str | Path) -> ArmModel:
    """Joint tree and collision shapes of a URDF; KinematicsError if unreadable or malformed."""
    path = Path(urdf)
    try:
        root = ElementTree.parse(path).getroot()
    except (OSError, ElementTree.ParseError) as exc:
        raise kinematics.KinematicsError(f'cannot read URDF {path}: {exc}') from None
    try:
        joints = [_joint(element) for element in root.iter('joint')]
        shapes = tuple(
            (link.get('name'), _shape(f'{link.get("name")}[{i}]', element))
            for link in root.iter('link')
            for i, element in enumerate(link.iter('collision'))
        )
    except (KeyError, ValueError) as exc:
        raise kinematics.KinematicsError(f'URDF {path}: {exc}') from None
    children = {joint.child for joint in joints}
    roots = [link.get('name') for link in root.iter('link') if link.get('name') not in children]
    if len(roots) != 1:
        raise kinematics.KinematicsError(f'URDF {path}: expected one root link, found {roots}')
    ordered, known = [], {roots[0]}
    while len(ordered) < len(joints):
        ready = [j for j in joints if j.parent in known and j.child not in known]
        if not ready:
            raise kinematics.KinematicsError(f'URDF {path}: joints do not form a tree')
        ordered += ready
        known |= {j.child for j in ready}
    missing = set(JOINT_NAMES) - {j.name for j in ordered}
    if missing:
        raise kinematics.KinematicsError(f'URDF {path}: no joints {sorted(missing)}')
    return ArmModel(root=roots[0], joints=tuple(ordered), shapes=shapes)


def _origin(element) -> np.ndarray:
    """4x4 pose of a URDF <origin> element (identity when absent)."""
    if element is None:
        return np.eye(4)
    xyz = [float(v) for v in element.get('xyz', '0 0 0').split()]
    rpy = [float(v) for v in element.get('rpy', '0 0 0').split()]
    return kinematics.pose(xyz, rpy)


def _joint(element) -> Joint:
    """A Joint from its URDF element."""
    axis = element.find('axis')
    direction = np.array(
        [float(v) for v in (axis.get('xyz') if axis is not None else '1 0 0').split()]
    )
    return Joint(
        name=element.attrib['name'],
        kind=element.attrib['type'],
        parent=element.find('parent').attrib['link'],
        child=element.find('child').attrib['link'],
        origin=_origin(element.find('origin')),
        axis=direction / np.linalg.norm(direction),
    )


def _shape(name: str, element) -> Shape:
    """A Shape from a URDF <collision> element (cylinder, sphere or box)."""
    geometry = element.find('geometry')
    for kind, keys in (('cylinder', ('radius', 'length')), ('sphere', ('radius',))):
        found = geometry.find(kind)
        if found is not None:
            return Shape(
                name,
                kind,
                tuple(float(found.attrib[k]) for k in keys),
                _origin(element.find('origin')),
            )
    box = geometry.find('box')
    if box is None:
        raise ValueError(f'collision {name}: only cylinder, sphere and box are supported')
    size = tuple(float(v) for v in box.attrib['size'].split())
    return Shape(name, 'box', size, _origin(element.find('origin')))


@dataclass(frozen=True)
class _Body:
    """A shape to check: its label, the link it rides on (None: fixed in the base frame), reach.

    frame, offset: its pose is offset in that frame of ArmModel.arm_frames.
    """

    label: str
    shape: Shape
    link: str | None
    reach: np.ndarray
    frame: int
    offset: np.ndarray


@dataclass(frozen=True)
class CheckStats:
    """What one check did: samples placed by FK, pairs bounded by spines, FCL distance queries."""

    samples: int
    bounded: int
    distance_queries: int


class CollisionChecker:
    """Checks fetch trajectories of one task against a workcell's obstacles and the arm itself.

    Built once per planner; calling it with a FetchTrajectory raises CollisionError naming the
    earliest sample found where a pair comes within its clearance, else returns None (the
    signature of a FetchPlanner check). urdf: the arm's URDF (None: the bundled one), whose tool
    link must agree with ``arm``'s chain.
    """

    def __init__(
        self, arm: Arm, workcell: Workcell, task: str | None = None, urdf: str | None = None
    ):
        """Collision model of the arm in urdf, the workcell's obstacles and the task's parts."""
        self.task = task or workcell.default_task
        if self.task not in workcell.tasks:
            raise WorkcellError(f"unknown task '{self.task}' (workcell {workcell.path})")
        self.parts = workcell.tasks[self.task]
        check_storage(self.parts, self.task)
        self.clearance = workcell.safety.clearance
        urdf = urdf or bundled_path(ARM_URDF)
        self.model = load_arm_model(urdf)
        home = np.asarray(workcell.home)[None]
        if not np.allclose(
            self.model.link_poses(home)[TOOL_LINK][0], kinematics.forward(arm, home)[0], atol=1e-6
        ):
            raise kinematics.KinematicsError(
                f'the collision URDF {urdf} does not place {TOOL_LINK} as the arm does'
            )
        depth = self.hand_depth(home)
        if workcell.gripper.withdraw < depth + self.clearance:
            raise WorkcellError(
                f'workcell {workcell.path}: gripper.withdraw ({workcell.gripper.withdraw} m) '
                f'must be at least the open hand\'s depth below the tool in {urdf} '
                f'({depth:.4f} m) plus safety.clearance ({self.clearance} m)'
            )
        self.axes = [next(j for j in self.model.joints if j.name == n) for n in JOINT_NAMES]
        self.axis_directions = np.array([joint.axis for joint in self.axes])
        self.bodies = [self._body(link, link, shape) for link, shape in self.model.shapes]
        obstacles = workcell.safety.obstacles_of(self.task)
        boxes = [_fixed_box(o.name, o.centre, o.size) for o in obstacles]
        self.obstacles = [body for body, _ in boxes]
        self.obstacle_objects = [found for _, found in boxes]
        self.objects = [fcl.CollisionObject(b.shape.geometry()) for b in self.bodies]
        self.tray = {slot.name: slot for slot in workcell.tray}
        self._staged = {}  # (tray slot, part type): its obstacle body and FCL object
        self._stored = {}  # grasped slot (or None): the obstacle bodies and FCL objects in storage
        self._to_grasp = {}  # storage slot: its part standing there, until the grasp
        self.moving = [i for i, body in enumerate(self.bodies) if body.reach.any()]
        self.turning = {i for i, body in enumerate(self.bodies) if body.reach[-1] > 0.0}
        wanted = {frozenset(pair) for pair in SELF_PAIRS}
        self.self_pairs = [
            (i, k)
            for i in range(len(self.bodies))
            for k in range(i + 1, len(self.bodies))
            if frozenset((self.bodies[i].link, self.bodies[k].link)) in wanted
        ]

    def hand_depth(self, q: np.ndarray) -> float:
        """How far the hand and the open fingers reach beyond the tool along its axis (m).

        At joints q (1, 6); the same at any: the holding links ride on the last joint.
        """
        poses = self.model.link_poses(q)
        tool = poses[TOOL_LINK][0]
        return max(
            shape.extent_along(np.linalg.inv(tool) @ poses[link][0] @ shape.origin, AXIS_Z)
            for link, shape in self.model.shapes
            if link in HOLDING_LINKS
        )

    def _body(self, label: str, link: str, shape: Shape) -> _Body:
        """A body riding on link, with its reach from every arm joint's axis."""
        extent = float(np.linalg.norm(shape.origin[:3, 3])) + shape.bounding_radius
        frame, pose = self.model.placements[link]
        reach = self.model.reach(link, extent)
        return _Body(label, shape, link, reach, frame, pose @ shape.origin)

    def __call__(self, trajectory: Trajectory) -> None:
        """Raise CollisionError if the fetch comes within the clearance of anything."""
        self.check(trajectory)

    def check_range(self, trajectory: Trajectory, first: int, last: int) -> None:
        """Raise CollisionError if samples first..last (inclusive) of the fetch collide.

        The whole check's verdict on those samples alone (the range check of a FetchPlanner).
        """
        self.check(trajectory, first, last)

    def judge_range(self, trajectory: Trajectory, first: int, last: int, hints=()) -> None:
        """check_range as a FetchPlanner judges a fixed part: one refusal for every tool turn.

        The pairs of bodies the last joint does not move (`holds_when_turned`: neither the
        hand nor a finger) are searched first, those named by hints (this check's
        CollisionErrors on the plan's faster chains) before the others, each group to the
        first round of cuts that finds a collision, which is raised; then the other pairs,
        to the earliest collision. So a refusal stands at every turn of the last joint
        whenever some collision of those samples does, whichever comes first and whatever
        the hints; it may name a later collision than the earliest (the planner finds the
        earliest again to report it). The fastest chains of a slot are often refused for one
        pair (the long column against a short column in the rack).
        """
        bodies, objects, pairs, q, grid = self._prepared(trajectory, first, last)
        suspects = {(e.body, e.obstacle) for e in hints if self.holds_when_turned(e)}
        hinted, standing, turning = [], [], []
        for pair in pairs:
            if self._turns(pair):
                turning.append(pair)
            elif (bodies[pair[0]].label, bodies[pair[1]].label) in suspects:
                hinted.append(pair)
            else:
                standing.append(pair)
        for group in (hinted, standing):
            if group:
                self._search(bodies, objects, group, q, grid, trajectory.times, True)
        if turning:
            self._search(bodies, objects, turning, q, grid, trajectory.times)

    def holds_when_turned(self, error: PlanningError) -> bool:
        """Whether a refusal of this check stands at every turn of the last joint.

        A CollisionError between bodies the last joint does not move (not the hand or a
        finger: the carried part, the other links, the obstacles).
        """
        turning = {self.bodies[i].label for i in self.turning}
        return isinstance(error, CollisionError) and not {error.body, error.obstacle} & turning

    def passes_over(self, error: PlanningError) -> bool:
        """Whether a refusal of this check is one a carry raised higher may pass over.

        A CollisionError of the carried part with a part standing in storage or on the tray
        (with the arm, or the workcell's boxes, raising it changes nothing in particular).
        """
        fixed = {body.label for body in self.bodies} | {box.label for box in self.obstacles}
        return (
            isinstance(error, CollisionError)
            and error.body.startswith(CARRIED)
            and error.obstacle not in fixed
        )

    def check_range_turned(self, trajectory: Trajectory, first: int, last: int) -> None:
        """check_range of a motion that passed it with the last joint turned by a constant.

        Only the pairs with a body the last joint moves (the hand and fingers) are checked:
        the other links are where they were, and so is the carried part (held as it stood in
        its slot, it turns with the hand's grasp), so their pairs keep their verdict.
        """
        self.check(trajectory, first, last, turned=True)

    def scene(self, trajectory: Trajectory, first: int = 0, last: int | None = None) -> tuple:
        """Bodies, their FCL objects, and the pairs checked on samples first..last of a fetch.

        A pair is (body, other body, other is an obstacle, segments), each segment an inclusive
        sample range within first..last (None: the fetch's end) with the clearance kept on it
        (the allowed contacts of the module docstring). The obstacles: the workcell's, the
        parts left in storage and the fetch's staged parts (`obstacles_with`), the part to
        be grasped standing in its slot until the grasp (`to_grasp`), and from the release on
        the part as put down. A range that ends by the waypoint before the grasp (a free
        segment) has no carried part and no part put down.
        """
        q = np.asarray(trajectory.positions, dtype=np.float64)
        end = len(q) - 1
        last = end if last is None else last
        if not 0 <= first <= last <= end:
            raise PlanningError(f'samples {first}..{last} are not in the fetch (0..{end})')
        order = sorted(trajectory.waypoints, key=lambda w: w.index)
        names = [w.name for w in order]
        for needed in ('grasp', 'release'):
            if needed not in names:
                raise PlanningError(f'fetch of {trajectory.part}: no {needed} waypoint')
        g, r = names.index('grasp'), names.index('release')
        if r <= g:
            raise PlanningError(f'fetch of {trajectory.part}: release before grasp')
        marks = [0] + [w.index for w in order] + [end]
        grasp, release = order[g].index, order[r].index
        reaching, lifted = marks[g], marks[g + 2]  # the waypoints before and after the grasp
        lowering, leaving = marks[r], marks[r + 2]  # and the release
        c = self.clearance
        self._slot(trajectory)  # a slot of the fetch's part type, or PlanningError
        if last <= reaching:
            obstacles, obstacle_objects = self._free_obstacles(trajectory.staged, trajectory.slot)
            return (
                self.bodies + obstacles,
                self.objects + obstacle_objects,
                self._free_pairs(len(obstacles), first, last),
            )
        obstacles, obstacle_objects, supports = self.obstacles_with(
            trajectory.staged, trajectory.slot
        )
        pairs = self._free_pairs(0, 0, end)  # the arm's own
        carried = self._part_body(trajectory, q[grasp])
        bodies = self.bodies + [carried] + obstacles
        objects = self.objects + [fcl.CollisionObject(carried.shape.geometry())] + obstacle_objects
        part, obstacle = len(self.bodies), len(self.bodies) + 1
        held = self._poses(bodies, q[[grasp, release]])
        # the part's bounding ball against the boxes spares FCL those far from it
        radius, half = carried.shape.bounding_radius, body_geometry(obstacles)[3]
        apart = held[:, part, None, :3, 3] - held[:, obstacle:, :3, 3]
        outside = np.maximum(np.abs(apart) - half, 0.0)
        in_reach = np.linalg.norm(outside, axis=-1) - radius <= c  # (2, obstacles)
        everywhere = _segments(0, end, [], c)
        for k in range(obstacle, len(bodies)):
            # the workcell's boxes and the parts in storage support a part; a staged one never
            support = k < obstacle + supports
            picked, placed = (
                support and close and self._distance(objects, part, k, pose, True) <= c
                for pose, close in zip(held, in_reach[:, k - obstacle])
            )
            loose, firm = [], []  # part exempt; gripper at zero clearance
            if picked:
                loose.append((grasp, lifted, None))
                firm.append((reaching, lifted, 0.0))
            if placed:
                loose.append((lowering, release, None))
                firm.append((lowering, leaving, 0.0))
            pairs.append((part, k, True, _segments(grasp, release, loose, c)))
            gripper = _segments(0, end, firm, c)
            for i in self.moving:  # the base does not move: it is mounted on the table
                holding = self.bodies[i].link in HOLDING_LINKS
                pairs.append((i, k, True, gripper if holding else everywhere))
        pairs += [
            (part, i, False, [(grasp, release, c)])
            for i, body in enumerate(self.bodies)
            if body.link not in HOLDING_LINKS
        ]
        # the part as put down: an obstacle from the release on (to the open hand and
        # fingers from the withdraw's end: until then they slide straight up off it), as the
        # box that holds it in the base frame (exact at a release's quarter-turn yaws)
        placed = self._poses([carried], q[[release]])[0, 0]
        size = np.abs(placed[:3, :3]) @ np.array(carried.shape.dimensions)
        body, found = _fixed_box(f'{trajectory.part} put down', placed[:3, 3], size)
        bodies.append(body)
        objects.append(found)
        for i in self.moving:
            since = leaving if self.bodies[i].link in HOLDING_LINKS else release
            pairs.append((i, len(bodies) - 1, True, [(since, end, c)]))
        # the part to be grasped, standing in its slot until the grasp (the carried part from
        # there on): the hand and fingers close around it after the waypoint before the grasp
        standing, standing_object = self.to_grasp(trajectory.slot)
        bodies.append(standing)
        objects.append(standing_object)
        for i in self.moving:
            until = reaching if self.bodies[i].link in HOLDING_LINKS else grasp
            pairs.append((i, len(bodies) - 1, True, [(0, until, c)]))
        return bodies, objects, pairs if (first, last) == (0, end) else _cut(pairs, first, last)

    def check_free(self, trajectory: Trajectory, staged: tuple = ()) -> CheckStats:
        """Check a motion without a part (the way home) at every sample; raise CollisionError.

        The arm against the workcell's obstacles and the parts staged on the tray (staged:
        (tray slot, part type) pairs, as FetchTrajectory.staged), and the arm's own pairs.
        """
        obstacles, obstacle_objects, _ = self.obstacles_with(staged)
        end = len(trajectory.times) - 1
        grid = np.array(sorted(set(range(0, end + 1, STEP)) | {end}))
        return self._search(
            self.bodies + obstacles,
            self.objects + obstacle_objects,
            self._free_pairs(len(obstacles), 0, end),
            np.asarray(trajectory.positions, dtype=np.float64),
            grid,
            trajectory.times,
        )

    def check_state(self, q, staged: tuple = (), grasped: str | None = None) -> CheckStats:
        """Check the arm at joints q (6,) as a fetch's free segment starts; raise CollisionError.

        The pairs of the free segment (`scene`): the arm's own, and the arm against the
        workcell's obstacles, the parts in storage when grasped is taken, the part standing
        in the grasped slot, and the staged parts.
        """
        obstacles, obstacle_objects = self._free_obstacles(staged, grasped)
        return self._search(
            self.bodies + obstacles,
            self.objects + obstacle_objects,
            self._free_pairs(len(obstacles), 0, 0),
            np.asarray(q, dtype=np.float64).reshape(1, -1),
            np.array([0]),
            np.zeros(1),
        )

    def obstacles_with(self, staged: tuple, grasped: str | None = None) -> tuple:
        """Obstacle bodies and FCL objects, and how many of the first may support a part.

        First the workcell's boxes and the parts in storage, which may support a part (a
        stack holds the boards below the one taken); then the staged parts. In storage every
        slot holds its part as it stands there, but the grasped slot and the slots of its
        part type before it: the slots of a type are taken in turn (a stack from the top)
        and refilled after the last; the parts of a type left at one place (a stack) are one
        box. grasped: None for a motion without a part (every slot full). staged: (tray
        slot, part type) pairs, each part standing on its tray slot as it is put down (its
        base at the slot's position, turned to the slot's yaw). A box is the one that holds
        the part in the base frame (exact at quarter-turn yaws).
        """
        bodies, objects = list(self.obstacles), list(self.obstacle_objects)
        if grasped not in self._stored:
            self._stored[grasped] = self._in_storage(grasped)
        for body, found in self._stored[grasped]:
            bodies.append(body)
            objects.append(found)
        supports = len(bodies)
        for slot, part in staged:
            if (slot, part) not in self._staged:
                if slot not in self.tray or part not in self.parts:
                    raise PlanningError(
                        f"staged part '{part}' on '{slot}': no such tray slot or part type of "
                        f'task {self.task}'
                    )
                place = self.tray[slot]
                self._staged[slot, part] = _fixed_box(
                    f'{part} staged on {slot}',
                    *_standing(self.parts[part], place.position, place.yaw),
                )
            body, found = self._staged[slot, part]
            bodies.append(body)
            objects.append(found)
        return bodies, objects, supports

    def _free_obstacles(self, staged: tuple, grasped: str | None) -> tuple:
        """Obstacle bodies and FCL objects of a free segment (before grasped is taken).

        `obstacles_with`'s, then the part standing in the grasped slot (none for None).
        """
        bodies, objects, _ = self.obstacles_with(staged, grasped)
        if grasped is not None:
            standing, found = self.to_grasp(grasped)
            bodies, objects = [*bodies, standing], [*objects, found]
        return bodies, objects

    def to_grasp(self, slot: str) -> tuple:
        """(body, FCL object) of the part standing in a storage slot, to be grasped there.

        Its box in base axes as it stands (exact at quarter-turn yaws), an obstacle of a fetch
        from that slot until the grasp. Raises PlanningError for a slot of no part type.
        """
        if slot not in self._to_grasp:
            found = [(p, s) for p in self.parts.values() for s in p.slots if s.name == slot]
            if not found:
                raise PlanningError(f"no part of task {self.task} stands in slot '{slot}'")
            spec, place = found[0]
            self._to_grasp[slot] = _fixed_box(
                f'{spec.name} in {slot} (to be grasped)',
                *_standing(spec, place.position, place.yaw),
            )
        return self._to_grasp[slot]

    def _in_storage(self, grasped: str | None) -> list:
        """(body, FCL object) of each place in storage holding parts when grasped is taken.

        Every slot but the grasped one and those of its part type before it (`obstacles_with`);
        the slots of a type at one position and yaw (a stack) left are one box, from the
        lowest one's base to the highest one's top, named after them.
        """
        places = {}  # (part type, position x y, yaw): the slots left there
        for part in self.parts.values():
            names = [slot.name for slot in part.slots]
            first = names.index(grasped) + 1 if grasped in names else 0
            for slot in part.slots[first:]:
                key = (part.name, *np.round(slot.position[:2], 6), round(slot.yaw, 9))
                places.setdefault(key, []).append(slot)
        found = []
        for (name, *_), slots in places.items():
            part = self.parts[name]
            low = min(slots, key=lambda slot: slot.position[2])
            height = max(slot.position[2] for slot in slots) - low.position[2] + part.size[2]
            centre, size = _standing(part, low.position, low.yaw)
            centre[2] = low.position[2] + height / 2.0
            size[2] = height
            label = ' to '.join(dict.fromkeys([slots[0].name, slots[-1].name]))
            found.append(_fixed_box(f'{name} in {label}', centre, size))
        return found

    def _free_pairs(self, obstacles: int, first: int, last: int) -> list:
        """Pairs of a motion without a part: the arm's own, and moving bodies to obstacles.

        obstacles: how many obstacle bodies follow the arm's; all keep the clearance on
        samples first..last (one segment, shared).
        """
        segments = [(first, last, self.clearance)]
        pairs = [(i, k, False, segments) for i, k in self.self_pairs]
        return pairs + [
            (i, len(self.bodies) + k, True, segments)
            for k in range(obstacles)
            for i in self.moving
        ]

    def check(
        self, trajectory: Trajectory, first: int = 0, last: int | None = None, turned=False
    ) -> CheckStats:
        """Check samples first..last of a fetch (None: to its end); raise CollisionError.

        Returns what the check did. The checked samples start every STEP samples from first.
        turned: only the pairs with a body the last joint moves (`check_range_turned`).
        """
        bodies, objects, pairs, q, grid = self._prepared(trajectory, first, last)
        if turned:
            pairs = [pair for pair in pairs if self._turns(pair)]
        return self._search(bodies, objects, pairs, q, grid, trajectory.times)

    def _prepared(self, trajectory: Trajectory, first: int, last: int | None) -> tuple:
        """The scene of samples first..last, the joint samples, and the first checked ones."""
        last = len(trajectory.times) - 1 if last is None else last
        bodies, objects, pairs = self.scene(trajectory, first, last)
        marks = {w.index for w in trajectory.waypoints if first <= w.index <= last}
        grid = np.array(sorted(set(range(first, last + 1, STEP)) | marks | {last}))
        return bodies, objects, pairs, np.asarray(trajectory.positions, dtype=np.float64), grid

    def _turns(self, pair: tuple) -> bool:
        """Whether a pair has a body the last joint moves (the hand or a finger)."""
        a, b, box, _ = pair
        return a in self.turning or (not box and b in self.turning)

    def _slot(self, trajectory: Trajectory) -> tuple:
        """(part type, slot) a fetch takes its part from; PlanningError if the task has none."""
        spec: PartType = self.parts.get(trajectory.part)
        if spec is None:
            raise PlanningError(f"unknown part '{trajectory.part}' for task {self.task}")
        slot = next((s for s in spec.slots if s.name == trajectory.slot), None)
        if slot is None:
            raise PlanningError(f"part '{spec.name}' has no slot '{trajectory.slot}'")
        return spec, slot

    def _part_body(self, trajectory: Trajectory, at_grasp: np.ndarray) -> _Body:
        """The carried part's box in the tool frame, as it stood in its slot at the grasp."""
        spec, slot = self._slot(trajectory)
        in_slot = _turn(AXIS_Z, np.array([slot.yaw]))[0]
        in_slot[:3, 3] = slot.position + np.array([0.0, 0.0, spec.size[2] / 2.0])
        frame, pose = self.model.placements[TOOL_LINK]
        tool = self.model.arm_frames(at_grasp[None])[0, frame] @ pose
        shape = Shape(
            f'{CARRIED}{spec.name}', 'box', tuple(spec.size), np.linalg.inv(tool) @ in_slot
        )
        return self._body(shape.name, TOOL_LINK, shape)

    def _poses(self, bodies: list, q: np.ndarray, frames: np.ndarray | None = None) -> np.ndarray:
        """Poses (S, bodies, 4, 4) in the base frame of every body at joints q (S, 6).

        frames: the model's arm_frames at q, if known.
        """
        frames = self.model.arm_frames(q) if frames is None else frames
        return frame_poses(frames, bodies)

    @staticmethod
    def bounds(pose_a, pose_b, geometry, a, b, box) -> tuple:
        """Lower and upper bounds (E,) on the distances of bodies a and b at poses (E, 4, 4).

        Each body holds a segment (its spine) and lies within ``thickness`` of it. Against an
        obstacle box the spine is sampled at SPINE_POINTS points: the nearest point's distance
        to the box, less half the spacing and the thickness, is a lower bound, and without
        those an upper bound. Between two bodies: the distance of their spines, less both
        thicknesses (lower) or not (upper). A box against an obstacle box (the carried part)
        also has the separation of their bounding boxes, in the base frame and in its own, as
        a lower bound (the gaps between the two boxes' extents along three axes bound their
        distance from below; exact for boxes parallel to the obstacle), and the distance of its
        nearest corner to the obstacle as an upper bound (exact when that corner is nearest,
        as when the part passes over a stored one). geometry:
        body_geometry of the bodies; a, b (E,) their indices, box (E,) whether b is an
        obstacle box.
        """
        _, spine, thickness, half, sizes = geometry
        axis_a = np.matmul(pose_a[:, :3, :3], spine[a][:, :, None])[..., 0]
        centre_a, centre_b = pose_a[:, :3, 3], pose_b[:, :3, 3]
        bound = np.empty(len(a))
        k = np.flatnonzero(box)
        along = np.linspace(-1.0, 1.0, SPINE_POINTS)[None, :, None]
        points = centre_a[k, None] + along * axis_a[k, None]
        outside = np.maximum(np.abs(points - centre_b[k, None]) - half[b[k], None], 0.0)
        spacing = 2.0 * np.linalg.norm(axis_a[k], axis=-1) / (SPINE_POINTS - 1)
        upper = np.empty(len(a))
        upper[k] = np.sqrt(np.min(np.sum(outside * outside, axis=-1), axis=1))
        bound[k] = upper[k] - spacing / 2.0
        k = np.flatnonzero(~box)
        axis_b = np.matmul(pose_b[k, :3, :3], spine[b[k]][:, :, None])[..., 0]
        upper[k] = _segment_distance(
            centre_a[k] - axis_a[k], 2.0 * axis_a[k], centre_b[k] - axis_b, 2.0 * axis_b
        )
        bound[k] = upper[k] - thickness[b[k]]
        lower = bound - thickness[a]
        k = np.flatnonzero(box & sizes[a].any(axis=1))
        if len(k):
            turn, gap = pose_a[k, :3, :3], centre_a[k] - centre_b[k]
            own, other = sizes[a[k]], half[b[k]]
            extent = np.abs(turn)  # a's half sizes along the base axes, b's along a's
            in_base = np.abs(gap) - other - np.matmul(extent, own[:, :, None])[..., 0]
            in_own = (
                np.abs(np.matmul(gap[:, None], turn)[:, 0])
                - own
                - np.matmul(other[:, None], extent)[:, 0]
            )
            separated = np.maximum(
                np.linalg.norm(np.maximum(in_base, 0.0), axis=-1),
                np.linalg.norm(np.maximum(in_own, 0.0), axis=-1),
            )
            lower[k] = np.maximum(lower[k], separated)
            # its corners are points of it: the nearest one's distance is an upper bound
            local = (own[:, None] * CORNERS)[..., None]  # (K, 8, 3, 1)
            corners = centre_a[k, None] + np.matmul(turn[:, None], local)[..., 0]
            beyond = np.maximum(np.abs(corners - centre_b[k, None]) - other[:, None], 0.0)
            upper[k] = np.minimum(upper[k], np.sqrt(np.min(np.sum(beyond**2, axis=-1), axis=1)))
        return lower, upper

    @staticmethod
    def _distance(objects: list, a: int, b: int, pose: np.ndarray, box: bool = False) -> float:
        """FCL distance (m; <= 0 when touching) of bodies a and b at poses (bodies, 4, 4).

        box: b is an obstacle box, whose FCL object is placed once (`_fixed_box`).
        """
        for i in (a,) if box else (a, b):
            objects[i].setTransform(fcl.Transform(pose[i, :3, :3], pose[i, :3, 3]))
        return fcl.distance(objects[a], objects[b])

    def sweep_bounds(self, bodies: list, q: np.ndarray, start, end) -> np.ndarray:
        """Bound (E, bodies) on how far any point of each body moves from sample start to end.

        The bound used between checked samples (see _sweep), for intervals start..end (E,) of
        the joint samples q (N, 6).
        """
        start, end = np.asarray(start), np.asarray(end)
        frames = self.model.arm_frames(q[start])
        near = self.axis_distances(frames, self._poses(bodies, q[start], frames)[:, :, :3, 3])
        moved = (_travel(q)[end] - _travel(q)[start])[:, None, :]
        fixed = np.array([b.reach for b in bodies])[None]
        radius = np.array([b.shape.bounding_radius for b in bodies])[None, :, None]
        return np.sum(_sweep(moved, fixed, near, radius), axis=-1)

    def axis_distances(self, frames: np.ndarray, centres: np.ndarray) -> np.ndarray:
        """Distances (S, bodies, 6) of body centres (S, bodies, 3) from each arm joint's axis.

        frames: the model's arm_frames (S, 7, 4, 4) at those samples. With c a centre, o a
        point on the axis and d its direction, the squared distance |c - o|^2 - ((c - o).d)^2
        is expanded into products of c with all axes at once; AXIS_ROUNDING covers the
        rounding of the expanded form, so the result is never below the true distance.
        """
        frames = frames[:, 1:]  # each arm joint's child link, where its axis is fixed
        directions = np.matmul(frames[:, :, :3, :3], self.axis_directions[:, :, None])[..., 0]
        origins = frames[:, :, :3, 3]  # (S, 6, 3)
        on_axis = np.sum(origins * directions, axis=-1)[:, None]  # (S, 1, 6)
        along = centres @ directions.transpose(0, 2, 1) - on_axis
        squared = (
            np.sum(centres * centres, axis=-1)[:, :, None]
            - 2.0 * centres @ origins.transpose(0, 2, 1)
            + np.sum(origins * origins, axis=-1)[:, None]
            - along * along
        )
        return np.sqrt(np.maximum(squared, 0.0)) + AXIS_ROUNDING

    def _search(self, bodies, objects, pairs, q, grid, times, any_one=False) -> CheckStats:
        """Check the pairs on their segments by intervals of the grid, cut where needed.

        Raises CollisionError naming the earliest collision; any_one: the earliest of the
        first round of cuts that finds one.
        """
        first = np.array([pair[0] for pair in pairs])
        second = np.array([pair[1] for pair in pairs])
        box = np.array([pair[2] for pair in pairs])
        by_segment = {}
        for p, pair in enumerate(pairs):
            for segment in pair[3]:
                by_segment.setdefault(segment, []).append(p)
        entries, keeps = [], []
        for (lo, hi, clearance), members in by_segment.items():
            nodes = np.concatenate([[lo], grid[(grid > lo) & (grid < hi)], [hi]])
            starts, ends = np.append(nodes[:-1], hi), np.append(nodes[1:], hi)
            entries.append(
                np.stack(
                    [
                        np.repeat(members, len(starts)),
                        np.tile(starts, len(members)),
                        np.tile(ends, len(members)),
                    ],
                    axis=1,
                )
            )
            keeps.append(np.full(len(entries[-1]), clearance))
        pending, keep = np.concatenate(entries), np.concatenate(keeps)
        # A joint that moves both bodies of a pair does not change their distance.
        fixed = np.array([b.reach for b in bodies])
        own = ~((fixed[first] > 0.0) & (fixed[second] > 0.0))
        geometry = body_geometry(bodies)
        radius, half = geometry[0], geometry[3]
        poses = np.empty((len(q), len(bodies), 4, 4))
        # The bodies a joint moves; the others keep their place (no sweep, no axis distances).
        moving = np.flatnonzero(fixed.any(axis=1))
        column = np.full(len(bodies), len(moving))  # into the moving bodies' terms, then 0
        column[moving] = np.arange(len(moving))
        still = np.flatnonzero(~fixed.any(axis=1))
        riding, resting = [bodies[i] for i in moving], np.stack([bodies[i].offset for i in still])
        near = np.empty((len(q), len(moving), len(self.axes)))
        placed = np.zeros(len(q), dtype=bool)
        travel = _travel(q)
        known = {}  # FCL distances by (pair, sample)
        found, bounded = [], 0
        while len(pending):
            p, start, end = pending.T
            wanted = np.zeros(len(q), dtype=bool)
            wanted[start] = True
            new = np.flatnonzero(wanted & ~placed)
            if len(new):
                frames = self.model.arm_frames(q[new])
                poses[new[:, None], moving] = frame_poses(frames, riding)
                poses[new[:, None], still] = resting  # in the base frame (frame 0)
                near[new] = self.axis_distances(frames, poses[new[:, None], moving, :3, 3])
                placed[new] = True
            a, b = first[p], second[p]
            # Per interval and body (many pairs share both), then per pair.
            spans, which = np.unique(start * len(q) + end, return_inverse=True)
            first_sample, last_sample = spans // len(q), spans % len(q)
            moved = (travel[last_sample] - travel[first_sample])[:, None, :]
            terms = _sweep(
                moved, fixed[None, moving], near[first_sample], radius[None, moving, None]
            )
            terms = np.concatenate([terms, np.zeros((len(spans), 1, len(self.axes)))], axis=1)
            # against an obstacle (which does not move, and no joint moves both) it is a's
            sweep = np.sum(terms, axis=-1)[which, column[a]]
            k = np.flatnonzero(~box[p])
            both = terms[which[k], column[a[k]]] + terms[which[k], column[b[k]]]
            sweep[k] = np.sum(both * own[p[k]], axis=-1)
            # Bounding balls first (cheap), then spines for the pairs the balls do not settle.
            offset = poses[start, a, :3, 3] - poses[start, b, :3, 3]
            outside = np.maximum(np.abs(offset) - half[b], 0.0)
            bound = np.where(
                box[p],
                np.linalg.norm(outside, axis=1) - radius[a],
                np.linalg.norm(offset, axis=1) - radius[a] - radius[b],
            )
            upper = np.full(len(p), np.inf)
            close = np.flatnonzero(bound - sweep <= keep)
            bound[close], upper[close] = self.bounds(
                poses[start[close], a[close]],
                poses[start[close], b[close]],
                geometry,
                a[close],
                b[close],
                box[p[close]],
            )
            bounded += len(close)
            # FCL only where its distance can settle the interval: no closer than the bounds
            # allow, and not to be cut anyway (the start is checked again in the first piece).
            # An interval of one step is never cut: only its start's verdict counts, which
            # the lower bound settles alone once it exceeds the clearance.
            long = end - start > 1
            unsure = np.flatnonzero(
                np.where(long, (bound - sweep <= keep) & (upper - sweep > keep), bound <= keep)
            )
            split = long & (bound - sweep <= keep) & (upper - sweep <= keep)
            distance = bound
            asked = zip(p[unsure].tolist(), start[unsure].tolist())
            for e, i, j, key in zip(unsure, a[unsure].tolist(), b[unsure].tolist(), asked):
                if key not in known:
                    known[key] = self._distance(objects, i, j, poses[key[1]], box[key[0]])
                distance[e] = known[key]
            hit = np.zeros(len(p), dtype=bool)
            hit[unsure] = distance[unsure] <= keep[unsure]
            found += [(start[e], a[e], b[e], distance[e], keep[e]) for e in np.flatnonzero(hit)]
            cut = np.flatnonzero(split | (~hit & (distance - sweep <= keep) & long))
            cuts = start[cut, None] + (
                (end[cut] - start[cut])[:, None] * np.arange(PARTS + 1) // PARTS
            )
            pieces = np.stack(
                [np.repeat(p[cut], PARTS), cuts[:, :-1].ravel(), cuts[:, 1:].ravel()], axis=1
            )
            nonempty = pieces[:, 2] > pieces[:, 1]
            pending, keep = pieces[nonempty], np.repeat(keep[cut], PARTS)[nonempty]
            if found and any_one:
                break
            if found:  # only an earlier collision can change the report
                earlier = pending[:, 1] < min(found)[0]
                pending, keep = pending[earlier], keep[earlier]
        if found:
            sample, a, b, distance, clearance = min(found)
            raise CollisionError(
                bodies[a].label, bodies[b].label, float(times[sample]), distance, clearance
            )
        return CheckStats(int(placed.sum()), bounded, len(known))


#: Overlap (m) two stored parts may share, at most: stacked parts touch.
STORAGE_TOLERANCE = 1e-3


def check_storage(parts: dict, task: str) -> None:
    """Raise WorkcellError if two parts in storage take the same space.

    Each slot holds its part's box (size: x along the slot's yaw, base at the slot's
    position); two boxes collide (FCL) when they overlap by more than STORAGE_TOLERANCE.
    """
    boxes = []
    for part in parts.values():
        size = np.maximum(part.size - STORAGE_TOLERANCE, STORAGE_TOLERANCE)  # half on each face
        for slot in part.slots:
            centre = slot.position + np.array([0.0, 0.0, part.size[2] / 2.0])
            turn = _turn(np.array([0.0, 0.0, 1.0]), np.array([slot.yaw]))[0, :3, :3]
            box = fcl.CollisionObject(fcl.Box(*size), fcl.Transform(turn, centre))
            boxes.append((slot.name, box))
    for i, (name, box) in enumerate(boxes):
        for other, other_box in boxes[i + 1 :]:
            if fcl.collide(box, other_box, fcl.CollisionRequest(), fcl.CollisionResult()):
                raise WorkcellError(
                    f"task {task}: the parts in storage slots '{name}' and '{other}' overlap "
                    f'(by more than {1e3 * STORAGE_TOLERANCE:g} mm)'
                )


def body_geometry(bodies: list) -> tuple:
    """Shapes of bodies for `CollisionChecker.bounds`, each an array over the bodies.

    Bounding radii (B,), spines (B, 3), their thicknesses (B,), the obstacles' half sizes
    (B, 3), and the half sizes (B, 3) of the boxes that move (the carried part); 0 elsewhere.
    """
    spines = [b.shape.spine for b in bodies]
    halves = [np.array(b.shape.dimensions) / 2.0 for b in bodies]
    moving_boxes = [b.shape.kind == 'box' and b.link is not None for b in bodies]
    return (
        np.array([b.shape.bounding_radius for b in bodies]),
        np.array([s[0] for s in spines]),
        np.array([s[1] for s in spines]),
        np.array([h if b.link is None else np.zeros(3) for b, h in zip(bodies, halves)]),
        np.array([h if box else np.zeros(3) for h, box in zip(halves, moving_boxes)]),
    )


def frame_poses(frames: np.ndarray, bodies: list) -> np.ndarray:
    """Poses (S, bodies, 4, 4) of bodies in the base frame, given arm_frames (S, 7, 4, 4).

    Each body's pose is its offset in its frame: all of them in one matrix product, the frames
    side by side times a block matrix holding each body's offset in its frame's rows.
    """
    count, slots = len(bodies), frames.shape[1]
    blocks = np.zeros((4 * slots, 4 * count))
    for i, body in enumerate(bodies):
        blocks[4 * body.frame : 4 * body.frame + 4, 4 * i : 4 * i + 4] = body.offset
    side_by_side = frames.transpose(0, 2, 1, 3).reshape(-1, 4 * slots)
    return (side_by_side @ blocks).reshape(len(frames), 4, count, 4).transpose(0, 2, 1, 3)


def _segment_distance(p1, d1, p2, d2) -> np.ndarray:
    """Distances (E,) between the segments p1 + s d1 and p2 + t d2, s and t in [0, 1].

    Closest points as in Ericson, Real-Time Collision Detection (2005), section 5.1.9.
    """
    tiny = 1e-12
    r = p1 - p2
    a, e = np.sum(d1 * d1, axis=-1), np.sum(d2 * d2, axis=-1)
    b, c, f = np.sum(d1 * d2, axis=-1), np.sum(d1 * r, axis=-1), np.sum(d2 * r, axis=-1)
    denominator = a * e - b * b
    s = np.where(
        denominator > tiny, np.clip((b * f - c * e) / np.maximum(denominator, tiny), 0, 1), 0
    )
    t = (b * s + f) / np.maximum(e, tiny)
    s = np.where(t < 0, np.clip(-c / np.maximum(a, tiny), 0, 1), s)
    s = np.where(t > 1, np.clip((b - c) / np.maximum(a, tiny), 0, 1), s)
    point = e <= tiny  # the second segment is a point
    s = np.where(point, np.clip(-c / np.maximum(a, tiny), 0, 1), s)
    t = np.where(point, 0.0, np.clip(t, 0, 1))
    return np.linalg.norm(r + s[:, None] * d1 - t[:, None] * d2, axis=-1)


def _travel(q: np.ndarray) -> np.ndarray:
    """Cumulative travel (N, 6) of each joint along the samples q (N, 6): summed |dq|."""
    return np.vstack([np.zeros((1, q.shape[1])), np.cumsum(np.abs(np.diff(q, axis=0)), axis=0)])


def _sweep(moved, fixed, axis_distance, radius) -> np.ndarray:
    """Per joint (..., 6): bound on a body's displacement due to each joint over an interval.

    moved: each joint's travel over the interval; fixed: the body's fixed reach from each
    joint's axis (ArmModel.reach, 0 for joints not moving it); axis_distance: its centre's
    distance from each axis at the interval's start; radius: its bounding radius. Joint j moves
    a point by at most V_j times its distance from j's axis, which is at most the distance at the
    start plus how far the joints after j (in chain order) move it: sum_{k>j} V_k fixed_k.
    """
    share = moved * fixed
    later = np.cumsum(share[..., ::-1], axis=-1)[..., ::-1] - share
    reach = np.where(fixed > 0.0, np.minimum(fixed, axis_distance + radius + later), 0.0)
    return moved * reach


def _cut(pairs: list, first: int, last: int) -> list:
    """The pairs with their segments cut to first..last; those with none there left out."""
    found = []
    for a, b, box, segments in pairs:
        cut = [
            (max(lo, first), min(hi, last), keep)
            for lo, hi, keep in segments
            if lo <= last and hi >= first
        ]
        if cut:
            found.append((a, b, box, cut))
    return found


def _segments(lo: int, hi: int, overrides: list, clearance: float) -> list:
    """Inclusive sample ranges covering lo..hi, each with the clearance kept on it.

    overrides (first, last, value) set the clearance on their range (None: not checked there);
    where several apply, not checking wins, else the smallest value.
    """
    cuts = sorted({lo, hi} | {x for o in overrides for x in o[:2] if lo < x < hi})
    out = []
    for begin, end in zip(cuts[:-1], cuts[1:]) if len(cuts) > 1 else [(lo, hi)]:
        values = [v for first, last, v in overrides if first <= begin and end <= last]
        if None not in values:
            out.append((begin, end, min(values, default=clearance)))
    return out


def _cross_matrix(axis: np.ndarray) -> np.ndarray:
    """The 3x3 matrix K with K v = axis x v."""
    return np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])


def _turn(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rotations (M, 4, 4) by angles (M,) about a unit axis (Rodrigues' formula)."""
    cross = _cross_matrix(axis)
    turn = np.zeros((len(angles), 4, 4))
    turn[:, :3, :3] = (
        np.eye(3)
        + np.sin(angles)[:, None, None] * cross
        + (1.0 - np.cos(angles))[:, None, None] * (cross @ cross)
    )
    turn[:, 3, 3] = 1.0
    return turn


def _standing(part: PartType, position: np.ndarray, yaw: float) -> tuple:
    """Centre and size in base axes of the box of a part standing at position (its base), yaw."""
    turn = np.abs(_turn(np.array([0.0, 0.0, 1.0]), np.array([yaw]))[0, :3, :3])
    return position + np.array([0.0, 0.0, part.size[2] / 2.0]), turn @ part.size


def _fixed_box(name: str, centre, size) -> tuple:
    """An axis-aligned box that no joint moves, as an obstacle: its _Body and FCL object."""
    pose = _translation(centre)
    shape = Shape(name, 'box', tuple(float(v) for v in size), pose)
    body = _Body(name, shape, None, np.zeros(len(JOINT_NAMES)), 0, pose)
    return body, fcl.CollisionObject(shape.geometry(), fcl.Transform(pose[:3, 3]))


def _translation(position) -> np.ndarray:
    """4x4 pose translated by position, not turned."""
    matrix = np.eye(4)
    matrix[:3, 3] = position
    return matrix
