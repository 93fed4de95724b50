"""How long the arm's fetches take, for the simulation: from the real planner, or a constant.

A fetch is named by where the arm starts (``HOME`` or the destination of its previous fetch: a
fetch ends after its retreat from where it put the part down, not at home), the part type, the
storage slot it is taken from (an index into the part type's slots, taken in turn), its
destination (a tray slot or the handover) and the parts standing on the tray meanwhile
(``staged``: (tray slot, part type) pairs, obstacles to the arm). Its ``FetchTime`` is the
duration (the arm is busy until then) and the release time (the part is down and can be
taken), seconds after the start.
"""
from __future__ import annotations

from typing import NamedTuple

from assembly_assist.anticipation.scheduler import HANDOVER
from assembly_assist.planner.errors import PlanningError

HOME = 'home'


class FetchTimeError(ValueError):
    """A fetch time that cannot be given (a part or slot the workcell lacks, a bad constant)."""


class FetchRefused(Exception):
    """The planner finds no motion for this fetch (a collision, say): the arm cannot do it."""


class FetchTime(NamedTuple):
    """Seconds after the start: the arm is free at ``duration``, the part down at ``release``."""

    duration: float
    release: float


class ConstantFetchTimes:
    """Every fetch takes ``seconds`` and releases its part at the end (``--fetch-seconds``).

    For a task without a workcell: one storage slot per part type, a tray of ``tray_slots``
    slots called ``tray_1``, ``tray_2``, ...
    """

    def __init__(self, seconds: float, tray_slots: int = 3):
        if not seconds >= 0.0 or seconds == float('inf'):
            raise FetchTimeError(f'fetch seconds must be a finite number >= 0 (got {seconds})')
        if tray_slots < 0:
            raise FetchTimeError(f'tray slots must be >= 0 (got {tray_slots})')
        self.seconds = float(seconds)
        self.tray = tuple(f'tray_{i + 1}' for i in range(tray_slots))

    def storage_slots(self, part: str) -> int:
        """One storage slot per part type."""
        return 1

    def fetch(
        self, place: str, part: str, slot: int, destination: str, staged: tuple = ()
    ) -> FetchTime:
        """The constant, whatever the fetch."""
        return FetchTime(self.seconds, self.seconds)


class PlannerFetchTimes:
    """The planner's durations, cached per (start place, part, slot, destination, staged).

    ``planner`` is a ``planner.fetch_planner.FetchPlanner`` of the task; its ``plan(part,
    start, slot, destination, staged)`` gives a trajectory with ``duration``, ``release_time``
    and ``positions`` (the last row: the joints where the fetch ends, after the retreat). The
    arm's joints at a place other than home are those a fetch of the task's first part type
    from its first slot, planned from home with the tray empty, ends with there: one joint
    state per place, so that the cache stays small (places x slots x destinations x the tray
    contents met plans in all).
    """

    def __init__(self, planner, parts):
        missing = [p for p in parts if p not in planner.parts]
        if missing:
            raise FetchTimeError(f'the workcell has no storage for parts {missing} of task '
                                 f'{planner.task}')
        self.planner = planner
        self.tray = tuple(slot.name for slot in planner.workcell.tray)
        self._first = next(iter(planner.parts))
        self._places = {HOME: planner.workcell.home}
        self._cache = {}

    @property
    def planned(self) -> int:
        """How many distinct fetches have been planned (the cache's size)."""
        return len(self._cache)

    def storage_slots(self, part: str) -> int:
        """The number of storage slots of the part type in the workcell."""
        return len(self.planner.parts[part].slots)

    def fetch(
        self, place: str, part: str, slot: int, destination: str, staged: tuple = ()
    ) -> FetchTime:
        """The planned fetch's duration and release time (s); planned once per key.

        staged: the parts on the tray, (tray slot, part type) pairs or {tray slot: part type}.
        Raises FetchRefused (with the planner's reason) when the planner finds no motion.
        """
        placed = tuple(sorted((s, p) for s, p in dict(staged).items() if p))
        key = (place, part, slot, destination, placed)
        if key not in self._cache:
            try:
                trajectory = self.planner.plan(part, start=self._joints(place), slot=slot,
                                               destination=destination, staged=dict(placed))
            except PlanningError as error:
                self._cache[key] = FetchRefused(str(error))
            else:
                self._cache[key] = FetchTime(float(trajectory.duration),
                                             float(trajectory.release_time))
        if isinstance(self._cache[key], FetchRefused):
            raise self._cache[key]
        return self._cache[key]

    def _joints(self, place: str):
        """The arm's joints at ``place`` (home, the handover or a tray slot)."""
        if place not in self._places:
            if place != HANDOVER and place not in self.tray:
                raise FetchTimeError(f'unknown place {place!r} (home, {HANDOVER} or a tray '
                                     'slot)')
            trajectory = self.planner.plan(self._first, start=None, slot=0, destination=place)
            self._places[place] = trajectory.positions[-1]
        return self._places[place]
