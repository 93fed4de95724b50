"""Two-stage training (paper Sec. III, Offline Training Phase).

High level: people are clustered on their event sequences. Low level: for each event (a part set
and its occurrence, see ``steps.event_keys``), the people who performed it are clustered on the
step sets they performed within it. The model file is ``assembly_assist.io.model_file``.
"""
from __future__ import annotations

from dataclasses import dataclass

from assembly_assist.method.clustering import (
    LINKAGES,
    ZERO_DISPERSION,
    Clustering,
    cluster_sequences,
)
from assembly_assist.method.demonstration import DemoError, check_demonstration
from assembly_assist.method.steps import (
    ABSTRACTIONS,
    EVENT_BASES,
    event_basis,
    event_keys,
    events,
    split_steps,
)

LOW_LEVEL_CONTEXTS = ('assumed', 'literal')
DEFAULT_OPTIONS = {'abstraction': 'part', 'events_from': 'steps', 'linkage': 'average',
                   'zero_dispersion': 'one', 'low_level_context': 'assumed'}


@dataclass(frozen=True)
class Person:
    """One training demonstration as the method sees it: steps, events and event keys."""

    steps: tuple
    part_steps: tuple
    primaries: tuple
    basis: tuple
    events: tuple
    keys: tuple

    @property
    def labels(self):
        """The event sequence (the labels of the events)."""
        return tuple(e.label for e in self.events)

    def event_steps(self, index):
        """The step sets performed within event ``index``."""
        event = self.events[index]
        return self.steps[event.start:event.stop]


def person_of(tokens, task, abstraction, events_from='steps'):
    """Split a demonstration into its steps and events (Sec. III-A)."""
    sequence = split_steps(tokens, task, abstraction)
    basis = event_basis(sequence.part_steps, sequence.primaries, task, events_from)
    found = tuple(events(basis))
    return Person(sequence.steps, sequence.part_steps, sequence.primaries, basis, found,
                  event_keys(e.label for e in found))


def people_of(demos, task, options):
    """The Person of each demonstration; identical token sequences are split once."""
    split = {}
    for demo in demos:
        if demo.tokens not in split:
            split[demo.tokens] = person_of(demo.tokens, task, options['abstraction'],
                                           options['events_from'])
    return [split[d.tokens] for d in demos]


def check_options(options):
    """Complete ``options`` with the defaults and reject unknown keys or values."""
    unknown = set(options) - set(DEFAULT_OPTIONS)
    if unknown:
        raise ValueError(f'unknown model options {sorted(unknown)}')
    merged = dict(DEFAULT_OPTIONS, **options)
    allowed = {'abstraction': ABSTRACTIONS, 'events_from': EVENT_BASES, 'linkage': LINKAGES,
               'zero_dispersion': ZERO_DISPERSION, 'low_level_context': LOW_LEVEL_CONTEXTS}
    for key, values in allowed.items():
        if merged[key] not in values:
            raise ValueError(f'option {key}={merged[key]!r}: use one of {values}')
    return merged


@dataclass
class Model:
    """A trained two-stage model: people, high-level clusters and per-event low-level clusters.

    ``low`` maps an event key to (indices of the people who performed it, their Clustering).
    """

    task: object
    options: dict
    demos: list
    people: list
    high: Clustering
    low: dict


def train(task, demos, **options):
    """Learn both stages of the model from demonstrations.

    Parameters
    ----------
    task : Task
        The task the demonstrations are of (its primary and secondary actions and parts).
    demos : list of Demonstration
        The training demonstrations, one per person (tokens in the order performed).
    **options
        The choices the paper leaves open, each defaulting to ``DEFAULT_OPTIONS``:
        ``abstraction`` (one of ``steps.ABSTRACTIONS``: step sets by part type or by raw
        action), ``events_from`` (``steps.EVENT_BASES``: events cut by the step sets or by the
        parts each primary action needs), ``linkage`` (``clustering.LINKAGES``),
        ``zero_dispersion`` (``clustering.ZERO_DISPERSION``: the variance ratio of a partition
        without within-cluster dispersion) and ``low_level_context`` (``LOW_LEVEL_CONTEXTS``:
        where the steps so far within the coming event begin, used online).

    Returns
    -------
    Model
        The people, their high-level clustering on event sequences and, for every event key,
        the indices of the people who performed it and their low-level clustering on the step
        sets they performed within it.

    Raises
    ------
    ValueError
        If an option is unknown or has a value not allowed.
    DemoError
        If there are no demonstrations, or one is not a valid demonstration of ``task``.

    See Also
    --------
    clustering.cluster_sequences : each stage's clustering.
    predictors.make_predictor : the Online Execution Phase on the trained model.

    Notes
    -----
    The Offline Training Phase of paper Sec. III: demonstrations are split into step sets and
    cut into events (Sec. III-A, Algorithm 1), people are clustered on their event sequences
    (high level, Sec. III-B) and, for each event (a part set and its occurrence,
    ``steps.event_keys``), the people who performed it are clustered on the step sets they
    performed within it (low level, Sec. III-C); ``Model.low`` is ordered by occurrence, then
    label.
    """
    options = check_options(options)
    if not demos:
        raise DemoError('no demonstrations to train on')
    demos = [check_demonstration(d, task) for d in demos]
    people = people_of(demos, task, options)
    high = cluster_sequences([p.labels for p in people], options['linkage'],
                             options['zero_dispersion'])
    low = {}
    by_key = {}
    for index, person in enumerate(people):
        for position, key in enumerate(person.keys):
            by_key.setdefault(key, []).append((index, person.event_steps(position)))
    for key in sorted(by_key, key=lambda k: (k[1], k[0])):
        indices = [i for i, _ in by_key[key]]
        clusters = cluster_sequences([s for _, s in by_key[key]], options['linkage'],
                                     options['zero_dispersion'])
        low[key] = (indices, clusters)
    return Model(task, options, demos, people, high, low)
