"""The bookcase reconstruction, its generator, and leave-one-user-out evaluation."""
from collections import Counter
from pathlib import Path

import pytest

from assembly_assist.io.demonstrations import load_demonstrations
from assembly_assist.io.task_file import load_task
from assembly_assist.method.bookcase import DOMINANT_ORDERS, generate_users
from assembly_assist.method.demonstration import check_demonstration
from assembly_assist.method.evaluation import evaluate
from assembly_assist.method.model import person_of, train

ROOT = Path(__file__).resolve().parents[2]
BOOKCASE = load_task(ROOT / 'config/tasks/bookcase.yaml')
EVENT = {'C': ('connector',), 'F': ('long_board', 'short_board'), 'S': ('shelf',)}
# The README's leave-one-user-out means on the 18 bundled users (100 trials of the tie-breaks).
README_BOOKCASE = {'two-stage': 0.874, 'event': 0.805, 'one-stage': 0.632}


def bundled_users():
    return load_demonstrations([ROOT / 'data/bookcase/bookcase_users.csv'], BOOKCASE)


def clusters_by_order(demos, model):
    """Drawn order (meta['order']) -> the high-level clusters of the people drawn with it."""
    clusters = {}
    for demo, cluster in zip(demos, model.high.person_cluster):
        clusters.setdefault(demo.meta['order'], set()).add(int(cluster))
    return clusters


def test_generated_people_do_every_connection_once_with_declared_parts():
    for demo in generate_users(200, seed=5):
        check_demonstration(demo, BOOKCASE)
        person = person_of(demo.tokens, BOOKCASE, 'part')
        assert sorted(person.primaries) == sorted(BOOKCASE.primary_actions)
        fetched = Counter(BOOKCASE.part_of(t) for t in demo.tokens if not BOOKCASE.is_primary(t))
        assert fetched == {'long_board': 2, 'short_board': 2, 'connector': 8, 'shelf': 5}


def test_generator_is_seeded_and_draws_the_dominant_event_orders():
    assert [d.tokens for d in generate_users(30, seed=3)] == \
           [d.tokens for d in generate_users(30, seed=3)]
    demos = generate_users(300, seed=4)
    orders = Counter(person_of(d.tokens, BOOKCASE, 'part').labels for d in demos)
    dominant = {tuple(EVENT[e] for e in order) for order in DOMINANT_ORDERS}
    share = sum(n for labels, n in orders.items() if labels in dominant) / len(demos)
    assert 0.75 < share < 0.95
    styles = Counter(d.meta['shelves'] for d in demos)
    assert set(styles) == {'both-sides', 'one-side-first'}


def test_bundled_users_are_the_generator_output():
    bundled = bundled_users()
    assert [d.tokens for d in bundled] == [d.tokens for d in generate_users(18, seed=0)]
    assert [d.meta['order'] for d in bundled] == \
           [d.meta['order'] for d in generate_users(18, seed=0)]


def test_high_level_clusters_of_the_bundled_users_follow_the_drawn_orders():
    """What the high level finds on the 18 bundled users, by the order each was drawn with.

    Drawn: F S C x7, C F S x4, F C S x3 (dominant); C S1 F S2 x2, S C F x1, S F C x1 (outliers).
    Found (threshold 1.0, variance ratio 40.8): {F S C, F C S} (10 people), {C F S, C S1 F S2}
    (6), {S C F, S F C} (2). People of one dominant order always share a cluster, and C F S is
    apart from the orders that start with the frame; but F S C and F C S are one shift apart
    under the modified Levenshtein distance, and merge at height 1 together with the other
    one-edit pairs, so the best cut keeps them in one cluster.
    """
    demos = bundled_users()
    model = train(BOOKCASE, demos)
    clusters = clusters_by_order(demos, model)
    dominant = [' '.join(order) for order in DOMINANT_ORDERS]
    assert {order: len(clusters[order]) for order in dominant} == dict.fromkeys(dominant, 1)
    (fsc,), (cfs,), (fcs,) = clusters['F S C'], clusters['C F S'], clusters['F C S']
    assert cfs != fsc and cfs != fcs
    assert fcs == fsc  # one shift apart: not told apart at this cut (see the docstring)
    assert model.high.cluster_sizes().tolist() == [10, 6, 2]
    assert model.high.threshold == 1.0 and model.high.dominant() == [0, 1, 2]
    assert clusters == {'F S C': {0}, 'F C S': {0}, 'C F S': {1}, 'C S1 F S2': {1},
                        'S C F': {2}, 'S F C': {2}}


def test_two_stage_model_finds_the_dominant_orders():
    """60 generated people, as on the bundled users: clusters of 32 (F C S x20, F S C x11, one
    outlier), 23 (C F S x22, one outlier) and 5 (outliers that start with the shelves).
    """
    demos = generate_users(60, seed=6)
    model = train(BOOKCASE, demos)
    clusters = clusters_by_order(demos, model)
    assert all(len(clusters[' '.join(order)]) == 1 for order in DOMINANT_ORDERS)
    assert clusters['C F S'] != clusters['F S C'] == clusters['F C S']
    assert model.high.cluster_sizes().tolist() == [32, 23, 5]
    assert (('shelf',), 0) in model.low


def test_leave_one_user_out_report(tmp_path):
    demos = generate_users(12, seed=8)
    methods = ['two-stage', 'event', 'most-frequent']
    report = evaluate(BOOKCASE, demos, methods, trials=3, progress=False)
    assert report['n_users'] == 12 and report['trials'] == 3
    for method in methods:
        result = report['methods'][method]
        assert len(result['per_user']) == 12 and len(result['per_timestep']) == 32
        assert 0 <= result['mean'] <= 1 and result['se'] >= 0
    assert set(report['tests']) == {'two-stage vs event', 'two-stage vs most-frequent',
                                    'event vs most-frequent'}
    assert report['methods']['two-stage']['mean'] > report['methods']['most-frequent']['mean']


def test_leave_one_user_out_on_the_bundled_users_keeps_the_papers_order():
    """5 trials give 0.8740 / 0.8035 / 0.6340 (100 trials: the README's 0.874 / 0.805 / 0.632)."""
    report = evaluate(BOOKCASE, bundled_users(), list(README_BOOKCASE), trials=5,
                      progress=False)
    means = {m: report['methods'][m]['mean'] for m in README_BOOKCASE}
    assert means['two-stage'] > means['event'] > means['one-stage']
    assert means == pytest.approx(README_BOOKCASE, abs=0.005)
    assert report['tests']['two-stage vs event']['p'] < 0.01
    assert report['tests']['event vs one-stage']['p'] < 0.01


def test_bundled_users_two_stage_accuracy_falls_with_the_horizon():
    """100 trials, over time steps 5 to 32: 0.903, 0.879, 0.865, 0.863, 0.798 for k = 1..5."""
    horizon = 4
    report = evaluate(BOOKCASE, bundled_users(), ['two-stage', 'most-frequent'], trials=3,
                      progress=False, horizon=horizon)

    def common(method, k):
        curve = report['methods'][method]['horizon'][str(k)]['per_timestep'][horizon - 1:]
        return sum(curve) / len(curve)

    two_stage = [common('two-stage', k) for k in range(1, horizon + 1)]
    assert two_stage[-1] < two_stage[0]
    assert all(a <= two_stage[0] + 1e-9 for a in two_stage)
    assert all(a > common('most-frequent', 1) for a in two_stage)
