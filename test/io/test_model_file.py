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
