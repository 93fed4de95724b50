"""The timing of a fetch in motion (release, done, failed), on an injected clock (seconds)."""

from types import SimpleNamespace

import numpy as np
import pytest

from assembly_assist.planner.fetch_execution import (
    DONE,
    ECHO_CHARS,
    FAILED,
    RELEASED,
    ActiveFetch,
    echo,
    shorten,
    start_joints,
)

FINAL = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
TOLERANCE, TIMEOUT = 0.01, 5.0
STARTED, DURATION, RELEASE = 100.0, 12.5, 8.25  # binary-exact: "exactly at" is exact


def fetch(timeout=TIMEOUT, released=True):
    """A fetch in motion; released: its release time has been checked already."""
    trajectory = SimpleNamespace(
        part='shelf',
        slot='shelf_rack_1',
        destination='tray_1',
        duration=DURATION,
        release_time=RELEASE,
        positions=np.vstack([np.zeros(6), FINAL]),
    )
    active = ActiveFetch.of(trajectory, STARTED, TOLERANCE, timeout)
    if released:
        assert active.check(STARTED + RELEASE, None).state == RELEASED
    return active


def away(by):
    return FINAL + np.array([0.0, 0.0, by, 0.0, 0.0, 0.0])


def test_the_part_is_released_once_at_the_release_time_then_the_fetch_is_done():
    active = fetch(released=False)
    assert active.check(STARTED + RELEASE - 0.001, away(0.5)) is None
    assert not active.released
    assert active.check(STARTED + RELEASE, away(0.5)).state == RELEASED and active.released
    assert active.check(STARTED + RELEASE + 0.5, away(0.5)) is None  # only once
    assert active.check(STARTED + DURATION, FINAL).state == DONE


def test_a_late_check_reports_the_release_before_the_end():
    active = fetch(released=False)
    assert active.check(STARTED + DURATION + 1.0, FINAL).state == RELEASED
    assert active.check(STARTED + DURATION + 1.0, FINAL).state == DONE


def test_the_way_home_releases_nothing():
    home = SimpleNamespace(duration=DURATION, positions=np.vstack([np.zeros(6), FINAL]))
    active = ActiveFetch.homing(home, STARTED, TOLERANCE, TIMEOUT)
    assert (active.part, active.destination, active.release) == ('', 'home', None)
    assert active.check(STARTED + RELEASE, None) is None
    assert active.check(STARTED + DURATION, None).state == DONE


def test_user_text_is_echoed_short():
    assert echo('shelf') == "'shelf'" and shorten('shelf') == 'shelf'
    assert shorten('y' * 100).endswith('... (100 characters)') and len(shorten('y' * 100)) < 90
    long = 'x' * 1_000_000
    assert len(echo(long)) < ECHO_CHARS + 40 and echo(long).endswith('(1000000 characters)')


def test_active_fetch_takes_part_slot_duration_and_final_point_of_the_trajectory():
    active = fetch()
    assert (active.part, active.slot, active.destination, active.duration, active.started) == (
        'shelf', 'shelf_rack_1', 'tray_1', DURATION, STARTED)
    assert np.array_equal(active.final, FINAL)


def test_done_exactly_when_the_duration_has_elapsed_and_the_arm_is_there():
    active = fetch()
    assert active.check(STARTED, FINAL) is None
    assert active.check(STARTED + DURATION - 0.001, FINAL) is None  # arrived early: not yet
    outcome = active.check(STARTED + DURATION, FINAL)
    assert outcome.state == DONE and outcome.reason == ''
    assert np.array_equal(outcome.end, FINAL)


def test_arrived_means_every_joint_within_the_tolerance():
    active = fetch()
    assert active.check(STARTED + DURATION, away(0.0099)).state == DONE
    assert active.check(STARTED + DURATION, away(-0.0099)).state == DONE
    assert active.check(STARTED + DURATION, away(0.0101)) is None
    assert active.check(STARTED + DURATION, away(-0.0101)) is None


def test_not_done_while_the_arm_is_away_then_done_when_it_arrives():
    active = fetch()
    for now in (STARTED + DURATION, STARTED + DURATION + 2.0, STARTED + DURATION + 4.999):
        assert active.check(now, away(0.5)) is None
    assert active.check(STARTED + DURATION + 4.999, FINAL).state == DONE


def test_failed_at_duration_plus_timeout_if_the_arm_is_not_there():
    active = fetch()
    assert active.check(STARTED + DURATION + TIMEOUT - 0.001, away(0.5)) is None
    outcome = active.check(STARTED + DURATION + TIMEOUT, away(0.5))
    assert outcome.state == FAILED and outcome.end is None
    assert outcome.reason == (
        'the arm did not reach the final point within 5.0 s after the trajectory ended'
    )
    assert active.check(STARTED + DURATION + TIMEOUT, FINAL).state == DONE  # arrival wins


def test_a_zero_timeout_decides_at_the_duration():
    active = fetch(timeout=0.0)
    assert active.check(STARTED + DURATION - 0.001, away(0.5)) is None
    assert active.check(STARTED + DURATION, away(0.5)).state == FAILED
    assert active.check(STARTED + DURATION, FINAL).state == DONE


def test_without_joint_states_a_fetch_is_done_when_its_duration_has_elapsed():
    active = fetch()
    assert active.check(STARTED + DURATION - 0.001, None) is None
    assert active.check(STARTED + DURATION, None).state == DONE


def test_the_next_fetch_starts_at_the_last_end_if_the_arm_is_there():
    joints = away(0.005)
    assert start_joints(FINAL, joints, TOLERANCE) is FINAL
    assert start_joints(FINAL, None, TOLERANCE) is FINAL  # no joint state: the planned end


def test_the_next_fetch_starts_at_the_joint_state_if_the_arm_is_elsewhere():
    joints = away(0.02)
    assert start_joints(FINAL, joints, TOLERANCE) is joints
    assert start_joints(None, joints, TOLERANCE) is joints  # the last fetch failed or none yet


def test_the_next_fetch_starts_at_home_without_last_end_or_joint_state():
    assert start_joints(None, None, TOLERANCE) is None  # None: the planner's home


@pytest.mark.parametrize('state', [DONE, FAILED])
def test_the_end_of_an_outcome_is_where_the_next_fetch_may_start(state):
    active = fetch()
    joints = FINAL if state == DONE else away(0.5)
    outcome = active.check(STARTED + DURATION + TIMEOUT, joints)
    assert outcome.state == state
    expected = FINAL if state == DONE else joints
    assert np.array_equal(start_joints(outcome.end, joints, TOLERANCE), expected)
