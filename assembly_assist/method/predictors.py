"""Online inference (paper Sec. III, Online Execution Phase) and the baselines it is compared with.

After each primary action a_t of a new person the history x = (s_1, a_1, ..., s_t, a_t) is known
and the next step set s_{t+1} is predicted. The steps of the Online Execution Phase are one
function each:

1. ``history_events``: the event sequence of the history is recomputed (Algorithm 1);
2. ``high_level_posterior``: p(z_h | x) is proportional to p(x | z_h) p(z_h) with
   p(z_h) = |z_h| / N and p(x | z_h) the fraction of the cluster's members whose demonstration,
   truncated to time step t, has the same event sequence; so p(z_h | x) is proportional to the
   number of matching members, and z_h* is the cluster with the most;
3. ``coming_event``: the most likely event sequence of z_h* is the most frequent full event
   sequence among those matching members, and the coming event (which event s_{t+1} belongs to)
   and where it started are the most frequent among the members who performed that sequence
   (METHOD_NOTES 3);
4. ``low_level_posterior``: the low-level cluster z_l* of the coming event is inferred the same
   way from the step sets performed so far within it (``event_start``: by default counted from
   where the members' event started, i.e. assuming the person follows the most likely sequence's
   boundaries; METHOD_NOTES 4);
5. ``next_step_set``: the prediction is the most frequent next step set of z_l*'s members with
   the same steps so far within the event.

When no cluster explains the history (no member matches), the clusters whose members' truncated
sequences are nearest to it in the modified Levenshtein distance take its place and the prediction
is flagged ``explained=False``; when a stage has nothing to say (no dominant cluster, the event is
over), the prediction falls back to the next stage below: the events-only prediction
(``events_only_step``), then the most frequent step set at that time step (``most_frequent_at``),
then NOOP. Ties are broken by a seeded random generator, so the same calls with the same seed give
the same predictions.

Methods, one class each with ``predict(history, rng)`` (``make_predictor`` picks it by name):
``two-stage`` (the paper's), ``event`` (events only: steps 1-3, then the most frequent step at
that position of the coming event among the high-level cluster's members), ``one-stage`` (clusters
of primary-action sequences, then the most frequent next step of the matching members),
``most-frequent`` (the most frequent step set at each time step) and ``markov`` (a first-order
Markov chain on step sets).

``predict_steps(history, horizon, rng)`` gives the next H step sets from the same inference: the
Online Execution Phase runs once and the later step sets are rolled forward from what it found
(the two-stage method along z_h*'s most likely event sequence, over the futures of the matching
low-level members of each coming event; ``EventRollout``); ``format_steps`` joins them for
``/assembly/predicted_steps``.

A predictor only reads its model's ``InferenceIndex`` (module ``index``), so predictors of the
same model can share one (``make_predictor(model, method, index)``); each keeps its own bounded
cache of nearest-candidate searches.
"""

from __future__ import annotations

import random
from abc import ABC, abstractmethod
from collections import Counter
from collections.abc import Callable, Hashable, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import ClassVar, NamedTuple

from assembly_assist.interfaces import METHODS, STEPS_SEPARATOR, format_step
from assembly_assist.method.distance import distances_to
from assembly_assist.method.index import (
    END,
    NO_CLUSTER,
    Cluster,
    EventKey,
    EventSequence,
    HighLevelTables,
    InferenceIndex,
    LowLevelTables,
    NextSteps,
    OneStageIndex,
    SequenceVotes,
    Step,
    build_index,
    build_one_stage_index,
)
from assembly_assist.method.model import LOW_LEVEL_CONTEXTS, Model
from assembly_assist.method.steps import Event, StepSequence, event_basis, event_keys, events
from assembly_assist.method.task import Task

NEAREST_CACHE_SIZE = 100_000
_EMPTY: dict = {}
_NO_STEPS: Counter = Counter()


@dataclass
class Prediction:
    """The predicted next step set and how it was reached.

    ``step`` is a sorted tuple of part types (``()`` is NOOP) or None once the task is complete.
    """

    step: Step | None
    time_step: int
    method: str
    confidence: float = 0.0
    high_cluster: int | None = None
    low_cluster: int | None = None
    posterior: dict[str, float] = field(default_factory=dict)
    low_posterior: dict[str, float] = field(default_factory=dict)
    event: EventKey | None = None
    explained: bool = True

    def text(self, threshold: float = 0.0) -> str:
        """The topic string: parts joined by ',', 'NOOP', or '' (abstain or task complete)."""
        if self.step is None or self.confidence < threshold:
            return ''
        return format_step(self.step)


def format_steps(predictions: list[Prediction], threshold: float = 0.0) -> str:
    """The text of ``/assembly/predicted_steps``: each prediction's ``text`` joined by ``;``.

    ``predict_steps`` gives the predictions; a step below ``threshold`` (or None) is ``''``, as
    on the single-step topic (INTERFACES.md).
    """
    return STEPS_SEPARATOR.join(p.text(threshold) for p in predictions)


def _mode(counter, rng):
    """The most frequent key of ``counter`` and its share; ties broken by ``rng``."""
    if not counter:
        return None, 0.0
    best = max(counter.values())
    tied = [k for k, v in counter.items() if v == best]
    choice = tied[0] if len(tied) == 1 else rng.choice(tied)
    return choice, best / sum(counter.values())


def _posterior(counts):
    total = sum(counts.values())
    return {c: n / total for c, n in counts.items()}


def _merge(entries):
    """The entries' values gathered by cluster: cluster -> [value of each entry that has it]."""
    merged = {}
    for entry in entries:
        for cluster, value in entry.items():
            merged.setdefault(cluster, []).append(value)
    return merged


def _sum_counters(counters):
    total = Counter()
    for counter in counters:
        total.update(counter)
    return total


def nearest(query: tuple, candidates: Mapping[tuple, object]) -> list:
    """The values of ``candidates`` (sequence -> value) whose sequences are nearest to ``query``.

    Nearest in the modified Levenshtein distance (``distance.distances_to``); all values at the
    smallest distance, in the order of ``candidates``; ``[]`` when there are none.
    """
    sequences = list(candidates)
    if not sequences:
        return []
    found = distances_to(query, sequences)
    smallest = found.min()
    return [candidates[s] for s, d in zip(sequences, found) if d == smallest]


class NearestCache:
    """``nearest`` with its answers kept, at most ``size`` of them (then all are forgotten).

    A history that no cluster explains tends to come back (every trial of an evaluation). The
    candidates of a search are named by ``table``, a hashable name such as ``('high', t)``: the
    same name must always come with the same candidates, so a cache serves one index only.
    """

    def __init__(self, size: int = NEAREST_CACHE_SIZE):
        self.size = size
        self._found: dict[tuple[Hashable, tuple], list] = {}

    def __len__(self) -> int:
        return len(self._found)

    def __call__(self, table: Hashable, query: tuple, candidates: Mapping[tuple, object]) -> list:
        """``nearest(query, candidates)``, computed once per (``table``, ``query``)."""
        key = (table, query)
        found = self._found.get(key)
        if found is None:
            if len(self._found) >= self.size:
                self._found.clear()
            found = self._found[key] = nearest(query, candidates)
        return found


# The steps of the Online Execution Phase (paper Sec. III), in order.


def history_events(history: StepSequence, task: Task, events_from: str) -> list[Event]:
    """Step 1: recompute the events of the history (Algorithm 1, ``steps.events``).

    ``events_from`` is the model's option: cut by the step sets performed (``'steps'``) or by
    the parts each primary action needs (``'needs'``), as in training.
    """
    return events(event_basis(history.part_steps, history.primaries, task, events_from))


@dataclass(slots=True)
class ClusterVotes:
    """The members of each cluster who match the history, counted (weights of p(z | x)).

    ``counts`` maps each cluster to its number of matching members; ``explained`` is false when
    no member matched and the nearest candidates voted instead. No votes at all: ``counts`` empty.
    """

    counts: dict[Cluster, int]
    explained: bool

    def posterior(self) -> dict[Cluster, float]:
        """p(z | x): each cluster's share of the matching members."""
        return _posterior(self.counts)

    def most_likely(self, rng: random.Random) -> Cluster:
        """The cluster with the most matching members (ties broken by ``rng``)."""
        return _mode(self.counts, rng)[0]


@dataclass(slots=True)
class HighLevelVotes(ClusterVotes):
    """The votes of step 2, with the event sequences of the matching members.

    ``members[z_h]`` holds the ``SequenceVotes`` of z_h's matching members, one per matched entry
    of the high-level prefix table (several when nearest ones voted).
    """

    members: dict[Cluster, list[SequenceVotes]]


def high_level_posterior(high: HighLevelTables, t: int, labels: EventSequence,
                         cache: NearestCache) -> HighLevelVotes:
    """Step 2: p(z_h | x) by Bayesian counting of the members who match the history.

    With p(z_h) = |z_h| / N and p(x | z_h) the fraction of z_h's members whose first t step sets
    have the event sequence ``labels``, p(z_h | x) is proportional to the number of matching
    members. When no member matches, the members whose event sequences at t are nearest to
    ``labels`` (modified Levenshtein distance) vote instead, ``explained=False``.
    """
    entry = high.prefix.get((t, labels))
    if entry is None:
        members = _merge(cache(('high', t), labels, high.by_time.get(t, _EMPTY)))
        explained = False
    else:
        members = {c: [v] for c, v in entry.items()}
        explained = True
    counts = {
        c: sum(sum(counter.values()) for sequences in values for counter in sequences.values())
        for c, values in members.items()
    }
    return HighLevelVotes(counts, explained, members)


class ComingEvent(NamedTuple):
    """Where in z_h*'s most likely event sequence the person is at s_{t+1} (step 3)."""

    sequence: EventSequence
    """The most likely event sequence of z_h*."""
    index: int
    """The position in ``sequence`` of the event that s_{t+1} belongs to."""
    start: int
    """The 0-based index of that event's first step set, as z_h*'s matching members had it."""
    key: EventKey
    """The event's key (label, occurrence), which names its low-level clusters."""

    @classmethod
    def of(cls, sequence: EventSequence, index: int, start: int) -> ComingEvent:
        """The coming event ``index`` of ``sequence``, started at ``start``."""
        return cls(sequence, index, start, event_keys(sequence)[index])


def coming_event(votes: HighLevelVotes, high_cluster: Cluster, rng: random.Random) -> ComingEvent:
    """Step 3: the most likely event sequence of z_h* and the coming event (METHOD_NOTES 3).

    The most likely event sequence is the most frequent full event sequence among z_h*'s
    matching members; the coming event and its start are the most frequent among the members
    who performed that sequence. Ties are broken by ``rng``.
    """
    sequences = Counter()
    boundaries = {}
    for value in votes.members[high_cluster]:
        for sequence, counter in value.items():
            sequences[sequence] += sum(counter.values())
            boundaries.setdefault(sequence, Counter()).update(counter)
    likely, _ = _mode(sequences, rng)
    (index, start), _ = _mode(boundaries[likely], rng)
    return ComingEvent.of(likely, index, start)


def event_start(coming: ComingEvent, history: list[Event], t: int, low_level_context: str) -> int:
    """Where the step sets "so far within the coming event" begin (step 4, METHOD_NOTES 4).

    ``'assumed'``: where z_h*'s members' coming event started (the person is assumed to follow
    the most likely sequence's boundaries). ``'literal'``: where the person's own current event
    (the last of ``history``) started, if it has the coming event's label; otherwise at t
    (nothing performed within it yet). Never after t. ValueError for another context.
    """
    start = coming.start
    if low_level_context == 'literal':
        own = history[-1] if history else None
        start = own.start if own is not None and own.label == coming.sequence[coming.index] else t
    elif low_level_context != 'assumed':
        raise ValueError(f'unknown low_level_context {low_level_context!r} '
                         f'(use one of {LOW_LEVEL_CONTEXTS})')
    return min(start, t)


class HighStage(NamedTuple):
    """What steps 1 to 3 found: z_h*, p(z_h | x), the coming event and where it started."""

    high_cluster: Cluster
    posterior: dict[Cluster, float]
    coming: ComingEvent
    start: int
    """Where the step sets so far within the coming event begin (``event_start``)."""
    explained: bool


@dataclass(slots=True)
class LowLevelVotes(ClusterVotes):
    """The votes of step 4: ``next_steps[z_l]`` counts what z_l's matching members did next."""

    next_steps: dict[Cluster, NextSteps]


def low_level_posterior(low: LowLevelTables, event: EventKey, so_far: tuple[Step, ...],
                        cache: NearestCache) -> LowLevelVotes:
    """Step 4: the low-level cluster of the coming event from the step sets so far in it.

    p(z_l | x) is counted as in step 2, among the members of ``event``'s dominant low-level
    clusters, from the step sets ``so_far`` that the person performed within the event. When no
    member performed them, the members whose first ``len(so_far)`` step sets within the event
    are nearest vote instead, ``explained=False``.
    """
    position = len(so_far)
    entry = low.prefix.get((event, position, so_far))
    explained = entry is not None
    if entry is None:
        found = cache(('low', event, position), so_far, low.by_position.get((event, position),
                                                                            _EMPTY))
        entry = {c: _sum_counters(v) for c, v in _merge(found).items()}
    counts = {c: sum(counter.values()) for c, counter in entry.items()}
    return LowLevelVotes(counts, explained, entry)


def next_step_set(votes: LowLevelVotes, low_cluster: Cluster,
                  rng: random.Random) -> tuple[Step | str, float]:
    """Step 5: the most frequent next step set of z_l*'s matching members, and its share.

    ``END`` when most of them had finished the event (ties broken by ``rng``).
    """
    return _mode(votes.next_steps[low_cluster], rng)


# The fallbacks, from the stage above to NOOP.


def events_only_step(high: HighLevelTables, high_cluster: Cluster, coming: ComingEvent,
                     position: int, rng: random.Random) -> tuple[Step, float, int] | None:
    """The events-only prediction: the step set of the coming event at ``position``.

    The most frequent step set at that position of the coming event among z_h*'s members who
    performed the most likely sequence; past the event's last step set, the first step set of
    the next event; None when there is neither. Returns (step set, share, index in the sequence
    of the event it belongs to).
    """
    found = _events_only_counts(high, high_cluster, coming.sequence, coming.index, position)
    if found is None:
        return None
    counter, event, _ = found
    return (*_mode(counter, rng), event)


def _events_only_counts(high: HighLevelTables, high_cluster: Cluster, sequence: EventSequence,
                        index: int, position: int) -> tuple[Counter, int, int] | None:
    """The step counts ``events_only_step`` votes on, and the (event index, position) they are at.

    Those of event ``index`` of ``sequence`` at ``position``; past its last step set, those of the
    next event at position 0; None when there are neither.
    """
    keys = event_keys(sequence)
    for event, at in ((index, position), (index + 1, 0)):
        if event < len(sequence):
            counter = high.event_steps.get((high_cluster, sequence, keys[event], at))
            if counter is not None:
                return counter, event, at
    return None


def most_frequent_at(index: InferenceIndex, t: int, rng: random.Random) -> tuple[Step, float]:
    """The most frequent step set at time step t and its share; NOOP, share 0, if none got there.

    (The index counts the step set s_{t+1}, 0-based index t, of every training person.)
    """
    step, share = _mode(index.time_counts.get(t, _NO_STEPS), rng)
    return (() if step is None else step), share


# The rollout of predict_steps: the step sets after s_{t+1}, one at a time.


class Rolled(NamedTuple):
    """One rolled-forward step set: the step, its share among the voters, where it was found."""

    step: Step
    share: float
    event: EventKey | None = None
    low_cluster: Cluster | None = None


class Rollout(ABC):
    """A rollout's state after the step sets predicted so far (``Predictor.predict_steps``)."""

    @abstractmethod
    def next(self, t: int, rng: random.Random) -> Rolled:
        """The step set with 0-based index ``t`` (s_{t+1}) after the ones rolled so far."""


class FrequentRollout(Rollout):
    """The most frequent step set at each time step (``most_frequent_at``), the last fallback."""

    def __init__(self, index: InferenceIndex):
        self.index = index

    def next(self, t: int, rng: random.Random) -> Rolled:
        """The most frequent step set at ``t`` and its share."""
        return Rolled(*most_frequent_at(self.index, t, rng))


class MarkovRollout(FrequentRollout):
    """The Markov chain run on: the step set that most often followed the last one."""

    def __init__(self, index: InferenceIndex, last: Step):
        super().__init__(index)
        self.last = last

    def next(self, t: int, rng: random.Random) -> Rolled:
        """The most frequent successor of the last step set, else the most frequent at ``t``."""
        following = self.index.transitions.get(self.last)
        rolled = super().next(t, rng) if following is None else Rolled(*_mode(following, rng))
        self.last = rolled.step
        return rolled


class MembersRollout(FrequentRollout):
    """The futures of the matching members: what those who also did the rolled steps did next.

    ``futures`` gives (when first needed) the whole step sequences of the matching members with
    their weights, and ``last`` is the step set rolled last. Each step keeps the members who
    performed ``last`` then and votes on what they did next; when none is left, the most
    frequent step set at each time step.
    """

    def __init__(self, index: InferenceIndex, futures: Callable[[], Counter], last: Step):
        super().__init__(index)
        self.futures = futures
        self.last = last

    def next(self, t: int, rng: random.Random) -> Rolled:
        """The most frequent s_{t+1} of the members who did the rolled steps, and its share."""
        if callable(self.futures):
            self.futures = self.futures()
        next_steps = Counter()
        kept = Counter()
        for steps, weight in self.futures.items():
            if steps[t - 1] == self.last:
                kept[steps] = weight
                next_steps[steps[t]] += weight
        self.futures = kept
        rolled = Rolled(*_mode(next_steps, rng)) if kept else super().next(t, rng)
        self.last = rolled.step
        return rolled


class EventRollout(FrequentRollout):
    """The two-stage (and events-only) rollout along z_h*'s most likely event sequence.

    The state is the event being rolled (``event``, its index in ``sequence``), the step sets
    performed and rolled within it (``so_far``) and its low-level cluster z_l* (``low``; None:
    events only). Each step:

    - low-level: z_l*'s members who performed ``so_far`` within the event (or, when none did,
      those nearest to it: ``low_level_posterior``, step 4) vote on the next step set (step 5
      of the Online Execution Phase); when most of them had finished the event (``END``), the
      next event of ``sequence`` begins;
    - events only, when the event has no dominant low-level cluster, or no member of z_l* is
      among the voters (the matching members ran out, e.g. past the longest member's event),
      or for the events-only method: z_h*'s members who performed ``sequence`` vote on the step
      set at that position of the event (``events_only_step``) while at least half of them
      were still in it; then the next event begins;
    - a begun event's z_l* (two-stage only) is the low-level cluster with the most voters for
      the event's step sets rolled so far (step 4), and p(z_l*) enters the share of the next
      step set; the person's clusters in earlier events do not carry over (low-level clusters
      are learned per event, Sec. III-C);
    - past the last event of ``sequence``, the most frequent step set at each time step.
    """

    def __init__(self, index: InferenceIndex, high_cluster: Cluster, sequence: EventSequence,
                 event: int, so_far: tuple[Step, ...], low: Cluster | None, two_stage: bool,
                 cache: NearestCache):
        super().__init__(index)
        self.cache = cache
        self.high_cluster = high_cluster
        self.sequence = sequence
        self.event = event
        self.so_far = so_far
        self.low = low
        self.two_stage = two_stage
        self.choose_low = False
        """Whether z_l* of the event is still to be chosen (an event begun by the rollout)."""

    @cached_property
    def keys(self) -> tuple[EventKey, ...]:
        """The keys of the events of ``sequence``."""
        return event_keys(self.sequence)

    def begin(self, event: int) -> None:
        """Begin event ``event`` of ``sequence``: nothing in it yet, z_l* to be chosen."""
        self.event, self.so_far, self.low = event, (), None
        self.choose_low = self.two_stage

    def next(self, t: int, rng: random.Random) -> Rolled:
        """The next step set of the rollout and its share (see the class docstring)."""
        while self.event < len(self.sequence):
            key = self.keys[self.event]
            low_share = 1.0
            if self.choose_low:
                self.choose_low = False
                if self.index.low.has_dominant.get(key):
                    votes = low_level_posterior(self.index.low, key, self.so_far, self.cache)
                    if votes.counts:
                        self.low, low_share = _mode(votes.counts, rng)
            if self.low is not None:
                votes = low_level_posterior(self.index.low, key, self.so_far, self.cache)
                counter = votes.next_steps.get(self.low)
                if counter is None:
                    self.low = None                     # no member of z_l* near: events only
                    continue
                step, share = _mode(counter, rng)
                if step != END:
                    self.so_far += (step,)
                    return Rolled(step, low_share * share, key, self.low)
            else:
                high = self.index.high.event_steps
                counter = high.get((self.high_cluster, self.sequence, key, len(self.so_far)))
                begun = high[(self.high_cluster, self.sequence, key, 0)]
                if counter is not None and 2 * counter.total() >= begun.total():
                    step, share = _mode(counter, rng)
                    self.so_far += (step,)
                    return Rolled(step, share, key)
            self.begin(self.event + 1)
        return super().next(t, rng)


def _cluster_id(cluster: Cluster) -> int | None:
    return None if cluster == NO_CLUSTER else cluster


def _labelled(posterior: dict[Cluster, float]) -> dict[str, float]:
    return {str(c): p for c, p in posterior.items()}


# The methods.


class Predictor(ABC):
    """Next-step prediction for one model by one method (see the module docstring).

    Parameters
    ----------
    model : Model
        The trained model.
    index : InferenceIndex, optional
        ``build_index(model)``, to share between predictors of the same model; built when
        omitted.

    Raises
    ------
    ValueError
        If ``index`` was built from another model.
    """

    method: ClassVar[str]
    """The method's name (one of ``METHODS``)."""

    def __init__(self, model: Model, index: InferenceIndex | None = None):
        if index is None:
            index = build_index(model)
        elif index.model is not model:
            raise ValueError('the inference index was built from another model')
        self.model = model
        self.index = index
        self.nearest_cache = NearestCache()

    def predict(self, history: StepSequence, rng: random.Random) -> Prediction:
        """Predict s_{t+1} after the history of t primary actions (``_predict`` of the method).

        The same history and generator state give the same prediction.
        """
        return self._predict(history, rng)[0]

    def predict_steps(self, history: StepSequence, horizon: int,
                      rng: random.Random) -> list[Prediction]:
        """Predict the next ``horizon`` step sets s_{t+1}, ..., s_{t+horizon}, from one inference.

        Parameters
        ----------
        history : StepSequence
            The person's t primary actions and the step set before each.
        horizon : int
            How many step sets to predict (at least 1).
        rng : random.Random
            Breaks ties; the same history and generator state give the same predictions.

        Returns
        -------
        list of Prediction
            The k-th (k = 1, 2, ...) is the step set s_{t+k}, ``time_step`` t + k - 1, with
            ``confidence`` the probability of the predicted s_{t+1}, ..., s_{t+k} together: the
            first prediction's confidence times the share of each later step among those who
            voted for it (chain rule; so it never grows with k). The first is
            ``predict(history, rng)`` for the same generator state. Fewer than ``horizon`` when
            the task is complete before t + horizon; once it is complete, the one prediction
            with step None.

        Raises
        ------
        ValueError
            If ``horizon`` is not a positive int.

        Notes
        -----
        The Online Execution Phase (paper Sec. III) runs once, for s_{t+1}; the later step sets
        are rolled forward from what it found, without re-inferring z_h* or the event sequence:
        two-stage and events only along the most likely event sequence of z_h*
        (``EventRollout``: within each coming event, the futures of z_l*'s members who
        performed the step sets so far, nearest ones standing in as in step 4; the next event
        when most of them had finished; when z_l*'s members run out, the events-only votes of
        z_h*'s members while at least half of them were still in the event; past the last
        event, the most frequent step set at each time step); one-stage over the futures of
        the matching members of its cluster (``MembersRollout``), then the most frequent step
        set; Markov by running the chain on from the predicted step set; most-frequent, and
        every prediction made without a cluster, by the most frequent step set at each time
        step.
        """
        if isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 1:
            raise ValueError(f'horizon must be a positive int, not {horizon!r}')
        first, rollout = self._predict(history, rng)
        predictions = [first]
        if first.step is None:
            return predictions
        t, confidence = first.time_step, first.confidence
        for time_step in range(t + 1, min(t + horizon, self.index.total_steps)):
            rolled = rollout.next(time_step, rng)
            confidence *= rolled.share
            predictions.append(Prediction(
                rolled.step, time_step, self.method, confidence=confidence,
                high_cluster=first.high_cluster, low_cluster=rolled.low_cluster,
                event=rolled.event, explained=first.explained))
        return predictions

    @abstractmethod
    def _predict(self, history: StepSequence,
                 rng: random.Random) -> tuple[Prediction, Rollout | None]:
        """s_{t+1} and the rollout that continues it (None once the task is complete).

        Each method documents its prediction here; ``predict`` returns it, and ``predict_steps``
        rolls the later step sets on from where the method's inference left off.
        """

    def _task_complete(self, t: int) -> tuple[Prediction, None]:
        """The prediction once every primary action is performed: nothing (step None)."""
        return Prediction(None, t, self.method, confidence=1.0), None

    def _unexplained(self, t: int, rng: random.Random) -> tuple[Prediction, Rollout]:
        """No cluster near the history: the most frequent step set at t, confidence 0."""
        step, _ = most_frequent_at(self.index, t, rng)
        return Prediction(step, t, self.method, explained=False), FrequentRollout(self.index)


class EventPredictor(Predictor):
    """The events-only baseline (paper Sec. V): the two-stage method without its second stage."""

    method = 'event'
    two_stage: ClassVar[bool] = False
    """Whether rollouts use the low-level clusters of the coming events (``EventRollout``)."""

    def __init__(self, model: Model, index: InferenceIndex | None = None):
        super().__init__(model, index)
        self.events_from = model.options['events_from']
        self.low_level_context = model.options['low_level_context']

    def _predict(self, history: StepSequence,
                 rng: random.Random) -> tuple[Prediction, Rollout | None]:
        """Predict s_{t+1} from the high-level cluster and the coming event alone.

        Parameters
        ----------
        history : StepSequence
            The person's t primary actions and the step set before each.
        rng : random.Random
            Breaks ties; the same history and generator state give the same prediction.

        Returns
        -------
        Prediction, Rollout
            The most frequent step set at the person's position in the coming event among the
            members of z_h* who performed its most likely event sequence (``events_only_step``),
            with ``high_cluster``, ``posterior``, ``event`` and the confidence p(z_h*) x the
            step's share. Step None once the task is complete.

        Notes
        -----
        The events-only baseline of paper Sec. V: steps 1 to 3 of the Online Execution Phase
        (Sec. III), then ``events_only_step``, falling back to the most frequent step set at t.
        When no high-level cluster is near the history at all, the most frequent step set at t
        with confidence 0 (``explained=False``).
        """
        t = len(history.steps)
        if t >= self.index.total_steps:
            return self._task_complete(t)
        stage = self._high_stage(history, t, rng)
        if stage is None:
            return self._unexplained(t, rng)
        return self._events_only(history, t, stage, stage.explained, rng)

    def _high_stage(self, history: StepSequence, t: int,
                    rng: random.Random) -> HighStage | None:
        """Steps 1 to 3 of the Online Execution Phase; None when no high-level cluster votes."""
        # Step 1: the event sequence of the history.
        found = history_events(history, self.model.task, self.events_from)
        # Step 2: p(z_h | x) and the most likely high-level cluster z_h*.
        votes = high_level_posterior(self.index.high, t, tuple(e.label for e in found),
                                     self.nearest_cache)
        if not votes.counts:
            return None
        posterior = votes.posterior()
        high = votes.most_likely(rng)
        # Step 3: z_h*'s most likely event sequence and the coming event.
        coming = coming_event(votes, high, rng)
        start = event_start(coming, found, t, self.low_level_context)
        return HighStage(high, posterior, coming, start, votes.explained)

    def _events_only(self, history: StepSequence, t: int, stage: HighStage, explained: bool,
                     rng: random.Random) -> tuple[Prediction, Rollout]:
        """The events-only prediction, else the most frequent step set at t; and its rollout."""
        high, coming = stage.high_cluster, stage.coming
        found = events_only_step(self.index.high, high, coming, t - stage.start, rng)
        if found is None:
            step, share = most_frequent_at(self.index, t, rng)
            rollout = FrequentRollout(self.index)
        else:
            step, share, event = found
            rollout = EventRollout(self.index, high, coming.sequence, coming.index,
                                   tuple(history.steps[stage.start:t]), None, self.two_stage,
                                   self.nearest_cache)
            if event != coming.index:
                rollout.begin(event)
            rollout.so_far += (step,)
        return Prediction(step, t, self.method, confidence=stage.posterior[high] * share,
                          high_cluster=_cluster_id(high), posterior=_labelled(stage.posterior),
                          event=coming.key, explained=explained), rollout


class TwoStagePredictor(EventPredictor):
    """The paper's two-stage method: high-level cluster, coming event, low-level cluster."""

    method = 'two-stage'
    two_stage = True

    def _predict(self, history: StepSequence,
                 rng: random.Random) -> tuple[Prediction, Rollout | None]:
        """Predict s_{t+1} by the Online Execution Phase of the two-stage model.

        Parameters
        ----------
        history : StepSequence
            The person's t primary actions and the step set before each.
        rng : random.Random
            Breaks ties; the same history and generator state give the same prediction.

        Returns
        -------
        Prediction, Rollout
            The most frequent next step set of the matching members of z_l*, with the clusters,
            their posteriors, the coming event, the confidence p(z_h*) p(z_l*) x the step's
            share among the voting members, and ``explained`` (false when nearest clusters stood
            in at either stage). Step None once the task is complete.

        Notes
        -----
        The Online Execution Phase of paper Sec. III, steps 1 to 5: ``history_events``,
        ``high_level_posterior``, ``coming_event``, ``low_level_posterior`` (from
        ``event_start``, METHOD_NOTES 4) and ``next_step_set``. When the coming event has no
        dominant low-level cluster, no low-level member is near, or z_l*'s members had finished
        the event, the events-only prediction (``EventPredictor``) is given instead; when no
        high-level cluster is near the history at all, the most frequent step set at t with
        confidence 0.
        """
        t = len(history.steps)
        if t >= self.index.total_steps:
            return self._task_complete(t)
        stage = self._high_stage(history, t, rng)            # steps 1 to 3
        if stage is None:
            return self._unexplained(t, rng)
        explained = stage.explained
        if self.index.low.has_dominant.get(stage.coming.key):
            # Step 4: p(z_l | x) from the step sets so far within the coming event, and z_l*.
            low_votes = low_level_posterior(self.index.low, stage.coming.key,
                                            tuple(history.steps[stage.start:t]),
                                            self.nearest_cache)
            explained = explained and low_votes.explained
            if low_votes.counts:
                low_posterior = low_votes.posterior()
                low = low_votes.most_likely(rng)
                # Step 5: the most frequent next step set of z_l*'s members.
                step, share = next_step_set(low_votes, low, rng)
                if step != END:
                    high, coming = stage.high_cluster, stage.coming
                    rollout = EventRollout(self.index, high, coming.sequence, coming.index,
                                           tuple(history.steps[stage.start:t]) + (step,), low,
                                           self.two_stage, self.nearest_cache)
                    return Prediction(
                        step, t, self.method,
                        confidence=stage.posterior[high] * (low_posterior[low] * share),
                        high_cluster=_cluster_id(high), low_cluster=low,
                        posterior=_labelled(stage.posterior),
                        low_posterior=_labelled(low_posterior),
                        event=coming.key, explained=explained,
                    ), rollout
        return self._events_only(history, t, stage, explained, rng)


class OneStagePredictor(Predictor):
    """The one-stage baseline (paper Sec. V): clusters of primary-action sequences.

    Its clustering (``index.build_one_stage_index``) is made when the predictor is.
    """

    method = 'one-stage'

    def __init__(self, model: Model, index: InferenceIndex | None = None):
        super().__init__(model, index)
        self.one_stage: OneStageIndex = build_one_stage_index(model)

    def _predict(self, history: StepSequence,
                 rng: random.Random) -> tuple[Prediction, Rollout | None]:
        """Predict s_{t+1} from the members who performed the same primary actions.

        Parameters
        ----------
        history : StepSequence
            The person's t primary actions and the step set before each.
        rng : random.Random
            Breaks ties; the same history and generator state give the same prediction.

        Returns
        -------
        Prediction, Rollout
            The most frequent next step set of the matching members of the most likely cluster
            of primary-action sequences, with ``high_cluster`` (that cluster) and ``posterior``.
            Step None once the task is complete.

        Notes
        -----
        The one-stage baseline of paper Sec. V: step 2 of the Online Execution Phase (Sec. III)
        on primary-action sequences, the nearest clusters standing in when no member matches
        (``explained=False``); when no cluster is near, the most frequent step set at t with
        confidence 0.
        """
        t = len(history.steps)
        if t >= self.index.total_steps:
            return self._task_complete(t)
        primaries = tuple(history.primaries)
        entry = self.one_stage.prefix.get((t, primaries))
        explained = entry is not None
        if entry is None:
            found = self.nearest_cache(('one-stage', t), primaries,
                                       self.one_stage.by_time.get(t, _EMPTY))
            entry = {c: _sum_counters(v) for c, v in _merge(found).items()}
        if not entry:
            return self._unexplained(t, rng)
        counts = {c: sum(v.values()) for c, v in entry.items()}
        posterior = _posterior(counts)
        cluster, _ = _mode(counts, rng)
        step, share = _mode(entry[cluster], rng)
        return Prediction(step, t, self.method, confidence=posterior[cluster] * share,
                          high_cluster=_cluster_id(cluster), posterior=_labelled(posterior),
                          explained=explained), MembersRollout(
            self.index, lambda: self._futures(t, primaries, cluster, explained), step)

    def _futures(self, t: int, primaries: tuple, cluster: Cluster, explained: bool) -> Counter:
        """The step sequences of ``cluster``'s members who voted at t (nearest: not explained)."""
        if explained:
            return self.one_stage.futures[(t, primaries)][cluster]
        found = self.nearest_cache(('one-stage futures', t), primaries,
                                   self.one_stage.futures_by_time.get(t, _EMPTY))
        return _sum_counters(_merge(found)[cluster])


class MostFrequentPredictor(Predictor):
    """The most-frequent baseline: the step set most people performed at that time step."""

    method = 'most-frequent'

    def _predict(self, history: StepSequence,
                 rng: random.Random) -> tuple[Prediction, Rollout | None]:
        """Predict s_{t+1} as the most frequent step set at time step t.

        Parameters
        ----------
        history : StepSequence
            The person's t primary actions and the step set before each (only t is used).
        rng : random.Random
            Breaks ties.

        Returns
        -------
        Prediction, Rollout
            The step set and its share among the training people as confidence; NOOP with
            confidence 0 if no one got that far. Step None once the task is complete.

        Notes
        -----
        A reference method, not in the paper (whose baselines, Sec. V, are the one-stage and
        the events-only methods); also the last fallback of the other methods before NOOP.
        """
        t = len(history.steps)
        if t >= self.index.total_steps:
            return self._task_complete(t)
        step, share = most_frequent_at(self.index, t, rng)
        return Prediction(step, t, self.method, confidence=share), FrequentRollout(self.index)


class MarkovPredictor(Predictor):
    """The Markov baseline: a first-order Markov chain on step sets."""

    method = 'markov'

    def _predict(self, history: StepSequence,
                 rng: random.Random) -> tuple[Prediction, Rollout | None]:
        """Predict s_{t+1} as the step set that most often followed s_t in training.

        Parameters
        ----------
        history : StepSequence
            The person's t primary actions and the step set before each (only s_t is used).
        rng : random.Random
            Breaks ties.

        Returns
        -------
        Prediction, Rollout
            The step set and its share among the transitions from s_t as confidence; at t = 0,
            or after a step set no training person performed before another, the most frequent
            step set at t. Step None once the task is complete.

        Notes
        -----
        A reference method, not in the paper (whose baselines, Sec. V, are the one-stage and
        the events-only methods).
        """
        t = len(history.steps)
        if t >= self.index.total_steps:
            return self._task_complete(t)
        following = self.index.transitions.get(history.steps[-1]) if t else None
        if following is None:
            step, share = most_frequent_at(self.index, t, rng)
        else:
            step, share = _mode(following, rng)
        return Prediction(step, t, self.method, confidence=share), MarkovRollout(self.index, step)


PREDICTORS: dict[str, type[Predictor]] = {
    cls.method: cls
    for cls in (TwoStagePredictor, EventPredictor, OneStagePredictor, MostFrequentPredictor,
                MarkovPredictor)
}


def make_predictor(model: Model, method: str = 'two-stage',
                   index: InferenceIndex | None = None) -> Predictor:
    """The predictor of ``method`` for ``model``.

    Parameters
    ----------
    model : Model
        The trained model.
    method : str
        One of ``METHODS``.
    index : InferenceIndex, optional
        ``index.build_index(model)`` to share between the predictors of one model (building it
        takes a tenth to a third of the training time); built when omitted.

    Returns
    -------
    Predictor
        The method's predictor: ``predict(history, rng)`` gives a ``Prediction``.

    Raises
    ------
    ValueError
        If ``method`` is not one of ``METHODS``, or ``index`` was built from another model.
    """
    cls = PREDICTORS.get(method)
    if cls is None:
        raise ValueError(f'unknown method {method!r} (use one of {METHODS})')
    return cls(model, index)
