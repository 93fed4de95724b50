"""Inputs in send order (ArrivalOrder) and lost messages counted (SequenceGaps), without DDS."""
import pytest

from assembly_assist.method.arrival import ArrivalOrder, SequenceGaps

MS = 1_000_000
KINDS = ('p', 's')


def test_an_input_is_released_once_every_topic_passed_its_send_time():
    order = ArrivalOrder(KINDS, 20 * MS, 100)
    # sent: s1 at 0 ms, p at 0.5 ms, s2 at 1 ms; the primary topic delivered first
    assert order.push('p', 'p', 0.5 * MS, 1 * MS) == []
    assert order.push('s2', 's', 1 * MS, 1.2 * MS) == ['p']     # the s topic is past p
    assert order.push('s1', 's', 0, 1.5 * MS) == ['s1']         # too late: p went already
    assert order.late == 1


def test_inputs_held_until_the_window_passes_when_input_stops():
    order = ArrivalOrder(KINDS, 20 * MS, 100)
    assert order.push('p', 'p', 0.5 * MS, 1 * MS) == []
    assert order.push('s1', 's', 0, 1.5 * MS) == ['s1']         # before p: both topics past it
    assert order.tick(30 * MS) == []                             # an input came since last tick
    assert order.tick(20.9 * MS) == []                           # p has waited 19.9 ms only
    assert order.tick(21 * MS) == ['p']
    assert order.reordered == 1 and order.late == 0 and len(order) == 0


def test_a_window_held_input_releases_the_ones_sent_before_it():
    order = ArrivalOrder(KINDS, 20 * MS, 100)
    order.push('p2', 'p', 5, 10)
    order.push('p1', 'p', 4, 30 * MS)            # sent earlier, arrived much later (p's order)
    order.tick(0)
    assert order.tick(21 * MS) == ['p1', 'p2']


def test_a_zero_window_releases_on_arrival_and_counts_what_came_late():
    order = ArrivalOrder(KINDS, 0, 100)
    assert order.push('p', 'p', 2, 10) == ['p']
    assert order.push('s', 's', 1, 11) == ['s']          # sent before p, too late to put back
    assert order.push('q', 'p', 3, 12) == ['q']
    assert order.late == 1 and order.reordered == 0


def test_the_held_inputs_are_bounded_the_oldest_going_first():
    order = ArrivalOrder(KINDS, 10**12, 3)
    released = [x for i in range(10) for x in order.push(i, 'p', i, i)]
    assert len(order) == 3 and released == [0, 1, 2, 3, 4, 5, 6]
    assert order.flush() == [7, 8, 9] and len(order) == 0


def test_flush_releases_everything_in_send_order():
    order = ArrivalOrder(KINDS, 20 * MS, 10)
    assert order.flush() == []
    order.push('b', 'p', 2, 5 * MS)
    order.push('a', 'p', 1, 7 * MS)
    assert order.flush() == ['a', 'b'] and len(order) == 0


def test_equal_stamps_keep_their_arrival_order():
    order = ArrivalOrder(KINDS, 1, 10)
    order.push('x', 'p', 5, 0)
    order.push('y', 'p', 5, 0)
    assert order.push('z', 's', 6, 0) == ['x', 'y']


@pytest.mark.parametrize('window, capacity', [(-1, 10), (0, 0)])
def test_a_bad_window_or_capacity_is_refused(window, capacity):
    with pytest.raises(ValueError):
        ArrivalOrder(KINDS, window, capacity)


def test_sequence_gaps_count_exactly_what_one_publisher_lost():
    gaps = SequenceGaps()
    assert [gaps.add(n) for n in (1, 2, 5, 6, 10)] == [0, 0, 2, 0, 3]
    assert gaps.add(1) == 0 and gaps.add(3) == 1          # a new publisher: 1 again
    assert gaps.add(None) == 0 and gaps.lost == 6
