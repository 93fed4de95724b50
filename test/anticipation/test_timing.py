"""The person's timing model: the task file's optional timing key, defaults and overrides."""
import math

import pytest

from assembly_assist.anticipation.timing import DEFAULT_TIMING, TimingModel, timing_model
from assembly_assist.io.task_file import load_task
from assembly_assist.method.task import TaskError, task_from_dict

from helpers import ROOT

BASE = {'name': 't', 'parts': ['a'], 'primary_actions': ['p'], 'secondary_actions': {'fa': 'a'}}


def test_the_bundled_tasks_timing():
    shelf = load_task(ROOT / 'config/tasks/shelf_game.yaml')
    assert shelf.timing == {'connect': 2.1, 'fetch': 2.1, 'take': 1.1}
    assert timing_model(shelf) == TimingModel(2.1, 2.1, 1.1)
    bookcase = load_task(ROOT / 'config/tasks/bookcase.yaml')
    assert bookcase.timing == {}
    assert timing_model(bookcase) == TimingModel(**DEFAULT_TIMING)


def test_the_defaults_follow_from_the_shelf_game_round_times():
    # median of the users' fastest rounds 5-7 (44 s) over 12 connections + 9 fetched parts
    assert DEFAULT_TIMING['connect'] == DEFAULT_TIMING['fetch'] == round(44 / 21, 1)
    # MTM-1 R30B + G1A + M30B + RL1 = 30.3 TMU of 0.036 s
    assert DEFAULT_TIMING['take'] == round(30.3 * 0.036, 1)
    assert DEFAULT_TIMING['take'] < DEFAULT_TIMING['fetch']


def test_task_file_then_overrides_take_precedence():
    task = task_from_dict(dict(BASE, timing={'take': 0.5}))
    assert timing_model(task) == TimingModel(DEFAULT_TIMING['connect'], DEFAULT_TIMING['fetch'],
                                             0.5)
    model = timing_model(task, {'take': None, 'connect': 3, 'fetch': 4.0})
    assert model == TimingModel(3, 4.0, 0.5)
    assert model.to_dict() == {'connect': 3, 'fetch': 4.0, 'take': 0.5}


def test_the_timing_key_survives_the_task_mapping():
    task = task_from_dict(dict(BASE, timing={'connect': 1.5}))
    assert task_from_dict(task.to_dict()).timing == {'connect': 1.5}
    assert 'timing' not in task_from_dict(BASE).to_dict()


@pytest.mark.parametrize('timing, message', [
    ([1, 2], 'must map'),
    ({'connect': 1, 'walk': 2}, "unknown timing keys \\['walk'\\]"),
    ({'connect': -1}, 'timing connect must be a positive number'),
    ({'take': 0}, 'timing take must be a positive'),
    ({'fetch': 'slow'}, "got 'slow'"),
    ({'fetch': True}, 'got True'),
    ({'fetch': math.nan}, 'got nan'),
    ({'fetch': math.inf}, 'got inf'),
])
def test_a_bad_timing_key_is_a_clear_task_error(timing, message):
    with pytest.raises(TaskError, match=message):
        task_from_dict(dict(BASE, timing=timing), 'bad.yaml')


def test_a_bad_override_is_a_clear_task_error():
    task = task_from_dict(BASE)
    with pytest.raises(TaskError, match='timing override: timing take must be a positive'):
        timing_model(task, {'take': -0.5})
    with pytest.raises(TaskError, match='unknown timing keys'):
        timing_model(task, {'run': 1.0})
