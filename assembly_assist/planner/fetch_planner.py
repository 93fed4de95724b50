"""Fetch planner: from the current joints to a part's storage slot, then to its destination.

A fetch is a chain of Cartesian waypoints: pre_grasp, grasp, lift, carry, release, withdrawn,
retreat.
The destination is the handover (the person takes the part) or a slot of the staging tray
(the part is put down top-down, its base at the slot position, at the slot's yaw). The hand
is at rest only where it must be: at the grasp (the fingers close), at the release (they
open) and at the end of the retreat, where the next fetch starts (home is `plan_home`).

Motion pieces, each blended into the next without stopping except at the rests:
- start -> pre_grasp: a free ruckig segment that stops at the pre-grasp or arrives moving
  along the approach line, with target_velocity q'(0) v and target_acceleration q''(0) v^2
  of the approach at its entry speed v (half the line's speed limit, and no more than it can
  stop from over its length); both are timed and the faster kept;
- approach (pre_grasp -> grasp), lift (grasp -> lift), place (carry -> release) and withdraw
  (release -> withdrawn): straight Cartesian lines, dense IK along them
  (`kinematics.follow_path`), timed by `trajectory.time_path` so that every joint keeps its
  limits, the tool pointing down at the grasp's (or release's) rotation. The withdraw rises
  straight up until the open hand is gripper.withdraw above the top of the part just let go
  (the part's top above the grasp point, plus that), so the fingers slide off it; from its
  end the part is an obstacle to the collision check;
- carry (lift -> carry): a ruckig joint-space segment whose start and target states are the
  lift line's end and the place line's start at their blend speeds (q' v and q'' v^2, v half
  each line's speed limit at that end), so lift and carry are passed moving. It is kept only
  if the tool stays within max_tilt of pointing down at 25 samples (every sample in
  `validate`) and slowed where the tool or the part would move too fast in a person zone:
  along its own joint curve on that stretch only (`trajectory.slowed_segment`), else, if
  that breaks a joint limit, re-planned with softer limits or slower as a whole;
- retreat (withdrawn -> retreat): a ruckig joint-space segment from the withdraw's end at its
  blend speed to the retreat waypoint at rest (its joints from dense IK along the line from
  the withdraw's end, for the IK branch), slowed near the person like the carry, else with
  the limits scaled down. The retreat waypoint is the first point from the withdraw's end in
  the destination's retreat direction where the tool is outside every person zone by
  ZONE_MARGIN, at least MIN_RETREAT on (`_retreat_way`), so that the next fetch starts out of
  the zones.
The carry waypoint is the nearest point, along the configured approach direction or a few
around it, where the carried part (its corners' cylinder about the tool axis) is outside
every person zone (safety.person_zone around the handover and every tray slot); for a tray
slot the candidates of PLACE_LINES such points (in different directions) are kept: the
NEAREST nearest (a tray's shortest place line often passes near a wrist singularity) and the
quickest of the others by a rough estimate of joint 1's turn (`carry_estimate`). In a zone the
lines are capped so that no corner of the part moves faster than its max_speed, at a
constant orientation. Every result is validated sample by sample: the joint limits
(`check_limits`; a sampled approach that breaks one is re-timed slower, a candidate whose
lift, carry, place or withdraw does is dropped for the next), and by forward
kinematics the lines (2 mm; the withdraw too), the tilt of the carried part and the speeds
near the person.

Choosing: a tool rotation about the tool axis is joint 6 turned, the rest of the arm and the
carried part as before, so a chain (pre-grasp to retreat) is solved at the part's first
rotation only and turned to the others when planned (`rotation_turns`): its lines, timings
and carry are the same at every rotation. The IK branches of the grasp (random-restart IK of
every rotation's pose, turned back to the first: more seeds for the same configurations),
paired with the IK branches of the release poses (the part turned by the slot yaws'
difference or half a turn more: a box is the same after half a turn), are the candidates of
a slot and destination: of each carry waypoint the first MAX_PAIRS pairs, nearest in carry
time, that pass (`ServedLine`), cached. The release branches and the lines followed from them
are shared by the slots of a part at one yaw (`SharedRelease`). A pair is timed only when a
plan needs it: a plan turns each candidate to the tool rotations nearest the start in joint 6
and shifts it by whole turns next to the start, adds the free segment from the actual start,
and keeps the shortest total duration, sorted by a lower bound (the free segment's, plus the
fixed part's, or for a pair not timed yet its lines' by the bolder shares, unchecked
(`trajectory.PathTimer`), and its carry's before any slowing near the person), so few free
segments and pairs are timed; when the best fails validation, the next is tried.
Plain Python: no ROS imports here.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from assembly_assist.interfaces import HANDOVER
from assembly_assist.io.resources import ARM_URDF, bundled_path
from assembly_assist.planner import kinematics
from assembly_assist.planner.collision import CollisionChecker
from assembly_assist.planner.errors import PlanningError
from assembly_assist.planner.kinematics import FINGER_NAMES, JOINT_NAMES, Arm
from assembly_assist.planner.trajectory import (
    JointPath,
    Limits,
    PathTimer,
    Trajectory,
    TrajectoryError,
    Waypoint,
    check_limits,
    piece_limits,
    sample_path,
    sample_profile,
    sample_segment,
    segment,
    slowed_segment,
    smoothstep,
    time_path,
    within_joint_limits,
)
from assembly_assist.planner.workcell import PartType, Slot, Workcell, WorkcellError, load_workcell

CARTESIAN_WAYPOINTS = (
    'pre_grasp',
    'grasp',
    'lift',
    'carry',
    'release',
    'withdrawn',
    'retreat',
)
#: A validated trajectory puts the tool within these of every Cartesian waypoint (m, rad).
POSITION_TOLERANCE = 1e-3
ROTATION_TOLERANCE = math.radians(1.0)
#: ... and within this of the approach, lift, place and withdraw lines at every sample (m).
LINE_TOLERANCE = 2e-3
#: Spacing of the dense IK knots along Cartesian paths (m); a cubic spline joins them.
KNOT_SPACING = 0.02
#: A joint moving more than this between two knots has jumped to another IK branch (rad).
MAX_KNOT_STEP = 0.5
#: Shortest piece of a line left uncapped before or after the person's zone (m).
MIN_PIECE = 0.06
#: Release branches paired with each grasp branch (the nearest; the rest cannot be faster
#: by much: the carry is the fetch's longest joint motion). The nearest by the slowest joint
#: need not be the fastest: turning joint 6 the other way moves the part's corners otherwise
#: near the person. With 2, 17 of the 160 fetches of both cells were up to 2.4 s slower than
#: with every rotation solved apart; with 4 none, 50 faster (6: as 4).
PAIRS_PER_GRASP = 4
MAX_PAIRS = 12
#: Paths of dense IK solved in one batch: the place lines of the next carry waypoints are
#: followed together up to about this many (below it numpy's per-call cost dominates),
#: except the first batch: only the lines the destination keeps (1 or PLACE_LINES), as those
#: often serve (the columns' first line does: six lines at once were 1.7 times the IK work).
FOLLOW_ROWS = 128
#: ... and of at most this many times the knots of the first of them: a batch's knots are
#: followed one after another for all its lines, so one long line made the batch cost its
#: length (the long board's 14 further lines to the handover, the last of 41 knots against
#: 23: 15 ms, against 7 ms for the 12 up to 28 knots).
FOLLOW_KNOTS = 1.25
#: Shortest retreat from the withdraw's end (m): a segment to blend the withdraw into.
MIN_RETREAT = 0.04
#: Margin (m) by which the carry waypoint keeps the part outside the person zones.
ZONE_MARGIN = 0.02
#: Longest place line (m) searched for a carry waypoint outside the person zones, and the
#: lengths tried at once (KNOT_SPACING / 2 apart), shortest first.
MAX_APPROACH = 1.0
ZONE_CHUNK = 8
#: Carry waypoints (place lines) with candidates kept per tray slot: the NEAREST nearest,
#: then the quickest of the others by `carry_estimate`. The shortest line is not always the
#: fastest (one near a wrist singularity is slow), and the nearest may lie beyond the tray as
#: seen from the storage, joint 1 turning past it and back (the long column to tray_3: 3.1 s
#: longer). Over the 120 tray fetches of both bundled cells the third line made 64 faster and
#: none slower. The handover keeps one line, nearest first: a second line gained nothing and
#: doubled the cold planning time, and the estimate's order made its first choice a refused one.
PLACE_LINES = 3
#: Of a tray slot's PLACE_LINES, those taken nearest first.
NEAREST = 2
#: Fastest estimated chains tried in turn (each at its tool rotations) until one samples
#: within the limits.
ASSEMBLY_TRIES = 8
#: Tool rotations of a chain timed from a start: those nearest it in joint 6. With the parts
#: left in storage as obstacles, the open fingers of some rotations pass a neighbouring
#: column within the clearance: of the shelf game's 48 column fetches from home with joint 6
#: turned by 0-330 degrees, 7 were refused with 2, 2 with 4.
ROTATIONS_TRIED = 4
#: Validated candidates offered to the checks (collisions) in turn, fastest first. With 4,
#: the long board's fetch to tray_3 chained from tray_2 had its first passing chain after
#: four refused ones (they bring its far end within the clearance of the person). With 6,
#: 8 of 37 random collision-free starts of the shelf game's short column (slot 0) were
#: refused, a finger near the long column next to it at the pre-grasp of the fastest
#: candidates from there; with 24 none is (nor any of the long column's 38), and the 144 fetches
#: of `bench planner`, and the work of a plan from home, are the same as with 6.
CHECKED_TRIES = 24
#: Samples of a candidate's carry segment checked for tilt while choosing (validate: all).
TILT_SAMPLES = 25
#: Tool rotations whose poses the random-restart IK solves (`ik_rotations`): the columns'
#: twelve found the same three configurations as four, in more time.
IK_ROTATIONS = 4
#: Distinct IK branches kept per IK target (configurations 0.1 rad apart, turns aside).
BRANCHES = 2
#: Share of the person's max_speed the planner aims at, against sampling round-off.
SPEED_MARGIN = 0.95
#: How far (m) the way home moves the hand first when the direct and the folded ways collide.
HOME_LIFT = 0.15
#: Times a free segment is slowed down (by trajectory.SLOWER each) to keep the person's speed.
SLOWDOWNS = 12
SLOWER = 0.8
#: Ramps (s) into and out of a carry's slow stretch near the person, shortest first.
RAMPS = (0.4, 0.8, 1.6)
#: Shares of the acceleration and jerk limits of a carry re-planned to leave its slowed
#: stretch headroom (the ramps add q' dr/dtau r and more to the joints' accelerations).
SOFTER = (0.8, 0.6)


Check = Callable[['FetchTrajectory'], None]


@dataclass(frozen=True)
class FetchTrajectory(Trajectory):
    """A fetch's trajectory, with what it serves and the gripper's timing.

    fingers: positions (rad) of FINGER_NAMES at every sample (N, 3): open until the grasp,
    closing during the grasp dwell, closed while carried, opening during the release dwell.
    release_time: time (s from the start) when the hand is at rest at the release.
    staged: the parts standing on the tray when it was planned, ((tray slot, part type), ...)
    in the tray's order: obstacles to its collision check.
    """

    task: str = ''
    part: str = ''
    slot: str = ''
    destination: str = HANDOVER
    release_time: float = 0.0
    fingers: np.ndarray | None = None
    finger_names: tuple = FINGER_NAMES
    staged: tuple = ()


@dataclass(frozen=True)
class Candidate:
    """One way through a fetch's fixed part (pre-grasp to retreat), at the first tool rotation.

    In canonical turns; a plan turns it to the others (joint 6, `FetchPlanner.rotation_turns`).

    paths: approach, lift, place and withdraw lines (JointPath); pieces: their (end, speed
    cap) lists; approach_timings: the approach's PathTiming per entry speed; timings: the
    lift's, place's and withdraw's (the lift leaving and the place entering at the carry's
    blend speeds, the withdraw leaving at the retreat's); carry: the sampled joint segment
    between lift and place (positions, velocities, accelerations at t = period, ..., its
    end); retreat: the sampled joint segment from the withdraw's end to the retreat waypoint,
    ending at rest; poses: the tool pose of each Cartesian
    waypoint; durations: the fixed part's duration (s) per approach entry speed (0: the free
    segment stops at the pre-grasp); low, high: each joint's extremes over the chain.
    """

    paths: tuple
    pieces: tuple
    approach_timings: dict
    timings: tuple
    carry: object
    retreat: object
    poses: dict
    durations: dict
    low: np.ndarray
    high: np.ndarray
    samples: dict = field(default_factory=dict)  # sampled fixed part per entry speed, on use
    verdicts: dict = field(default_factory=dict)  # per (entry, rule, tool rotation, staged)


class GraspSide(NamedTuple):
    """A grasp branch's approach and lift lines, timed (`FetchPlanner._grasp_side`).

    approach, lift: (JointPath, pieces); leave: the tool speed leaving the lift (m/s);
    lift_timing: its PathTimer, None if it cannot be timed; approach_timings: the
    approach's PathTimer per entry speed it may be timed from. A timer's bound serves the
    pairs' lower bounds; its timing (which samples the line) is found when a pair is timed.
    """

    approach: tuple
    lift: tuple
    leave: float
    lift_timing: object
    approach_timings: dict


class ReleaseSide(NamedTuple):
    """A release branch's place and withdraw lines, timed (`FetchPlanner._release_side`).

    place, withdraw: (JointPath, pieces); enter: the tool speed entering the place line,
    leave: leaving the withdraw (m/s); timings: their PathTimers (as GraspSide's), None if
    either cannot be timed; retreat_end: the joints at the retreat waypoint; retreat: the
    retreat segment from the withdraw's end at full limits (a ruckig Trajectory), None if
    timings is; memo: {'retreat': the retreat as sampled (`_retreat_samples`)} once needed,
    for every grasp branch paired with it.
    """

    place: tuple
    withdraw: tuple
    enter: float
    leave: float
    timings: tuple | None
    retreat_end: np.ndarray
    retreat: object
    memo: dict


@dataclass(frozen=True, eq=False)
class Pending:
    """A pair of a grasp and a release branch not timed yet (`FetchPlanner._pending`).

    paths: its approach line (as a Candidate's first path); low, high: each joint's
    extremes over the chain; durations: lower bounds of the candidate's durations per
    entry speed; time(): the Candidate, or None if the pair fails.
    """

    paths: tuple
    low: np.ndarray
    high: np.ndarray
    durations: dict
    time: Callable[[], Candidate | None]


@dataclass(eq=False)
class SharedRelease:
    """A part's release branches at a destination, and the lines followed from them.

    The same for every storage slot of the part at the same yaw (the release poses are the
    grasp's turned to the destination): so solved once for them
    (`FetchPlanner._served_lines`). joints, turn: the release branches at the part's first
    tool rotation and the release turn of each (`FetchPlanner._branches`); offsets: {carry
    raised by (m): the carry waypoints outside the person zones, nearest first}; retreat_ok:
    whether the withdraw and the line on to the retreat waypoint were followed from each branch;
    withdraw_paths: the withdraw's JointPath per branch followed; retreat_ends: the joints at
    the retreat waypoint per branch (the retreat segment's target); places:
    {carry waypoint offset: (place line joints, followed, a JointPath per branch whose place
    and withdraw are followed)}, as followed so far; sides: {(carry waypoint offset, branch,
    whole-turn shift): ReleaseSide}, as timed so far (the part's corners in the tool frame,
    which cap the lines near the person, are those of the first rotation, at every slot of
    the yaw).
    """

    joints: np.ndarray
    turn: np.ndarray
    offsets: dict
    retreat_ok: np.ndarray | None = None
    withdraw_paths: dict = field(default_factory=dict)
    retreat_ends: np.ndarray | None = None
    places: dict = field(default_factory=dict)
    sides: dict = field(default_factory=dict)


class ServedLine:
    """A carry waypoint's candidates: the first MAX_PAIRS pairs (in _pairs order) that pass.

    Timed on demand: timed holds the candidates timed so far, members the pairs among the
    first MAX_PAIRS not timed yet, reserve the later pairs, in order: the first moves up
    into members when a member fails.
    """

    def __init__(self, pairs: Iterator[Pending]):
        """From the pairs that may pass (Pending), in _pairs order, made on demand."""
        self.timed = []
        self.reserve = pairs
        self.members = list(itertools.islice(pairs, MAX_PAIRS))

    def settle(self, pending: Pending) -> list:
        """Time a member: the candidate, or the reserve pair moved up in its place, or []."""
        self.members.remove(pending)
        candidate = pending.time()
        if candidate is not None:
            self.timed.append(candidate)
            return [candidate]
        promoted = next(self.reserve, None)
        if promoted is None:
            return []
        self.members.append(promoted)
        return [promoted]


@dataclass(frozen=True)
class Refusal:
    """Why a fetch was refused: the error, and how to find it again for a remembered verdict.

    again: None, or a callable raising the error as on the refused fetch itself (a verdict
    remembered from a candidate's fixed part alone names times from its pre-grasp).
    """

    found: PlanningError
    again: Callable[[], None] | None = None

    def error(self) -> PlanningError:
        """The error, as on the refused fetch."""
        if self.again is not None:
            try:
                self.again()
            except PlanningError as exc:
                return exc
            except TrajectoryError as exc:  # a line of the fixed part breaks a limit
                return PlanningError(str(exc))
        return self.found


@dataclass(frozen=True)
class Destination:
    """Where the part leaves the hand: a point (m), the part's yaw (rad), offsets (m), dwell (s).

    base: whether point is where the part's base goes (the tool is then the part's grasp
    height above it) or the tool's own point. approach: carry waypoint = release + approach;
    retreat: the direction of the retreat from the withdraw's end, which ends where the tool
    is just outside the person zones (`_retreat_way`); dwell: time at rest at the release.
    """

    name: str
    point: np.ndarray
    base: bool
    yaw: float
    approach: np.ndarray
    retreat: np.ndarray
    dwell: float


class FetchPlanner:
    """Plans fetches of the part types of one task of a workcell for one arm.

    Building it solves (and caches) the candidates of every slot of every task of the workcell
    to the handover, so a slot the arm cannot reach fails here with a WorkcellError naming it;
    the candidates to a tray slot are solved on first use (a PlanningError names the slot if
    none passes). `next_slot[part]` is the index of the slot the next fetch of that part takes
    (in turn, wrapping around). checks: callables run on every validated fetch (for example
    collision checks); one raising PlanningError makes the planner check the next fastest
    validated candidate (up to CHECKED_TRIES). If all are refused, it tries the candidates of
    the next carry waypoint, then those with the whole carry (lift and carry waypoints) raised
    by safety.via_raise (the raised first if a check's passes_over(error) says the carried part
    may pass over what refused it), and fails with the first error if a check refuses all of
    them. A check with a method check_range(trajectory, first, last) (inclusive sample indices;
    CollisionChecker has one) is run on ranges instead: on each plan's free segment, and once
    per candidate and entry speed on the fixed part alone, whose verdict, a refusal too, is
    remembered (`_fixed_refusal`), like validation's own rules by forward kinematics. Such a
    check must judge a range by its samples' positions alone, the same after whole turns of the
    joints. One with holds_when_turned(error) (whether its refusal stands at every tool
    rotation) has such refusals remembered for every rotation; one with judge_range(trajectory,
    first, last, hints) judges fixed parts with it (CollisionChecker has these and passes_over).
    """

    def __init__(
        self,
        workcell: Workcell,
        arm: Arm,
        task: str | None = None,
        checks: Sequence[Check] = (),
    ):
        """Planner for task (None: the workcell's default task)."""
        self.workcell = workcell
        self.arm = arm
        self.checks = tuple(checks)
        self.task = task or workcell.default_task
        if self.task not in workcell.tasks:
            raise WorkcellError(
                f"unknown task '{self.task}' (workcell {workcell.path} has "
                f'{", ".join(sorted(workcell.tasks))})'
            )
        self.parts = workcell.tasks[self.task]
        self.limits = Limits(
            lower=arm.lower,
            upper=arm.upper,
            velocity=workcell.velocity,
            acceleration=workcell.acceleration,
            jerk=workcell.jerk,
        )
        self.tool_turn = kinematics.tool_turn_sign(arm)
        self.restarts = kinematics.random_configurations(
            arm, workcell.ik_restarts, np.random.default_rng(workcell.random_seed)
        )
        if not kinematics.within_limits(arm, workcell.home):
            raise WorkcellError(f'workcell {workcell.path}: home is outside the joint limits')
        self.zones = np.array(
            [workcell.handover.pose[:3, 3]] + [slot.position for slot in workcell.tray]
        )
        self.destinations = {HANDOVER: self._handover()} | {
            slot.name: self._tray_slot(slot) for slot in workcell.tray
        }
        self.grasps = {}
        self.releases = {}  # SharedRelease per (task, part, slot yaw, destination)
        self.cache = {}
        self.next_slot = {name: 0 for name in self.parts}
        for task, parts in workcell.tasks.items():
            for part in parts.values():
                for slot in part.slots:
                    for destination in (HANDOVER,):
                        try:
                            self.candidates(task, part, slot, destination)
                        except PlanningError as exc:
                            raise WorkcellError(
                                f'workcell {workcell.path}: task {task}: {exc}'
                            ) from None

    @classmethod
    def from_files(
        cls,
        workcell: str | None = None,
        urdf: str | None = None,
        task: str | None = None,
        checks: Sequence[Check] = (),
    ) -> FetchPlanner:
        """Planner from a workcell YAML and a URDF (None: the bundled files).

        Its checks are the FCL collision check of the arm, the carried part and the workcell's
        obstacles (``collision.CollisionChecker``), then ``checks``.
        """
        cell = load_workcell(workcell)
        arm = kinematics.load_arm(str(urdf or bundled_path(ARM_URDF)))
        collisions = CollisionChecker(arm, cell, task, urdf)
        return cls(cell, arm, task, (collisions, *checks))

    # -- candidates (cached per slot and destination) -------------------------------------

    def candidates(
        self,
        task: str,
        part: PartType,
        slot: Slot,
        destination: str,
        raise_by: float = 0.0,
        skip: int = 0,
    ) -> list:
        """The cached candidates of a slot and destination timed so far (`served_lines`)."""
        lines = self.served_lines(task, part, slot, destination, raise_by, skip)
        return [candidate for line in lines for candidate in line.timed]

    def served_lines(
        self,
        task: str,
        part: PartType,
        slot: Slot,
        destination: str,
        raise_by: float = 0.0,
        skip: int = 0,
    ) -> list:
        """The cached carry waypoints (ServedLine) of a slot and destination.

        raise_by: the carry (its lift and carry waypoints) raised by this (m); skip: the nearest
        carry waypoints with candidates left out (the next ones taken instead). The carry waypoints
        are solved once for every skip (`_served_lines`, cached under the key without skip).
        """
        key = (task, part.name, slot.name, destination, raise_by, skip)
        if key in self.cache:
            return self.cache[key]
        lines = key[:-1]  # the serving carry waypoints so far, and the rest
        place = self.destinations[destination]
        if lines not in self.cache:
            self.cache[lines] = ([], self._served_lines(task, part, slot, place, raise_by))
        served, more = self.cache[lines]
        wanted = skip + (PLACE_LINES if place.base else 1)
        while len(served) < wanted:
            try:
                served.append(next(more))
            except StopIteration:
                break
            except PlanningError:
                del self.cache[lines]  # solved again next time, as the first time
                raise
        if not served[skip:wanted]:
            raise PlanningError(
                f"slot '{slot.name}' of part '{part.name}' to {destination}: no IK branch "
                'and rotation follows the whole chain (pre_grasp to retreat) within joint '
                'limits, away from singularities and with the part upright'
            )
        self.cache[key] = served[skip:wanted]
        return self.cache[key]

    def grasp_branches(
        self, task: str, part: PartType, slot: Slot, releases: tuple | None = None
    ) -> tuple:
        """Distinct arm configurations (B, 6) grasping a slot at the part's first tool rotation.

        Every other rotation's branches are these with joint 6 turned (`rotation_turns`).
        releases: None, or the release problem (targets, turns, groups) of `_branches`,
        solved in the same batched IK call as the grasps when they are not cached yet (one
        call costs about as much as either alone); returns (grasp branches, the releases'
        (joints, group), or None when the grasps were cached and the releases not solved).
        """
        key = (task, part.name, slot.name)
        solved = None
        if key not in self.grasps:
            self.grasps[key], solved = self._solve_grasps(part, slot, releases)
        return self.grasps[key], solved

    def rotation_turns(self, part: PartType) -> np.ndarray:
        """Joint 6's turn (R,) that turns the tool from the part's first rotation to each one."""
        rotations = np.array(part.tool_rotations)
        return self.tool_turn * (rotations - rotations[0])

    def _solve_grasps(self, part: PartType, slot: Slot, releases: tuple | None) -> tuple:
        """Random-restart IK of the grasp at some rotations, turned back to the first.

        `ik_rotations`, `_branches`; releases: another problem solved in the same call (see
        grasp_branches). Returns the grasp branches and the releases' (joints, group) or None.
        """
        solved = ik_rotations(part)
        targets = grasp_poses(part, slot)[solved]
        turns = self.rotation_turns(part)[solved]
        problems = [(targets, turns, np.zeros(len(targets)))] + ([releases] if releases else [])
        (joints, _), *released = self._branches(problems)
        if not len(joints):
            raise PlanningError(
                f"slot '{slot.name}' of part '{part.name}': grasp pose unreachable: "
                'no IK solution within joint limits and away from singularities'
            )
        return joints, (released[0] if released else None)

    def _branches(self, problems: list) -> list:
        """Distinct valid IK configurations (B, 6) at the first tool rotation, and their group.

        problems: (targets, turns, groups) each; targets (T, 4, 4): poses of group groups[t]
        turned about the tool axis, which joint 6 turns by turns[t] (`rotation_turns`). One
        batched random-restart solve of every problem's targets from home and the restarts
        (each rotation's own targets: more seeds for the same configurations); up to BRANCHES
        per target, each turned back by its joint-6 turn, whole turns next to home; distinct
        within a group of a problem: 0.1 rad apart, whole turns aside. Returns (joints,
        group) per problem.
        """
        home = self.workcell.home
        targets = np.concatenate([problem[0] for problem in problems])
        seeds = np.vstack([home[None], self.restarts])
        solutions, converged = kinematics.ik_candidates(self.arm, targets, seeds, self.workcell.ik)
        shifted = kinematics.shift_turns(solutions, home, self.arm.lower, self.arm.upper)
        position, rotation = kinematics.pose_errors(
            kinematics.forward(self.arm, shifted), targets[:, None]
        )
        settings = self.workcell.ik
        valid = (
            converged
            & kinematics.within_limits(self.arm, shifted)
            & ~kinematics.near_singular(shifted, settings.singularity_margin)
            & (position <= settings.position_tolerance)
            & (rotation <= settings.rotation_tolerance)
        )
        found, first = [], 0
        for _, turns, groups in problems:
            rows = slice(first, first + len(turns))
            found.append(self._distinct(shifted[rows], valid[rows], turns, groups))
            first += len(turns)
        return found

    def _distinct(self, shifted, valid, turns: np.ndarray, groups: np.ndarray) -> tuple:
        """One problem's distinct configurations and their group (`_branches`)."""
        home = self.workcell.home
        kept = {}  # per group: its distinct configurations, wrapped to [0, 2 pi)
        joints, group = [], []
        for t in range(len(turns)):
            own = []  # this target's distinct configurations
            for q in shifted[t][valid[t]]:
                back = q - np.array([0.0, 0.0, 0.0, 0.0, 0.0, turns[t]])
                back = kinematics.shift_turns(back, home, self.arm.lower, self.arm.upper)
                if not kinematics.within_limits(self.arm, back) or not distinct(back, own):
                    continue
                own.append(np.remainder(back, kinematics.TWO_PI))
                others = kept.setdefault(int(groups[t]), [])
                if distinct(back, others):
                    others.append(own[-1])
                    joints.append(back)
                    group.append(int(groups[t]))
                if len(own) == BRANCHES:
                    break
        return np.array(joints).reshape(-1, 6), np.array(group, dtype=int)

    def _served_lines(
        self,
        task: str,
        part: PartType,
        slot: Slot,
        destination: Destination,
        raise_by: float,
    ) -> Iterator[list]:
        """The candidates of each carry waypoint that has some, nearest first (a generator).

        At the part's first tool rotation (a plan turns them to the others), each grasp
        branch is paired with the nearest release branches (`_pairs`). The approach and
        lift lines are followed from each grasp branch, the place lines and the withdraw (and
        the line on from it, for the retreat waypoint's joints) from each release branch
        (random-restart IK of the release poses, the part turned by release_turns); the carry
        between lift and carry waypoints is a joint-space ruckig segment blended into both
        lines (entered and left at the lines' blend speeds), kept only if the tool stays
        within max_tilt of down at every sample (coarse here, every sample in validate).
        """
        rotated = grasp_poses(part, slot)  # the first rotation's is the chain's
        # release poses: the part turned by every release turn, at the first rotation (solved
        # with the poses of the ik_rotations, turned back, as the grasps)
        turns = release_turns(destination.yaw - slot.yaw)
        point = destination.point + np.array([0.0, 0.0, part.grasp_height * destination.base])
        solved = ik_rotations(part)
        targets = np.array([turned_pose(p, t, point) for p in rotated[solved] for t in turns])
        shared_key = (task, part.name, round(slot.yaw, 9), destination.name)
        shared = self.releases.get(shared_key)
        problem = (
            targets,
            np.repeat(self.rotation_turns(part)[solved], len(turns)),
            np.tile(np.arange(len(turns)), len(solved)),
        )
        starts, released = self.grasp_branches(
            task, part, slot, problem if shared is None else None
        )
        if shared is not None:
            release_joints, release_turn = shared.joints, shared.turn
        else:
            release_joints, release_turn = released or self._branches([problem])[0]
        grasps = np.repeat(rotated[:1], len(starts), axis=0)
        settings = self.workcell.ik
        pre = translated(grasps, -part.approach_distance * grasps[:, :3, 2])
        s_approach, approach_targets = line_poses(pre, grasps)
        lifted = translated(grasps, np.array([0.0, 0.0, part.lift_height + raise_by]))
        s_lift, lift_targets = line_poses(grasps, lifted)
        (approach_joints, lift_joints), (approach_ok, lift_ok) = follow_lines(
            self.arm, (approach_targets[:, ::-1], lift_targets), starts, settings
        )
        grasp_ok = approach_ok & lift_ok
        if not len(release_joints) or not grasp_ok.any():
            raise PlanningError(
                f"slot '{slot.name}' of part '{part.name}' to {destination.name}: grasp or "
                'release unreachable within joint limits and away from singularities'
            )
        releases = targets[release_turn]  # the first rotation's, turned by each release turn
        corners = part_corners(part, slot, grasps)
        speed = SPEED_MARGIN * self.workcell.safety.person_max_speed
        rise = max(part.size[2] - part.grasp_height, 0.0) + self.workcell.gripper.withdraw
        withdrawn_point = point + np.array([0.0, 0.0, rise])
        way = self._retreat_way(withdrawn_point, destination.retreat)
        s_retreat, retreat_targets, withdrawn = retreat_poses(releases, rise, way)
        nearest = {} if shared is None else shared.offsets
        if raise_by not in nearest:  # found as for a release raise_by higher, raised as much
            up = np.array([0.0, 0.0, raise_by])
            found = self._outside_zones(point + up, part_hull(corners), destination.approach)
            nearest[raise_by] = [up + offset for offset in found]
        offsets = list(nearest[raise_by])
        if destination.base:  # a tray slot: the NEAREST nearest, then the quickest (PLACE_LINES)
            lift = lifted[0, :3, 3]
            offsets[NEAREST:] = sorted(
                offsets[NEAREST:],
                key=lambda o: carry_estimate(lift, point + o, point, self.limits, speed),
            )
        places = [line_poses(translated(releases, offset), releases) for offset in offsets]
        lines_at = [tuple(np.round(offset, 9)) for offset in offsets]
        batch = max(1, FOLLOW_ROWS // len(releases))  # place lines followed together

        def follow(lines: list, retreat: bool = False) -> None:
            """Follow the place lines (indices into places), and the retreats, into shared."""
            sets = [places[k][1][:, ::-1] for k in lines]
            joints, ok = follow_lines(
                self.arm, ([retreat_targets] if retreat else []) + sets, release_joints, settings
            )
            if retreat:
                shared.retreat_ok = ok.pop(0)
                followed = joints.pop(0)
                shared.withdraw_paths = joint_paths(
                    s_retreat[:withdrawn], followed[:, :withdrawn], shared.retreat_ok
                )
                shared.retreat_ends = followed[:, -1]
            for k, back, followed in zip(lines, joints, ok):
                paths = joint_paths(places[k][0], back[:, ::-1], followed & shared.retreat_ok)
                shared.places[lines_at[k]] = (back, followed, paths)

        if shared is None:
            shared = SharedRelease(release_joints, release_turn, nearest)
            first = PLACE_LINES if destination.base else 1  # as many as serve (FOLLOW_ROWS)
            follow(list(range(min(first, len(places)))), retreat=True)
            self.releases[shared_key] = shared
        retreat_ok, withdraw_paths = shared.retreat_ok, shared.withdraw_paths
        withdraw_targets = retreat_targets[:, :withdrawn]
        grasp_side = {}  # the approach and lift lines of the grasp branches paired so far
        release_side = shared.sides  # the place and withdraw lines, shared by the slots
        dwell = self.workcell.gripper.closing_time + destination.dwell
        approach_paths = joint_paths(s_approach, approach_joints[:, ::-1], grasp_ok)
        lift_paths = joint_paths(s_lift, lift_joints, grasp_ok)

        def line_pairs(line, place_targets):
            """A carry waypoint's pairs that may pass (Pending), in _pairs order, on demand."""
            carry_points = place_targets[:, 0]
            place_back, place_ok, place_paths = shared.places[lines_at[line]]
            for g, b in self._pairs(
                lift_joints[:, -1], place_back[:, -1], grasp_ok, place_ok & retreat_ok
            ):
                if g not in grasp_side:
                    grasp_side[g] = self._grasp_side(
                        self._line(approach_paths[g], approach_targets[g], None, speed),
                        self._line(lift_paths[g], lift_targets[g], corners[g], speed),
                    )
                shift = (
                    kinematics.shift_turns(
                        place_back[b, -1], lift_joints[g, -1], self.arm.lower, self.arm.upper
                    )
                    - place_back[b, -1]
                )
                key = (lines_at[line], b, tuple(shift))
                if key not in release_side:
                    release_side[key] = self._release_side(
                        self._line(
                            place_paths[b].shifted(shift), place_targets[b], corners[g], speed
                        ),
                        self._line(
                            withdraw_paths[b].shifted(shift), withdraw_targets[b], None, speed
                        ),
                        shared.retreat_ends[b] + shift,
                    )
                poses = {
                    'pre_grasp': pre[g],
                    'grasp': grasps[g],
                    'lift': lifted[g],
                    'carry': carry_points[b],
                    'release': releases[b],
                    'withdrawn': retreat_targets[b, withdrawn - 1],
                    'retreat': retreat_targets[b, -1],
                }
                pending = self._pending(grasp_side[g], release_side[key], corners[g], dwell, poses)
                if pending is not None:
                    yield pending

        for line, (_, place_targets) in enumerate(places):
            if lines_at[line] not in shared.places:
                todo = [k for k in range(line, len(places)) if lines_at[k] not in shared.places]
                longest = FOLLOW_KNOTS * len(places[todo[0]][0])
                follow([k for k in todo[:batch] if len(places[k][0]) <= longest])
            served = ServedLine(line_pairs(line, place_targets))
            while not served.timed and served.members:
                served.settle(served.members[0])  # the nearest pair that passes
            if served.timed:
                yield served

    def _pairs(self, lifts, carries, grasp_ok, release_ok):
        """(grasp, release) branch pairs worth timing.

        Per grasp branch the PAIRS_PER_GRASP release branches nearest in time (slowest joint
        at full speed, whole turns aside) from its lift to their carry waypoint, nearest
        first: the caller keeps the first MAX_PAIRS that pass (`ServedLine`).
        """
        pairs = []
        for g in np.flatnonzero(grasp_ok):
            options = np.flatnonzero(release_ok)
            if not len(options):
                continue
            targets = kinematics.shift_turns(
                carries[options], lifts[g], self.arm.lower, self.arm.upper
            )
            times = np.abs(targets - lifts[g]) / self.limits.velocity
            bound, effort = times.max(axis=1), times.sum(axis=1)  # effort breaks ties
            nearest = np.lexsort((effort, bound))[:PAIRS_PER_GRASP]
            pairs += [(bound[k], effort[k], g, options[k]) for k in nearest]
        return [(g, b) for _, _, g, b in sorted(pairs)]

    def _outside_zones(self, point: np.ndarray, hull: np.ndarray, approach: np.ndarray):
        """Approach offsets whose carry waypoint is outside every zone, shortest first.

        Along the configured direction and the approach_directions around it, each the
        shortest clear one at least as long as configured. hull: points bounding the carried
        part around the tool point (part_hull), so that the joint-space carry segment never
        starts or ends with the part near the person.
        """
        lengths = np.arange(float(np.linalg.norm(approach)), MAX_APPROACH, KNOT_SPACING / 2)
        directions = np.array(approach_directions(approach))
        found = self._shortest_clear(point, hull, directions, lengths)
        offsets = [
            (length, k, length * direction)
            for k, (length, direction) in enumerate(zip(found, directions))
            if not np.isnan(length)
        ]
        if not offsets:
            raise PlanningError(
                f'no carry waypoint within {MAX_APPROACH} m of {point.round(3).tolist()} is '
                'outside the person zones'
            )
        return [offset for _, _, offset in sorted(offsets, key=lambda o: o[:2])]

    def _retreat_way(self, start: np.ndarray, towards: np.ndarray) -> np.ndarray:
        """The retreat (m) from start (the withdraw's end) in the direction of towards (3,).

        The shortest, MIN_RETREAT at least (in steps of KNOT_SPACING / 4), whose end keeps the
        tool ZONE_MARGIN outside every person zone, where the next fetch starts; PlanningError
        if none within MAX_APPROACH does.
        """
        direction = towards / np.linalg.norm(towards)
        lengths = np.arange(MIN_RETREAT, MAX_APPROACH, KNOT_SPACING / 4)
        length = self._shortest_clear(start, np.zeros((1, 3)), direction[None], lengths)[0]
        if np.isnan(length):
            raise PlanningError(
                f'no retreat waypoint within {MAX_APPROACH} m of {start.round(3).tolist()} '
                'is outside the person zones'
            )
        return length * direction

    def _shortest_clear(self, point, hull, directions, lengths: np.ndarray) -> np.ndarray:
        """The first of lengths (m) along each unit direction (D, 3) whose hull is clear.

        hull: points (M, 3) around the moved point; clear: every one ZONE_MARGIN outside
        every person zone. NaN for a direction along which no length is.
        """
        limit = (self.workcell.safety.person_radius + ZONE_MARGIN) ** 2
        found = np.full(len(directions), np.nan)
        for first in range(0, len(lengths), ZONE_CHUNK):  # the shortest clear is near
            pending = np.flatnonzero(np.isnan(found))
            if not len(pending):
                break
            chunk = lengths[first : first + ZONE_CHUNK]
            moves = chunk[None, :, None] * directions[pending, None]  # (D, L, 3)
            gaps = point + moves[:, :, None, None] + hull[:, None] - self.zones  # (D, L, M, Z, 3)
            clear = (np.einsum('dlmzk,dlmzk->dlmz', gaps, gaps) >= limit).all(axis=(2, 3))
            hit = clear.any(axis=1)
            found[pending[hit]] = chunk[np.argmax(clear[hit], axis=1)]
        return found

    def _carried_speeds(self, positions: np.ndarray, corners) -> np.ndarray:
        """Speeds (n - 1,) in a person zone between samples (n, 6): the tool and the part.

        At every sample, the tool point and the part's corners (8, 3, tool frame; None: no
        part, the tool alone); the corners only over the stretch where the tool is within the
        part's reach of a zone (elsewhere no point is in one: the speeds there are zero).
        """
        corners = np.zeros((1, 3)) if corners is None else corners
        tools = kinematics.forward(self.arm, positions)
        speeds = np.zeros(len(positions) - 1)
        reach = self.workcell.safety.person_radius + np.linalg.norm(corners, axis=-1).max()
        gaps = tools[:, None, :3, 3] - self.zones
        close = np.einsum('nzk,nzk->nz', gaps, gaps).min(axis=1) <= (reach + 1e-6) ** 2
        steps = np.flatnonzero(close[:-1] | close[1:])
        if not len(steps):
            return speeds
        near = tools[steps[0] : steps[-1] + 2]
        points = np.concatenate(
            [
                near[:, None, :3, 3],
                (near[:, None, :3, :3] @ corners[None, :, :, None])[..., 0] + near[:, None, :3, 3],
            ],
            axis=1,
        )
        speeds[steps[0] : steps[-1] + 1] = self._zone_speeds(points)
        return speeds

    def _carry_samples(self, carry, start: np.ndarray, corners):
        """The sampled carry (or retreat: corners None), slowed only near the person, or None.

        Where the tool or the part would move faster than SPEED_MARGIN times the person's
        max_speed in a zone, the carry runs slower along the same joint curve
        (`slowed_segment`, ramps of RAMPS tried in turn) and must then keep every joint
        limit and the speed; else the whole segment is slowed (`scaled`, SLOWER each time).
        """
        period = self.workcell.sample_period
        limit = SPEED_MARGIN * self.workcell.safety.person_max_speed
        samples = sample_segment(carry, period)
        speeds = self._carried_speeds(np.vstack([start[None], samples[0]]), corners)
        fast = np.flatnonzero(speeds > limit)
        if not len(fast):
            return samples
        window = (fast[0] * period, (fast[-1] + 1) * period)
        for ramp in RAMPS:
            try:
                slowed = slowed_segment(carry, window, limit / speeds.max(), ramp, period)
            except TrajectoryError:
                break
            if not within_joint_limits(slowed, self.limits, period):
                continue  # the usual failure (3 in 4 ramps tried): checked before the FK
            steps = self._carried_speeds(np.vstack([start[None], slowed[0]]), corners)
            if steps.max(initial=0.0) <= limit:
                return slowed
        return None

    def _line(self, path: JointPath, poses, corners, speed) -> tuple:
        """A Cartesian line as (JointPath, pieces), the pieces capped near the person."""
        return path, self._pieces(path.s, poses, corners, speed, ())

    def _grasp_side(self, approach: tuple, lift: tuple) -> GraspSide:
        """A grasp branch's approach and lift lines, timed: the part of _pair they alone fix."""
        period = self.workcell.sample_period
        leave = self._entry_speed(*lift, at_end=True)
        try:
            timing = PathTimer(lift[0], list(lift[1]), self.limits, period, end_speed=leave)
        except TrajectoryError:
            timing = None
        approach_timings = {}
        for entry in {0.0, self._entry_speed(*approach)}:
            try:
                approach_timings[entry] = PathTimer(
                    approach[0], list(approach[1]), self.limits, period, entry
                )
            except TrajectoryError:
                continue  # too short to stop from that speed
        return GraspSide(approach, lift, leave, timing, approach_timings)

    def _release_side(self, place: tuple, withdraw: tuple, retreat_end) -> ReleaseSide:
        """A release branch's place and withdraw lines (turned next to a lift), timed.

        retreat_end: the joints at the retreat waypoint, turned as the lines.
        """
        period = self.workcell.sample_period
        enter = self._entry_speed(*place)
        leave = self._entry_speed(*withdraw, at_end=True)
        try:
            timings = (
                PathTimer(place[0], list(place[1]), self.limits, period, enter),
                PathTimer(withdraw[0], list(withdraw[1]), self.limits, period, end_speed=leave),
            )
            retreat = self._retreat_segment(withdraw[0], leave, retreat_end, self.limits)
        except TrajectoryError:
            timings = retreat = None
        return ReleaseSide(place, withdraw, enter, leave, timings, retreat_end, retreat, {})

    def _retreat_segment(self, withdraw: JointPath, leave: float, end, limits: Limits):
        """The retreat: a ruckig segment from the withdraw's end at leave (m/s) to end, at rest."""
        return segment(
            withdraw.joints[-1],
            end,
            limits,
            self.workcell.sample_period,
            current_velocity=withdraw.spline(withdraw.length, 1) * leave,
            current_acceleration=withdraw.spline(withdraw.length, 2) * leave**2,
        )

    def _pending(
        self, grasp: GraspSide, release: ReleaseSide, corners, dwell: float, poses: dict
    ):
        """A pair of a grasp branch's lines and a release branch's, to time on demand, or None.

        grasp: from _grasp_side; release: from _release_side, turned next to its lift. None
        when its chain leaves the joint limits, a line or the carry cannot be timed, or the
        carry tilts the part too far (at TILT_SAMPLES samples). The lower bound of its
        duration per entry speed: its lines' bounds (`PathTimer.bound`), the dwells, and the
        carry's and the retreat's at full limits (slowing them only makes them longer; a
        period less each for sampling).
        """
        if grasp.lift_timing is None or release.timings is None or not grasp.approach_timings:
            return None
        lines = (grasp.approach, grasp.lift, release.place, release.withdraw)
        chain = np.concatenate([path.joints for path, _ in lines] + [release.retreat_end[None]])
        if not kinematics.within_limits(self.arm, chain).all():
            return None
        try:
            carry = self._blended_carry(grasp, release, self.limits)
        except TrajectoryError:
            return None
        times = np.linspace(0.0, carry.duration, TILT_SAMPLES)
        coarse = np.stack([_positions(profile, times) for profile in carry.profiles[0]], axis=1)
        tools = kinematics.forward(self.arm, coarse)
        if np.arccos(np.clip(-tools[:, 2, 2], -1.0, 1.0)).max() > self.workcell.safety.max_tilt:
            return None
        period = self.workcell.sample_period
        least = max(carry.duration - period, 0.0) + max(release.retreat.duration - period, 0.0)
        timed = grasp.lift_timing.bound + sum(t.bound for t in release.timings)
        bounds = chain.min(axis=0), chain.max(axis=0)
        return Pending(
            paths=(grasp.approach[0],),
            low=bounds[0],
            high=bounds[1],
            durations={
                entry: timed + least + dwell + timer.bound - 1e-9
                for entry, timer in grasp.approach_timings.items()
            },
            time=lambda: self._pair(grasp, release, corners, dwell, poses, bounds, carry),
        )

    def _blended_carry(self, grasp: GraspSide, release: ReleaseSide, limits: Limits):
        """The carry within limits, leaving the lift and entering the place at their speeds."""
        (lift_path, _), (place_path, _) = grasp.lift, release.place
        leave, enter = grasp.leave, release.enter
        return segment(
            lift_path.joints[-1],
            place_path.joints[0],
            limits,
            self.workcell.sample_period,
            target_velocity=place_path.spline(0.0, 1) * enter,
            target_acceleration=place_path.spline(0.0, 2) * enter**2,
            current_velocity=lift_path.spline(lift_path.length, 1) * leave,
            current_acceleration=lift_path.spline(lift_path.length, 2) * leave**2,
        )

    def _pair(
        self, grasp: GraspSide, release: ReleaseSide, corners, dwell, poses, bounds, carry
    ):
        """The candidate joining a grasp branch's lines to a release branch's, or None.

        grasp, release, carry: as _pending found them; bounds: each joint's (low, high) over
        the chain. The lines get their timings (`PathTimer.timing`; an approach entry speed
        that cannot be timed is dropped). The carry is slowed where the part would move too
        fast near the person (`_carry_samples`), with softer limits or slower as a whole if
        that breaks a joint limit.
        """
        period = self.workcell.sample_period
        try:
            timed = (grasp.lift_timing.timing(), *(t.timing() for t in release.timings))
        except TrajectoryError:
            return None
        approach_timings = {}
        for entry, timer in grasp.approach_timings.items():
            try:
                approach_timings[entry] = timer.timing()
            except TrajectoryError:
                continue  # too short to stop from that speed
        if not approach_timings:
            return None
        lines = (grasp.approach, grasp.lift, release.place, release.withdraw)
        q_lift = grasp.lift[0].joints[-1]
        softer = replace(
            self.limits,
            acceleration=self.limits.acceleration * SOFTER[0],
            jerk=self.limits.jerk * SOFTER[1],
        )
        tried = [softer] + [scaled(self.limits, SLOWER ** (k + 1)) for k in range(SLOWDOWNS)]
        for limits in tried:
            sampled = self._carry_samples(carry, q_lift, corners)
            if sampled is not None:
                break
            try:
                carry = self._blended_carry(grasp, release, limits)
            except TrajectoryError:
                return None  # the blends are too fast for a carry this slow
        else:
            return None
        sampled[0][-1] = release.place[0].joints[0]
        retreat = self._retreat_samples(release)
        if retreat is None:
            return None
        rest = sum(t.duration for t in timed) + (len(sampled[0]) + len(retreat[0])) * period
        rest += dwell
        return Candidate(
            paths=tuple(path for path, _ in lines),
            pieces=tuple(pieces for _, pieces in lines),
            approach_timings=approach_timings,
            timings=timed,
            carry=sampled,
            retreat=retreat,
            poses=poses,
            durations={entry: rest + t.duration for entry, t in approach_timings.items()},
            low=bounds[0],
            high=bounds[1],
        )

    def _retreat_samples(self, release: ReleaseSide):
        """The sampled retreat segment, slowed near the person like a carry, or None.

        With the limits scaled down (SLOWER each time) when slowing it near the person alone
        breaks a joint limit; it ends exactly at the retreat waypoint's joints. Kept in
        release.memo.
        """
        if 'retreat' not in release.memo:
            release.memo['retreat'] = self._sampled_retreat(release)
        return release.memo['retreat']

    def _sampled_retreat(self, release: ReleaseSide):
        """`_retreat_samples`, worked out."""
        path, leave = release.withdraw[0], release.leave
        retreat = release.retreat
        for k in range(SLOWDOWNS + 1):
            if k:
                try:
                    retreat = self._retreat_segment(
                        path, leave, release.retreat_end, scaled(self.limits, SLOWER**k)
                    )
                except TrajectoryError:
                    return None  # the withdraw leaves too fast for a retreat this slow
            sampled = self._carry_samples(retreat, path.joints[-1], None)
            if sampled is not None:
                sampled[0][-1] = release.retreat_end
                return sampled
        return None

    def _pieces(
        self,
        s: np.ndarray,
        poses: np.ndarray,
        corners,
        cap: float,
        marks: tuple,
    ) -> tuple:
        """(end, speed cap) pieces of a path, capped near the person.

        Capped from the knot before its first point in a person zone (the tool, or a corner
        of the carried part) to the knot after its last; also split at marks.
        """
        points = poses[:, None, :3, 3]
        if corners is not None:
            world = poses[:, None, :3, :3] @ corners[None, :, :, None]
            points = np.concatenate([points, world[..., 0] + poses[:, None, :3, 3]], axis=1)
        distance = np.linalg.norm(points[:, :, None] - self.zones[None, None], axis=-1)
        inside = np.flatnonzero((distance <= self.workcell.safety.person_radius).any(axis=(1, 2)))
        bounds = set(marks)
        zone = None
        if len(inside):
            zone = (s[max(inside[0] - 1, 0)], s[min(inside[-1] + 1, len(s) - 1)])
            # a short free piece gains little and ruckig may find no whole-period profile
            zone = (
                0.0 if zone[0] < MIN_PIECE else zone[0],
                float(s[-1]) if s[-1] - zone[1] < MIN_PIECE else zone[1],
            )
            bounds |= set(zone)
        ends = sorted(b for b in bounds if 1e-9 < b < s[-1] - 1e-9) + [float(s[-1])]
        starts = [0.0] + ends[:-1]
        return tuple(
            (
                float(end),
                cap
                if zone is not None and begin < zone[1] - 1e-9 and end > zone[0] + 1e-9
                else math.inf,
            )
            for begin, end in zip(starts, ends)
        )

    def _entry_speed(self, path: JointPath, pieces: tuple, at_end: bool = False) -> float:
        """Tool speed (m/s) at which a joint segment blends into a line (or out of it).

        Half the line's own speed limit at that end (by joint limits and the person's zone),
        and no more than it can reach from rest over its length: that saves most of the stop
        at the waypoint while leaving the line room to brake (or to speed up).
        """
        ends = [0.0] + [end for end, _ in pieces]
        k = len(pieces) - 1 if at_end else 0
        speed, acceleration, _ = piece_limits(
            path, ends[k], ends[k + 1], self.limits, pieces[k][1]
        )
        return 0.5 * min(speed, math.sqrt(acceleration * path.length))

    # -- planning -------------------------------------------------------------------------

    def plan(
        self,
        part: str,
        start=None,
        slot: int | None = None,
        destination: str = HANDOVER,
        staged=None,
    ) -> FetchTrajectory:
        """Validated trajectory fetching one part of this type, from start joints (None: home).

        slot: index into the part's slots; None takes the next one in turn and advances it.
        destination: 'handover' or a tray slot name. staged: the parts standing on the tray,
        {tray slot: part type} (None: none), obstacles to the collision check. The trajectory
        ends at rest at the retreat. Raises PlanningError, and returns nothing, when the fetch
        cannot be planned or a check refuses it (and the candidates of the next carry
        waypoint and those of the carry raised by safety.via_raise, see `_retried`).
        """
        spec = self._part_type(part)
        begin = self._start_state(start)
        index = self.next_slot[part] if slot is None else self._slot_index(spec, slot)
        if destination not in self.destinations:
            raise PlanningError(
                f"unknown destination '{destination}' (valid: {', '.join(self.destinations)})"
            )
        placed = self._staged(staged, destination)
        chosen = spec.slots[index]
        trajectory = self._checked(spec, chosen, destination, begin, 0.0, 0, placed)
        if isinstance(trajectory, Refusal):
            trajectory = self._retried(spec, chosen, destination, begin, placed, trajectory)
        if slot is None:
            self.next_slot[part] = (index + 1) % len(spec.slots)
        return trajectory

    def _retried(
        self,
        spec: PartType,
        slot: Slot,
        destination: str,
        begin: np.ndarray,
        placed: tuple,
        refusal: Refusal,
    ) -> FetchTrajectory:
        """After a refused first try: the next carry waypoint's fetch, or the raised carry's.

        The raised carry (safety.via_raise lifts both the lift and the carry waypoints, the
        latter found outside the person zones as for a release that much higher) comes first
        when a check says the carried part may pass over what refused it (its
        passes_over(error): a part in storage or on the tray), else second. PlanningError if
        both are refused or cannot be planned: the start's collision, else the first try's
        refusal.
        """
        tries = [(0.0, 1), (self.workcell.safety.via_raise, 0)]
        if any(
            hasattr(c, 'passes_over') and c.passes_over(refusal.found) for c in self.checks
        ):
            tries.reverse()
        for raise_by, skip in tries:
            try:
                tried = self._checked(spec, slot, destination, begin, raise_by, skip, placed)
            except PlanningError:
                continue  # no further carry waypoint, or the raised carry unreachable
            if isinstance(tried, FetchTrajectory):
                return tried
        raise self._start_refusal(begin, placed, slot) or refusal.error()

    def _checked(
        self,
        spec: PartType,
        slot: Slot,
        destination: str,
        begin: np.ndarray,
        raise_by: float,
        skip: int = 0,
        staged: tuple = (),
    ):
        """The fastest validated fetch every check accepts, or the first check's Refusal.

        The fastest candidates from begin are tried in turn (`_timed`): first
        their fixed part (pre-grasp to retreat, at the entry speed) by validation's rules and
        the range checks (`_fixed_refusal`, remembered), then the whole fetch's limits and
        its free segment; up to CHECKED_TRIES whose fixed part validates (and, slowed or
        joined to its free segment, still keeps validation's rules) are offered to the
        checks. A fixed part refused for bodies that no tool rotation
        moves (a check's holds_when_turned) is not offered at the chain's other rotations
        (only the hand and fingers turn with joint 6), and the refusal is a hint to the
        next chains' checks. Raises PlanningError when none validates.
        """
        failure = 'no candidate chain can be reached from the start within the joint limits'
        refused, offered, unturnable = None, 0, set()
        hints = []  # refusals for bodies no tool rotation moves, for the next chains' checks
        for candidate, shift, entry, free in self._timed(
            spec, slot, destination, begin, raise_by, skip
        ):
            if id(candidate) in unturnable:
                continue  # a check refused it for bodies that no tool rotation moves

            def planned(candidate=candidate, shift=shift, entry=entry, free=free):
                """The fetch as planned, not slowed: to name a remembered refusal's time."""
                head = sample_segment(free, self.workcell.sample_period)
                return self._assemble(
                    spec, slot, destination, begin, candidate, shift, entry, head, staged
                )

            invalid, refusal = self._fixed_refusal(
                spec, slot, destination, candidate, entry, shift, planned, staged, hints
            )
            trajectory = None
            if invalid is None and refusal is None:
                try:
                    head, used = self._free_samples(begin, candidate, shift, entry, free)
                    trajectory = self._assemble(
                        spec, slot, destination, begin, candidate, shift, used, head, staged
                    )
                    if used != entry:  # slowed, it arrives at rest: another fixed part
                        invalid, refusal = self._fixed_refusal(
                            spec, slot, destination, candidate, used, shift,
                            lambda t=trajectory: t, staged, hints,
                        )
                    if invalid is None and refusal is None:
                        self._check_structure(trajectory)
                        self._check_samples(trajectory, 0, trajectory.waypoint('pre_grasp').index)
                except (TrajectoryError, PlanningError) as exc:
                    invalid = Refusal(PlanningError(str(exc)))
            if invalid is not None:
                failure = invalid  # its samples break a limit or a rule: the next fastest
                continue
            offered += 1
            if refusal is None:
                refusal = self._free_refusal(trajectory)
                if refusal is None:
                    return trajectory
            elif any(
                hasattr(c, 'holds_when_turned') and c.holds_when_turned(refusal.found)
                for c in self.checks
            ):
                unturnable.add(id(candidate))
                hints.append(refusal.found)
            refused = refused or refusal
            if offered == CHECKED_TRIES:
                break
        if not offered:
            reason = failure.error() if isinstance(failure, Refusal) else failure
            raise PlanningError(
                f"fetch of {spec.name} from slot '{slot.name}' to {destination}: {reason}"
            )
        return refused

    def _fixed_refusal(
        self,
        spec: PartType,
        slot: Slot,
        destination: str,
        candidate: Candidate,
        entry: float,
        shift: np.ndarray,
        fetch: Callable,
        staged: tuple = (),
        hints: Sequence = (),
    ) -> tuple:
        """(validation's, a range check's) Refusal of a candidate's fixed part, None if none.

        The rules, on the fixed part alone (a trajectory from the pre-grasp, without the
        shift's whole turns: they judge by positions, the same after whole turns), each
        verdict remembered, a refusal too:
        - validation's rules by forward kinematics (`_check_samples`), once per candidate
          and entry speed (they judge the tool's positions and axis and the part's corners,
          the same at every rotation). A line of the fixed part that cannot be sampled
          within the joint limits is validation's refusal;
        - then each check's check_range, once per candidate, entry speed, tool rotation (the
          rotation part of shift) and staged parts; a refusal that stands at every tool
          rotation (the check's holds_when_turned) once for all of them. A check with
          check_range_turned that passed the chain at another rotation judges it there (the
          pairs the turn changes: the hand and fingers). A check with judge_range judges
          with it (a refusal that stands at every rotation whenever there is one), given
          hints: the plan's refusals of faster chains that stand at every rotation.
        fetch() gives the fetch itself, on which a refusal is found again when reported, to
        name its time there (and the earliest collision).
        """
        validate = self._check_samples
        validated = (entry, validate, None, ())  # at every rotation (joint 6 turned)
        rules = [(validate, None, None, None)] + [
            (
                check.check_range,
                getattr(check, 'check_range_turned', None),
                getattr(check, 'holds_when_turned', None),
                getattr(check, 'judge_range', None),
            )
            for check in self.checks
            if hasattr(check, 'check_range')
        ]
        rotation, turn = rotation_of(shift), rotation_key(shift)
        alone = None
        for rule, turned, holds_when_turned, judge in rules:
            key = validated if rule == validate else (entry, rule, turn, staged)
            if (entry, rule, None, staged) in candidate.verdicts:
                key = (entry, rule, None, staged)  # a refusal standing at every rotation
            if key not in candidate.verdicts:
                if alone is None:
                    pre = candidate.paths[0].joints[0] + rotation
                    try:
                        alone = self._assemble(
                            spec, slot, destination, pre, candidate, rotation, entry, None, staged
                        )
                    except TrajectoryError as exc:  # a line breaks a limit at this entry
                        candidate.verdicts[validated] = PlanningError(str(exc))
                        return Refusal(candidate.verdicts[validated]), None
                passed = turned is not None and any(
                    (other[:2], other[3]) == (key[:2], key[3]) and verdict is None
                    for other, verdict in candidate.verdicts.items()
                )
                try:
                    if passed:
                        turned(alone, 0, len(alone.times) - 1)
                    elif judge is not None:
                        judge(alone, 0, len(alone.times) - 1, hints=tuple(hints))
                    else:
                        rule(alone, 0, len(alone.times) - 1)
                    candidate.verdicts[key] = None
                except PlanningError as exc:
                    if holds_when_turned and holds_when_turned(exc):
                        key = (entry, rule, None, staged)
                    candidate.verdicts[key] = exc
            error = candidate.verdicts[key]
            if error is not None:

                def again(rule=rule):
                    """Run the rule on the fixed part of the fetch itself."""
                    trajectory = fetch()
                    first = trajectory.waypoint('pre_grasp').index
                    rule(trajectory, first, len(trajectory.times) - 1)

                refusal = Refusal(error, again)
                return (refusal, None) if rule == validate else (None, refusal)
        return None, None

    def _start_refusal(self, begin: np.ndarray, staged: tuple, slot: Slot):
        """A check's PlanningError on the arm where it starts (then no fetch can pass), or None.

        Asked only when a fetch is refused, since that refusal may name a later sample of the
        fastest chains (their fixed parts are judged first): a check with check_state judges
        the start alone, as the free segment's first sample (its error names t = 0).
        """
        for check in self.checks:
            if hasattr(check, 'check_state'):
                try:
                    check.check_state(begin, staged, slot.name)
                except PlanningError as exc:
                    return exc
        return None

    def _free_refusal(self, trajectory: FetchTrajectory) -> Refusal | None:
        """The first check's Refusal of a fetch whose fixed part they accept, None if none.

        A check with check_range judges the free segment (samples 0 to the pre-grasp), any
        other the whole fetch.
        """
        pre = trajectory.waypoint('pre_grasp').index
        for check in self.checks:
            try:
                if hasattr(check, 'check_range'):
                    check.check_range(trajectory, 0, pre)
                else:
                    check(trajectory)
            except PlanningError as exc:
                return Refusal(exc)
        return None

    def _timed(
        self,
        spec: PartType,
        slot: Slot,
        destination: str,
        begin: np.ndarray,
        raise_by: float,
        skip: int = 0,
    ) -> Iterator[tuple]:
        """(candidate, shift, entry, free segment) of the fastest candidates from begin.

        Up to ASSEMBLY_TRIES chains in order of their total duration, each at every tool
        rotation of the part (joint 6 turned, `rotation_turns`) and shifted by whole turns
        next to begin; a free segment is timed only when its lower bound (each joint's travel
        at full speed, plus the fixed part) could beat the fastest timed so far, and so is a
        pair not timed yet (a ServedLine member, by its lower bound): timed, it stays cached.
        """
        lines = self.served_lines(self.task, spec, slot, destination, raise_by, skip)
        line_of = {id(p): line for line in lines for p in line.members}
        options, count = [], itertools.count()  # options: a heap by lower bound

        def offer(items: list) -> None:
            """Push the options (per tool rotation and entry speed) of candidates or pairs."""
            if not items:
                return
            shifts, valid = self._turns(items, begin, self.rotation_turns(spec))
            pre = np.array([c.paths[0].joints[0] for c in items]) + shifts
            bounds = np.max(np.abs(pre - begin) / self.limits.velocity, axis=-1)
            # a chain's rotations differ only in joint 6's travel to the pre-grasp: those
            # with the least are the ones whose free segment can be the fastest
            travel = np.where(valid, np.abs(pre[..., 5] - begin[5]), np.inf)
            rank = np.argsort(np.argsort(travel, axis=0, kind='stable'), axis=0)
            valid &= rank < ROTATIONS_TRIED
            for r, i in zip(*np.nonzero(valid)):
                for k, (entry, fixed) in enumerate(items[i].durations.items()):
                    option = (bounds[r, i] + fixed, k, next(count), items[i], shifts[r, i], entry)
                    heapq.heappush(options, option)

        offer([c for line in lines for c in line.timed + line.members])
        timed, order = [], itertools.count()  # timed: a heap by total duration
        chains = set()  # those yielded, each at one or more tool rotations
        while len(chains) < ASSEMBLY_TRIES:
            while options and (not timed or options[0][0] < timed[0][0]):
                _, _, _, candidate, shift, entry = heapq.heappop(options)
                if isinstance(candidate, Pending):
                    line = line_of.pop(id(candidate), None)
                    if line is not None:  # not timed by its other entry speed's option
                        found = line.settle(candidate)
                        line_of |= {id(p): line for p in found if isinstance(p, Pending)}
                        offer(found)
                    continue
                try:
                    free = self._free_segment(begin, candidate, shift, entry)
                except TrajectoryError:
                    continue
                total = free.duration + candidate.durations[entry]
                # of equally fast rotations, one whose fixed part was judged already
                turn = rotation_key(shift)
                judged = any(k[0] == entry and k[2] == turn for k in candidate.verdicts)
                item = (total, not judged, next(order), candidate, shift, entry, free)
                heapq.heappush(timed, item)
            if not timed:
                return
            best = heapq.heappop(timed)[3:]
            chains.add(id(best[0]))
            yield best

    def _turns(self, candidates: list, begin: np.ndarray, turns: np.ndarray) -> tuple:
        """Shifts (R, C, 6) of chains at tool rotations, and whether each has one (R, C).

        Joint 6 turned by each of turns (R,) (`rotation_turns`), then whole turns that put the
        chain's pre-grasp next to begin with the whole chain within limits.
        """
        rotated = np.zeros((len(turns), 1, 6))
        rotated[..., 5] = np.reshape(turns, (-1, 1))
        pre = np.array([c.paths[0].joints[0] for c in candidates]) + rotated
        low = np.array([c.low for c in candidates]) + rotated
        high = np.array([c.high for c in candidates]) + rotated
        base = np.round((begin - pre) / kinematics.TWO_PI)
        shifts = kinematics.TWO_PI * (base[..., None] + np.arange(-2.0, 3.0))
        inside = (low[..., None] + shifts >= self.arm.lower[:, None]) & (
            high[..., None] + shifts <= self.arm.upper[:, None]
        )
        cost = np.abs(pre[..., None] + shifts - begin[:, None]) + np.where(inside, 0.0, np.inf)
        best = np.take_along_axis(shifts, np.argmin(cost, axis=-1)[..., None], axis=-1)[..., 0]
        return best + rotated, inside.any(axis=-1).all(axis=-1)

    def _free_segment(
        self, begin: np.ndarray, candidate: Candidate, shift: np.ndarray, entry: float, slow=1.0
    ):
        """Ruckig segment from rest at begin to the pre-grasp, arriving at the entry speed."""
        path = candidate.paths[0]
        tangent, curvature = path.start_derivatives
        return segment(
            begin,
            path.joints[0] + shift,
            scaled(self.limits, slow),
            self.workcell.sample_period,
            target_velocity=tangent * entry,
            target_acceleration=curvature * entry**2,
        )

    def _fixed_samples(self, candidate: Candidate, entry: float) -> tuple:
        """Sampled approach, lift, carry, place, withdraw and retreat (cached per entry speed).

        The lines as the candidate timed them. The approach (ending at rest) is slowed (by
        SLOWER) until its samples keep every joint limit; the lift, place and withdraw lines
        keep the speeds the carry and the retreat blend at, and fail (TrajectoryError: the
        planner takes its next candidate) if they break one.
        """
        if entry not in candidate.samples:
            period = self.workcell.sample_period
            timings = (candidate.approach_timings[entry], *candidate.timings)
            sampled = []
            for i, (path, pieces, timing) in enumerate(
                zip(candidate.paths, candidate.pieces, timings)
            ):
                for k in range(SLOWDOWNS if i == 0 else 1):
                    if k:
                        timing = time_path(
                            path, list(pieces), self.limits, period, entry, SLOWER**k
                        )
                    samples = sample_path(path, timing, period)[1:]
                    if within_joint_limits(samples, self.limits, period):
                        break
                else:
                    raise TrajectoryError('a Cartesian line cannot be timed within the limits')
                sampled.append(samples)
                if i == 1:
                    sampled.append(candidate.carry)
            sampled.append(candidate.retreat)
            candidate.samples[entry] = tuple(sampled)
        return candidate.samples[entry]

    def _free_samples(self, begin, candidate: Candidate, shift, entry: float, free) -> tuple:
        """The free segment's samples after begin, and its entry speed.

        Slowed (by SLOWER each time, arriving at rest: entry 0) until the tool keeps the
        person's speed.
        """
        period = self.workcell.sample_period
        for k in range(SLOWDOWNS):
            positions, velocities, accelerations = sample_segment(free, period)
            if len(positions):
                positions[-1] = candidate.paths[0].joints[0] + shift
            if not len(positions) or self._zone_speed_ok(positions):
                return (positions, velocities, accelerations), entry
            entry = 0.0
            free = self._free_segment(begin, candidate, shift, 0.0, SLOWER ** (k + 1))
        raise TrajectoryError('the move to the pre-grasp is too fast near the person')

    def _assemble(
        self,
        spec: PartType,
        slot: Slot,
        destination: str,
        begin: np.ndarray,
        candidate: Candidate,
        shift: np.ndarray,
        entry: float,
        head,
        staged: tuple = (),
    ) -> FetchTrajectory:
        """One trajectory: begin, the free segment's samples head, the fixed part at entry.

        The fixed part moved by shift (whole turns, and joint 6 by a tool rotation, which
        turns the waypoints' poses with it). head None: the fixed part alone, from begin at
        the pre-grasp (at rest: for the rules judged by positions only). staged: as
        FetchTrajectory's.
        """
        period = self.workcell.sample_period
        fixed = self._fixed_samples(candidate, entry)
        zero = np.zeros((1, 6))
        parts = [(begin[None], zero, zero)] + ([head] if head is not None else [])
        count = sum(len(p[0]) for p in parts)
        marks = {'pre_grasp': count - 1}
        gripper = self.workcell.gripper
        dwells = (gripper.closing_time, self.destinations[destination].dwell)
        names = CARTESIAN_WAYPOINTS[1:]
        for (q, v, a), name in zip(fixed, names):
            parts.append((q + shift, v, a))
            count += len(q)
            marks[name] = count - 1
            if name in ('grasp', 'release'):
                hold = int(round(dwells[name == 'release'] / period))
                held = np.zeros((hold, 6))
                parts.append((np.repeat(q[-1:] + shift, hold, axis=0), held, held))
                count += hold
        positions, velocities, accelerations = (
            np.concatenate([p[k] for p in parts]) for k in range(3)
        )
        times = period * np.arange(count)
        turn = self.tool_turn * rotation_of(shift)[5]  # the tool's, from the chain's first
        waypoints = tuple(
            Waypoint(
                name,
                float(times[marks[name]]),
                marks[name],
                positions[marks[name]].copy(),
                candidate.poses[name]
                if turn == 0.0
                else kinematics.rotate_about_tool_axis(candidate.poses[name], [turn])[0],
            )
            for name in CARTESIAN_WAYPOINTS
        )
        release_time = float(times[marks['release']])
        return FetchTrajectory(
            joint_names=JOINT_NAMES,
            times=times,
            positions=positions,
            velocities=velocities,
            accelerations=accelerations,
            waypoints=waypoints,
            sample_period=period,
            task=self.task,
            part=spec.name,
            slot=slot.name,
            destination=destination,
            release_time=release_time,
            fingers=finger_positions(times, float(times[marks['grasp']]), release_time, gripper),
            staged=staged,
        )

    def plan_home(self, start, staged=None) -> Trajectory:
        """Validated rest-to-rest trajectory from start to home (the turn of home nearest it).

        For the node to call when its queue has been empty for a while; slowed like the free
        segments when the start is near the person. A check with a method
        check_free(trajectory, staged) judges it (the collision check, against the staged
        parts too: {tray slot: part type}, None: none). A refused move is tried by way of the
        arm folded as at home where it is (joint 1 turned last), then with the hand moved
        HOME_LIFT first (IK): straight up, then along the tray's retreat direction (back, up
        and towards the storage); a refusal of those too (or a way that cannot keep the
        limits) raises the first refusal's PlanningError.
        """
        begin = self._start_state(start)
        placed = self._staged(staged, HANDOVER)
        home = kinematics.shift_turns(self.workcell.home, begin, self.arm.lower, self.arm.upper)

        def ways():
            """The stops of each way home, in the order tried."""
            yield [home]
            yield [np.concatenate([begin[:1], home[1:]]), home]
            tool = kinematics.forward(self.arm, begin)
            back = self.workcell.tray_motion.retreat
            for offset in ([0.0, 0.0, HOME_LIFT], HOME_LIFT * back / np.linalg.norm(back)):
                moved = translated(tool, np.asarray(offset))
                try:
                    first, _ = kinematics.solve_ik(
                        self.arm, moved[None], begin, self.restarts, self.workcell.ik
                    )
                except kinematics.IKError:
                    continue  # out of reach
                yield [first, home]

        refusal = None
        for stops in ways():
            try:
                trajectory = self._rest_to_rest(begin, stops)
                for check in self.checks:
                    if hasattr(check, 'check_free'):
                        check.check_free(trajectory, placed)
            except PlanningError as exc:
                refusal = refusal or exc
                continue
            return trajectory
        raise refusal

    def _rest_to_rest(self, begin: np.ndarray, stops: list) -> Trajectory:
        """Rest-to-rest segments from begin through stops, each slowed near the person."""
        period = self.workcell.sample_period
        zero = np.zeros((1, 6))
        samples, here = [(begin[None], zero, zero)], begin
        for stop in stops:
            for k in range(SLOWDOWNS):
                try:
                    positions, velocities, accelerations = sample_segment(
                        segment(here, stop, scaled(self.limits, SLOWER**k), period), period
                    )
                except TrajectoryError as exc:
                    raise PlanningError(f'move home: {exc}') from None
                if len(positions):
                    positions[-1] = stop
                if self._zone_speed_ok(np.vstack([here[None], positions])):
                    break
            else:
                raise PlanningError('move home: too fast near the person at any speed tried')
            samples.append((positions, velocities, accelerations))
            here = stop
        positions, velocities, accelerations = (
            np.concatenate([part[k] for part in samples]) for k in range(3)
        )
        end = len(positions) - 1
        trajectory = Trajectory(
            joint_names=JOINT_NAMES,
            times=period * np.arange(len(positions)),
            positions=positions,
            velocities=velocities,
            accelerations=accelerations,
            waypoints=(
                Waypoint(
                    'home',
                    period * end,
                    end,
                    positions[end],
                    kinematics.forward(self.arm, positions[end]),
                ),
            ),
            sample_period=period,
        )
        try:
            check_limits(trajectory, self.limits)
        except TrajectoryError as exc:
            raise PlanningError(f'invalid trajectory home: {exc}') from None
        return trajectory

    # -- validation -----------------------------------------------------------------------

    def validate(self, trajectory: FetchTrajectory) -> None:
        """Raise PlanningError unless the fetch keeps every limit and every safety rule.

        Joint limits (check_limits); a grasp and a release; each waypoint's sample equal to
        its joints; and by forward kinematics at every sample (`_check_samples`): the tool
        within 1 mm and 1 degree of every Cartesian waypoint; the approach, lift, place and
        withdraw within 2 mm of their straight lines, the withdraw within 1 degree of the
        release's orientation (the open fingers around the part); the tool pointing down within
        safety.max_tilt_deg from the grasp to the release (the carried part upright); the
        tool, and every corner of the carried part, no faster than the person's max_speed
        inside the person's zone.
        """
        self._check_structure(trajectory)
        self._check_samples(trajectory, 0, len(trajectory.times) - 1)

    def _check_structure(self, trajectory: FetchTrajectory) -> None:
        """PlanningError unless within limits, with a grasp and a release, waypoints on it."""
        try:
            check_limits(trajectory, self.limits)
        except TrajectoryError as exc:
            raise PlanningError(f'invalid trajectory: {exc}') from None
        names = [w.name for w in trajectory.waypoints]
        for required in ('grasp', 'release'):
            if required not in names:
                raise PlanningError(f'invalid trajectory: it has no {required} waypoint')
        at = np.array([trajectory.positions[w.index] for w in trajectory.waypoints])
        if not np.allclose(at, [w.positions for w in trajectory.waypoints], rtol=0.0, atol=1e-9):
            raise PlanningError('invalid trajectory: a waypoint is not on the trajectory')

    def _check_samples(self, trajectory: FetchTrajectory, first: int, last: int) -> None:
        """PlanningError unless samples first..last keep validate's rules by forward kinematics.

        The tool at each Cartesian waypoint in the range; each line, and the tilt and speed of
        the carried part, where both their waypoints are in the range; the tool's speed near
        the person between the range's samples. A structurally valid fetch (_check_structure).
        """
        tools = kinematics.forward(self.arm, trajectory.positions[first : last + 1])
        inside = {w.name: w for w in trajectory.waypoints if first <= w.index <= last}
        posed = [w for w in inside.values() if w.pose is not None]
        position, rotation = kinematics.pose_errors(
            tools[[w.index - first for w in posed]], np.array([w.pose for w in posed])
        )
        for waypoint, p, r in zip(posed, position, rotation):
            if p > POSITION_TOLERANCE or r > ROTATION_TOLERANCE:
                raise PlanningError(
                    f'invalid trajectory: tool misses {waypoint.name} by {p * 1e3:.2f} mm, '
                    f'{math.degrees(r):.2f} deg'
                )
        for start, end in (
            ('pre_grasp', 'grasp'),
            ('grasp', 'lift'),
            ('carry', 'release'),
            ('release', 'withdrawn'),
        ):
            if start in inside and end in inside:
                a, b = inside[start].index - first, inside[end].index - first
                off = segment_distance(
                    tools[a : b + 1, :3, 3], inside[start].pose[:3, 3], inside[end].pose[:3, 3]
                )
                if off.max() > LINE_TOLERANCE:
                    k = first + a + int(np.argmax(off))
                    raise PlanningError(
                        f'invalid trajectory: {start} to {end} leaves its line by '
                        f'{off.max() * 1e3:.2f} mm at t={trajectory.times[k]:.2f} s'
                    )
        if 'release' in inside and 'withdrawn' in inside:  # the open hand must not turn on it
            a, b = inside['release'].index - first, inside['withdrawn'].index - first
            turned = kinematics.pose_errors(tools[a : b + 1], inside['release'].pose)[1]
            if turned.max() > ROTATION_TOLERANCE:
                k = first + a + int(np.argmax(turned))
                raise PlanningError(
                    f'invalid trajectory: the hand turns {math.degrees(turned.max()):.2f} deg '
                    f'as it withdraws, at t={trajectory.times[k]:.2f} s'
                )
        self._check_zone_speed(trajectory, tools[:, None, :3, 3], 'tool', offset=first)
        if 'grasp' not in inside or 'release' not in inside:
            return
        grasp, release = inside['grasp'].index - first, inside['release'].index - first
        tilt = np.arccos(np.clip(-tools[grasp : release + 1, 2, 2], -1.0, 1.0))
        if tilt.max() > self.workcell.safety.max_tilt + 1e-9:
            k = first + grasp + int(np.argmax(tilt))
            raise PlanningError(
                f'invalid trajectory: the carried part tilts {math.degrees(tilt.max()):.1f} deg '
                f'from upright at t={trajectory.times[k]:.2f} s (limit '
                f'{math.degrees(self.workcell.safety.max_tilt):.1f} deg)'
            )
        spec = self.parts.get(trajectory.part)
        slot = next((s for s in spec.slots if s.name == trajectory.slot), None) if spec else None
        if slot is not None:
            corners = part_corners(spec, slot, inside['grasp'].pose[None])[0]
            carried = tools[grasp : release + 1]
            points = carried[:, None, :3, :3] @ corners[None, :, :, None]
            points = points[..., 0] + carried[:, None, :3, 3]
            self._check_zone_speed(trajectory, points, 'carried part', offset=first + grasp)

    def _zone_speeds(self, points: np.ndarray) -> np.ndarray:
        """Highest speed (m/s) between samples of points (n, m, 3) in a person zone.

        Over the m points, counting a step when the point is in a zone at either end.
        """
        period = self.workcell.sample_period
        speed = np.linalg.norm(np.diff(points, axis=0), axis=-1) / period
        offsets = points[:, :, None] - self.zones
        near = (
            np.einsum('nmzk,nmzk->nmz', offsets, offsets) <= self.workcell.safety.person_radius**2
        ).any(axis=-1)
        return np.where(near[:-1] | near[1:], speed, 0.0).max(axis=1, initial=0.0)

    def _zone_speed_ok(self, joints: np.ndarray) -> bool:
        """Whether the tool keeps the person's max_speed along joints (n, 6)."""
        speeds = self._zone_speeds(kinematics.forward(self.arm, joints)[:, None, :3, 3])
        return bool(speeds.max(initial=0.0) <= self.workcell.safety.person_max_speed)

    def _check_zone_speed(
        self, trajectory: Trajectory, points: np.ndarray, what: str, offset: int = 0
    ) -> None:
        """PlanningError if points (n, m, 3) of a trajectory go too fast near the person."""
        speeds = self._zone_speeds(points)
        limit = self.workcell.safety.person_max_speed
        if speeds.max(initial=0.0) > limit * (1 + 1e-6):
            k = offset + int(np.argmax(speeds))
            raise PlanningError(
                f'invalid trajectory: the {what} moves at {speeds.max():.3f} m/s near the person '
                f'at t={trajectory.times[k]:.2f} s (limit {limit:.2f} m/s)'
            )

    # -- inputs ---------------------------------------------------------------------------

    def _handover(self) -> Destination:
        """The handover as a destination (its pose checked to point the tool down)."""
        handover = self.workcell.handover
        matrix = handover.pose
        if matrix[2, 2] > -1.0 + 1e-9:
            raise WorkcellError(
                f'workcell {self.workcell.path}: handover.rpy_deg must point the tool straight '
                'down ([180, 0, yaw]): the carried part stays upright'
            )
        return Destination(
            name=HANDOVER,
            point=matrix[:3, 3],
            base=False,
            yaw=math.atan2(matrix[1, 0], matrix[0, 0]),
            approach=handover.approach,
            retreat=handover.retreat,
            dwell=handover.dwell,
        )

    def _tray_slot(self, slot: Slot) -> Destination:
        """A tray slot as a destination: the grasp point above it, placed from above."""
        tray = self.workcell.tray_motion
        return Destination(
            name=slot.name,
            point=slot.position,
            base=True,
            yaw=slot.yaw,
            approach=tray.approach,
            retreat=tray.retreat,
            dwell=self.workcell.gripper.closing_time,
        )

    def _part_type(self, part: str) -> PartType:
        """The part type called part, or PlanningError."""
        if not isinstance(part, str) or part not in self.parts:
            raise PlanningError(
                f"unknown part '{part}' for task {self.task} (known: {', '.join(self.parts)})"
            )
        return self.parts[part]

    def _staged(self, staged, destination: str) -> tuple:
        """The parts on the tray as FetchTrajectory.staged, or PlanningError.

        staged: {tray slot: part type} (or such pairs; None: none); a slot mapped to None or
        '' is empty. The destination must be free.
        """
        if staged is None:
            return ()
        try:
            standing = {slot: part for slot, part in dict(staged).items() if part}
        except (TypeError, ValueError):
            raise PlanningError(
                f'staged parts are not {{tray slot: part type}}: {staged!r}'
            ) from None
        order = [slot.name for slot in self.workcell.tray]
        for slot, part in standing.items():
            if slot not in order:
                raise PlanningError(
                    f"staged part on unknown tray slot '{slot}' (tray: {', '.join(order)})"
                )
            try:
                self._part_type(part)
            except PlanningError as exc:
                raise PlanningError(f"staged part on '{slot}': {exc}") from None
        if destination in standing:
            raise PlanningError(
                f"tray slot '{destination}' is taken: {standing[destination]} stands there"
            )
        return tuple((slot, standing[slot]) for slot in order if slot in standing)

    def _start_state(self, start) -> np.ndarray:
        """Start joints as float64 (None: home); PlanningError unless 6 finite in-limit values."""
        if start is None:
            return np.array(self.workcell.home)
        try:
            begin = np.asarray(start, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise PlanningError(f'start joint state is not numeric: {start!r}') from None
        if begin.shape != (len(JOINT_NAMES),):
            raise PlanningError(
                f'start joint state has {begin.size} values, expected {len(JOINT_NAMES)}'
            )
        if not np.all(np.isfinite(begin)):
            raise PlanningError('start joint state contains NaN or infinite values')
        outside = (begin < self.arm.lower) | (begin > self.arm.upper)
        if outside.any():
            j = int(np.argmax(outside))
            raise PlanningError(
                f'start joint {JOINT_NAMES[j]} = {begin[j]:.4f} rad is outside its limits '
                f'[{self.arm.lower[j]:.4f}, {self.arm.upper[j]:.4f}]'
            )
        return begin

    def _slot_index(self, spec: PartType, slot) -> int:
        """Slot checked as an index into spec.slots."""
        if (
            isinstance(slot, bool)
            or not isinstance(slot, (int, np.integer))
            or not 0 <= slot < len(spec.slots)
        ):
            raise PlanningError(
                f'slot index {slot!r} out of range for {spec.name} (0..{len(spec.slots) - 1})'
            )
        return int(slot)


def grasp_poses(part: PartType, slot: Slot) -> np.ndarray:
    """Top-down grasp poses (R, 4, 4) of a slot, one per allowed tool rotation."""
    return top_down_poses(slot.position + np.array([0.0, 0.0, part.grasp_height]), slot.yaw, part)


def top_down_poses(point: np.ndarray, yaw: float, part: PartType) -> np.ndarray:
    """Tool poses (R, 4, 4) pointing down at point, tool x at yaw turned by each rotation."""
    return kinematics.rotate_about_tool_axis(
        kinematics.pose(point, [math.pi, 0.0, yaw]), part.tool_rotations
    )


def turned_pose(pose: np.ndarray, turn: float, point: np.ndarray) -> np.ndarray:
    """Pose turned about the vertical by turn (rad) and moved to point."""
    cos, sin = math.cos(turn), math.sin(turn)
    moved = np.array(pose, dtype=np.float64)
    moved[:3, :3] = np.array([[cos, -sin, 0.0], [sin, cos, 0.0], [0.0, 0.0, 1.0]]) @ pose[:3, :3]
    moved[:3, 3] = point
    return moved


def _positions(profile, times: np.ndarray) -> np.ndarray:
    """Positions of one joint's ruckig profile at times (s)."""
    return sample_profile(profile, times)[0]


def translated(poses: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Poses (..., 4, 4) moved by offset (..., 3) in the base frame."""
    moved = np.array(poses, dtype=np.float64)
    moved[..., :3, 3] += offset
    return moved


def line_poses(starts: np.ndarray, ends: np.ndarray) -> tuple:
    """Knots along straight lines of equal length: arc lengths (K,) and poses (C, K, 4, 4).

    The rotation stays that of starts; ends only give the positions.
    """
    length = float(np.linalg.norm(ends[0, :3, 3] - starts[0, :3, 3]))
    s = np.linspace(0.0, length, max(2, math.ceil(length / KNOT_SPACING) + 1))
    fraction = s / length
    poses = np.repeat(starts[:, None], len(s), axis=1)
    poses[..., :3, 3] = starts[:, None, :3, 3] + fraction[None, :, None] * (
        ends[:, None, :3, 3] - starts[:, None, :3, 3]
    )
    return s, poses


def retreat_poses(releases: np.ndarray, rise: float, way: np.ndarray) -> tuple:
    """Knots of the withdraw and the line on to the retreat waypoint: s (K,), poses (C, K, 4, 4).

    From the releases (C, 4, 4; at one position) straight up by rise (the withdraw: the open
    hand slides off the part just put down), then straight on by way (to the retreat
    waypoint), as `line_poses`; s: arc lengths along both. Also the knots of the withdraw,
    both ends included: the last of them is where it ends.
    """
    withdrawn = translated(releases, np.array([0.0, 0.0, rise]))
    s_up, up = line_poses(releases, withdrawn)
    s_on, on = line_poses(withdrawn, translated(withdrawn, way))
    knots = np.concatenate([up, on[:, 1:]], axis=1)
    return np.concatenate([s_up, rise + s_on[1:]]), knots, len(s_up)


def follow_lines(arm, lines: Sequence, starts: np.ndarray, settings) -> tuple:
    """Dense IK along several sets of lines from the same starts, in one batch.

    lines: targets (C, K_i, 4, 4) per set, all from starts (C, 6); returns the joints
    (C, K_i, 6) and whether each line was followed (C,) per set (`kinematics.follow_path`).
    """
    knots = [len(targets[0]) for targets in lines]
    count, total = len(starts), max(knots)
    padded = np.empty((len(lines) * count, total, 4, 4))  # beyond a line's knots: never read
    for i, targets in enumerate(lines):
        padded[i * count : (i + 1) * count, : knots[i]] = targets
    joints, ok = kinematics.follow_path(
        arm,
        padded,
        np.tile(starts, (len(lines), 1)),
        settings,
        MAX_KNOT_STEP,
        np.repeat(knots, count),
    )
    return (
        [joints[i * count : (i + 1) * count, :k] for i, k in enumerate(knots)],
        [ok[i * count : (i + 1) * count] for i in range(len(lines))],
    )


def joint_paths(s: np.ndarray, joints: np.ndarray, followed: np.ndarray) -> dict:
    """{row: JointPath} of the lines followed (joints (C, K, 6) at s, followed (C,)), at once."""
    rows = np.flatnonzero(followed)
    return dict(zip(rows.tolist(), JointPath.batch(s, joints[rows])))


def carry_estimate(lift, carry, release, limits: Limits, place_speed: float) -> float:
    """Rough time (s) from a lift point through a carry waypoint to the release point (m).

    Joint 1's turn about the base, lift to carry and carry to release (the turns of the
    points' azimuths, at its velocity limit), plus the place line at place_speed: a carry
    waypoint beyond the release, as seen from the lift, costs the turn past it and back.
    """

    def azimuth(point):
        return math.atan2(point[1], point[0])

    turn = abs(math.remainder(azimuth(carry) - azimuth(lift), kinematics.TWO_PI)) + abs(
        math.remainder(azimuth(release) - azimuth(carry), kinematics.TWO_PI)
    )
    return turn / limits.velocity[0] + float(np.linalg.norm(release - carry)) / place_speed


def ik_rotations(part: PartType) -> np.ndarray:
    """Indices of the tool rotations whose poses the IK solves: at most IK_ROTATIONS, spread.

    The first among them; their solutions, turned back to it, seed the others' too.
    """
    return np.arange(0, len(part.tool_rotations), -(-len(part.tool_rotations) // IK_ROTATIONS))


def rotation_of(shift: np.ndarray) -> np.ndarray:
    """The tool-rotation part of a chain's shift (6,): joint 6's, whole turns aside (0 if none)."""
    turn = math.remainder(float(shift[5]), kinematics.TWO_PI)
    return np.array([0.0, 0.0, 0.0, 0.0, 0.0, turn if abs(turn) > 1e-9 else 0.0])


def rotation_key(shift: np.ndarray) -> float:
    """The tool rotation of a shift as a key of remembered verdicts: in (-pi, pi], rounded."""
    turn = rotation_of(shift)[5]
    return round(turn + kinematics.TWO_PI if turn <= -math.pi + 1e-9 else turn, 9)


def distinct(q: np.ndarray, kept: list) -> bool:
    """Whether q (6,) is more than 0.1 rad from each of kept (wrapped), whole turns aside."""
    wrapped = np.remainder(q, kinematics.TWO_PI)
    return all(
        np.abs(np.remainder(wrapped - k + math.pi, kinematics.TWO_PI) - math.pi).max() > 0.1
        for k in kept
    )


def release_turns(difference: float) -> np.ndarray:
    """Yaw turns (rad) from grasp to release, each within half a turn either way.

    The difference and the half turn next to it (a box is the same after half a turn); half
    a turn either way is one release pose, so -pi is left out.
    """
    base = math.remainder(difference, math.pi)
    return np.array([t for t in (base - math.pi, base, base + math.pi) if -math.pi < t <= math.pi])


def part_corners(part: PartType, slot: Slot, grasps: np.ndarray) -> np.ndarray:
    """Corners (C, 8, 3) of the part's box in the tool frame of each grasp pose (C, 4, 4)."""
    half = part.size / 2.0
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    local = signs * half + np.array([0.0, 0.0, half[2]])
    cos, sin = math.cos(slot.yaw), math.sin(slot.yaw)
    turn = np.array([[cos, -sin, 0.0], [sin, cos, 0.0], [0.0, 0.0, 1.0]])
    world = local @ turn.T + slot.position
    inverse = np.linalg.inv(grasps)
    return (inverse[:, None, :3, :3] @ world[None, :, :, None])[..., 0] + inverse[:, None, :3, 3]


def approach_directions(approach: np.ndarray) -> list:
    """Distinct unit approach directions: the configured one and ones turned from it.

    Turned about the vertical by 45 and 90 degrees either way, and raised by 30 and 60.
    """
    unit = approach / np.linalg.norm(approach)
    azimuth = math.atan2(unit[1], unit[0])
    elevation = math.asin(float(np.clip(unit[2], -1.0, 1.0)))
    found = [unit]
    for turn in (0.0, -math.pi / 4, math.pi / 4, -math.pi / 2, math.pi / 2):
        for lift in (0.0, math.pi / 6, math.pi / 3):
            a, e = azimuth + turn, min(elevation + lift, math.pi / 2)
            direction = np.array(
                [math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)]
            )
            if min(np.linalg.norm(direction - other) for other in found) > 1e-9:
                found.append(direction)
    return found


def part_hull(corners: np.ndarray) -> np.ndarray:
    """Points (M, 3) bounding a carried part about the tool point, upright, any yaw.

    The vertical cylinder about the tool axis through the corners (C, 8, 3) of every grasp
    (tool frame, tool pointing down), sampled on 16 rays at 5 heights, and the tool point.
    """
    radius = float(np.linalg.norm(corners[..., :2], axis=-1).max())
    heights = -corners[..., 2]  # tool z points down: tool-frame z is the depth below the tool
    angles = np.linspace(0.0, kinematics.TWO_PI, 16, endpoint=False)
    levels = np.linspace(heights.min(), heights.max(), 5)
    ring = [(radius * math.cos(a), radius * math.sin(a)) for a in angles]
    return np.array([[x, y, z] for x, y in ring for z in levels] + [[0.0, 0.0, 0.0]])


def segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances (n,) of points (n, 3) from the segment from a to b (3,) (m)."""
    along = np.clip((points - a) @ (b - a) / max(float((b - a) @ (b - a)), 1e-12), 0.0, 1.0)
    return np.linalg.norm(points - (a + along[:, None] * (b - a)), axis=-1)


def finger_positions(times: np.ndarray, grasp: float, release: float, gripper) -> np.ndarray:
    """Finger angles (N, 3): open, closing from the grasp, closed, opening from the release.

    Each change follows the smoothstep ramp over the gripper's closing time.
    """
    closing, _ = smoothstep((times - grasp) / gripper.closing_time)
    opening, _ = smoothstep((times - release) / gripper.closing_time)
    share = closing - opening
    angle = gripper.open + share * (gripper.closed - gripper.open)
    return np.repeat(angle[:, None], len(FINGER_NAMES), axis=1)


def scaled(limits: Limits, factor: float) -> Limits:
    """Limits with velocity times factor, acceleration times its square, jerk its cube.

    A rest-to-rest segment within them takes exactly 1/factor as long.
    """
    if factor == 1.0:
        return limits
    return Limits(
        lower=limits.lower,
        upper=limits.upper,
        velocity=limits.velocity * factor,
        acceleration=limits.acceleration * factor**2,
        jerk=limits.jerk * factor**3,
    )
