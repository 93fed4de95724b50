"""Hierarchical clustering with the Calinski-Harabasz threshold (Sec. III-B)."""
import numpy as np
import pytest
from scipy.cluster.hierarchy import fcluster, linkage
from scipy.spatial.distance import pdist, squareform
from sklearn.metrics import calinski_harabasz_score

from assembly_assist.method.clustering import ZERO_DISPERSION, cluster_sequences, cut_scores


def sklearn_scores(points, counts, tree):
    """scikit-learn's score of every cut that cut_scores reports, points repeated by counts."""
    expanded = np.repeat(points, counts, axis=0)
    scores = []
    for threshold in [0.0, *sorted(set(tree[:, 2]))]:
        labels = fcluster(tree, threshold, 'distance')
        clusters = len(np.unique(labels))
        if 2 <= clusters <= counts.sum() - 1:
            score = calinski_harabasz_score(expanded, np.repeat(labels, counts))
            scores.append((float(threshold), clusters, score))
    return scores


@pytest.mark.parametrize('seed', [0, 1, 2])
@pytest.mark.parametrize('method', ['single', 'complete', 'average', 'weighted'])
def test_cut_scores_equal_sklearn_on_euclidean_data(seed, method):
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(40, 3))
    points[:15] += 5
    counts = np.ones(len(points), dtype=int)
    tree = linkage(pdist(points), method)
    scores = cut_scores(tree, squareform(pdist(points)), counts)
    expected = sklearn_scores(points, counts, tree)
    assert len(scores) > 10
    assert [(t, k) for t, k, _ in scores] == [(t, k) for t, k, _ in expected]
    assert [s for _, _, s in scores] == pytest.approx([s for _, _, s in expected], rel=1e-9)


@pytest.mark.parametrize('seed', [3, 4])
def test_weights_equal_repeated_points(seed):
    rng = np.random.default_rng(seed)
    points = rng.integers(-20, 20, size=(12, 2)).astype(float)   # exact means: W = 0 at t = 0
    counts = rng.integers(1, 5, size=len(points))
    tree = linkage(pdist(points), 'average')
    scores = cut_scores(tree, squareform(pdist(points)), counts)
    expected = sklearn_scores(points, counts, tree)
    assert [(t, k) for t, k, _ in scores] == [(t, k) for t, k, _ in expected]
    assert [s for _, _, s in scores] == pytest.approx([s for _, _, s in expected], rel=1e-9)
    assert scores[0][:2] == (0.0, len(points)) and scores[0][2] == 1.0


def test_zero_dispersion_convention():
    points = np.array([[0.0], [5.0]])                  # two people at each point
    counts = np.array([2, 2])
    tree = linkage(pdist(points), 'average')
    square = squareform(pdist(points))
    sklearn = calinski_harabasz_score(np.repeat(points, counts, axis=0), [0, 0, 1, 1])
    assert cut_scores(tree, square, counts) == [(0.0, 2, sklearn)] == [(0.0, 2, 1.0)]
    assert cut_scores(tree, square, counts, 'inf') == [(0.0, 2, np.inf)]


def test_undefined_cuts_are_skipped():
    points = np.array([[0.0], [1.0], [3.0], [7.0]])    # one person each: k = 4 and k = 1 undefined
    tree = linkage(pdist(points), 'single')
    scores = cut_scores(tree, squareform(pdist(points)), np.ones(4))
    assert [k for _, k, _ in scores] == [3, 2]


@pytest.mark.parametrize('value', ['zero', 'INF', None, 1.0])
def test_unknown_zero_dispersion_is_an_error(value):
    points = np.array([[0.0], [1.0], [3.0]])
    tree = linkage(pdist(points), 'single')
    with pytest.raises(ValueError, match='zero_dispersion'):
        cut_scores(tree, squareform(pdist(points)), np.ones(3), value)
    with pytest.raises(ValueError, match='zero_dispersion'):
        cluster_sequences([('a', 'b'), ('b', 'a'), ('c',)], zero_dispersion=value)
    with pytest.raises(ValueError, match='zero_dispersion'):
        cluster_sequences([('a',)], zero_dispersion=value)   # even when no cut is scored
    assert value not in ZERO_DISPERSION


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
