"""The model file: JSON round trip, format version, task checks (INTERFACES.md, Model)."""
import json
import random

import pytest

from assembly_assist.io.demonstrations import load_demonstrations
from assembly_assist.io.model_file import ModelError, load_model, save_model
from assembly_assist.io.task_file import load_task
from assembly_assist.method.model import train
from assembly_assist.method.predictors import METHODS, make_predictor
from assembly_assist.method.steps import StepSequence

from helpers import ROOT, toy_model


def test_model_file_round_trip_gives_the_same_predictions(tmp_path):
    task = load_task(ROOT / 'config/tasks/shelf_game.yaml')
    demos = load_demonstrations([ROOT / 'data/shelf_game/shelf_game_demonstrations.csv'], task)
    model = train(task, demos)
    save_model(model, tmp_path / 'm.json')
    loaded = load_model(tmp_path / 'm.json', task=task)
    assert json.loads((tmp_path / 'm.json').read_text())['format_version'] == 1
    assert loaded.high.person_cluster.tolist() == model.high.person_cluster.tolist()
    for method in METHODS:
        a, b = make_predictor(model, method), make_predictor(loaded, method)
        person = loaded.people[3]
        for t in range(len(person.steps)):
            history = StepSequence(person.primaries[:t], person.steps[:t], person.part_steps[:t])
            assert (a.predict(history, random.Random(t)).step
                    == b.predict(history, random.Random(t)).step)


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


def edited(data, edit):
    """A deep copy of a model document with ``edit(copy)`` applied."""
    copy = json.loads(json.dumps(data))
    edit(copy)
    return copy


def set_first_low_part(value):
    def edit(data):
        data['low_level'][0]['sequences'][0][0] = [value]
    return edit


# Each once loaded (or crashed later with a TypeError, IndexError or RecursionError traceback).
CORRUPT = {
    'null part name': (set_first_low_part(None), 'low_level[0].sequences[0][0][0]'),
    'undeclared part': (set_first_low_part('unicorn'), "'unicorn', not a part type"),
    'undeclared event part': (
        lambda d: d['low_level'][0]['event'].update(parts=['unicorn']), 'event'),
    'count as text': (lambda d: d['high_level'].update(counts=['3'] * 3), 'counts'),
    'threshold as list': (lambda d: d['high_level'].update(threshold=[1]), 'threshold'),
    'task parts as text': (lambda d: d['task'].update(parts='shelf'), 'task.parts'),
    'tokens as text': (lambda d: d['demonstrations'][0].update(tokens='cl'), 'tokens'),
    'truncated counts': (lambda d: d['high_level']['counts'].pop(), 'counts'),
    'truncated person leaves': (lambda d: d['high_level']['person_leaf'].pop(), 'person leaves'),
    'truncated linkage': (lambda d: d['low_level'][0]['linkage'].pop(), 'merges'),
    'truncated linkage row': (lambda d: d['high_level']['linkage'][0].pop(), 'linkage'),
    'leaf out of range': (lambda d: d['high_level']['person_leaf'].__setitem__(0, 99),
                          'out of range'),
    'person out of range': (lambda d: d['low_level'][0]['people'].__setitem__(0, 999),
                            'out of range'),
    'negative occurrence': (lambda d: d['low_level'][0]['event'].update(occurrence=-1),
                            'occurrence'),
    'no demonstrations': (lambda d: d.update(demonstrations=[]), 'demonstrations'),
    'unknown key': (lambda d: d.update(extra=1), 'extra'),
    'missing low level': (lambda d: d.pop('low_level'), 'low_level'),
    'wrong cluster sizes': (lambda d: d['high_level'].update(cluster_sizes=[1, 1]),
                            'cluster sizes'),
}


@pytest.mark.parametrize('name', CORRUPT)
def test_a_corrupt_model_is_one_model_error(name, tmp_path):
    edit, where = CORRUPT[name]
    data = edited(json.loads((ROOT / 'models/shelf_game.json').read_text()), edit)
    (tmp_path / 'm.json').write_text(json.dumps(data))
    with pytest.raises(ModelError) as error:
        load_model(tmp_path / 'm.json')
    message = str(error.value)
    assert where in message and '\n' not in message and len(message) < 400, message


@pytest.mark.parametrize('depth', [100, 100_000])
def test_deep_nesting_is_a_model_error(depth, tmp_path):
    data = json.loads((ROOT / 'models/shelf_game.json').read_text())
    data['high_level']['sequences'] = '[' * depth + ']' * depth
    text = json.dumps(data).replace('"' + '[' * depth + ']' * depth + '"',
                                    '[' * depth + ']' * depth)
    (tmp_path / 'm.json').write_text(text)
    with pytest.raises(ModelError, match='nested too deep|sequences'):
        load_model(tmp_path / 'm.json')


@pytest.mark.parametrize('name', ['shelf_game', 'bookcase'])
def test_the_bundled_models_pass_the_checks(name):
    assert load_model(ROOT / f'models/{name}.json').task.name == name
