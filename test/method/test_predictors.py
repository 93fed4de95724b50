"""Two-stage training and the predictors of every method (Sec. III, both phases)."""

import random
from collections import Counter

import pytest

from assembly_assist.interfaces import STEPS_SEPARATOR, parse_steps
from assembly_assist.io.demonstrations import load_demonstrations
from assembly_assist.io.model_file import load_model, save_model
from assembly_assist.io.task_file import load_task
from assembly_assist.method.demonstration import Demonstration
from assembly_assist.method.index import (
    END,
    NO_CLUSTER,
    Boundary,
    InferenceIndex,
    build_index,
    build_one_stage_index,
)
from assembly_assist.method.model import train
from assembly_assist.method.predictors import (
    METHODS,
    NEAREST_CACHE_SIZE,
    ComingEvent,
    EventPredictor,
    EventRollout,
    MarkovPredictor,
    MembersRollout,
    MostFrequentPredictor,
    NearestCache,
    OneStagePredictor,
    Predictor,
    Rolled,
    TwoStagePredictor,
    coming_event,
    event_start,
    events_only_step,
    format_steps,
    high_level_posterior,
    history_events,
    low_level_posterior,
    make_predictor,
    most_frequent_at,
    next_step_set,
)
from assembly_assist.method.session import OnlineSession
from assembly_assist.method.steps import Event, split_steps

from helpers import ROOT, TOY, predict_after, toy_model

A, B, C = ('a',), ('b',), ('c',)
ABC, CBA = (A, B, C), (C, B, A)          # the toy's two event sequences: X1 and X3, Y


def history(text):
    """The StepSequence of the toy task's tokens ``text`` (a history of t primary actions)."""
    return split_steps(text.split(), TOY)


def predict(model, text, method='two-stage', seed=0):
    """A fresh predictor's prediction after ``text`` with ``random.Random(seed)``."""
    return make_predictor(model, method).predict(history(text), random.Random(seed))


@pytest.fixture(scope='module')
def toy():
    return toy_model()


@pytest.fixture(scope='module')
def clusters(toy):
    """The high-level cluster ids of X (X1, X1, X3: events a, b, c) and of Y (events c, b, a)."""
    return int(toy.high.person_cluster[0]), int(toy.high.person_cluster[3])


# Training (Offline Training Phase).


def test_high_and_low_level_clusters():
    model = toy_model()
    assert model.high.cluster_sizes().tolist() == [3, 3]
    x, y = model.high.person_cluster[0], model.high.person_cluster[3]
    assert x != y
    indices, low = model.low[(('b',), 0)]
    assert indices == [0, 1, 2, 3, 4, 5]
    assert low.cluster_sizes().tolist() == [5, 1] and low.dominant() == [0]


def test_options_are_validated():
    with pytest.raises(ValueError, match='abstraction'):
        toy_model(abstraction='colour')
    with pytest.raises(ValueError, match='unknown model options'):
        toy_model(smoothing=1)
    assert toy_model(abstraction='action', linkage='single').options['linkage'] == 'single'


@pytest.mark.parametrize('option', ['abstraction', 'events_from', 'linkage', 'zero_dispersion',
                                    'low_level_context'])
def test_every_option_value_is_validated(option):
    with pytest.raises(ValueError, match=f"option {option}='nonsense': use one of"):
        toy_model(**{option: 'nonsense'})


# The inference index.


def test_index_counts_identical_people_once_with_their_number(toy, clusters):
    x, y = clusters
    index = build_index(toy)
    assert isinstance(index, InferenceIndex) and index.model is toy and index.total_steps == 6
    # t = 2, events so far (a): X1 (twice) and X3 are at the first step set of event b.
    assert index.high.prefix[(2, (A,))] == {x: {ABC: Counter({Boundary(coming=1, start=2): 3})}}
    assert index.high.prefix[(0, ())] == {x: {ABC: Counter({Boundary(0, 0): 3})},
                                          y: {CBA: Counter({Boundary(0, 0): 3})}}
    assert set(index.high.by_time[1]) == {(A,), (C,)}
    assert index.high.event_steps[(x, ABC, (B, 0), 1)] == Counter({(): 2, B: 1})
    # Event b's dominant low-level cluster (X1, X1, Y, Y, Y: one fetch of b) ends after 2 steps.
    assert index.low.prefix[((B, 0), 1, (B,))] == {0: Counter({(): 5})}
    assert index.low.prefix[((B, 0), 2, (B, ()))] == {0: Counter({END: 5})}
    assert index.low.has_dominant == {(A, 0): True, (B, 0): True, (C, 0): True}
    assert index.time_counts[3] == Counter({(): 5, B: 1})
    assert index.transitions[B] == Counter({(): 5, B: 1, C: 1})


def test_one_stage_index_without_a_dominant_cluster_counts_everyone(toy):
    one_stage = build_one_stage_index(toy)          # every toy person connects p1 ... p6
    assert one_stage.clustering.cluster_sizes().tolist() == [6]
    assert one_stage.prefix[(2, ('p1', 'p2'))] == {0: Counter({B: 6})}
    no_dominant = train(TOY, [d for d in toy.demos][2:4])       # X3 and Y: one person each
    assert no_dominant.high.dominant() == []
    index = build_index(no_dominant)
    assert set(index.high.prefix[(0, ())]) == {NO_CLUSTER}
    assert predict(no_dominant, 'fa p1 p2').high_cluster is None


# The steps of the Online Execution Phase, one by one.


def test_step_1_history_events():
    found = history_events(history('fa p1 p2 fb p3 fb p4'), TOY, 'steps')
    assert found == [Event(A, 0, 2), Event(B, 2, 4)]
    assert history_events(history(''), TOY, 'steps') == []
    with pytest.raises(ValueError, match='needs'):
        history_events(history('fa p1'), TOY, 'needs')     # the toy task declares no needs


def test_step_2_high_level_posterior_counts_matching_members(toy, clusters):
    x, y = clusters
    high = build_index(toy).high
    votes = high_level_posterior(high, 1, (C,), NearestCache())
    assert votes.counts == {y: 3} and votes.explained
    assert votes.posterior() == {y: 1.0}
    assert votes.members == {y: [{CBA: Counter({Boundary(0, 0): 3})}]}
    both = high_level_posterior(high, 0, (), NearestCache())
    assert both.counts == {x: 3, y: 3} and both.posterior() == {x: 0.5, y: 0.5}
    assert {both.most_likely(random.Random(seed)) for seed in range(10)} == {x, y}


def test_step_2_nearest_clusters_vote_when_no_member_matches(toy, clusters):
    x, y = clusters
    high = build_index(toy).high
    cache = NearestCache()
    votes = high_level_posterior(high, 1, (B,), cache)    # nobody starts with b
    assert not votes.explained
    assert votes.counts == {x: 3, y: 3}                    # (b) is as far from (a) as from (c)
    assert len(cache) == 1
    assert high_level_posterior(high, 1, (B,), cache).members == votes.members
    assert len(cache) == 1                                 # answered from the cache
    assert high_level_posterior(high, 9, (B,), NearestCache()).counts == {}   # nobody got there


def test_step_3_coming_event(toy, clusters):
    x, y = clusters
    high = build_index(toy).high
    votes = high_level_posterior(high, 2, (A,), NearestCache())
    coming = coming_event(votes, x, random.Random(0))
    assert coming == ComingEvent.of(ABC, 1, 2)                # s_3 opens event b, X's second
    assert coming.key == (B, 0)
    later = coming_event(high_level_posterior(high, 3, (C, B), NearestCache()), y,
                         random.Random(0))
    assert (later.sequence, later.index, later.start, later.key) == (CBA, 1, 2, (B, 0))


def test_step_4_event_start_assumed_and_literal():
    coming = ComingEvent.of(ABC, 1, 2)                        # the members' event b started at 2
    own_b = [Event(A, 0, 2), Event(B, 2, 3)]
    own_a = [Event(A, 0, 3)]                               # the person is still in event a
    assert event_start(coming, own_a, 3, 'assumed') == 2
    assert event_start(coming, own_a, 3, 'literal') == 3   # nothing within b yet
    assert event_start(coming, own_b, 3, 'literal') == 2
    assert event_start(coming, [Event(A, 0, 1), Event(B, 1, 3)], 3, 'literal') == 1
    assert event_start(coming, [], 0, 'literal') == 0
    assert event_start(ComingEvent.of(ABC, 1, 2), own_a, 1, 'assumed') == 1   # never after t
    with pytest.raises(ValueError, match='low_level_context'):
        event_start(coming, own_b, 3, 'own')


def test_step_4_low_level_posterior(toy):
    low = build_index(toy).low
    votes = low_level_posterior(low, (B, 0), (B,), NearestCache())
    assert votes.explained and votes.counts == {0: 5} and votes.posterior() == {0: 1.0}
    assert votes.next_steps == {0: Counter({(): 5})}
    # Fetching b twice is the non-dominant style (X3 alone): the nearest dominant members vote.
    twice = low_level_posterior(low, (B, 0), (B, B), NearestCache())
    assert not twice.explained and twice.counts == {0: 5}
    assert twice.next_steps == {0: Counter({END: 5})}
    assert low_level_posterior(low, (B, 1), (), NearestCache()).counts == {}   # no such event


def test_step_5_next_step_set(toy):
    low = build_index(toy).low
    votes = low_level_posterior(low, (A, 0), (), NearestCache())
    assert next_step_set(votes, 0, random.Random(0)) == (A, 1.0)
    over = low_level_posterior(low, (A, 0), (A, ()), NearestCache())
    assert next_step_set(over, 0, random.Random(0)) == (END, 1.0)


def test_fallback_events_only_step(toy, clusters):
    x, _ = clusters
    high = build_index(toy).high
    rng = random.Random(0)
    assert events_only_step(high, x, ComingEvent.of(ABC, 1, 2), 1, rng) == ((), 2 / 3, 1)
    assert events_only_step(high, x, ComingEvent.of(ABC, 1, 2), 2, rng) == (C, 1.0, 2)  # next
    assert events_only_step(high, x, ComingEvent.of(ABC, 2, 4), 2, rng) is None      # all over


def test_fallback_most_frequent_at(toy):
    index = build_index(toy)
    assert most_frequent_at(index, 2, random.Random(0)) == (B, 1.0)
    assert most_frequent_at(index, 3, random.Random(0)) == ((), 5 / 6)
    assert {most_frequent_at(index, 0, random.Random(s)) for s in range(10)} == {(A, .5), (C, .5)}
    assert most_frequent_at(index, 6, random.Random(0)) == ((), 0.0)   # NOOP: nobody got there


def test_nearest_cache_is_bounded():
    assert NearestCache().size == NEAREST_CACHE_SIZE == 100_000
    cache = NearestCache(size=3)
    candidates = {(A,): 'a', (C,): 'c', (A, C, A): 'aca'}
    assert cache('t', (B,), candidates) == ['a', 'c']   # all at the smallest distance, in order
    assert cache('t', (A, A, C, A), candidates) == ['aca']
    assert cache('t', (B,), {}) == ['a', 'c']           # the same name means the same candidates
    assert cache('other', (B,), {}) == []
    assert len(cache) == 3
    cache('t', (C, C), candidates)                      # full: forget everything, then count
    assert len(cache) == 1
    for query in [(B, B), (A, A), (B, C), (C, B), (A, B)]:
        cache('t', query, candidates)
        assert len(cache) <= 3


# The methods.


def test_make_predictor_gives_each_method_its_object(toy):
    classes = [TwoStagePredictor, EventPredictor, OneStagePredictor, MostFrequentPredictor,
               MarkovPredictor]
    assert METHODS == ('two-stage', 'event', 'one-stage', 'most-frequent', 'markov')
    assert make_predictor(toy).method == 'two-stage'
    for method, cls in zip(METHODS, classes):
        predictor = make_predictor(toy, method)
        assert type(predictor) is cls and isinstance(predictor, Predictor)
        assert predictor.method == method
    with pytest.raises(ValueError, match="unknown method 'bayes'.*two-stage.*markov"):
        make_predictor(toy, 'bayes')
    with pytest.raises(TypeError):
        Predictor(toy)


def test_predictors_of_one_model_share_its_index(toy):
    index = build_index(toy)
    predictors = [make_predictor(toy, method, index) for method in METHODS]
    assert all(p.index is index for p in predictors)
    assert len({id(p.nearest_cache) for p in predictors}) == len(METHODS)   # caches their own
    assert make_predictor(toy).index is not index                            # built when omitted
    with pytest.raises(ValueError, match='another model'):
        make_predictor(toy_model(), 'event', index)


@pytest.mark.parametrize('method', METHODS)
def test_complete_task_predicts_nothing(toy, method):
    prediction = predict(toy, 'fa p1 p2 fb p3 p4 fc p5 p6', method)
    assert (prediction.step, prediction.time_step, prediction.confidence) == (None, 6, 1.0)
    assert prediction.method == method and prediction.text() == ''


def test_two_stage_predictor(toy, clusters):
    x, y = clusters
    predictor = TwoStagePredictor(toy)
    prediction = predictor.predict(history('fa p1 p2 fb p3'), random.Random(0))
    assert (prediction.step, prediction.high_cluster, prediction.low_cluster) == ((), x, 0)
    assert prediction.event == (B, 0) and prediction.explained
    assert prediction.posterior == {str(x): 1.0} and prediction.low_posterior == {'0': 1.0}
    assert prediction.confidence == 1.0 and prediction.text() == 'NOOP'
    assert predictor.predict(history('fc p1 p2'), random.Random(0)).step == B
    over = predictor.predict(history('fa p1 p2 fb p3 p4'), random.Random(0))
    assert (over.step, over.event, over.low_cluster, over.confidence) == (C, (C, 0), 0, 1.0)
    # No b at t = 3: X is nearest ((a) is one insertion from (a, b)) and the person is assumed
    # at the second step set of its event b; no member of b's low-level clusters did NOOP
    # there, so the nearest, who fetched b, vote: NOOP next.
    late = predictor.predict(history('fa p1 p2 p3'), random.Random(0))
    assert (late.step, late.high_cluster, late.event, late.low_cluster) == ((), x, (B, 0), 0)
    assert not late.explained


def test_two_stage_falls_back_to_events_only_when_the_low_level_members_are_done(clusters):
    x, _ = clusters
    model = toy_model(low_level_context='literal')
    # Read literally, the person's own event b started at t = 1 and has two step sets (b, NOOP),
    # after which every member of b's low-level cluster had finished it: the events-only
    # prediction gives the first step set of X's next event, c.
    prediction = predict(model, 'fa p1 fb p2 p3')
    assert (prediction.step, prediction.high_cluster, prediction.event) == (C, x, (B, 0))
    assert prediction.low_cluster is None and prediction.low_posterior == {}
    assert prediction.explained and prediction.confidence == 1.0
    # Assumed context: the members' event b started at t = 2, one step set ago: NOOP next.
    assumed = predict(toy_model(), 'fa p1 fb p2 p3')
    assert (assumed.step, assumed.event, assumed.low_cluster) == ((), (B, 0), 0)


def test_event_predictor(toy, clusters):
    x, _ = clusters
    predictor = EventPredictor(toy)
    prediction = predictor.predict(history('fa p1 p2 fb p3'), random.Random(0))
    assert (prediction.step, prediction.high_cluster, prediction.low_cluster) == ((), x, None)
    assert prediction.event == (B, 0) and prediction.confidence == pytest.approx(2 / 3)
    assert prediction.low_posterior == {}


def test_one_stage_predictor(toy):
    predictor = OneStagePredictor(toy)
    assert predictor.one_stage.clustering.cluster_sizes().tolist() == [6]
    prediction = predictor.predict(history('fc p1 p2'), random.Random(0))
    assert (prediction.step, prediction.high_cluster, prediction.event) == (B, 0, None)
    late = predictor.predict(history('fa p1 p2 fb p3'), random.Random(0))
    assert late.step == () and late.confidence == pytest.approx(5 / 6)
    swapped = predictor.predict(history('fa p2 p1'), random.Random(0))    # nobody did p2 first
    assert not swapped.explained and swapped.step == B


def test_most_frequent_predictor(toy):
    predictor = MostFrequentPredictor(toy)
    prediction = predictor.predict(history('fa p1 p2'), random.Random(0))
    assert (prediction.step, prediction.confidence, prediction.high_cluster) == (B, 1.0, None)
    assert predictor.predict(history('fa p1 p2 fb p3'), random.Random(0)).confidence == 5 / 6


def test_markov_predictor(toy):
    predictor = MarkovPredictor(toy)
    after_a = predictor.predict(history('fa p1'), random.Random(0))
    assert (after_a.step, after_a.confidence) == ((), 1.0)       # a is always followed by NOOP
    after_b = predictor.predict(history('fa p1 p2 fb p3 fb p4'), random.Random(0))
    assert (after_b.step, after_b.confidence) == ((), 5 / 7)
    first = {predictor.predict(history(''), random.Random(s)).step for s in range(10)}
    assert first == {A, C}                                        # t = 0: the most frequent


# Ties and the nearest clusters, through every method and the session.


def test_history_no_cluster_explains_falls_back_to_the_nearest_clusters(toy, clusters):
    x, y = clusters
    # Nobody starts with b: (b) is as far from (a) as from (c), so X and Y tie, the seeded
    # generator picks one and the person is assumed to be in that cluster's first event.
    for seed, cluster, event in [(1, x, (A, 0)), (0, y, (C, 0))]:
        prediction = predict(toy, 'fb p1', seed=seed)
        assert not prediction.explained
        assert prediction.posterior == {'0': 0.5, '1': 0.5}
        assert (prediction.high_cluster, prediction.event, prediction.low_cluster) == (
            cluster, event, 0)
        assert prediction.step == () and prediction.confidence == 0.5
    # Read literally, the person has performed nothing within a (or c) yet: fetch its part.
    literal = toy_model(low_level_context='literal')
    assert predict(literal, 'fb p1', seed=1).step == A
    assert predict(literal, 'fb p1', seed=0).step == C


def test_same_seed_same_predictions(toy):
    texts = ['', 'fb p1', 'fb p1 fc p2', 'fa p2 p1', 'fc p1 p2 fa p3']
    for method in METHODS:
        predictor = make_predictor(toy, method)
        runs = []
        for _ in range(2):
            rng = random.Random(11)
            runs.append([predictor.predict(history(text), rng) for text in texts * 3])
        assert runs[0] == runs[1]


def test_bayesian_counting_picks_the_cluster_whose_members_match():
    model = toy_model()
    y = int(model.high.person_cluster[3])
    prediction = predict_after(model, 'fc p1')
    assert prediction.high_cluster == y
    assert prediction.posterior == {str(y): 1.0}
    assert prediction.explained
    assert prediction.step == ()                     # Y's members fetch nothing before p2
    assert predict_after(model, 'fc p1 p2').step == ('b',)
    assert predict_after(model, 'fc p1 p2 fb p3 p4').step == ('a',)


def test_low_level_cluster_of_the_coming_event():
    model = toy_model()
    prediction = predict_after(model, 'fa p1 p2 fb p3')
    assert prediction.event == (('b',), 0)
    assert prediction.low_cluster == 0
    assert prediction.step == ()                     # the dominant style: one fetch of b
    assert prediction.text() == 'NOOP'


def test_ties_are_broken_by_the_seeded_generator():
    model = toy_model()
    firsts = {OnlineSession(model, seed=seed).prediction.step for seed in range(20)}
    assert firsts == {('a',), ('c',)}                # 3 people start with a, 3 with c
    again = [OnlineSession(model, seed=7).prediction.step for _ in range(3)]
    assert len(set(again)) == 1


def test_baselines():
    model = toy_model()
    assert predict_after(model, 'fa p1', 'markov').step == ()     # a is always followed by NOOP
    assert predict_after(model, 'fa p1 p2', 'most-frequent').step == ('b',)
    assert predict_after(model, 'fc p1 p2', 'one-stage').step == ('b',)
    assert predict_after(model, 'fa p1 p2 fb p3', 'event').step == ()


def test_events_from_needs_trains_and_predicts(tmp_path):
    task = load_task(ROOT / 'config/tasks/shelf_game.yaml')
    demos = load_demonstrations([ROOT / 'data/shelf_game/shelf_game_demonstrations.csv'], task)
    model = train(task, demos, events_from='needs')
    save_model(model, tmp_path / 'needs.json')
    loaded = load_model(tmp_path / 'needs.json', task=task)
    assert loaded.options['events_from'] == 'needs'
    tokens = 'lr_left sm_left cl lr_right sm_right cr'.split()
    prediction = make_predictor(loaded).predict(split_steps(tokens, task), random.Random(0))
    assert prediction.event == (('shelf',), 0)
    assert prediction.step == ('shelf',)


# Several steps ahead (predict_steps).

HISTORIES = ['', 'fa p1', 'fa p1 p2', 'fa p1 p2 fb p3', 'fc p1', 'fa p1 fa p2', 'fb p1',
             'fc p1 p2 fa p3', 'fa p1 p2 fb p3 p4 fc p5']


@pytest.mark.parametrize('method', METHODS)
def test_the_first_of_the_steps_is_the_prediction(toy, method):
    predictor = make_predictor(toy, method)
    for text in HISTORIES:
        for seed in range(4):
            steps = predictor.predict_steps(history(text), 4, random.Random(seed))
            assert steps[0] == predictor.predict(history(text), random.Random(seed))
            t = len(history(text).steps)
            assert len(steps) == min(4, 6 - t)            # no step past the task's end
            assert [p.time_step for p in steps] == list(range(t, t + len(steps)))
            assert all(p.method == method and p.step is not None for p in steps)
            confidences = [p.confidence for p in steps]
            assert confidences == sorted(confidences, reverse=True)   # a path's probability
            again = predictor.predict_steps(history(text), 4, random.Random(seed))
            assert again == steps


@pytest.mark.parametrize('method', METHODS)
def test_steps_of_a_complete_task_are_nothing(toy, method):
    steps = make_predictor(toy, method).predict_steps(history(X1_TEXT), 3, random.Random(0))
    assert [(p.step, p.time_step) for p in steps] == [(None, 6)]
    assert format_steps(steps) == ''


X1_TEXT = 'fa p1 p2 fb p3 p4 fc p5 p6'


@pytest.mark.parametrize('horizon', [0, -1, 1.5, '3', True, None])
def test_horizon_is_validated(toy, horizon):
    with pytest.raises(ValueError, match='horizon must be a positive int'):
        make_predictor(toy).predict_steps(history('fa p1'), horizon, random.Random(0))


def test_two_stage_rolls_forward_over_the_members_futures(toy, clusters):
    x, _ = clusters
    steps = make_predictor(toy).predict_steps(history('fa p1 p2'), 4, random.Random(0))
    # Event b's dominant low-level cluster (X1, X1, Y, Y, Y; X3's b, b is a singleton) fetch b
    # once, then nothing; then the members are done with b and the next event, c, begins.
    assert [(p.step, p.event, p.low_cluster) for p in steps] == [
        (B, (B, 0), 0), ((), (B, 0), 0), (C, (C, 0), 0), ((), (C, 0), 0)]
    assert all(p.high_cluster == x and p.confidence == 1.0 for p in steps)
    assert format_steps(steps) == STEPS_SEPARATOR.join(['b', 'NOOP', 'c', 'NOOP'])
    assert parse_steps(format_steps(steps)) == [('b',), (), ('c',), ()]
    # Events only: X's members who performed a, b, c: one of three (X3) fetched b again.
    event = make_predictor(toy, 'event').predict_steps(history('fa p1 p2'), 4, random.Random(0))
    assert [(p.step, p.confidence) for p in event] == [
        (B, 1.0), ((), 2 / 3), (C, 2 / 3), ((), 2 / 3)]
    assert format_steps(event, threshold=0.9) == 'b;;;'     # below it: abstain, as one step


def test_rollout_when_the_matching_members_run_out(toy, clusters):
    x, _ = clusters
    index = build_index(toy)
    rng = random.Random(0)
    # No member of a's low-level clusters had a third step set within a, nor any of X's
    # members: both stages have run out, so b begins, with its low-level cluster of most
    # members (X3's b, b style is a singleton: cluster 0, all of them).
    rollout = EventRollout(index, x, ABC, 0, (A, (), ()), 0, True, NearestCache())
    rolled = [rollout.next(t, rng) for t in range(3, 8)]
    assert rolled[:4] == [Rolled(B, 1.0, (B, 0), 0), Rolled((), 1.0, (B, 0), 0),
                          Rolled(C, 1.0, (C, 0), 0), Rolled((), 1.0, (C, 0), 0)]
    # Past the last event: the most frequent step set at that time step (nobody got to t = 7).
    assert rolled[4] == Rolled((), 0.0)
    # Nobody did a, b within a: the nearest members of z_l* (a, NOOP) vote, as in step 4; they
    # had finished a, so b begins.
    nearest = EventRollout(index, x, ABC, 0, (A, B), 0, True, NearestCache())
    assert nearest.next(2, rng) == Rolled(B, 1.0, (B, 0), 0)
    # One-stage: members' futures, then the most frequent step set at each time step.
    futures = MembersRollout(index, lambda: Counter({(A, (), B): 2, (C, (), A): 1}), A)
    assert futures.next(1, rng) == Rolled((), 1.0)
    assert futures.next(2, rng) == Rolled(B, 1.0)
    nobody = MembersRollout(index, lambda: Counter({(A, (), B): 2}), C)
    assert nobody.next(1, rng) == Rolled(*most_frequent_at(index, 1, rng))


def test_events_only_rollout_ends_an_event_when_most_members_had():
    # Three people with events a, b, c; only one of them fetched nothing more within a.
    demos = [Demonstration(f'u{i}', tuple(text.split())) for i, text in enumerate([
        'fa p1 p2 fb p3 p4 fc p5 p6', 'fa p1 fb p2 p3 p4 fc p5 p6',
        'fa p1 fb p2 p3 p4 fc p5 p6'])]
    model = train(TOY, demos)
    index = build_index(model)
    cluster = int(model.high.person_cluster[0])
    coming = ComingEvent.of(ABC, 0, 0)
    # The next-step prediction at position 1 of a is the one member's NOOP ...
    assert events_only_step(index.high, cluster, coming, 1, random.Random(0)) == ((), 1.0, 0)
    # ... but rolled on from a, two of three had begun b: the rollout goes on with b.
    rollout = EventRollout(index, cluster, ABC, 0, (A,), None, False, NearestCache())
    assert rollout.next(1, random.Random(0)) == Rolled(B, 1.0, (B, 0))


def test_markov_and_most_frequent_roll_on(toy):
    # Transitions (weights 2 X1, 1 X3, 3 Y): NOOP -> b 6 of 11, b -> NOOP 5 of 7.
    markov = make_predictor(toy, 'markov').predict_steps(history('fa p1 p2'), 3,
                                                          random.Random(0))
    assert [p.step for p in markov] == [B, (), B]
    assert [p.confidence for p in markov] == pytest.approx(
        [6 / 11, 6 / 11 * 5 / 7, 6 / 11 * 5 / 7 * 6 / 11])
    frequent = make_predictor(toy, 'most-frequent').predict_steps(history(''), 6,
                                                                   random.Random(0))
    steps = [p.step for p in frequent]
    assert steps[1:4] == [(), B, ()] and steps[5] == ()      # the majority at each t
    assert steps[4] in (A, C)                                # 3 and 3: a tie
    assert [p.confidence for p in frequent][1:4] == pytest.approx([.5, .5, .5 * 5 / 6])
