"""Workcell of the fetch planner: storage, handover, staging tray, home, limits, safety model.

The safety model holds the obstacles, the person's zone and the carried part's allowed tilt.

`load_workcell` reads and checks the YAML (structure, types, sizes, limits). Whether the arm
reaches every slot is checked when a FetchPlanner is built on it (that needs the kinematics).
All positions are in the robot base frame, metres; keys ending in `_deg` are degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from assembly_assist.io.resources import WORKCELL, bundled_path, read_yaml
from assembly_assist.planner.kinematics import IKSettings, pose

#: Hardware maximum joint speeds of the Kinova Gen2 (36 deg/s joints 1-3, 48 deg/s joints 4-6).
HARDWARE_MAX_VELOCITY = (0.628, 0.628, 0.628, 0.838, 0.838, 0.838)
#: Joint limits of the fingers in kinova-ros (j2n6s300.xacro): 0 (open) to about 1.51 rad.
FINGER_RANGE = (0.0, 1.51)
DOF = 6


class WorkcellError(ValueError):
    """The workcell file is missing, malformed, or names something the arm cannot do."""


@dataclass(frozen=True)
class Slot:
    """Where one part waits: its grasp reference on the table (m) and its yaw about z (rad)."""

    name: str
    position: np.ndarray
    yaw: float


@dataclass(frozen=True)
class PartType:
    """How to pick parts of one type: top-down grasp above the slot, approach and lift (m)."""

    name: str
    grasp_height: float
    approach_distance: float
    lift_height: float
    tool_rotations: tuple
    slots: tuple
    size: np.ndarray  # bounding box in its slot (m): x along the slot's yaw, y across, z up


@dataclass(frozen=True)
class Handover:
    """Tool pose (4x4) where the person takes the part, approach and retreat, wait (s).

    approach: the carry waypoint's offset (m) from the pose; retreat: the retreat's direction
    from the withdraw's end.
    """

    pose: np.ndarray
    approach: np.ndarray
    retreat: np.ndarray
    dwell: float


@dataclass(frozen=True)
class TrayMotion:
    """How parts are put on the tray: carry waypoint offset (m), retreat direction.

    approach: the carry waypoint's offset from the release; retreat: the retreat's direction
    from the withdraw's end.
    """

    approach: np.ndarray
    retreat: np.ndarray


@dataclass(frozen=True)
class Gripper:
    """Finger angles (rad) open and closed, the time (s) to close (and to open), withdraw.

    withdraw (m): how far above a released part's top the open hand rises straight up first.
    """

    open: float
    closed: float
    closing_time: float
    withdraw: float


@dataclass(frozen=True)
class Obstacle:
    """An axis-aligned box (table, storage rack, tray, person): centre and size (m).

    ``tasks`` names the tasks whose cell has it (a task's own storage rack); empty: every task.
    """

    name: str
    centre: np.ndarray
    size: np.ndarray
    tasks: tuple = ()


@dataclass(frozen=True)
class Safety:
    """Limits near the person (radius m, speed m/s), tilt of the carried part (rad), obstacles.

    The person's zone is a ball of ``person_radius`` around the handover and every tray slot;
    ``clearance`` (m) is kept between the arm, or the carried part, and every obstacle;
    ``via_raise`` (m) raises the carry (lift and carry waypoints) when a check refuses a
    fetch, for one more try.
    """

    person_radius: float
    person_max_speed: float
    max_tilt: float
    clearance: float
    via_raise: float
    obstacles: tuple

    def obstacles_of(self, task: str) -> tuple:
        """The obstacles in the cell when it serves ``task``."""
        return tuple(o for o in self.obstacles if not o.tasks or task in o.tasks)


@dataclass(frozen=True)
class Workcell:
    """A loaded, checked workcell: tasks map part type names to PartType."""

    path: Path
    home: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    sample_period: float
    gripper: Gripper
    ik: IKSettings
    ik_restarts: int
    random_seed: int
    handover: Handover
    tray: tuple  # Slot per place of the staging tray, where predicted parts are put down
    tray_motion: TrayMotion
    safety: Safety
    default_task: str
    tasks: dict


def load_workcell(path: str | Path | None = None) -> Workcell:
    """Read and check a workcell YAML file (None: the bundled config/workcell.yaml)."""
    path = Path(path) if path else bundled_path(WORKCELL)
    data = read_yaml(path, WorkcellError, 'workcell')
    try:
        return _parse(path, data)
    except WorkcellError as exc:
        raise WorkcellError(f'workcell {path}: {exc}') from None


def _parse(path: Path, data) -> Workcell:
    """Workcell from the parsed YAML document."""
    top = _mapping(
        data,
        'the document',
        required=(
            'home',
            'limits',
            'sample_period',
            'gripper',
            'ik',
            'handover',
            'tray',
            'safety',
            'default_task',
            'tasks',
        ),
    )
    limits = _mapping(top['limits'], 'limits', required=('velocity', 'acceleration', 'jerk'))
    velocity = _vector(limits['velocity'], 'limits.velocity', DOF, positive=True)
    too_fast = velocity > np.array(HARDWARE_MAX_VELOCITY)
    if too_fast.any():
        joint = int(np.argmax(too_fast)) + 1
        raise WorkcellError(
            f'limits.velocity of joint {joint} exceeds the hardware maximum '
            f'{HARDWARE_MAX_VELOCITY[joint - 1]} rad/s'
        )
    ik = _mapping(
        top['ik'],
        'ik',
        required=(
            'position_tolerance',
            'rotation_tolerance_deg',
            'iterations',
            'restarts',
            'random_seed',
            'singularity_margin_deg',
        ),
    )
    tasks = _mapping(top['tasks'], 'tasks', free=True)
    if not tasks:
        raise WorkcellError('tasks is empty')
    parsed_tasks = {str(name): _task(parts, f'tasks.{name}') for name, parts in tasks.items()}
    tray, tray_motion = _tray(top['tray'])
    gripper = _gripper(top['gripper'])
    handover = _handover(top['handover'])
    if handover.dwell < gripper.closing_time:
        raise WorkcellError(
            f'handover.dwell ({handover.dwell} s) is shorter than gripper.closing_time '
            f'({gripper.closing_time} s): the fingers must open before the arm leaves'
        )
    _unique_slot_names(parsed_tasks, tray)
    default_task = str(top['default_task'])
    safety = _safety(top['safety'])
    for obstacle in safety.obstacles:
        unknown = sorted(set(obstacle.tasks) - set(parsed_tasks))
        if unknown:
            raise WorkcellError(
                f"safety.obstacles: '{obstacle.name}' names unknown tasks {', '.join(unknown)}"
            )
    if default_task not in parsed_tasks:
        raise WorkcellError(
            f"default_task '{default_task}' is not among tasks {sorted(parsed_tasks)}"
        )
    return Workcell(
        path=path,
        home=_vector(top['home'], 'home', DOF),
        velocity=velocity,
        acceleration=_vector(limits['acceleration'], 'limits.acceleration', DOF, positive=True),
        jerk=_vector(limits['jerk'], 'limits.jerk', DOF, positive=True),
        sample_period=_number(top['sample_period'], 'sample_period', positive=True),
        gripper=gripper,
        ik=IKSettings(
            position_tolerance=_number(
                ik['position_tolerance'], 'ik.position_tolerance', positive=True
            ),
            rotation_tolerance=math.radians(
                _number(ik['rotation_tolerance_deg'], 'ik.rotation_tolerance_deg', positive=True)
            ),
            iterations=_integer(ik['iterations'], 'ik.iterations', minimum=1),
            singularity_margin=math.radians(
                _number(ik['singularity_margin_deg'], 'ik.singularity_margin_deg', minimum=0.0)
            ),
        ),
        ik_restarts=_integer(ik['restarts'], 'ik.restarts', minimum=0),
        random_seed=_integer(ik['random_seed'], 'ik.random_seed', minimum=0),
        handover=handover,
        tray=tray,
        tray_motion=tray_motion,
        safety=safety,
        default_task=default_task,
        tasks=parsed_tasks,
    )


def _handover(data) -> Handover:
    """Handover from its YAML mapping."""
    entry = _mapping(
        data, 'handover', required=('position', 'rpy_deg', 'approach', 'retreat', 'dwell')
    )
    return Handover(
        pose=pose(
            _vector(entry['position'], 'handover.position', 3),
            np.radians(_vector(entry['rpy_deg'], 'handover.rpy_deg', 3)),
        ),
        approach=_nonzero(_vector(entry['approach'], 'handover.approach', 3), 'handover.approach'),
        retreat=_nonzero(_vector(entry['retreat'], 'handover.retreat', 3), 'handover.retreat'),
        dwell=_number(entry['dwell'], 'handover.dwell', minimum=0.0),
    )


def _tray(data) -> tuple:
    """Slots of the staging tray and how parts are put there, from its YAML mapping."""
    entry = _mapping(data, 'tray', required=('slots', 'approach', 'retreat'))
    slots = entry['slots']
    if not isinstance(slots, list) or not slots:
        raise WorkcellError('tray.slots must be a non-empty list')
    motion = TrayMotion(
        approach=_nonzero(_vector(entry['approach'], 'tray.approach', 3), 'tray.approach'),
        retreat=_nonzero(_vector(entry['retreat'], 'tray.retreat', 3), 'tray.retreat'),
    )
    return tuple(_slot(slot, f'tray.slots[{i}]') for i, slot in enumerate(slots)), motion


def _gripper(data) -> Gripper:
    """Finger angles and closing time from the gripper's YAML mapping."""
    entry = _mapping(data, 'gripper', required=('open', 'closed', 'closing_time', 'withdraw'))
    angles = {}
    for key in ('open', 'closed'):
        angles[key] = _number(entry[key], f'gripper.{key}')
        if not FINGER_RANGE[0] <= angles[key] <= FINGER_RANGE[1]:
            raise WorkcellError(
                f'gripper.{key} must lie within the finger joint range '
                f'{FINGER_RANGE[0]}..{FINGER_RANGE[1]} rad, got {angles[key]}'
            )
    return Gripper(
        open=angles['open'],
        closed=angles['closed'],
        closing_time=_number(entry['closing_time'], 'gripper.closing_time', positive=True),
        withdraw=_number(entry['withdraw'], 'gripper.withdraw', positive=True),
    )


def _safety(data) -> Safety:
    """Safety model from its YAML mapping."""
    entry = _mapping(
        data,
        'safety',
        required=('person_zone', 'max_tilt_deg', 'clearance', 'via_raise', 'obstacles'),
    )
    zone = _mapping(entry['person_zone'], 'safety.person_zone', required=('radius', 'max_speed'))
    obstacles = entry['obstacles']
    if not isinstance(obstacles, list):
        raise WorkcellError('safety.obstacles must be a list')
    parsed = tuple(_obstacle(o, f'safety.obstacles[{i}]') for i, o in enumerate(obstacles))
    names = [o.name for o in parsed]
    if len(set(names)) != len(names):
        raise WorkcellError('safety.obstacles: two obstacles share a name')
    return Safety(
        person_radius=_number(zone['radius'], 'safety.person_zone.radius', minimum=0.0),
        person_max_speed=_number(zone['max_speed'], 'safety.person_zone.max_speed', positive=True),
        max_tilt=math.radians(
            _number(entry['max_tilt_deg'], 'safety.max_tilt_deg', positive=True)
        ),
        clearance=_number(entry['clearance'], 'safety.clearance', minimum=0.0),
        via_raise=_number(entry['via_raise'], 'safety.via_raise', positive=True),
        obstacles=parsed,
    )


def _obstacle(data, where: str) -> Obstacle:
    """One box obstacle from its YAML mapping."""
    entry = _mapping(data, where, required=('name', 'centre', 'size'), optional=('tasks',))
    tasks = entry.get('tasks', [])
    if not isinstance(tasks, list) or not all(isinstance(t, str) for t in tasks):
        raise WorkcellError(f'{where}.tasks must be a list of task names')
    return Obstacle(
        name=str(entry['name']),
        centre=_vector(entry['centre'], f'{where}.centre', 3),
        size=_vector(entry['size'], f'{where}.size', 3, positive=True),
        tasks=tuple(tasks),
    )


def _task(data, where: str) -> dict:
    """Part types of one task from its YAML mapping."""
    parts = _mapping(data, where, free=True)
    if not parts:
        raise WorkcellError(f'{where} has no part types')
    return {str(name): _part(str(name), entry, f'{where}.{name}') for name, entry in parts.items()}


def _part(name: str, data, where: str) -> PartType:
    """One part type from its YAML mapping."""
    entry = _mapping(
        data,
        where,
        required=(
            'grasp_height',
            'approach_distance',
            'lift_height',
            'tool_rotations_deg',
            'slots',
            'size',
        ),
    )
    rotations = entry['tool_rotations_deg']
    if not isinstance(rotations, list) or not rotations:
        raise WorkcellError(f'{where}.tool_rotations_deg must be a non-empty list of angles')
    slots = entry['slots']
    if not isinstance(slots, list) or not slots:
        raise WorkcellError(f'{where}.slots must be a non-empty list')
    return PartType(
        name=name,
        grasp_height=_number(entry['grasp_height'], f'{where}.grasp_height'),
        approach_distance=_number(
            entry['approach_distance'], f'{where}.approach_distance', positive=True
        ),
        lift_height=_number(entry['lift_height'], f'{where}.lift_height', positive=True),
        tool_rotations=tuple(
            math.radians(_number(r, f'{where}.tool_rotations_deg')) for r in rotations
        ),
        slots=tuple(_slot(slot, f'{where}.slots[{i}]') for i, slot in enumerate(slots)),
        size=_vector(entry['size'], f'{where}.size', 3, positive=True),
    )


def _slot(data, where: str) -> Slot:
    """One storage slot from its YAML mapping."""
    entry = _mapping(data, where, required=('name', 'position', 'yaw_deg'))
    return Slot(
        name=str(entry['name']),
        position=_vector(entry['position'], f'{where}.position', 3),
        yaw=math.radians(_number(entry['yaw_deg'], f'{where}.yaw_deg')),
    )


def _unique_slot_names(tasks: dict, tray: tuple) -> None:
    """Raise WorkcellError if two slots of one task (storage or tray) share a name."""
    for task, parts in tasks.items():
        names = [slot.name for part in parts.values() for slot in part.slots]
        names += [slot.name for slot in tray]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise WorkcellError(f'task {task}: slot names used twice: {", ".join(duplicates)}')


def _mapping(
    data, where: str, required: tuple = (), optional: tuple = (), free: bool = False
) -> dict:
    """Data as a dict with the required keys and, unless free, no others beyond optional."""
    if not isinstance(data, dict):
        raise WorkcellError(f'{where} must be a mapping')
    missing = [key for key in required if key not in data]
    if missing:
        raise WorkcellError(f'{where} lacks {", ".join(missing)}')
    unknown = sorted(
        str(key) for key in data if not free and key not in required and key not in optional
    )
    if unknown:
        raise WorkcellError(f'{where} has unknown keys: {", ".join(unknown)}')
    return data


def _number(value, where: str, positive: bool = False, minimum: float | None = None) -> float:
    """Value as a finite float, checked against the bounds."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise WorkcellError(f'{where} must be a finite number, got {value!r}')
    if positive and value <= 0:
        raise WorkcellError(f'{where} must be positive, got {value}')
    if minimum is not None and value < minimum:
        raise WorkcellError(f'{where} must be at least {minimum}, got {value}')
    return float(value)


def _integer(value, where: str, minimum: int) -> int:
    """Value as an int of at least minimum."""
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise WorkcellError(f'{where} must be an integer of at least {minimum}, got {value!r}')
    return value


def _nonzero(vector: np.ndarray, where: str) -> np.ndarray:
    """Vector, unless it is zero (an offset that must give a direction)."""
    if not np.linalg.norm(vector) > 0.0:
        raise WorkcellError(f'{where} must not be zero')
    return vector


def _vector(value, where: str, size: int, positive: bool = False) -> np.ndarray:
    """Value as a float64 array of the given size, every entry finite (and positive if asked)."""
    if not isinstance(value, list) or len(value) != size:
        raise WorkcellError(f'{where} must be a list of {size} numbers')
    array = np.array([_number(v, f'{where}[{i}]', positive=positive) for i, v in enumerate(value)])
    array.flags.writeable = False
    return array
