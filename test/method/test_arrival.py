"""Inputs in send order (ArrivalOrder) and lost messages counted (SequenceGaps), without DDS."""
import pytest

from assembly_assist.method.arrival import ArrivalOrder, SequenceGaps

MS = 1_000_000


def test_inputs_arriving_out_of_order_within_the_window_are_released_in_send_order():
    order = ArrivalOrder(20 * MS, 100)
    # sent: s1 at 0 ms, p at 0.5 ms, s2 at 1 ms; taken p, s2, s1 (the secondary topic lagged)
    assert order.push('p', 0.5 * MS, 1 * MS) == []
    assert order.push('s2', 1 * MS, 1.2 * MS) == []
    assert order.push('s1', 0, 1.5 * MS) == []
    assert order.due(20 * MS) == []                     # p has waited 19 ms only
    assert order.due(21 * MS) == ['s1', 'p']            # p is due, and s1 was sent before it
    assert order.due(21.2 * MS) == ['s2']
    assert order.reordered == 2 and order.late == 0 and len(order) == 0   # p and s2 waited


def test_a_zero_window_releases_on_arrival_and_counts_what_came_late():
    order = ArrivalOrder(0, 100)
    assert order.push('p', 2, 10) == ['p']
    assert order.push('s', 1, 11) == ['s']                # sent before p, too late to put back
    assert order.push('q', 3, 12) == ['q']
    assert order.late == 1 and order.reordered == 0


def test_an_input_older_than_one_released_is_taken_at_once():
    order = ArrivalOrder(5 * MS, 100)
    assert order.push('a', 10 * MS, 10 * MS) == []
    assert order.due(15 * MS) == ['a']
    assert order.push('old', 9 * MS, 16 * MS) == ['old'] and order.late == 1


def test_the_held_inputs_are_bounded_the_oldest_going_first():
    order = ArrivalOrder(10**12, 3)
    released = [x for i in range(10) for x in order.push(i, 10 - i if i == 5 else i, i)]
    assert len(order) == 3 and released == [0, 1, 2, 3, 4, 5, 6]
    assert order.flush() == [7, 8, 9] and len(order) == 0


def test_flush_and_next_due():
    order = ArrivalOrder(20 * MS, 10)
    assert order.next_due() is None and order.flush() == []
    order.push('b', 2, 5 * MS)
    order.push('a', 1, 7 * MS)
    assert order.next_due() == 25 * MS
    assert order.flush() == ['a', 'b'] and order.next_due() is None


def test_equal_stamps_keep_their_arrival_order():
    order = ArrivalOrder(1, 10)
    order.push('x', 5, 0)
    order.push('y', 5, 0)
    assert order.due(1) == ['x', 'y']


@pytest.mark.parametrize('window, capacity', [(-1, 10), (0, 0)])
def test_a_bad_window_or_capacity_is_refused(window, capacity):
    with pytest.raises(ValueError):
        ArrivalOrder(window, capacity)


def test_sequence_gaps_count_exactly_what_one_publisher_lost():
    gaps = SequenceGaps()
    assert [gaps.add(n) for n in (1, 2, 5, 6, 10)] == [0, 0, 2, 0, 3]
    assert gaps.add(1) == 0 and gaps.add(3) == 1          # a new publisher: 1 again
    assert gaps.add(None) == 0 and gaps.lost == 6
