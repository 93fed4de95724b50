"""The scheduler's bounded request queue, cancelling, and where a part the person got came from."""
import pytest

from assembly_assist.anticipation import scheduler
from assembly_assist.anticipation.scheduler import HANDOVER, Fetch, SchedulerError, StagingState

TRAY = ('tray_1', 'tray_2')


def test_requests_beyond_the_bound_are_refused_and_change_nothing():
    state = StagingState.empty(TRAY)
    for _ in range(3):
        state = scheduler.request_within(state, 'shelf', max_requests=3)
    with pytest.raises(SchedulerError, match=r'full \(3 waiting\)'):
        scheduler.request_within(state, 'shelf', max_requests=3)
    assert state.requests == ('shelf',) * 3
    fetch = scheduler.next_fetch(state, [])
    state = scheduler.start(state, fetch)  # one leaves the queue: one more fits
    assert scheduler.request_within(state, 'long_column', 3).requests[-1] == 'long_column'


def test_cancel_drops_waiting_requests_of_a_type_or_all_but_not_the_fetch_in_motion():
    state = StagingState.empty(TRAY)
    for part in ('shelf', 'long_column', 'shelf', 'short_column'):
        state = scheduler.request(state, part)
    state = scheduler.start(state, scheduler.next_fetch(state, []))  # the first shelf moves
    state, dropped = scheduler.cancel(state, 'shelf')
    assert dropped == ('shelf',) and state.requests == ('long_column', 'short_column')
    assert state.moving == Fetch('shelf', HANDOVER, requested=True)
    state, dropped = scheduler.cancel(state, 'unicorn')
    assert dropped == () and state.requests == ('long_column', 'short_column')
    state, dropped = scheduler.cancel(state)
    assert dropped == ('long_column', 'short_column') and state.requests == ()
    assert state.moving is not None


def test_a_part_the_person_got_comes_from_the_handover_then_the_tray_then_storage():
    state = StagingState.empty(TRAY)
    for part, destination in (('shelf', 'tray_1'), ('shelf', HANDOVER)):
        state = scheduler.start(state, Fetch(part, destination))
        state = scheduler.done(scheduler.release(state))
    state, place = scheduler.person_got(state, 'shelf')
    assert place == HANDOVER and state.handover == () and state.tray[0] == ('tray_1', 'shelf')
    state, place = scheduler.person_got(state, 'shelf')
    assert place == 'tray' and state.tray[0] == ('tray_1', None)
    state = scheduler.request(state, 'shelf')
    state, place = scheduler.person_got(state, 'shelf')
    assert place == 'storage' and state.requests == ()  # fetched themselves: request dropped
    assert state.got == ('shelf',) * 3


def test_a_failed_part_type_is_not_staged_again_until_the_next_primary_action():
    state = StagingState.empty(TRAY)
    coming = [scheduler.Predicted(('shelf', 'long_column'), 1.0)]
    fetch = scheduler.next_fetch(state, coming)
    assert fetch.part == 'shelf'
    state = scheduler.failed(scheduler.start(state, fetch))
    assert state.refused == ('shelf',)
    assert scheduler.next_fetch(state, coming).part == 'long_column'  # the next need instead
    state = scheduler.request(state, 'shelf')  # a request of it is still tried
    assert scheduler.next_fetch(state, coming) == Fetch('shelf', HANDOVER, requested=True)
    state = scheduler.primary_action_done(scheduler.cancel(state)[0])
    assert state.refused == () and scheduler.next_fetch(state, coming).part == 'shelf'
