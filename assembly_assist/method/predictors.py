"""Online inference (paper Sec. III, Online Execution Phase) and the baselines it is compared with.

After each primary action a_t of a new person the history x = (s_1, a_1, ..., s_t, a_t) is known
and the next step set s_{t+1} is predicted:

1. the event sequence of the history is recomputed (Algorithm 1);
2. p(z_h | x) is proportional to p(x | z_h) p(z_h) with p(z_h) = |z_h| / N and p(x | z_h) the
   fraction of the cluster's members whose demonstration, truncated to time step t, has the same
   event sequence; so p(z_h | x) is proportional to the number of matching members;
3. the most likely event sequence of z_h* is the most frequent full event sequence among those
   matching members, and the coming event (which event step t+1 belongs to) and where it started
   are the most frequent among the members who performed that sequence (METHOD_NOTES 3);
4. the low-level cluster z_l* of the coming event is inferred the same way from the step sets
   performed so far within it (by default counted from where the members' event started, i.e.
   assuming the person follows the most likely sequence's boundaries: METHOD_NOTES 4);
5. the prediction is the most frequent next step set of z_l*'s members with the same steps so
   far within the event.

When no cluster explains the history (no member matches), the clusters whose members' truncated
sequences are nearest to it in the modified Levenshtein distance take its place and the prediction
is flagged ``explained=False``; when a stage has nothing to say (no dominant cluster, the event is
over), the prediction falls back to the next stage below: the events-only prediction, then the most
frequent step set at that time step, then NOOP. Ties are broken by a seeded random generator, so
the same calls with the same seed give the same predictions.

Methods: ``two-stage`` (the paper's), ``event`` (events only: steps 1-3, then the most frequent
step at that position of the coming event among the high-level cluster's members), ``one-stage``
(clusters of primary-action sequences, then the most frequent next step of the matching members),
``most-frequent`` (the most frequent step set at each time step) and ``markov`` (a first-order
Markov chain on step sets).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

from assembly_assist.interfaces import format_step
from assembly_assist.method.clustering import cluster_sequences
from assembly_assist.method.distance import distances_to
from assembly_assist.method.steps import event_basis, event_keys, events

METHODS = ('two-stage', 'event', 'one-stage', 'most-frequent', 'markov')
END = '<end of event>'


@dataclass
class Prediction:
    """The predicted next step set and how it was reached.

    ``step`` is a sorted tuple of part types (``()`` is NOOP) or None once the task is complete.
    """

    step: tuple
    time_step: int
    method: str
    confidence: float = 0.0
    high_cluster: int = None
    low_cluster: int = None
    posterior: dict = field(default_factory=dict)
    low_posterior: dict = field(default_factory=dict)
    event: tuple = None
    explained: bool = True

    def text(self, threshold=0.0):
        """The topic string: parts joined by ',', 'NOOP', or '' (abstain or task complete)."""
        if self.step is None or self.confidence < threshold:
            return ''
        return format_step(self.step)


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


NEAREST_CACHE_SIZE = 100_000
_EMPTY = {}


def _nearest(query, candidates, cache):
    """The candidates (sequence -> value) whose sequences are nearest to ``query``.

    Answers are kept in ``cache`` (keyed by the identity of ``candidates`` and the query), since
    a history that no cluster explains tends to come back (every trial of an evaluation).
    """
    key = (id(candidates), query)
    if key not in cache:
        sequences = list(candidates)
        if len(cache) >= NEAREST_CACHE_SIZE:
            cache.clear()
        if not sequences:
            cache[key] = []
        else:
            found = distances_to(query, sequences)
            cache[key] = [candidates[s] for s, d in zip(sequences, found) if d == found.min()]
    return cache[key]


class Index:
    """Counts of the training people arranged for constant-time lookups during inference.

    People who performed the same steps are counted once with their number as weight.
    """

    def __init__(self, model):
        people = model.people
        self.total_steps = len(model.task.primary_actions)
        self.nearest_cache = {}
        self.time_counts = {}
        self.transitions = {}
        for steps, weight in Counter(p.steps for p in people).items():
            for t, step in enumerate(steps):
                _count(self.time_counts, t, step, weight)
            for prev, step in zip(steps, steps[1:]):
                _count(self.transitions, prev, step, weight)
        self._build_high(model)
        self._build_low(model)

    def _build_high(self, model):
        clusters = model.high.person_cluster
        dominant = set(model.high.dominant())
        alike = Counter()
        for index, person in enumerate(model.people):
            cluster = int(clusters[index]) if dominant else -1
            if not dominant or cluster in dominant:
                alike[(cluster, person.steps, person.basis)] += 1
        self.high_prefix = {}
        self.event_steps = {}
        for (cluster, steps, basis), weight in alike.items():
            found = events(basis)
            labels = tuple(e.label for e in found)
            for key, event in zip(event_keys(labels), found):
                for p, step in enumerate(steps[event.start : event.stop]):
                    _count(self.event_steps, (cluster, labels, key, p), step, weight)
            started = 0
            for t in range(len(steps)):
                while started < len(found) and found[started].start <= t:
                    started += 1
                coming = started - 1
                start = found[coming].start
                entry = self.high_prefix.setdefault((t, labels[: started - (start == t)]), {})
                _count(entry.setdefault(cluster, {}), labels, (coming, start), weight)
        self.high_by_time = {}
        for (t, prefix), entry in self.high_prefix.items():
            self.high_by_time.setdefault(t, {})[prefix] = entry

    def _build_low(self, model):
        self.low_prefix = {}
        self.low_by_position = {}
        self.low_has_dominant = {}
        for key, (_indices, clustering) in model.low.items():
            dominant = set(clustering.dominant())
            self.low_has_dominant[key] = bool(dominant)
            leaves = Counter()
            for leaf, cluster in zip(clustering.person_leaf, clustering.person_cluster):
                if int(cluster) in dominant:
                    leaves[(int(leaf), int(cluster))] += 1
            for (leaf, cluster), weight in leaves.items():
                steps = clustering.sequences[leaf]
                for p in range(len(steps) + 1):
                    entry = self.low_prefix.setdefault((key, p, steps[:p]), {})
                    _count(entry, cluster, steps[p] if p < len(steps) else END, weight)
        for (key, p, prefix), entry in self.low_prefix.items():
            self.low_by_position.setdefault((key, p), {})[prefix] = entry


def _count(table, key, value, weight=1):
    """Add ``weight`` to ``table[key][value]`` (a Counter made on first use)."""
    counter = table.get(key)
    if counter is None:
        counter = table[key] = Counter()
    counter[value] += weight


def _merge(entries):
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


class Predictor:
    """Stateless next-step prediction for one model and method (see the module docstring)."""

    def __init__(self, model, method='two-stage'):
        if method not in METHODS:
            raise ValueError(f'unknown method {method!r} (use one of {METHODS})')
        self.model = model
        self.method = method
        self.index = model.cache('index', lambda: Index(model))
        if method == 'one-stage':
            self.one_stage = model.cache('one-stage', lambda: OneStageIndex(model))

    def predict(self, history, rng):
        """Predict s_{t+1} from the history (a StepSequence of t primary actions)."""
        steps, part_steps, primaries = history.steps, history.part_steps, history.primaries
        t = len(steps)
        if t >= self.index.total_steps:
            return Prediction(None, t, self.method, confidence=1.0)
        if self.method == 'most-frequent':
            return self._frequent(t, rng)
        if self.method == 'markov':
            if t == 0 or steps[-1] not in self.index.transitions:
                return self._frequent(t, rng)
            step, share = _mode(self.index.transitions[steps[-1]], rng)
            return Prediction(step, t, self.method, confidence=share)
        if self.method == 'one-stage':
            return self.one_stage.predict(self, primaries, t, rng)
        return self._two_stage(steps, part_steps, primaries, t, rng)

    def _frequent(self, t, rng, prediction=None):
        """The most frequent step set at time step t (NOOP if no one got that far)."""
        step, share = _mode(self.index.time_counts.get(t, Counter()), rng)
        if prediction is None:
            prediction = Prediction((), t, self.method, confidence=1.0)
        prediction.step = () if step is None else step
        prediction.confidence *= share
        return prediction

    def _two_stage(self, steps, part_steps, primaries, t, rng):
        index = self.index
        options = self.model.options
        history_events = events(
            event_basis(part_steps, primaries, self.model.task, options['events_from'])
        )
        labels = tuple(e.label for e in history_events)
        entry = index.high_prefix.get((t, labels))
        explained = entry is not None
        if entry is None:
            entry = _merge(
                _nearest(labels, index.high_by_time.get(t, _EMPTY), index.nearest_cache)
            )
        else:
            entry = {c: [v] for c, v in entry.items()}
        if not entry:
            return self._frequent(t, rng, Prediction((), t, self.method, explained=False))
        counts = {
            c: sum(sum(counter.values()) for sequences in values for counter in sequences.values())
            for c, values in entry.items()
        }
        posterior = _posterior(counts)
        high, _ = _mode(counts, rng)
        sequences = Counter()
        boundaries = {}
        for value in entry[high]:
            for sequence, counter in value.items():
                sequences[sequence] += sum(counter.values())
                boundaries.setdefault(sequence, Counter()).update(counter)
        likely, _ = _mode(sequences, rng)
        (coming, start), _ = _mode(boundaries[likely], rng)
        if options['low_level_context'] == 'literal':
            own = history_events[-1] if history_events else None
            start = own.start if own is not None and own.label == likely[coming] else t
        start = min(start, t)
        key = event_keys(likely)[coming]
        prediction = Prediction(
            (),
            t,
            self.method,
            confidence=posterior[high],
            high_cluster=None if high < 0 else high,
            posterior={str(c): p for c, p in posterior.items()},
            event=key,
            explained=explained,
        )
        position = t - start
        if self.method == 'two-stage' and index.low_has_dominant.get(key):
            low = self._low_level(key, position, tuple(steps[start:t]), rng, prediction)
            if low is not None:
                return low
        return self._event_step(high, likely, coming, position, t, rng, prediction)

    def _low_level(self, key, position, prefix, rng, prediction):
        index = self.index
        entry = index.low_prefix.get((key, position, prefix))
        if entry is None:
            prediction.explained = False
            found = _nearest(
                prefix, index.low_by_position.get((key, position), _EMPTY), index.nearest_cache
            )
            entry = {c: _sum_counters(v) for c, v in _merge(found).items()}
        if not entry:
            return None
        counts = {c: sum(counter.values()) for c, counter in entry.items()}
        posterior = _posterior(counts)
        low, _ = _mode(counts, rng)
        step, share = _mode(entry[low], rng)
        if step == END:
            return None
        prediction.low_cluster = low
        prediction.low_posterior = {str(c): p for c, p in posterior.items()}
        prediction.step = step
        prediction.confidence *= posterior[low] * share
        return prediction

    def _event_step(self, high, likely, coming, position, t, rng, prediction):
        keys = event_keys(likely)
        steps = self.index.event_steps
        counter = steps.get((high, likely, keys[coming], position))
        if counter is None and coming + 1 < len(keys):
            counter = steps.get((high, likely, keys[coming + 1], 0))
        if counter is None:
            return self._frequent(t, rng, prediction)
        step, share = _mode(counter, rng)
        prediction.step = step
        prediction.confidence *= share
        return prediction


class OneStageIndex:
    """The one-stage baseline: clusters of primary-action sequences (paper Sec. V, baseline)."""

    def __init__(self, model):
        clustering = cluster_sequences(
            [p.primaries for p in model.people],
            model.options['linkage'],
            model.options['zero_dispersion'],
        )
        self.clustering = clustering
        dominant = set(clustering.dominant())
        self.prefix = {}
        for person, cluster in zip(model.people, clustering.person_cluster):
            cluster = int(cluster) if dominant else -1
            if dominant and cluster not in dominant:
                continue
            for t, step in enumerate(person.steps):
                entry = self.prefix.setdefault((t, person.primaries[:t]), {})
                entry.setdefault(cluster, Counter())[step] += 1
        self.nearest_cache = {}
        self.by_time = {}
        for (t, prefix), entry in self.prefix.items():
            self.by_time.setdefault(t, {})[prefix] = entry

    def predict(self, predictor, primaries, t, rng):
        """Most frequent next step of the matching members of the most likely cluster."""
        entry = self.prefix.get((t, tuple(primaries)))
        explained = entry is not None
        if entry is None:
            found = _nearest(tuple(primaries), self.by_time.get(t, _EMPTY), self.nearest_cache)
            entry = {c: _sum_counters(v) for c, v in _merge(found).items()}
        if not entry:
            return predictor._frequent(t, rng, Prediction((), t, 'one-stage', explained=False))
        counts = {c: sum(v.values()) for c, v in entry.items()}
        posterior = _posterior(counts)
        cluster, _ = _mode(counts, rng)
        step, share = _mode(entry[cluster], rng)
        return Prediction(
            step,
            t,
            'one-stage',
            confidence=posterior[cluster] * share,
            high_cluster=None if cluster < 0 else cluster,
            posterior={str(c): p for c, p in posterior.items()},
            explained=explained,
        )


def make_predictor(model, method='two-stage'):
    """The predictor of ``method`` for ``model``."""
    return Predictor(model, method)
