"""Two-stage training, the model file and online inference (Sec. III, both phases)."""
import json
import random
from pathlib import Path

import pytest

from assembly_assist.io.demonstrations import load_demonstrations
from assembly_assist.io.model_file import ModelError, load_model, save_model
from assembly_assist.io.task_file import load_task
from assembly_assist.method.demonstration import Demonstration
from assembly_assist.method.model import train
from assembly_assist.method.predictors import METHODS, Predictor
from assembly_assist.method.session import OnlineSession, SessionError
from assembly_assist.method.task import Task

ROOT = Path(__file__).resolve().parents[2]
TOY = Task('toy', ('a', 'b', 'c'), ('p1', 'p2', 'p3', 'p4', 'p5', 'p6'),
           {'fa': 'a', 'fb': 'b', 'fc': 'c'})
X1 = 'fa p1 p2 fb p3 p4 fc p5 p6'          # events a, b, c
X3 = 'fa p1 p2 fb p3 fb p4 fc p5 p6'       # same events, fetches b twice
Y = 'fc p1 p2 fb p3 p4 fa p5 p6'           # events c, b, a


def toy_model(**options):
    demos = [Demonstration(f'u{i}', tuple(text.split()))
             for i, text in enumerate([X1, X1, X3, Y, Y, Y])]
    return train(TOY, demos, **options)


def predict_after(model, text, method='two-stage', seed=0):
    session = OnlineSession(model, method, seed, assume_prediction_accepted=False)
    for token in text.split():
        (session.add_primary if TOY.is_primary(token) else session.add_secondary)(token)
    return session.prediction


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


def test_session_rejects_bad_input_and_stays_unchanged():
    session = OnlineSession(toy_model(), assume_prediction_accepted=False)
    session.add_secondary('fa')
    session.add_primary('p1')
    before = (session.history, session.time_step, session.prediction)
    for bad, call in [('p1', session.add_primary), ('zz', session.add_primary),
                      ('fa', session.add_primary), ('zz', session.add_secondary),
                      ('p2', session.add_secondary)]:
        with pytest.raises(SessionError):
            call(bad)
    assert (session.history, session.time_step, session.prediction) == before
    with pytest.raises(SessionError, match='undeclared token'):
        session.add_secondary('zz')


def test_assumed_prediction_counts_as_the_performed_step():
    session = OnlineSession(toy_model(), seed=0)
    first = session.prediction.step
    session.add_primary('p1')
    assert session.steps[0] == first and session.history[:len(first)] == first
    session.add_secondary('NOOP')
    session.add_primary('p2')
    assert session.steps[1] == ()


def test_completed_task_predicts_nothing():
    session = OnlineSession(toy_model(), assume_prediction_accepted=False)
    for token in X1.split():
        (session.add_primary if TOY.is_primary(token) else session.add_secondary)(token)
    assert session.complete and session.prediction.step is None
    assert session.prediction.text() == ''
    with pytest.raises(SessionError, match='complete'):
        session.add_secondary('fa')
    session.reset()
    assert session.time_step == 0 and session.prediction.step is not None


def test_abstention_below_the_confidence_threshold():
    prediction = predict_after(toy_model(), 'fa p1 p2 fb p3')
    assert 0 < prediction.confidence <= 1
    assert prediction.text(prediction.confidence + 1e-9) == ''
    assert prediction.text(prediction.confidence) == 'NOOP'


def test_baselines():
    model = toy_model()
    assert predict_after(model, 'fa p1', 'markov').step == ()     # a is always followed by NOOP
    assert predict_after(model, 'fa p1 p2', 'most-frequent').step == ('b',)
    assert predict_after(model, 'fc p1 p2', 'one-stage').step == ('b',)
    assert predict_after(model, 'fa p1 p2 fb p3', 'event').step == ()


def test_model_file_round_trip_gives_the_same_predictions(tmp_path):
    task = load_task(ROOT / 'config/tasks/shelf_game.yaml')
    demos = load_demonstrations([ROOT / 'data/shelf_game/shelf_game_demonstrations.csv'], task)
    model = train(task, demos)
    save_model(model, tmp_path / 'm.json')
    loaded = load_model(tmp_path / 'm.json', task=task)
    assert json.loads((tmp_path / 'm.json').read_text())['format_version'] == 1
    assert loaded.high.person_cluster.tolist() == model.high.person_cluster.tolist()
    for method in METHODS:
        a, b = Predictor(model, method), Predictor(loaded, method)
        person = loaded.people[3]
        for t in range(len(person.steps)):
            args = (person.steps[:t], person.part_steps[:t], person.primaries[:t])
            assert (a.predict(*args, random.Random(t)).step
                    == b.predict(*args, random.Random(t)).step)


def test_model_file_errors(tmp_path):
    save_model(toy_model(), tmp_path / 'toy.json')
    with pytest.raises(ModelError, match='cannot read'):
        load_model(tmp_path / 'missing.json')
    (tmp_path / 'bad.json').write_text('{"format": ')
    with pytest.raises(ModelError, match='not a JSON model'):
        load_model(tmp_path / 'bad.json')
    data = json.loads((tmp_path / 'toy.json').read_text())
    (tmp_path / 'v9.json').write_text(json.dumps(dict(data, format_version=9)))
    with pytest.raises(ModelError, match='format version 9'):
        load_model(tmp_path / 'v9.json')
    with pytest.raises(ModelError, match="model of task 'toy', expected 'shelf_game'"):
        load_model(tmp_path / 'toy.json', task_name='shelf_game')
    broken = dict(data, demonstrations=[{'user': 'x', 'tokens': ['p1', 'nope']}])
    (tmp_path / 'tok.json').write_text(json.dumps(broken))
    with pytest.raises(ModelError, match="undeclared token 'nope'"):
        load_model(tmp_path / 'tok.json')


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
