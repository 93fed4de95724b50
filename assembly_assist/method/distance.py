"""The modified Levenshtein distance of the paper (Sec. III-B).

Edit operations are inserting a symbol, deleting one, and shifting one by a single position
(swapping two adjacent symbols), each of cost 1; there is no substitution. This equals the
unrestricted Damerau-Levenshtein distance with substitution cost 2 (= a deletion plus an
insertion), computed here with the Lowrance-Wagner recurrence, which is exact because twice the
transposition cost is not below the insertion plus deletion cost. (The restricted, optimal string
alignment variant is not a metric and gives ABCDE -> ACEBD = 4 instead of 3.)

All pairs are computed in one vectorised dynamic programme over numpy arrays, one anti-diagonal of
every pair's table at a time, so that thousands of pairs cost about as much as a handful would in
plain Python.
"""
from __future__ import annotations

import numpy as np

PAIRS_PER_CHUNK = 4000


def _encode(sequences):
    """Integer codes of the symbols of ``sequences`` (a list of tuples of hashable symbols)."""
    codes = {}
    encoded = [[codes.setdefault(s, len(codes)) for s in seq] for seq in sequences]
    return encoded, len(codes)


def _pad(encoded, fill):
    length = max((len(e) for e in encoded), default=0)
    array = np.full((len(encoded), max(length, 1)), fill, dtype=np.intp)
    for row, seq in zip(array, encoded):
        row[:len(seq)] = seq
    return array, np.array([len(e) for e in encoded], dtype=np.int64)


def _last_seen(codes, n_codes):
    """last[p, i, c]: the last 1-based position <= i where codes[p] holds c, else 0."""
    pairs, length = codes.shape
    last = np.zeros((pairs, length + 1, n_codes), dtype=np.int32)
    rows = np.arange(pairs)
    for i in range(1, length + 1):
        last[:, i] = last[:, i - 1]
        last[rows, i, codes[:, i - 1]] = i
    return last


def _distances(a_codes, a_len, b_codes, b_len, n_symbols):
    """Lowrance-Wagner distances of the pairs (a[p], b[p]).

    Symbols are coded 0 .. n_symbols - 1; ``a`` is padded with n_symbols and ``b`` with
    n_symbols + 1, which never match. The table h (1-based, with a border row and column) is
    filled one anti-diagonal i + j = d at a time, every cell of every pair in one numpy step.
    """
    pairs, m = a_codes.shape
    n = b_codes.shape[1]
    inf = m + n + 1
    h = np.empty((pairs, m + 2, n + 2), dtype=np.int32)
    h[:, 0, :] = inf
    h[:, :, 0] = inf
    h[:, 1, 1:] = np.arange(n + 1)
    h[:, 1:, 1] = np.arange(m + 1)
    last_a = _last_seen(a_codes, n_symbols + 2)
    last_b = _last_seen(b_codes, n_symbols + 2)
    rows = np.arange(pairs)[:, None]
    for d in range(2, m + n + 1):
        i = np.arange(max(1, d - n), min(m, d - 1) + 1)
        j = d - i
        a_sym = a_codes[:, i - 1]
        b_sym = b_codes[:, j - 1]
        k = last_a[rows, i - 1, b_sym]
        m_b = last_b[rows, j - 1, a_sym]
        cost = np.where(a_sym == b_sym, 0, 2)
        best = np.minimum(h[:, i, j] + cost, np.minimum(h[:, i + 1, j], h[:, i, j + 1]) + 1)
        swap = h[rows, k, m_b] + (i - k - 1) + 1 + (j - m_b - 1)
        h[:, i + 1, j + 1] = np.minimum(best, swap)
    return h[rows[:, 0], a_len + 1, b_len + 1]


def pair_distances(firsts, seconds):
    """Distances between ``firsts[p]`` and ``seconds[p]`` for every p, as an int array."""
    encoded, n_symbols = _encode(list(firsts) + list(seconds))
    split = len(firsts)
    result = np.empty(split, dtype=np.int64)
    for lo in range(0, split, PAIRS_PER_CHUNK):
        hi = min(lo + PAIRS_PER_CHUNK, split)
        a_codes, a_len = _pad(encoded[lo:hi], n_symbols)
        b_codes, b_len = _pad(encoded[split + lo:split + hi], n_symbols + 1)
        result[lo:hi] = _distances(a_codes, a_len, b_codes, b_len, n_symbols)
    return result


def distance(a, b):
    """The modified Levenshtein distance between two sequences of hashable symbols."""
    return int(pair_distances([tuple(a)], [tuple(b)])[0])


def condensed_distances(sequences):
    """All pairwise distances in scipy's condensed form (the order of ``pdist``)."""
    count = len(sequences)
    first, second = np.triu_indices(count, k=1)
    return pair_distances([sequences[i] for i in first],
                          [sequences[j] for j in second]).astype(float)


def distances_to(query, sequences):
    """Distances from one ``query`` sequence to each of ``sequences``."""
    return pair_distances([tuple(query)] * len(sequences), list(sequences))
