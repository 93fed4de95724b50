"""Task definitions and demonstration files: every bad input is a clear error naming where."""
from pathlib import Path

import pytest

from assembly_assist.io.demonstrations import load_demonstrations, read_csv, write_csv
from assembly_assist.io.task_file import load_task
from assembly_assist.method.demonstration import DemoError
from assembly_assist.method.task import TaskError

ROOT = Path(__file__).resolve().parents[2]
TASK = load_task(ROOT / 'config/tasks/shelf_game.yaml')
SHELF = ROOT / 'data/shelf_game/shelf_game_demonstrations.csv'


def test_bundled_tasks_load():
    bookcase = load_task(ROOT / 'config/tasks/bookcase.yaml')
    assert len(bookcase.primary_actions) == 32 and len(bookcase.parts) == 4
    assert TASK.part_of('lr_left') == 'long_column' and TASK.part_of('shelf') == 'shelf'


@pytest.mark.parametrize('text, message', [
    ('name: t\nparts: [a]\nprimary_actions: [p]\n', 'missing keys'),
    ('name: t\nparts: [a]\nprimary_actions: [p]\nsecondary_actions: {fa: b}\n', "part 'b'"),
    ('name: t\nparts: [a]\nprimary_actions: [p, p]\nsecondary_actions: {}\n', 'without repeats'),
    ('name: t\nparts: [a]\nprimary_actions: [fa]\nsecondary_actions: {fa: a}\n', 'both'),
    ('[1, 2', 'not valid YAML'),
])
def test_malformed_task_files(tmp_path, text, message):
    path = tmp_path / 'task.yaml'
    path.write_text(text)
    with pytest.raises(TaskError, match=message) as error:
        load_task(path)
    assert str(path) in str(error.value)


def test_shelf_game_rounds():
    fastest = load_demonstrations([SHELF], TASK)
    assert len(fastest) == 23 and all(5 <= d.meta['round'] <= 7 for d in fastest)
    assert len(load_demonstrations([SHELF], TASK, rounds='all')) == 161
    assert len(load_demonstrations([SHELF], TASK, rounds='1,2')) == 46


def test_csv_round_trip(tmp_path):
    demos = load_demonstrations([SHELF], TASK)
    write_csv(tmp_path / 'd.csv', demos)
    again = read_csv(tmp_path / 'd.csv', TASK)
    assert [d.tokens for d in again] == [d.tokens for d in demos]
    assert again[0].meta['round'] == str(demos[0].meta['round'])


@pytest.mark.parametrize('rows, message', [
    ('user,actions\nu1,lr_left cl sf1 bogus s1l\n', r":2: undeclared token 'bogus'"),
    ('user,actions\nu1,cl\nu2,\n', ':3: empty demonstration'),
    ('user,actions\nu1,lr_left sf1\n', ':2: no primary action'),
    ('user,actions\nu1,cl cr cl\n', ":2: primary action 'cl' performed twice"),
    ('user,actions\nu1,cl sf1\n', "ends with secondary action 'sf1'"),
    ('name,steps\nu1,cl\n', ':1: header must contain'),
    ('user,actions\nu1,cl,extra\n', ':2: more fields'),
    ('user,actions\n', 'no demonstrations'),
])
def test_malformed_demonstrations_name_file_line_and_token(tmp_path, rows, message):
    path = tmp_path / 'demos.csv'
    path.write_text(rows)
    with pytest.raises(DemoError, match=message) as error:
        load_demonstrations([path], TASK)
    assert str(path) in str(error.value)


def test_malformed_shelf_game_rows(tmp_path):
    path = tmp_path / 'game.csv'
    path.write_text('gameId, date, index, time, sequence\n1, d, five, 3, cl\n')
    with pytest.raises(DemoError, match=':2: index and time must be numbers'):
        load_demonstrations([path], TASK)
    with pytest.raises(DemoError, match='cannot read'):
        load_demonstrations([tmp_path / 'missing.csv'], TASK)
