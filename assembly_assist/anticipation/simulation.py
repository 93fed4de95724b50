"""A discrete-event simulation of assisted sessions, leave-one-user-out (issue 9).

For each user, the model is trained on everyone else and each of the user's demonstrations is
replayed as a session: the person performs their own recorded sequence, the arm fetches parts
as the scheduler (``scheduler``) decides from the predicted steps. The rules, exactly:

The person
  performs the recorded primary actions in order; before primary action t they need the parts of
  step t, one per secondary token of the step (``split_steps`` at raw-action level, mapped to
  part types: a token repeated within one step counts once), in the order of the step's sorted
  tokens. For each part, at the time ``now`` they need it:

  1. if a part of that type is at the handover or on the tray, they take it (``take`` seconds;
     handover first): it was *ready*; unless taking is slower than fetching (``take`` above
     ``fetch``), when they fetch it themselves (rule 4);
  2. else, if the fetch in motion carries that type and its release plus ``take`` is sooner than
     ``now`` plus ``fetch``, they wait for it (*idle* until the release), then take it;
  3. else, with a robot (every method but ``none``), if the free arm, or the busy arm once its
     fetch is over, would bring it to the handover sooner than they fetch it themselves (release
     plus ``take`` against ``fetch``), they ask for it (``scheduler.request``; requests come
     first), wait for it (idle) and take it: the person knows how long the arm takes;
  4. else they fetch it themselves (``fetch`` seconds; ``scheduler.fetched_by_person``); a fetch
     of that type in motion goes on and its part waits on the tray for a later need.

  Then the connection takes ``connect`` seconds. Ties go to the person's own action.

The arm
  starts at home and does one fetch at a time. Whenever it is free, and after every event of the
  person (a part got, a primary action done), it asks ``scheduler.next_fetch`` with the latest
  predicted steps; the predictions are made at the start and after each primary action: the
  next H steps (``predict_steps(history, H, rng)`` of the method's predictor, each step mapped to
  part types). A fetch from ``place`` (home, or where the previous fetch put its part down)
  takes the part type's next storage slot in turn and lasts what ``FetchTimes.fetch`` says; its
  part is down at the release time, the arm free at the duration. A fetch the planner finds
  no motion for (``FetchRefused``: a collision, say) is not started and its part type is not
  staged again until the next primary action (the scheduler's rule 7), as in the node. The
  person's own fetches take nothing from the arm's storage (refilled, as the workcell file
  assumes).

Methods: those of ``interfaces.METHODS`` (the trained predictors), ``none`` (no robot: the
person fetches everything), ``reactive`` (no predictions: the arm only fetches what is asked
for, rule 3) and ``oracle`` (the person's true next H steps, probability 1, each part of a step
as often as it is fetched in it). The oracle is perfect prediction through the same scheduler,
not an optimal schedule: it too stages parts that land after the person fetched them.

Measured per session: ``task_time`` (the end of the last connection), ``idle_time`` (the time
the person waited for the arm), ``ready_share`` (the share of the parts they needed that were at
the handover or on the tray when they needed them) and ``wasted`` (fetches the arm started whose
part the person never took, a fetch still in motion at the end included). A user's value is the
mean over their demonstrations; the report gives mean, standard error and per-user values, and a
paired t-test of each method's task times against ``none``.
"""
from __future__ import annotations

import math
import random
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy import stats
from tqdm import tqdm

from assembly_assist.anticipation import scheduler
from assembly_assist.anticipation.fetch_times import HOME, FetchRefused
from assembly_assist.anticipation.methods import (
    DEFAULT_HORIZON,
    NO_ROBOT,
    ORACLE,
    SIMULATION_METHODS,
)
from assembly_assist.anticipation.scheduler import HANDOVER, Predicted, StagingState
from assembly_assist.interfaces import METHODS
from assembly_assist.method.demonstration import DemoError
from assembly_assist.method.index import build_index
from assembly_assist.method.model import person_of, train
from assembly_assist.method.predictors import make_predictor
from assembly_assist.method.steps import StepSequence, split_steps

MEASURES = ('task_time', 'idle_time', 'ready_share', 'wasted')


class SimulationError(ValueError):
    """Inputs the simulation cannot run on (unknown method, bad horizon, too few users)."""


@dataclass(frozen=True)
class Performance:
    """One person's recorded sequence: the history the predictors see and the parts each needs.

    ``person`` is the demonstration at the model's abstraction (``model.person_of``); ``needs[t]``
    the part types fetched before primary action t, with repeats.
    """

    person: object
    needs: tuple

    def history(self, t: int) -> StepSequence:
        """The person's first t primary actions and step sets."""
        p = self.person
        return StepSequence(p.primaries[:t], p.steps[:t], p.part_steps[:t])


def performance_of(tokens, task, options) -> Performance:
    """The Performance of a token sequence (model ``options``: abstraction and events_from)."""
    person = person_of(tokens, task, options.get('abstraction', 'part'),
                       options.get('events_from', 'steps'))
    raw = split_steps(tokens, task, 'action')
    needs = tuple(tuple(task.part_of(token) for token in step) for step in raw.steps)
    return Performance(person, needs)


class OraclePredictor:
    """The person's true future: the next H steps with probability 1, then None."""

    def __init__(self, performance: Performance):
        self.needs = performance.needs

    def predict_steps(self, history: StepSequence, horizon: int, rng) -> list:
        """Steps t .. t + H - 1 of the recorded sequence (t = the history's length)."""
        t = len(history.steps)
        return [Predicted(tuple(sorted(self.needs[k])) if k < len(self.needs) else None, 1.0)
                for k in range(t, t + horizon)]


class Segment(NamedTuple):
    """What one actor (``'person'`` or ``'arm'``) does from ``start`` to ``end`` (s)."""

    actor: str
    start: float
    end: float
    kind: str
    label: str


@dataclass
class SessionResult:
    """The measures of one simulated session and its timeline."""

    task_time: float
    idle_time: float
    ready_share: float
    wasted: int
    segments: list = field(default_factory=list)


@dataclass
class _Arm:
    """The arm's clock within one session (the scheduler holds what it carries)."""

    place: str = HOME
    destination: str = HOME
    free_at: float = 0.0
    release_at: float = 0.0
    done_at: float = 0.0
    started: int = 0
    refused: int = 0  # fetches the planner found no motion for (not started)
    next_slot: dict = field(default_factory=dict)


class Session:
    """One simulated session of a person with a robot method (see the module docstring)."""

    def __init__(self, task, performance, predictor, times, timing, horizon, rng,
                 min_probability=0.0, robot=True):
        self.task = task
        self.performance = performance
        self.predictor = predictor
        self.times = times
        self.timing = timing
        self.horizon = horizon
        self.rng = rng
        self.min_probability = min_probability
        self.robot = robot
        self.state = StagingState.empty(times.tray)
        self.arm = _Arm()
        self.clock = 0.0
        self.predictions = []
        self.segments = []

    def run(self) -> SessionResult:
        """Simulate the session to the end of the last connection."""
        now, idle, ready, needed, taken = 0.0, 0.0, 0, 0, 0
        self._predict(0)
        self._event(now)
        for t, primary in enumerate(self.performance.person.primaries):
            for part in self.performance.needs[t]:
                needed += 1
                start, how = now, self._get(part, now)
                if how[0] == 'ready':
                    ready += 1
                    taken += 1
                elif how[0] == 'wait':
                    idle += how[1] - now
                    self.segments.append(Segment('person', now, how[1], 'wait', part))
                    start = how[1]
                    taken += 1
                self._event(start)
                kind = 'fetch' if how[0] == 'self' else 'take'
                now = start + (self.timing.fetch if kind == 'fetch' else self.timing.take)
                self.segments.append(Segment('person', start, now, kind, part))
            self.segments.append(Segment('person', now, now + self.timing.connect, 'connect',
                                         primary))
            now += self.timing.connect
            self._run_arm(now)
            self.state = scheduler.primary_action_done(self.state)
            self._predict(t + 1)
            self._event(now)
        share = ready / needed if needed else 1.0
        return SessionResult(now, idle, share, self.arm.started - taken, self.segments)

    def _get(self, part, now):
        """How the person gets ``part`` at ``now``: ('ready',), ('wait', until) or ('self',).

        Applies the scheduler events of taking, waiting, asking or fetching (rules 1 to 4).
        """
        self._run_arm(now)
        for place in (HANDOVER, 'tray'):
            if self._holds(place, part) and self.timing.take <= self.timing.fetch:
                self.state = scheduler.take(self.state, part, place)
                return ('ready',)
        own = now + self.timing.fetch
        moving = self.state.moving
        if moving is not None and moving.part == part and not self.state.released:
            if self.arm.release_at + self.timing.take < own:
                return self._wait(part, moving.destination, self.arm.release_at)
        elif self.robot:
            start = max(now, self.arm.done_at) if moving is not None else now
            origin = moving.destination if moving is not None else self.arm.place
            try:
                # timed with the tray as it will be then: the part in motion put down
                put_down = moving is None or self.state.released
                after = self.state if put_down else scheduler.release(self.state)
                release = start + self.times.fetch(
                    origin, part, self._slot(part), HANDOVER, self._staged(after)
                ).release
            except FetchRefused:  # the arm cannot bring it: the person fetches it
                release = math.inf
            if release + self.timing.take < own:
                self.state = scheduler.request(self.state, part)
                self.clock = now
                self._run_arm(now)
                return self._wait(part, HANDOVER, release)
        self.state = scheduler.fetched_by_person(self.state, part)
        return ('self',)

    def _wait(self, part, place, until):
        """The person waits until the release at ``until`` and takes the part there."""
        self._run_arm(until)
        self.state = scheduler.take(self.state, part, HANDOVER if place == HANDOVER else 'tray')
        return ('wait', until)

    def _holds(self, place, part):
        if place == HANDOVER:
            return part in self.state.handover
        return any(p == part for _, p in self.state.tray)

    def _parts(self, step):
        """A predicted step as part types (a raw-action model predicts tokens)."""
        return None if step is None else tuple(self.task.part_of(x) for x in step)

    def _slot(self, part):
        return self.arm.next_slot.get(part, 0)

    def _predict(self, t):
        if self.predictor is None:
            self.predictions = []
            return
        steps = self.predictor.predict_steps(self.performance.history(t), self.horizon, self.rng)
        self.predictions = [Predicted(self._parts(p.step), p.confidence) for p in steps]

    def _event(self, now):
        """The person changed the state at ``now``: the free arm may start a fetch then."""
        self.clock = now
        self._run_arm(now)

    def _run_arm(self, until):
        """Every arm event up to ``until``: releases, ends, and new fetches when free."""
        while True:
            if self.state.moving is None and not self._start():
                return
            if not self.state.released:
                if self.arm.release_at > until:
                    return
                self.state = scheduler.release(self.state)
            if self.arm.done_at > until:
                return
            self.state = scheduler.done(self.state)
            self.arm.place = self.arm.destination
            self.arm.free_at = self.arm.done_at

    @staticmethod
    def _staged(state) -> tuple:
        """The (tray slot, part type) pairs standing on the tray of a StagingState."""
        return tuple((slot, part) for slot, part in state.tray if part is not None)

    def _start(self):
        """Start the scheduler's next fetch, if any, when the arm is free; True if started."""
        if not self.robot:
            return False
        while True:
            fetch = scheduler.next_fetch(self.state, self.predictions, self.min_probability)
            if fetch is None:
                return False
            slot = self._slot(fetch.part)
            try:
                took = self.times.fetch(
                    self.arm.place, fetch.part, slot, fetch.destination, self._staged(self.state)
                )
            except FetchRefused:  # the planner finds no motion: the scheduler's rule 7
                self.state = scheduler.failed(scheduler.start(self.state, fetch))
                self.arm.refused += 1
                continue
            break
        begin = max(self.arm.free_at, self.clock)
        self.arm.next_slot[fetch.part] = (slot + 1) % self.times.storage_slots(fetch.part)
        self.arm.release_at = begin + took.release
        self.arm.done_at = begin + took.duration
        self.arm.destination = fetch.destination
        self.arm.started += 1
        self.state = scheduler.start(self.state, fetch)
        kind = 'handover' if fetch.requested else 'stage'
        self.segments.append(Segment('arm', begin, self.arm.done_at, kind,
                                     f'{fetch.part} -> {fetch.destination}'))
        return True


def _folds(demos):
    users = list(dict.fromkeys(d.user for d in demos))
    for user in users:
        yield user, [d for d in demos if d.user != user], [d for d in demos if d.user == user]


def _summary(values):
    values = np.asarray(values, dtype=float)
    se = float(values.std(ddof=1) / math.sqrt(len(values))) if len(values) > 1 else 0.0
    return {'mean': float(values.mean()), 'se': se, 'per_user': values.tolist()}


def _finite(value):
    return None if value is None or not math.isfinite(value) else float(value)


def _paired_test(a, b):
    """Paired t-test of two methods' per-user values.

    Equal values: t = 0, p = 1; a difference the same for every user: t None (infinite), p 0.
    """
    difference = np.asarray(a) - np.asarray(b)
    if np.allclose(difference, 0.0):
        return {'t': 0.0, 'p': 1.0}
    if np.allclose(difference, difference[0]):
        return {'t': None, 'p': 0.0}
    result = stats.ttest_rel(a, b)
    return {'t': _finite(result.statistic), 'p': _finite(result.pvalue)}


def check_methods(methods):
    """Raise SimulationError unless every method is one of ``SIMULATION_METHODS``."""
    unknown = [m for m in methods if m not in SIMULATION_METHODS]
    if unknown or not methods:
        raise SimulationError(f'unknown methods {unknown} (use {",".join(SIMULATION_METHODS)})')


def simulate(task, demos, methods, times, timing, horizon=DEFAULT_HORIZON, seed=0, options=None,
             min_probability=0.0, progress=True, timeline_user=None):
    """Simulate every method for every user, leave-one-user-out (see the module docstring).

    Parameters
    ----------
    task : method.task.Task
    demos : list of method.demonstration.Demonstration
        At least two users.
    methods : sequence of str
        Some of ``SIMULATION_METHODS``.
    times : fetch_times.ConstantFetchTimes or fetch_times.PlannerFetchTimes
        The arm's fetch durations and its tray.
    timing : timing.TimingModel
        The person's durations.
    horizon : int
        H, the predicted steps the scheduler sees (at least 1).
    seed : int
        Seeds the predictors' tie-breaks: the same seed gives the same report, and a method
        the same results whichever other methods run with it.
    options : dict, optional
        Model options (``method.model.train``).
    min_probability : float
        The scheduler's least probability of a step worth staging.
    progress : bool
        Show a progress bar over users.
    timeline_user : str, optional
        The user whose first session's timelines are returned (default: the first user).

    Returns
    -------
    (dict, dict)
        The report (``methods.<m>.<measure>`` = mean, se, per_user; ``tests`` of each method
        against ``none``; ``saving`` in seconds, percent of ``none`` and share of the oracle's;
        the timing, horizon and users) and the chosen user's segments per method.

    Raises
    ------
    SimulationError, method.demonstration.DemoError
        Unknown methods, a horizon below 1, fewer than two users.
    """
    check_methods(methods)
    if isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 1:
        raise SimulationError(f'the horizon must be a whole number >= 1 (got {horizon!r})')
    if not 0.0 <= min_probability <= 1.0:
        raise SimulationError(f'the least probability must be in [0, 1] (got {min_probability})')
    options = dict(options or {})
    folds = list(_folds(demos))
    if len(folds) < 2:
        raise DemoError('leave-one-user-out needs demonstrations of at least two users')
    users = [user for user, _, _ in folds]
    if timeline_user is not None and timeline_user not in users:
        raise SimulationError(f'unknown user {timeline_user!r} for the timeline')
    chosen = timeline_user if timeline_user is not None else users[0]
    learned = [m for m in methods if m in METHODS]
    values = {m: {k: [] for k in MEASURES} for m in methods}
    timelines = {}
    for fold, (user, training, held_out) in enumerate(tqdm(folds, desc='simulate', unit='user',
                                                            disable=not progress)):
        predictors = {}
        if learned:
            model = train(task, training, **options)
            index = build_index(model)
            predictors = {m: make_predictor(model, m, index) for m in learned}
        performances = [performance_of(d.tokens, task, options) for d in held_out]
        for method in methods:
            results = []
            for performance in performances:
                predictor = (OraclePredictor(performance) if method == ORACLE
                             else predictors.get(method))
                # a stream of its own per seed, user and method: the same whatever else runs
                rng = random.Random(f'{seed}/{fold}/{method}')
                session = Session(task, performance, predictor, times, timing, horizon, rng,
                                  min_probability, robot=method != NO_ROBOT)
                results.append(session.run())
            for key in MEASURES:
                values[method][key].append(float(np.mean([getattr(r, key) for r in results])))
            if user == chosen:
                timelines[method] = results[0].segments
    report = {'n_users': len(folds), 'users': users, 'horizon': horizon, 'seed': seed,
              'min_probability': min_probability, 'timing': timing.to_dict(),
              'options': options, 'timeline_user': chosen, 'methods': {}, 'tests': {},
              'saving': {}}
    for method in methods:
        report['methods'][method] = {k: _summary(values[method][k]) for k in MEASURES}
    if NO_ROBOT in methods:
        base = np.array(values[NO_ROBOT]['task_time'])
        oracle = (base - np.array(values[ORACLE]['task_time'])).mean() if ORACLE in methods \
            else None
        for method in methods:
            if method == NO_ROBOT:
                continue
            times_of = np.array(values[method]['task_time'])
            report['tests'][f'{method} vs {NO_ROBOT}'] = _paired_test(times_of, base)
            saved = float((base - times_of).mean())
            report['saving'][method] = {
                'seconds': saved,
                'percent': 100.0 * saved / float(base.mean()),
                'share_of_oracle': saved / oracle if oracle else None,
            }
    return report, timelines
