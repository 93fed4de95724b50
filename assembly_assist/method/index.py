"""The inference index: the training people's counts arranged for the Online Execution Phase.

The Online Execution Phase (paper Sec. III) asks the same questions after every primary action:
which members of each high-level cluster had the history's event sequence at time step t, which
event sequences and coming events they went on with, and, within the coming event, which members
of each low-level cluster performed the same step sets so far and what they did next. The tables
here answer each question with one dictionary lookup. They are built once from a trained model
(``build_index``) and only read afterwards.

People who performed the same steps are counted once, with their number as weight. Only the
members of dominant clusters (at least two people) vote. A high-level (or one-stage) clustering
without any dominant cluster counts everyone as one cluster, ``NO_CLUSTER`` (-1); an event
without a dominant low-level cluster has no low-level votes (``LowLevelTables.has_dominant``).
Every table keeps the order in which the training people were first counted, which is the order
in which ties are offered to the random generator, so a model gives the same predictions for
the same seeds.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import NamedTuple

from assembly_assist.method.clustering import Clustering, cluster_sequences
from assembly_assist.method.model import Model
from assembly_assist.method.steps import event_keys, events

Step = tuple[str, ...]
"""A step set: the sorted part types (or actions) fetched before a primary action; () is NOOP."""

Label = tuple[str, ...]
"""An event's label: the part types of the step set that opened it."""

EventSequence = tuple[Label, ...]
"""The labels of a demonstration's events, in order (Algorithm 1)."""

EventKey = tuple[Label, int]
"""An event named by its label and occurrence, e.g. the second shelf event (``steps.event_keys``);
low-level clusters are learned per event key."""

Cluster = int
"""A cluster id of a ``Clustering`` (0 is the largest), or ``NO_CLUSTER``."""

NO_CLUSTER = -1
"""The one cluster of everyone, used when a clustering has no dominant cluster."""

END = '<end of event>'
"""What a low-level member 'did next' after the last step set of the event."""


class Boundary(NamedTuple):
    """Where a member was at time step t + 1 in their own event sequence."""

    coming: int
    """Index, in the member's event sequence, of the event that step set s_{t+1} belongs to."""
    start: int
    """The 0-based index of that event's first step set (at most t: s_{t+1} has index t)."""


SequenceVotes = dict[EventSequence, Counter[Boundary]]
"""Of the matching members of one high-level cluster: full event sequence -> where they were."""

HighPrefixKey = tuple[int, EventSequence]
"""(t, the event sequence of a member's first t step sets)."""

HighPrefixTable = dict[HighPrefixKey, dict[Cluster, SequenceVotes]]
"""The high-level prefix table: history at t -> high-level cluster -> its matching members."""

EventStepKey = tuple[Cluster, EventSequence, EventKey, int]
"""(high-level cluster, full event sequence, event, position of the step set within the event)."""

EventStepCounts = dict[EventStepKey, Counter[Step]]
"""The per-event step counts: the step sets performed at each position of each event."""

LowPrefixKey = tuple[EventKey, int, tuple[Step, ...]]
"""(event, p, the first p step sets performed within the event)."""

NextSteps = Counter[Step | str]
"""The step sets that members performed next (``END`` when the event was over), weighted."""

LowPrefixTable = dict[LowPrefixKey, dict[Cluster, NextSteps]]
"""The low-level prefix table: steps so far within an event -> low-level cluster -> next steps."""

TimeCounts = dict[int, Counter[Step]]
"""The step sets performed at each time step t (0-based), by everyone."""

Transitions = dict[Step, Counter[Step]]
"""The step sets performed right after each step set, by everyone (the Markov chain)."""

OneStagePrefixKey = tuple[int, tuple[str, ...]]
"""(t, the first t primary actions)."""

OneStagePrefixTable = dict[OneStagePrefixKey, dict[Cluster, Counter[Step]]]
"""The one-stage table: primary actions so far -> primary-action cluster -> next step sets."""

OneStageFutures = dict[OneStagePrefixKey, dict[Cluster, Counter[tuple[Step, ...]]]]
"""Primary actions so far -> primary-action cluster -> the whole step sequences of its members."""


def _count(table, key, value, weight=1):
    """Add ``weight`` to ``table[key][value]`` (a Counter made on first use)."""
    counter = table.get(key)
    if counter is None:
        counter = table[key] = Counter()
    counter[value] += weight


def _by_first(table):
    """Regroup a table keyed by (a, b) as a -> b -> entry (the candidates of a nearest search)."""
    grouped = {}
    for (first, rest), entry in table.items():
        grouped.setdefault(first, {})[rest] = entry
    return grouped


@dataclass(frozen=True)
class HighLevelTables:
    """The high-level stage's tables (Online Execution Phase, steps 2 and 3).

    Attributes
    ----------
    prefix : HighPrefixTable
        For every time step t and event sequence of the first t step sets, the matching members
        of each dominant high-level cluster with their full event sequence and where, in it,
        their step t + 1 was (the coming event and where it started).
    by_time : dict
        The same entries grouped as t -> event sequence so far -> entry: the candidates when no
        cluster explains a history.
    event_steps : EventStepCounts
        The step sets that the members of each cluster who performed an event sequence performed
        at each position of each of its events (the events-only prediction).
    """

    prefix: HighPrefixTable
    by_time: dict[int, dict[EventSequence, dict[Cluster, SequenceVotes]]]
    event_steps: EventStepCounts


@dataclass(frozen=True)
class LowLevelTables:
    """The low-level stage's tables (Online Execution Phase, steps 4 and 5).

    Attributes
    ----------
    prefix : LowPrefixTable
        For every event, position p and first p step sets within the event, the members of each
        dominant low-level cluster of that event who performed them, and what they did next.
    by_position : dict
        The same entries grouped as (event, p) -> step sets so far -> entry: the candidates when
        no member performed the person's steps so far.
    has_dominant : dict
        Whether the low-level clustering of each event has a dominant cluster at all.
    """

    prefix: LowPrefixTable
    by_position: dict[tuple[EventKey, int], dict[tuple[Step, ...], dict[Cluster, NextSteps]]]
    has_dominant: dict[EventKey, bool]


@dataclass(frozen=True)
class InferenceIndex:
    """The counting tables of one trained model (see the module docstring).

    Attributes
    ----------
    model : Model
        The model they were built from.
    total_steps : int
        Number of primary actions of the task: a history this long is complete.
    time_counts : TimeCounts
        Step sets by time step (the most-frequent fallback and baseline).
    transitions : Transitions
        Step sets by the step set before them (the Markov baseline).
    high, low : HighLevelTables, LowLevelTables
        The two stages.
    """

    model: Model = field(repr=False, compare=False)
    total_steps: int
    time_counts: TimeCounts
    transitions: Transitions
    high: HighLevelTables
    low: LowLevelTables


def build_index(model: Model) -> InferenceIndex:
    """Count the training people of ``model`` into an ``InferenceIndex``."""
    time_counts: TimeCounts = {}
    transitions: Transitions = {}
    for steps, weight in Counter(p.steps for p in model.people).items():
        for t, step in enumerate(steps):
            _count(time_counts, t, step, weight)
        for previous, step in zip(steps, steps[1:]):
            _count(transitions, previous, step, weight)
    return InferenceIndex(model, len(model.task.primary_actions), time_counts, transitions,
                          build_high_level(model), build_low_level(model))


def build_high_level(model: Model) -> HighLevelTables:
    """Count the members of the dominant high-level clusters (all people if there is none).

    A member counts at every time step t of their demonstration under the event sequence of
    their first t step sets as their whole demonstration cuts it (Algorithm 1): the labels of
    the events that started within those t step sets.
    """
    clusters = model.high.person_cluster
    dominant = set(model.high.dominant())
    alike = Counter()
    for index, person in enumerate(model.people):
        cluster = int(clusters[index]) if dominant else NO_CLUSTER
        if not dominant or cluster in dominant:
            alike[(cluster, person.steps, person.basis)] += 1
    prefix: HighPrefixTable = {}
    event_steps: EventStepCounts = {}
    for (cluster, steps, basis), weight in alike.items():
        found = events(basis)
        labels = tuple(e.label for e in found)
        for key, event in zip(event_keys(labels), found):
            for position, step in enumerate(steps[event.start:event.stop]):
                _count(event_steps, (cluster, labels, key, position), step, weight)
        started = 0
        for t in range(len(steps)):
            while started < len(found) and found[started].start <= t:
                started += 1
            coming = started - 1
            start = found[coming].start
            so_far = labels[:started - (start == t)]
            entry = prefix.setdefault((t, so_far), {})
            _count(entry.setdefault(cluster, {}), labels, Boundary(coming, start), weight)
    return HighLevelTables(prefix, _by_first(prefix), event_steps)


def build_low_level(model: Model) -> LowLevelTables:
    """Count the members of the dominant low-level clusters of every event."""
    prefix: LowPrefixTable = {}
    has_dominant = {}
    for key, (_indices, clustering) in model.low.items():
        dominant = set(clustering.dominant())
        has_dominant[key] = bool(dominant)
        leaves = Counter()
        for leaf, cluster in zip(clustering.person_leaf, clustering.person_cluster):
            if int(cluster) in dominant:
                leaves[(int(leaf), int(cluster))] += 1
        for (leaf, cluster), weight in leaves.items():
            steps = clustering.sequences[leaf]
            for position in range(len(steps) + 1):
                entry = prefix.setdefault((key, position, steps[:position]), {})
                after = steps[position] if position < len(steps) else END
                _count(entry, cluster, after, weight)
    by_position = {}
    for (key, position, so_far), entry in prefix.items():
        by_position.setdefault((key, position), {})[so_far] = entry
    return LowLevelTables(prefix, by_position, has_dominant)


@dataclass(frozen=True)
class OneStageIndex:
    """The one-stage baseline's table: clusters of primary-action sequences (paper Sec. V).

    Attributes
    ----------
    clustering : Clustering
        The people clustered on their primary-action sequences, as the high level is clustered on
        event sequences (same linkage and zero-dispersion convention).
    prefix : OneStagePrefixTable
        For every t and first t primary actions, the next step set of the members of each
        dominant cluster who performed them (all people if no cluster is dominant).
    by_time : dict
        The same entries grouped as t -> primary actions so far -> entry.
    futures : OneStageFutures
        With the same keys, the whole step sequences of those members (for ``predict_steps``).
    futures_by_time : dict
        The futures grouped as t -> primary actions so far -> entry.
    """

    clustering: Clustering
    prefix: OneStagePrefixTable
    by_time: dict[int, dict[tuple[str, ...], dict[Cluster, Counter[Step]]]]
    futures: OneStageFutures
    futures_by_time: dict[int, dict[tuple[str, ...], dict[Cluster, Counter[tuple[Step, ...]]]]]


def build_one_stage_index(model: Model) -> OneStageIndex:
    """Cluster the people of ``model`` on their primary actions and count them.

    This clusters every distinct primary-action sequence, which costs quadratic time in their
    number (seconds for hundreds of generated people), so it is built only for that baseline.
    """
    clustering = cluster_sequences(
        [p.primaries for p in model.people],
        model.options['linkage'],
        model.options['zero_dispersion'],
    )
    dominant = set(clustering.dominant())
    prefix: OneStagePrefixTable = {}
    futures: OneStageFutures = {}
    for person, cluster in zip(model.people, clustering.person_cluster):
        cluster = int(cluster) if dominant else NO_CLUSTER
        if dominant and cluster not in dominant:
            continue
        for t, step in enumerate(person.steps):
            key = (t, person.primaries[:t])
            prefix.setdefault(key, {}).setdefault(cluster, Counter())[step] += 1
            futures.setdefault(key, {}).setdefault(cluster, Counter())[person.steps] += 1
    return OneStageIndex(clustering, prefix, _by_first(prefix), futures, _by_first(futures))
