"""Two-stage training and the predictors of every method (Sec. III, both phases)."""

import pytest

from assembly_assist.io.demonstrations import load_demonstrations
from assembly_assist.io.model_file import load_model, save_model
from assembly_assist.io.task_file import load_task
from assembly_assist.method.model import train
from assembly_assist.method.session import OnlineSession

from helpers import ROOT, predict_after, toy_model


def test_high_and_low_level_clusters():
    model = toy_model()
    assert model.high.cluster_sizes().tolist() == [3, 3]
    x, y = model.high.person_cluster[0], model.high.person_cluster[3]
    assert x != y
    indices, low = model.low[(('b',), 0)]
    assert indices == [0, 1, 2, 3, 4, 5]
    assert low.cluster_sizes().tolist() == [5, 1] and low.dominant() == [0]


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


def test_history_no_cluster_explains_falls_back_to_the_nearest_clusters():
    model = toy_model()
    prediction = predict_after(model, 'fb p1')       # nobody starts with b
    assert not prediction.explained
    assert set(prediction.posterior) == {'0', '1'}   # (b) is as far from (a) as from (c)
    assert prediction.step in {(), ('b',)}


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


def test_options_are_validated():
    with pytest.raises(ValueError, match='abstraction'):
        toy_model(abstraction='colour')
    with pytest.raises(ValueError, match='unknown model options'):
        toy_model(smoothing=1)
    assert toy_model(abstraction='action', linkage='single').options['linkage'] == 'single'


def test_events_from_needs_trains_and_predicts(tmp_path):
    task = load_task(ROOT / 'config/tasks/shelf_game.yaml')
    demos = load_demonstrations([ROOT / 'data/shelf_game/shelf_game_demonstrations.csv'], task)
    model = train(task, demos, events_from='needs')
    save_model(model, tmp_path / 'needs.json')
    loaded = load_model(tmp_path / 'needs.json', task=task)
    assert loaded.options['events_from'] == 'needs'
    session = OnlineSession(loaded, assume_prediction_accepted=False)
    for token in 'lr_left sm_left cl lr_right sm_right cr'.split():
        (session.add_primary if task.is_primary(token) else session.add_secondary)(token)
    assert session.prediction.event == (('shelf',), 0)
    assert session.prediction.step == ('shelf',)
