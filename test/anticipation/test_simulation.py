"""Invariants of the simulation of assisted sessions, on hand-made sequences and fake predictors.

The trained predictors' ``predict_steps`` is replaced by fakes here (``make_predictor`` is
monkeypatched), so that these tests pin the simulation's rules whatever the predictor does.
"""
import random

import pytest

from assembly_assist.anticipation import simulation
from assembly_assist.anticipation.fetch_times import ConstantFetchTimes
from assembly_assist.anticipation.simulation import (
    OraclePredictor,
    Predicted,
    Session,
    SimulationError,
    performance_of,
    simulate,
)
from assembly_assist.anticipation.timing import TimingModel
from assembly_assist.method.demonstration import DemoError, Demonstration
from assembly_assist.method.task import Task

TIMING = TimingModel(connect=2.1, fetch=2.1, take=1.1)
# four part types, d never used by anyone
TASK = Task('toy4', ('a', 'b', 'c', 'd'), ('p1', 'p2', 'p3', 'p4'),
            {'fa': 'a', 'fa2': 'a', 'fb': 'b', 'fc': 'c', 'fd': 'd'})
SEQUENCES = ['fa fa2 p1 fb p2 p3 fc p4', 'fa p1 fb fc p2 p3 fa2 p4', 'fc p1 fb p2 fa p3 p4',
             'fa fb p1 p2 fc p3 fa2 p4']
DEMOS = [Demonstration(f'u{i}', tuple(text.split())) for i, text in enumerate(SEQUENCES)]


def session(text, predictor, seconds, horizon=1, tray=3, robot=True):
    performance = performance_of(text.split(), TASK, {})
    if predictor == 'oracle':
        predictor = OraclePredictor(performance)
    return Session(TASK, performance, predictor, ConstantFetchTimes(seconds, tray), TIMING,
                   horizon, random.Random(0), robot=robot).run()


class Always:
    """A fake predictor: the same steps whatever the history."""

    def __init__(self, *steps):
        self.steps = [Predicted(step, 1.0) for step in steps]

    def predict_steps(self, history, horizon, rng):
        return self.steps[:horizon]


class Random:
    """A fake predictor drawing each step from its rng (for the seeding)."""

    def predict_steps(self, history, horizon, rng):
        return [Predicted((rng.choice('abc'),), rng.random()) for _ in range(horizon)]


def test_without_a_robot_the_task_time_is_the_sum_of_the_persons_own_times():
    for text in SEQUENCES:
        parts = sum(1 for token in text.split() if token.startswith('f'))
        result = session(text, None, 1.0, robot=False)
        assert result.task_time == pytest.approx(4 * TIMING.connect + parts * TIMING.fetch)
        assert (result.idle_time, result.ready_share, result.wasted) == (0.0, 0.0, 0)
        assert {s.actor for s in result.segments} == {'person'}


def test_the_oracle_with_instant_fetches_has_every_part_ready_and_no_idle_time():
    for text in SEQUENCES:
        parts = sum(1 for token in text.split() if token.startswith('f'))
        result = session(text, 'oracle', 0.0, horizon=2)
        assert result.idle_time == 0.0
        assert result.ready_share == 1.0
        assert result.wasted == 0
        assert result.task_time == pytest.approx(4 * TIMING.connect + parts * TIMING.take)


def test_a_part_on_the_tray_is_left_there_when_taking_is_slower_than_fetching():
    slow = TimingModel(connect=2.1, fetch=1.0, take=1.5)
    performance = performance_of('fa p1 fb p2'.split(), TASK, {})
    result = Session(TASK, performance, OraclePredictor(performance), ConstantFetchTimes(0.0),
                     slow, 2, random.Random(0)).run()
    assert result.task_time == pytest.approx(2 * (2.1 + 1.0))
    assert (result.ready_share, result.wasted) == (0.0, 2)


def test_a_fetch_slower_than_the_persons_own_is_wasted():
    # the staged part lands after the person fetched it themselves (1.5 + take > fetch) and no
    # later step needs it
    result = session('fa p1 fb p2', 'oracle', 1.5)
    assert result.task_time == pytest.approx(2 * TIMING.connect + 2 * TIMING.fetch)
    assert (result.idle_time, result.ready_share, result.wasted) == (0.0, 0.0, 2)


def test_the_person_waits_for_a_fetch_in_motion_when_that_is_sooner():
    result = session('fa p1 fb p2', 'oracle', 0.5)
    # each part: wait 0.5 s for the release, take it; the arm stages b only after p1
    assert result.idle_time == pytest.approx(1.0)
    assert result.task_time == pytest.approx(2 * (0.5 + TIMING.take + TIMING.connect))
    assert (result.ready_share, result.wasted) == (0.0, 0)
    ahead = session('fa p1 fb p2', 'oracle', 0.5, horizon=2)
    # with two steps ahead, b is on the tray by the time p1 is done
    assert ahead.idle_time == pytest.approx(0.5)
    assert ahead.ready_share == 0.5
    assert ahead.task_time == pytest.approx(0.5 + 2 * (TIMING.take + TIMING.connect))


def test_reactive_asks_only_when_the_arm_is_sooner_and_never_stages():
    fast = session('fa p1 fb fc p2', None, 0.5)
    assert fast.idle_time == pytest.approx(1.5)
    assert fast.task_time == pytest.approx(3 * (0.5 + TIMING.take) + 2 * TIMING.connect)
    assert fast.ready_share == 0.0 and fast.wasted == 0
    assert {s.kind for s in fast.segments if s.actor == 'arm'} == {'handover'}
    slow = session('fa p1 fb fc p2', None, 2.0)
    assert slow.task_time == pytest.approx(3 * TIMING.fetch + 2 * TIMING.connect)
    assert not [s for s in slow.segments if s.actor == 'arm']


def test_parts_never_used_are_counted_as_wasted():
    result = session('fa p1 fb p2', Always(('d',), ('d',)), 0.5, horizon=2)
    assert result.wasted == 2
    assert result.ready_share == 0.0
    # a tray of one slot holds one d: staging stops there
    assert session('fa p1 fb p2', Always(('d',), ('d',)), 0.5, horizon=2, tray=1).wasted == 1


def test_an_unused_part_on_the_tray_blocks_its_slot_but_not_requests():
    # d fills the only slot: nothing else is staged; the person asks for each part instead
    result = session('fa p1 fb p2', Always(('d',), ('a',), ('b',)), 0.1, horizon=3, tray=1)
    assert result.ready_share == 0.0 and result.wasted == 1
    # a: asked while d is in motion (done at 0.1), released at 0.2; b: asked, released 0.1 later
    assert result.idle_time == pytest.approx(0.3)
    assert result.task_time == pytest.approx(0.3 + 2 * (TIMING.take + TIMING.connect))
    kinds = [s.kind for s in result.segments if s.actor == 'arm']
    assert kinds == ['stage', 'handover', 'handover']


def test_predict_steps_is_asked_for_the_horizon_after_every_primary_action():
    seen = []

    class Recording(Always):
        def predict_steps(self, history, horizon, rng):
            seen.append((len(history.steps), horizon))
            return super().predict_steps(history, horizon, rng)

    session('fa p1 fb p2 p3', Recording(('a',)), 1.0, horizon=4)
    assert seen == [(0, 4), (1, 4), (2, 4), (3, 4)]


@pytest.fixture
def fake_predictors(monkeypatch):
    monkeypatch.setattr(simulation, 'make_predictor', lambda model, method, index: Random())


def test_the_report_is_the_same_for_the_same_seed(fake_predictors):
    times = ConstantFetchTimes(1.0)
    run = [simulate(TASK, DEMOS, ['none', 'two-stage', 'oracle'], times, TIMING, 2, seed,
                    progress=False)[0] for seed in (0, 0, 1)]
    assert run[0] == run[1]
    assert run[0]['methods']['two-stage'] != run[2]['methods']['two-stage']
    assert run[0]['methods']['oracle'] == run[2]['methods']['oracle']


def test_a_methods_results_do_not_depend_on_the_other_methods_run(fake_predictors):
    times = ConstantFetchTimes(1.0)
    alone = simulate(TASK, DEMOS, ['two-stage'], times, TIMING, 2, 3, progress=False)[0]
    among = simulate(TASK, DEMOS, ['none', 'markov', 'oracle', 'two-stage'], times, TIMING, 2, 3,
                     progress=False)[0]
    assert among['methods']['two-stage'] == alone['methods']['two-stage']
    assert among['methods']['markov'] != alone['methods']['two-stage']


def test_the_report_has_every_measure_per_user_and_the_tests_against_none(fake_predictors):
    report, timelines = simulate(TASK, DEMOS, ['none', 'reactive', 'markov', 'oracle'],
                                 ConstantFetchTimes(0.0), TIMING, 2, progress=False,
                                 timeline_user='u2')
    assert report['n_users'] == 4 and report['horizon'] == 2
    assert report['timing'] == {'connect': 2.1, 'fetch': 2.1, 'take': 1.1}
    for method in ('none', 'reactive', 'markov', 'oracle'):
        for measure in ('task_time', 'idle_time', 'ready_share', 'wasted'):
            summary = report['methods'][method][measure]
            assert set(summary) == {'mean', 'se', 'per_user'}
            assert len(summary['per_user']) == 4
    assert set(report['tests']) == {'reactive vs none', 'markov vs none', 'oracle vs none'}
    assert report['saving']['oracle']['share_of_oracle'] == pytest.approx(1.0)
    assert report['timeline_user'] == 'u2' and set(timelines) == set(report['methods'])
    # instant fetches: the oracle has every part ready
    assert report['methods']['oracle']['ready_share']['mean'] == 1.0


def test_bad_inputs_are_clear_errors():
    times = ConstantFetchTimes(1.0)
    with pytest.raises(SimulationError, match="unknown methods \\['magic'\\]"):
        simulate(TASK, DEMOS, ['none', 'magic'], times, TIMING, progress=False)
    with pytest.raises(SimulationError, match='horizon'):
        simulate(TASK, DEMOS, ['none'], times, TIMING, 0, progress=False)
    with pytest.raises(SimulationError, match='least probability'):
        simulate(TASK, DEMOS, ['none'], times, TIMING, 1, min_probability=2.0, progress=False)
    with pytest.raises(DemoError, match='at least two users'):
        simulate(TASK, DEMOS[:1], ['none'], times, TIMING, progress=False)
    with pytest.raises(SimulationError, match="unknown user 'nobody'"):
        simulate(TASK, DEMOS, ['none'], times, TIMING, timeline_user='nobody', progress=False)


class RecordingTimes(ConstantFetchTimes):
    """Constant fetch times that record every fetch asked for; two storage slots per part."""

    def __init__(self, seconds):
        super().__init__(seconds, 3)
        self.calls = []
        self.staged = []

    def storage_slots(self, part):
        return 2

    def fetch(self, place, part, slot, destination, staged=()):
        self.calls.append((place, part, slot, destination))
        self.staged.append(staged)
        return super().fetch(place, part, slot, destination, staged)


def test_each_fetch_starts_where_the_previous_one_ended_and_storage_slots_go_in_turn():
    times = RecordingTimes(0.0)
    performance = performance_of('fa p1 fa2 p2 fa p3'.split(), TASK, {})
    Session(TASK, performance, OraclePredictor(performance), times, TIMING, 1,
            random.Random(0)).run()
    assert times.calls == [('home', 'a', 0, 'tray_1'), ('tray_1', 'a', 1, 'tray_1'),
                           ('tray_1', 'a', 0, 'tray_1')]


def test_a_fetch_is_timed_with_the_parts_standing_on_the_tray():
    times = RecordingTimes(0.0)
    performance = performance_of('fa fb fc p1 p2'.split(), TASK, {})
    Session(TASK, performance, OraclePredictor(performance), times, TIMING, 1,
            random.Random(0)).run()
    assert [call[1:] for call in times.calls] == [('a', 0, 'tray_1'), ('b', 0, 'tray_2'),
                                                   ('c', 0, 'tray_3')]
    assert times.staged == [(), (('tray_1', 'a'),), (('tray_1', 'a'), ('tray_2', 'b'))]


def test_a_request_made_while_a_part_goes_to_the_tray_is_timed_with_it_there():
    """d (never used) is on its way to tray_1 when the person needs a: the estimate of a's
    handover fetch and the fetch itself both start at tray_1 with d standing there."""
    times = RecordingTimes(0.3)
    performance = performance_of('fa p1'.split(), TASK, {})
    Session(TASK, performance, Always(('d',)), times, TIMING, 1, random.Random(0)).run()
    handover = [(call, staged) for call, staged in zip(times.calls, times.staged)
                if call[1:] == ('a', 0, 'handover')]
    assert handover and all(call[0] == 'tray_1' for call, _ in handover)
    assert {staged for _, staged in handover} == {(('tray_1', 'd'),)}
