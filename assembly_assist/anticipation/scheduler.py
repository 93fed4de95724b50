"""The fetch scheduler: which part the arm fetches next, and where it puts it.

Plain Python, shared by the fetch planner node and the simulation (``simulation``). The whole
state is a ``StagingState`` (frozen); every function takes one and returns a new one, so the
caller holds the only copy. The caller reports what happens (a fetch started, released, done or
failed; a request; a part taken from the tray or the handover; a part the person fetched
themselves; a primary action done) and asks ``next_fetch`` whenever the arm is free. A caller
that only learns when a fetch is over (a fetch status ``done``) reports ``release`` then ``done``.

The rules (issue 9, "Stage parts before they are needed"):

1. Requests first. A part the person asks for (``request``) is fetched to the handover before
   anything is staged, in the order asked.
2. One fetch at a time, never given up. While a fetch is in motion ``next_fetch`` gives None,
   whatever the predictions say now; the part goes where it was sent.
3. Nothing twice. The predicted steps (the next H step sets, each with its probability) are
   turned into needs, one per part type of each step, in step order. The parts the person has
   got since the last primary action cover the needs of the first predicted step (the step they
   are on); then every part waiting (on the tray, at the handover, in motion, or requested)
   covers the earliest uncovered need of its type. Only an uncovered need is fetched: a part type
   already waiting for a step is never staged again for it.
4. Only likely steps. A step whose probability is below ``min_probability`` adds no need (and
   so covers nothing); a step of None (the task complete) ends the list.
5. Tray full, staging stops. A staged part goes to the first free tray slot in the tray's order
   (free: holding no part and not the destination of the fetch in motion); with none free,
   nothing is staged (requests still go to the handover).
6. What the person does updates the state. A part taken from the tray or the handover
   (``take``) leaves it; a part fetched by the person themselves (``fetched_by_person``) drops a
   waiting request of that type. Both count as got for the current step, until the next
   primary action (``primary_action_done``).
7. A failure is not repeated. A part type whose fetch failed (the planner found no motion, or
   the arm did not arrive) is not staged again until the next primary action; a request of it
   is still tried (the person asked).
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, replace
from typing import NamedTuple

from assembly_assist.interfaces import HANDOVER


class SchedulerError(ValueError):
    """An event that does not fit the state (no such part on the tray, no fetch in motion...)."""


class Predicted(NamedTuple):
    """A predicted step as the scheduler reads it: part types (None: complete), probability."""

    step: tuple | None
    confidence: float


@dataclass(frozen=True)
class Fetch:
    """One fetch of the arm: a part type, its destination (a tray slot or ``HANDOVER``)."""

    part: str
    destination: str
    requested: bool = False


@dataclass(frozen=True)
class StagingState:
    """Everything the scheduler knows.

    ``tray`` holds (slot name, part type or None) per tray slot, in the tray's order;
    ``handover`` the parts released at the handover and not taken yet; ``moving`` the fetch in
    motion (None when the arm is free) and ``released`` whether its part has been put down
    (it is then on the tray or at the handover, the arm retreating); ``requests`` the parts asked
    for and not started; ``got`` the parts the person has got since the last primary action;
    ``refused`` the part types whose fetch failed since then (rule 7).
    """

    tray: tuple
    handover: tuple = ()
    moving: Fetch | None = None
    released: bool = False
    requests: tuple = ()
    got: tuple = ()
    refused: tuple = ()

    @classmethod
    def empty(cls, tray_slots) -> StagingState:
        """The state of a free arm and an empty tray with ``tray_slots`` (names, in order)."""
        return cls(tray=tuple((slot, None) for slot in tray_slots))

    def waiting(self) -> Counter:
        """The parts waiting for the person: tray, handover, in motion, requested (by type)."""
        parts = Counter(p for _, p in self.tray if p is not None)
        parts.update(self.handover)
        parts.update(self.requests)
        if self.moving is not None and not self.released:
            parts[self.moving.part] += 1
        return parts

    def free_slots(self) -> list:
        """The tray slots holding nothing and not the destination of the fetch in motion."""
        busy = self.moving.destination if self.moving is not None else None
        return [slot for slot, part in self.tray if part is None and slot != busy]


@dataclass(frozen=True)
class Need:
    """A part type of a predicted step (``index`` 0 is the coming step) and its probability."""

    index: int
    part: str
    probability: float


def needs(predictions, min_probability=0.0) -> list:
    """The needs of predicted steps (rules 3, 4): one per part type of each likely step.

    ``predictions`` are objects with ``.step`` (a tuple of part types, ``()`` for NOOP, None
    once the task is complete) and ``.confidence`` (its probability), the coming step first.
    """
    found = []
    for index, prediction in enumerate(predictions):
        if prediction.step is None:
            break
        if prediction.confidence >= min_probability:
            found.extend(Need(index, part, prediction.confidence) for part in prediction.step)
    return found


def uncovered(state: StagingState, predictions, min_probability=0.0) -> list:
    """The needs no part the person got or no waiting part covers, in step order (rules 3, 7)."""
    got = Counter(state.got)
    waiting = state.waiting()
    left = []
    for need in needs(predictions, min_probability):
        if need.part in state.refused:
            continue
        if need.index == 0 and got[need.part] > 0:
            got[need.part] -= 1
        elif waiting[need.part] > 0:
            waiting[need.part] -= 1
        else:
            left.append(need)
    return left


def next_fetch(state: StagingState, predictions, min_probability=0.0) -> Fetch | None:
    """The fetch the free arm should start now, or None (rules 1 to 5).

    Parameters
    ----------
    state : StagingState
        What is on the tray, at the handover, in motion, requested and got.
    predictions : sequence
        The next H predicted steps, the coming one first (``.step``, ``.confidence``).
    min_probability : float
        A predicted step less likely than this is not staged.

    Returns
    -------
    Fetch or None
        A requested part to the handover, else the earliest uncovered need to the first free
        tray slot; None while a fetch is in motion, when nothing is uncovered or the tray is full.
    """
    if state.moving is not None:
        return None
    if state.requests:
        return Fetch(state.requests[0], HANDOVER, requested=True)
    slots = state.free_slots()
    if not slots:
        return None
    left = uncovered(state, predictions, min_probability)
    return Fetch(left[0].part, slots[0]) if left else None


def start(state: StagingState, fetch: Fetch) -> StagingState:
    """The arm starts ``fetch`` (from ``next_fetch``); a request leaves the queue."""
    if state.moving is not None:
        raise SchedulerError(f'a fetch of {state.moving.part} is in motion')
    if fetch.destination != HANDOVER and fetch.destination not in state.free_slots():
        raise SchedulerError(f'tray slot {fetch.destination!r} is not free')
    requests = state.requests
    if fetch.requested:
        if fetch.part not in requests:
            raise SchedulerError(f'no request of {fetch.part} is waiting')
        index = requests.index(fetch.part)
        requests = requests[:index] + requests[index + 1:]
    return replace(state, moving=fetch, released=False, requests=requests)


def release(state: StagingState) -> StagingState:
    """The part in motion is put down at its destination; the arm retreats (still busy)."""
    if state.moving is None or state.released:
        raise SchedulerError('no part in motion to release')
    fetch = state.moving
    if fetch.destination == HANDOVER:
        return replace(state, released=True, handover=state.handover + (fetch.part,))
    tray = tuple((slot, fetch.part if slot == fetch.destination else part)
                 for slot, part in state.tray)
    return replace(state, released=True, tray=tray)


def done(state: StagingState) -> StagingState:
    """The fetch in motion is over (after its release): the arm is free."""
    if state.moving is None or not state.released:
        raise SchedulerError('no released fetch to finish')
    return replace(state, moving=None, released=False)


def failed(state: StagingState) -> StagingState:
    """The fetch in motion failed before its release: the arm is free, nothing was put down.

    Its part type is not staged again until the next primary action (rule 7).
    """
    if state.moving is None or state.released:
        raise SchedulerError('no unreleased fetch in motion to fail')
    return replace(state, moving=None, refused=state.refused + (state.moving.part,))


def request(state: StagingState, part: str) -> StagingState:
    """The person asks for a part of type ``part`` (to the handover, before any staging)."""
    return replace(state, requests=state.requests + (part,))


def take(state: StagingState, part: str, place: str) -> StagingState:
    """The person takes a part of type ``part`` from ``place``: ``HANDOVER`` or ``'tray'``.

    From the tray, the first slot holding that part type (the person takes the nearest).
    """
    if place == HANDOVER:
        if part not in state.handover:
            raise SchedulerError(f'no {part} at the handover')
        index = state.handover.index(part)
        handover = state.handover[:index] + state.handover[index + 1:]
        return replace(state, handover=handover, got=state.got + (part,))
    if place != 'tray':
        raise SchedulerError(f"unknown place {place!r} (use '{HANDOVER}' or 'tray')")
    slot = next((s for s, p in state.tray if p == part), None)
    if slot is None:
        raise SchedulerError(f'no {part} on the tray')
    tray = tuple((s, None if s == slot else p) for s, p in state.tray)
    return replace(state, tray=tray, got=state.got + (part,))


def fetched_by_person(state: StagingState, part: str) -> StagingState:
    """The person fetched a part of type ``part`` themselves: a waiting request of it is dropped.

    A fetch of that type in motion goes on (rule 2); its part waits for a later step.
    """
    requests = state.requests
    if part in requests:
        index = requests.index(part)
        requests = requests[:index] + requests[index + 1:]
    return replace(state, requests=requests, got=state.got + (part,))


def primary_action_done(state: StagingState) -> StagingState:
    """The person completed a primary action: the parts got so far belong to a past step.

    The part types whose fetch failed may be tried again.
    """
    return replace(state, got=(), refused=())


def request_within(state: StagingState, part: str, max_requests: int) -> StagingState:
    """``request``, bounded: a request beyond ``max_requests`` waiting is a SchedulerError.

    The queue of requests is the only unbounded input of the scheduler (the tray bounds the
    staged parts); the node refuses what does not fit with a ``failed`` status.
    """
    if len(state.requests) >= max_requests:
        raise SchedulerError(f'the request queue is full ({max_requests} waiting)')
    return request(state, part)


def cancel(state: StagingState, part: str | None = None) -> tuple[StagingState, tuple]:
    """Drop the waiting requests of type ``part`` (None: all); the new state and what it dropped.

    A fetch in motion is not cancelled (rule 2: the arm is holding the part).
    """
    dropped = tuple(p for p in state.requests if part is None or p == part)
    kept = tuple(p for p in state.requests if not (part is None or p == part))
    return replace(state, requests=kept), dropped


def person_got(state: StagingState, part: str) -> tuple[StagingState, str]:
    """A secondary action of the person (rule 6): where they took the part from, and the state.

    A part of that type at the handover is taken from there, else from the tray, else the person
    fetched it themselves; the place is ``HANDOVER``, ``'tray'`` or ``'storage'``.
    """
    if part in state.handover:
        return take(state, part, HANDOVER), HANDOVER
    if any(p == part for _, p in state.tray):
        return take(state, part, 'tray'), 'tray'
    return fetched_by_person(state, part), 'storage'
