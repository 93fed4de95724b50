"""Hierarchical clustering with the Calinski-Harabasz threshold (Sec. III-B)."""
import numpy as np
import pytest
from scipy.cluster.hierarchy import fcluster, linkage
from scipy.spatial.distance import pdist, squareform
from sklearn.metrics import calinski_harabasz_score

from assembly_assist.method.clustering import cluster_sequences, cut_scores, variance_ratio


@pytest.mark.parametrize('seed', [0, 1, 2])
@pytest.mark.parametrize('method', ['single', 'complete', 'average'])
def test_variance_ratio_from_distances_equals_sklearn_on_euclidean_data(seed, method):
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(40, 3))
    points[:15] += 5
    square = squareform(pdist(points))
    tree = linkage(pdist(points), method)
    scores = cut_scores(tree, square, np.ones(len(points)))
    assert len(scores) > 10
    for threshold, clusters, score in scores:
        labels = fcluster(tree, threshold, 'distance')
        assert len(np.unique(labels)) == clusters
        expected = calinski_harabasz_score(points, labels)
        assert score == pytest.approx(expected, rel=1e-9)
        assert variance_ratio(square, np.ones(len(points)), labels) == pytest.approx(expected)


def test_weights_equal_repeated_points():
    rng = np.random.default_rng(3)
    points = rng.normal(size=(8, 2))
    counts = np.array([1, 3, 1, 2, 1, 1, 4, 1])
    labels = np.array([0, 0, 1, 1, 1, 2, 2, 2])
    expanded = np.repeat(points, counts, axis=0)
    expected = calinski_harabasz_score(expanded, np.repeat(labels, counts))
    assert variance_ratio(squareform(pdist(points)), counts, labels) == pytest.approx(expected)


def test_zero_dispersion_convention():
    square = squareform(pdist(np.array([[0.0], [0.0], [5.0], [5.0]])))
    assert variance_ratio(square, np.ones(4), [0, 0, 1, 1]) == 1.0
    assert variance_ratio(square, np.ones(4), [0, 0, 1, 1], 'inf') == np.inf
    with pytest.raises(ValueError, match='2 <= k <= n - 1'):
        variance_ratio(square, np.ones(4), [0, 0, 0, 0])


def test_identical_sequences_share_a_cluster_and_outliers_stay_alone():
    people = ([('a', 'b', 'c')] * 4 + [('a', 'c', 'b')] * 3
              + [('c', 'b', 'a', 'd', 'e')] * 3 + [('e', 'e', 'e', 'e', 'e', 'e')])
    clusters = cluster_sequences(people)
    assert len(clusters.sequences) == 4                # identical sequences are one leaf
    assert clusters.counts.tolist() == [4, 3, 3, 1]
    labels = clusters.person_cluster
    assert labels[0] == labels[4] != labels[7]         # abc and acb (one shift apart) together
    assert clusters.cluster_sizes().tolist() == [7, 3, 1]
    assert clusters.dominant() == [0, 1]               # the singleton is an outlier
    assert clusters.threshold > 0
    best = max(clusters.candidates, key=lambda c: c[2])
    assert clusters.threshold == best[0]


def test_zero_dispersion_inf_makes_threshold_zero_win():
    people = [('a', 'b')] * 3 + [('b', 'a')] * 3 + [('c',)]
    assert cluster_sequences(people, zero_dispersion='inf').threshold == 0.0
    assert cluster_sequences(people, zero_dispersion='one').threshold > 0.0


def test_degenerate_inputs():
    alike = cluster_sequences([('a',)] * 3)
    assert alike.person_cluster.tolist() == [0, 0, 0] and alike.dominant() == [0]
    two = cluster_sequences([('a',), ('b', 'c')])
    assert sorted(two.person_cluster.tolist()) == [0, 1] and two.dominant() == []
    with pytest.raises(ValueError, match='linkage'):
        cluster_sequences([('a',)], method='ward')
