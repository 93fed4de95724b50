"""Hierarchical clustering of sequences with a threshold chosen by the variance ratio (Sec. III-B).

People who performed the same sequence are one leaf of the dendrogram weighted by their number,
so identical sequences are compared once. For single and complete linkage this is exactly the
clustering of all people; for average linkage it weighs distinct sequences equally.

The cut of the dendrogram maximises the Calinski-Harabasz variance ratio, computed from the
distance matrix alone: for squared distances d_ij^2 and people counts w_i, a cluster c of n_c
people has dispersion W_c = sum_{i,j in c} w_i w_j d_ij^2 / (2 n_c), the whole set has T
likewise, and CH = ((T - W) / (k - 1)) / (W / (n - k)) for k clusters of n people, W = sum W_c.
On Euclidean data this is scikit-learn's calinski_harabasz_score.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.cluster.hierarchy import fcluster, linkage
from scipy.spatial.distance import squareform

from assembly_assist.method.distance import condensed_distances

LINKAGES = ('single', 'complete', 'average', 'weighted')
ZERO_DISPERSION = ('one', 'inf')


def _check_zero_dispersion(zero_dispersion):
    if zero_dispersion not in ZERO_DISPERSION:
        raise ValueError(f'unknown zero_dispersion {zero_dispersion!r} '
                         f'(use one of {ZERO_DISPERSION})')


def cut_scores(tree, square_distances, weights, zero_dispersion='one'):
    """Variance ratio of every cut of a dendrogram, in one pass over its merges.

    Returns a list of (threshold, clusters, score) for the partitions at threshold 0 and at
    each distinct merge height, skipping those that the ratio does not define (k < 2 or
    k > n - 1). Cutting at a merge height keeps every merge at or below it (``fcluster`` with
    the 'distance' criterion). A partition without within-cluster dispersion scores 1.0
    (``zero_dispersion='one'``, scikit-learn's convention) or +inf (``'inf'``); ValueError for
    any other value.
    """
    _check_zero_dispersion(zero_dispersion)
    weights = np.asarray(weights, dtype=float)
    leaves = len(weights)
    people = weights.sum()
    squared = np.asarray(square_distances, dtype=float) ** 2
    members = {i: np.array([i]) for i in range(leaves)}
    size = {i: weights[i] for i in range(leaves)}
    inside = {i: 0.0 for i in range(leaves)}
    within = 0.0
    total = float(weights @ squared @ weights) / (2 * people)

    def score(clusters):
        if not 2 <= clusters <= people - 1:
            return None
        if within <= 1e-12 * max(total, 1.0):
            return 1.0 if zero_dispersion == 'one' else np.inf
        return ((total - within) / (clusters - 1)) / (within / (people - clusters))

    results = []
    clusters = leaves
    first = score(clusters)
    if first is not None:
        results.append((0.0, clusters, first))
    for step, (left, right, height, _) in enumerate(tree):
        left, right = int(left), int(right)
        a, b = members.pop(left), members.pop(right)
        inside_before = inside[left] / (2 * size[left]) + inside[right] / (2 * size[right])
        cross = float(weights[a] @ squared[np.ix_(a, b)] @ weights[b])
        merged = leaves + step
        members[merged] = np.concatenate([a, b])
        size[merged] = size.pop(left) + size.pop(right)
        inside[merged] = inside.pop(left) + inside.pop(right) + 2 * cross
        within += (inside[merged] / (2 * size[merged]) - inside_before)
        clusters -= 1
        last_at_height = step + 1 == len(tree) or tree[step + 1][2] > height
        if last_at_height:
            value = score(clusters)
            if value is not None:
                results.append((float(height), clusters, value))
    return results


@dataclass
class Clustering:
    """Clusters of people by their sequences (one stage of the model).

    ``sequences`` are the distinct sequences (leaves), ``counts`` how many people performed each,
    ``leaf_cluster`` the cluster of each leaf, ``person_leaf`` the leaf of each person, and
    ``candidates`` the (threshold, clusters, score) of every cut considered. Clusters are numbered
    by decreasing size; a cluster is dominant when at least two people are in it.
    """

    sequences: list
    counts: np.ndarray
    leaf_cluster: np.ndarray
    person_leaf: np.ndarray
    threshold: float
    score: float
    tree: np.ndarray
    candidates: list

    @property
    def person_cluster(self):
        """The cluster of each person."""
        return self.leaf_cluster[self.person_leaf]

    def cluster_sizes(self):
        """Number of people in each cluster, indexed by cluster id."""
        return np.bincount(self.leaf_cluster, weights=self.counts).astype(int)

    def dominant(self):
        """Ids of the dominant clusters (at least two people)."""
        return [c for c, n in enumerate(self.cluster_sizes()) if n >= 2]


def _renumber_by_size(leaf_cluster, counts):
    sizes = np.bincount(leaf_cluster, weights=counts)
    order = sorted(range(len(sizes)), key=lambda c: (-sizes[c], c))
    rank = np.empty(len(sizes), dtype=int)
    rank[order] = np.arange(len(sizes))
    return rank[leaf_cluster]


def cluster_sequences(sequences, method='average', zero_dispersion='one'):
    """Cluster people by their sequences at the dendrogram cut of the best variance ratio.

    Parameters
    ----------
    sequences : sequence of sequences
        One sequence per person (event labels, step sets or primary actions); the items must
        be hashable and comparable for equality.
    method : str, optional
        The linkage of ``scipy.cluster.hierarchy.linkage``, one of ``LINKAGES``. Default
        ``'average'``.
    zero_dispersion : str, optional
        The variance ratio of a partition without within-cluster dispersion: ``'one'`` (1.0,
        scikit-learn's convention; the default) or ``'inf'``.

    Returns
    -------
    Clustering
        The distinct sequences (leaves) with their counts, the cluster of each leaf and person
        (clusters numbered by decreasing size), the chosen threshold and score, the linkage
        matrix and the (threshold, clusters, score) of every cut considered.

    Raises
    ------
    ValueError
        If ``method`` or ``zero_dispersion`` is not one of the allowed values.

    See Also
    --------
    cut_scores : the variance ratio of every cut.
    distance.condensed_distances : the modified Levenshtein distances.

    Notes
    -----
    The hierarchical clustering of paper Sec. III-B (used for both stages, Sec. III-B and
    III-C): distances are the modified Levenshtein distance (insert, delete, adjacent shift),
    and the dendrogram is cut at the threshold that maximises the Calinski-Harabasz variance
    ratio, among threshold 0 and every merge height with 2 <= k <= n - 1 clusters (ties to the
    lower threshold). People who performed the same sequence are one leaf weighted by their
    number. When no cut has a defined ratio (fewer than three people, or all alike), every
    distinct sequence is its own cluster, threshold 0, score NaN.
    """
    if method not in LINKAGES:
        raise ValueError(f'unknown linkage {method!r} (use one of {LINKAGES})')
    _check_zero_dispersion(zero_dispersion)
    index = {}
    person_leaf = np.array([index.setdefault(tuple(s), len(index)) for s in sequences], dtype=int)
    leaves = list(index)
    counts = np.bincount(person_leaf, minlength=len(leaves))
    if len(leaves) < 2:
        return Clustering(leaves, counts, np.zeros(len(leaves), dtype=int), person_leaf,
                          0.0, float('nan'), np.zeros((0, 4)), [])
    condensed = condensed_distances(leaves)
    tree = linkage(condensed, method=method)
    candidates = cut_scores(tree, squareform(condensed), counts, zero_dispersion)
    if candidates:
        threshold, _, score = max(candidates, key=lambda c: c[2])
    else:
        threshold, score = 0.0, float('nan')
    leaf_cluster = fcluster(tree, t=threshold, criterion='distance') - 1
    leaf_cluster = _renumber_by_size(leaf_cluster, counts)
    return Clustering(leaves, counts, leaf_cluster, person_leaf, float(threshold),
                      float(score), tree, candidates)
