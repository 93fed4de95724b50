"""The modified Levenshtein distance (Sec. III-B): insert, delete, adjacent shift, cost 1 each."""
from collections import deque

from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.distance import squareform

from assembly_assist.method.distance import (
    condensed_distances,
    distance,
    distances_to,
    pair_distances,
)


def _neighbours(text, alphabet):
    for i in range(len(text) + 1):
        for symbol in alphabet:
            yield text[:i] + symbol + text[i:]
    for i in range(len(text)):
        yield text[:i] + text[i + 1:]
    for i in range(len(text) - 1):
        yield text[:i] + text[i + 1] + text[i] + text[i + 2:]


def brute_force(a, b, alphabet):
    """Fewest edit operations from a to b, by breadth-first search over all edited strings."""
    limit = max(len(a), len(b)) + 2
    seen = {a: 0}
    queue = deque([a])
    while queue:
        text = queue.popleft()
        if text == b:
            return seen[text]
        for other in _neighbours(text, alphabet):
            if len(other) <= limit and other not in seen:
                seen[other] = seen[text] + 1
                queue.append(other)
    raise AssertionError('unreachable')


def test_known_values():
    assert distance('ABCDE', 'ACEBD') == 3      # the optimal-string-alignment variant says 4
    assert distance('AB', 'BA') == 1            # one shift
    assert distance('AB', 'CD') == 4            # no substitution: two deletions, two insertions
    assert distance('', 'ABC') == 3
    assert distance('ABC', 'CA') == 2
    assert distance((), ()) == 0


@settings(max_examples=150, deadline=None)
@given(st.text(alphabet='ABC', max_size=5), st.text(alphabet='ABC', max_size=5))
def test_equals_brute_force_search_over_edit_operations(a, b):
    assert distance(a, b) == brute_force(a, b, 'ABC')


def test_batched_pairs_of_mixed_lengths_equal_single_pairs():
    firsts = ['', 'A', 'ABAB', 'CBA', 'AABBCC', 'ABCABC']
    seconds = ['BB', '', 'BABA', 'ABC', 'CCBBAA', 'A']
    assert pair_distances(firsts, seconds).tolist() == [distance(a, b)
                                                        for a, b in zip(firsts, seconds)]


sequences = st.lists(st.sampled_from(['a', 'b', 'c', 'd']), max_size=6).map(tuple)


@settings(max_examples=60, deadline=None)
@given(sequences, sequences, sequences)
def test_metric_properties(x, y, z):
    assert distance(x, x) == 0
    assert (distance(x, y) == 0) == (x == y)
    assert distance(x, y) == distance(y, x)
    assert distance(x, z) <= distance(x, y) + distance(y, z)


def test_condensed_square_and_one_to_many_agree():
    seqs = [('a', 'b'), ('b', 'a', 'c'), (), ('c',)]
    square = squareform(condensed_distances(seqs))
    condensed = condensed_distances(seqs)
    assert square[0, 1] == condensed[0] == 1 + 1 == distance(seqs[0], seqs[1])
    assert distances_to(seqs[1], seqs).tolist() == square[1].tolist()
    assert (square == square.T).all()


def test_symbols_can_be_step_sets():
    shelf, noop, columns = ('shelf',), (), ('long_column', 'short_column')
    assert distance((columns, shelf, noop), (shelf, columns, noop)) == 1
