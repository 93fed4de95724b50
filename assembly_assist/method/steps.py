"""Step sets and events (paper Sec. III-A, Algorithm 1).

A demonstration alternates step sets and primary actions: s_1, a_1, s_2, a_2, ..., s_T, a_T, where
the step set s_t holds the secondary actions performed just before primary action a_t (empty,
i.e. NOOP, when there were none). Step sets are compared at a configurable abstraction: by part
type (``'part'``, the paper's choice: fetching the left or right long column is the same step) or
by raw secondary action (``'action'``).

An event is a run of consecutive primary actions that need the same set of parts. Events are
labelled by the part types of the step set that opens them; a later step set whose parts are a
subset of the label needs nothing new and continues the event (so NOOP, the empty set, continues
every event). On the shelf-game data this gives 9 distinct event sequences among the 161 rounds,
133 of them columns-then-shelves (cut by what each connection needs instead, the study's 11).
"""

from __future__ import annotations

from dataclasses import dataclass

from assembly_assist.interfaces import NOOP

ABSTRACTIONS = ('part', 'action')


@dataclass(frozen=True)
class StepSequence:
    """A demonstration split into primary actions and the step set before each one.

    ``steps[t]`` is the step set before ``primaries[t]`` at the chosen abstraction and
    ``part_steps[t]`` the same set by part type; both are sorted tuples, ``()`` for NOOP.
    """

    primaries: tuple
    steps: tuple
    part_steps: tuple


def step_key(tokens, task, abstraction):
    """The step set of the secondary ``tokens`` at ``abstraction``, as a sorted tuple."""
    if abstraction == 'part':
        return tuple(sorted({task.part_of(t) for t in tokens}))
    if abstraction == 'action':
        return tuple(sorted(set(tokens)))
    raise ValueError(f'unknown abstraction {abstraction!r} (use one of {ABSTRACTIONS})')


def split_steps(tokens, task, abstraction='part'):
    """Split a token sequence into a StepSequence (Sec. III: step sets before primary actions).

    Secondary tokens after the last primary action belong to no step and are dropped; the
    ``NOOP`` token marks an explicitly empty step and is otherwise ignored.
    """
    primaries, steps, part_steps, pending = [], [], [], []
    for token in tokens:
        if task.is_primary(token):
            primaries.append(token)
            steps.append(step_key(pending, task, abstraction))
            part_steps.append(step_key(pending, task, 'part'))
            pending = []
        elif token != NOOP:
            task.part_of(token)
            pending.append(token)
    return StepSequence(tuple(primaries), tuple(steps), tuple(part_steps))


@dataclass(frozen=True)
class Event:
    """A run of primary actions ``start <= t < stop`` that need the parts ``label``."""

    label: tuple
    start: int
    stop: int


def events(part_steps):
    """Cut a sequence of part-level step sets into events (Algorithm 1).

    Scanning the steps in order, a step set whose parts are a subset of the running event's parts
    (NOOP included) extends it; any other step set closes the running event and opens a new one
    labelled by its parts. Leading NOOP steps join the first event, and the last event is emitted
    too (the paper's listing omits it). Returns a list of Event.
    """
    found = []
    label, start = (), 0
    for t, parts in enumerate(part_steps):
        if set(parts) <= set(label):
            continue
        if label:
            found.append(Event(label, start, t))
            start = t
        label = parts
    if part_steps:
        found.append(Event(label, start, len(part_steps)))
    return found


EVENT_BASES = ('steps', 'needs')


def event_basis(part_steps, primaries, task, events_from='steps'):
    """The part set of each time step that Algorithm 1 cuts into events.

    ``'steps'``: the parts fetched before each primary action (the paper's step sets, NOOP
    continuing any event). ``'needs'``: the parts each primary action needs, as the task file
    declares them (its ``needs`` key), whatever was fetched.
    """
    if events_from == 'steps':
        return tuple(part_steps)
    if events_from == 'needs':
        missing = [a for a in primaries if a not in task.needs]
        if missing:
            raise ValueError(
                f'task {task.name} declares no "needs" for {missing[:3]}: '
                "events_from 'needs' needs them for every primary action"
            )
        return tuple(task.needs[a] for a in primaries)
    raise ValueError(f'unknown events_from {events_from!r} (use one of {EVENT_BASES})')


def event_labels(part_steps):
    """The event sequence of a demonstration: the tuple of its event labels."""
    return tuple(e.label for e in events(part_steps))


def event_keys(labels):
    """Name each event of an event sequence by (label, occurrence), e.g. the second shelf event.

    Low-level clusters are learned per event key (Sec. III-C), so a part set that a person comes
    back to later is a separate event.
    """
    seen = {}
    keys = []
    for label in labels:
        keys.append((label, seen.get(label, 0)))
        seen[label] = seen.get(label, 0) + 1
    return tuple(keys)
