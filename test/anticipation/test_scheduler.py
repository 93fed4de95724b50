"""The fetch scheduler's rules (anticipation.scheduler), one test or more per rule."""
import dataclasses

import pytest

from assembly_assist.anticipation import scheduler
from assembly_assist.anticipation.scheduler import (
    HANDOVER,
    Fetch,
    Predicted,
    SchedulerError,
    StagingState,
    next_fetch,
)

TRAY = ('tray_1', 'tray_2', 'tray_3')


def steps(*parts_and_probabilities):
    return [Predicted(step, p) for step, p in parts_and_probabilities]


def staged(state, *parts):
    """Stage each part through the scheduler's own start/release/done."""
    for part in parts:
        fetch = Fetch(part, state.free_slots()[0])
        state = scheduler.done(scheduler.release(scheduler.start(state, fetch)))
    return state


def test_an_empty_tray_stages_the_coming_step_first():
    state = StagingState.empty(TRAY)
    fetch = next_fetch(state, steps((('long_column', 'short_column'), 0.9), (('shelf',), 0.8)))
    assert fetch == Fetch('long_column', 'tray_1')


def test_a_part_type_waiting_on_the_tray_is_not_staged_again_for_the_same_step():
    state = staged(StagingState.empty(TRAY), 'shelf')
    assert next_fetch(state, steps((('shelf',), 0.9))) is None
    # a second predicted shelf step needs a second shelf
    assert next_fetch(state, steps((('shelf',), 0.9), (('shelf',), 0.9))) == Fetch('shelf',
                                                                                   'tray_2')


def test_a_part_in_motion_or_at_the_handover_or_requested_counts_as_waiting():
    predicted = steps((('shelf',), 0.9), (('long_column',), 0.9))
    moving = scheduler.start(StagingState.empty(TRAY), Fetch('shelf', 'tray_1'))
    released = scheduler.done(scheduler.release(moving))
    assert [n.part for n in scheduler.uncovered(moving, predicted)] == ['long_column']
    handed = scheduler.done(scheduler.release(
        scheduler.start(scheduler.request(StagingState.empty(TRAY), 'shelf'),
                        Fetch('shelf', HANDOVER, requested=True))))
    assert handed.handover == ('shelf',)
    asked = scheduler.request(StagingState.empty(TRAY), 'shelf')
    for state in (released, handed):
        assert next_fetch(state, predicted) == Fetch('long_column', state.free_slots()[0])
    assert [n.part for n in scheduler.uncovered(asked, predicted)] == ['long_column']


def test_a_fetch_in_motion_is_kept_when_the_prediction_changes():
    state = StagingState.empty(TRAY)
    fetch = next_fetch(state, steps((('shelf',), 0.9)))
    state = scheduler.start(state, fetch)
    assert next_fetch(state, steps((('long_column',), 1.0))) is None
    assert state.moving == fetch
    state = scheduler.done(scheduler.release(state))
    assert dict(state.tray)['tray_1'] == 'shelf'
    assert next_fetch(state, steps((('long_column',), 1.0))) == Fetch('long_column', 'tray_2')


def test_staging_stops_when_the_tray_is_full():
    state = staged(StagingState.empty(TRAY), 'shelf', 'shelf', 'shelf')
    assert state.free_slots() == []
    assert next_fetch(state, steps(*[(('shelf',), 0.9)] * 4)) is None
    # the slot a fetch in motion goes to is not free either
    two = scheduler.start(staged(StagingState.empty(TRAY), 'shelf', 'shelf'),
                          Fetch('shelf', 'tray_3'))
    assert two.free_slots() == []
    with pytest.raises(SchedulerError, match='not free'):
        scheduler.start(staged(StagingState.empty(TRAY), 'shelf'), Fetch('shelf', 'tray_1'))
    # no tray at all: nothing is staged, requests still go to the handover
    none = StagingState.empty(())
    assert next_fetch(none, steps((('shelf',), 1.0))) is None
    assert next_fetch(scheduler.request(none, 'shelf'), []) == Fetch('shelf', HANDOVER, True)


def test_requests_go_to_the_handover_and_come_first_in_order():
    state = scheduler.request(scheduler.request(StagingState.empty(TRAY), 'shelf'),
                              'short_column')
    predicted = steps((('long_column',), 1.0))
    fetch = next_fetch(state, predicted)
    assert fetch == Fetch('shelf', HANDOVER, requested=True)
    state = scheduler.start(state, fetch)
    assert state.requests == ('short_column',)
    state = scheduler.done(scheduler.release(state))
    assert next_fetch(state, predicted) == Fetch('short_column', HANDOVER, requested=True)
    # a full tray does not stop a request
    full = scheduler.request(staged(StagingState.empty(TRAY), 'a', 'b', 'c'), 'shelf')
    assert next_fetch(full, predicted) == Fetch('shelf', HANDOVER, requested=True)


def test_taking_from_the_tray_or_the_handover_updates_them():
    state = staged(StagingState.empty(TRAY), 'shelf', 'long_column')
    state = scheduler.take(state, 'long_column', 'tray')
    assert state.tray == (('tray_1', 'shelf'), ('tray_2', None), ('tray_3', None))
    assert state.got == ('long_column',)
    with pytest.raises(SchedulerError, match='no long_column on the tray'):
        scheduler.take(state, 'long_column', 'tray')
    with pytest.raises(SchedulerError, match='at the handover'):
        scheduler.take(state, 'shelf', HANDOVER)
    handed = scheduler.release(scheduler.start(scheduler.request(state, 'shelf'),
                                               Fetch('shelf', HANDOVER, True)))
    handed = scheduler.take(handed, 'shelf', HANDOVER)
    assert handed.handover == () and handed.got == ('long_column', 'shelf')


def test_the_parts_got_cover_the_coming_step_until_the_next_primary_action():
    predicted = steps((('long_column', 'short_column'), 1.0))
    state = staged(StagingState.empty(TRAY), 'long_column')
    state = scheduler.take(state, 'long_column', 'tray')
    # the long column taken covers the coming step: only the short column is staged
    assert next_fetch(state, predicted) == Fetch('short_column', 'tray_1')
    after = scheduler.primary_action_done(state)
    assert after.got == ()
    assert next_fetch(after, predicted) == Fetch('long_column', 'tray_1')


def test_a_part_the_person_fetched_themselves_drops_its_request_and_covers_the_step():
    state = scheduler.request(StagingState.empty(TRAY), 'shelf')
    state = scheduler.fetched_by_person(state, 'shelf')
    assert state.requests == () and state.got == ('shelf',)
    assert next_fetch(state, steps((('shelf',), 1.0))) is None
    # a fetch of that type in motion goes on
    moving = scheduler.start(StagingState.empty(TRAY), Fetch('shelf', 'tray_1'))
    moving = scheduler.fetched_by_person(moving, 'shelf')
    assert moving.moving == Fetch('shelf', 'tray_1')


def test_steps_below_the_least_probability_are_not_staged():
    predicted = steps((('shelf',), 0.3), (('long_column',), 0.6))
    state = StagingState.empty(TRAY)
    assert next_fetch(state, predicted, min_probability=0.5) == Fetch('long_column', 'tray_1')
    assert next_fetch(state, predicted, min_probability=0.7) is None
    assert next_fetch(state, predicted, min_probability=0.0) == Fetch('shelf', 'tray_1')


def test_noop_steps_need_nothing_and_task_complete_ends_the_list():
    predicted = steps(((), 1.0), (None, 1.0), (('shelf',), 1.0))
    assert next_fetch(StagingState.empty(TRAY), predicted) is None


def test_events_that_do_not_fit_the_state_are_errors():
    state = StagingState.empty(TRAY)
    with pytest.raises(SchedulerError):
        scheduler.release(state)
    with pytest.raises(SchedulerError):
        scheduler.done(scheduler.start(state, Fetch('shelf', 'tray_1')))
    with pytest.raises(SchedulerError, match='in motion'):
        scheduler.start(scheduler.start(state, Fetch('shelf', 'tray_1')), Fetch('a', 'tray_2'))
    with pytest.raises(SchedulerError, match='no request'):
        scheduler.start(state, Fetch('shelf', HANDOVER, requested=True))
    with pytest.raises(SchedulerError, match='unknown place'):
        scheduler.take(state, 'shelf', 'floor')
    failed = scheduler.failed(scheduler.start(state, Fetch('shelf', 'tray_1')))
    assert failed == dataclasses.replace(state, refused=('shelf',))  # rule 7
