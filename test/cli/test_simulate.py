"""`assembly_assist simulate`, run as a user runs it."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SHELF = ['--task', ROOT / 'config/tasks/shelf_game.yaml',
         '--demos', ROOT / 'data/shelf_game/shelf_game_demonstrations.csv']
MEASURES = {'task_time', 'idle_time', 'ready_share', 'wasted'}


def cli(*args):
    return subprocess.run([sys.executable, '-m', 'assembly_assist.cli.main', *map(str, args)],
                          capture_output=True, text=True, cwd=ROOT, timeout=600)


def check_report(report, methods, users):
    assert set(report['methods']) == set(methods)
    for result in report['methods'].values():
        assert set(result) == MEASURES
        for summary in result.values():
            assert set(summary) == {'mean', 'se', 'per_user'}
            assert len(summary['per_user']) == users
    assert set(report['tests']) == {f'{m} vs none' for m in methods if m != 'none'}
    assert all(set(test) == {'t', 'p'} for test in report['tests'].values())


def test_simulate_writes_the_report_and_the_plot(tmp_path):
    out, plot = tmp_path / 'r.json', tmp_path / 't.png'
    done = cli('simulate', *SHELF, '--fetch-seconds', '4', '--methods', 'none,reactive,oracle',
               '--horizon', '2', '--take-time', '1.0', '--out', out, '--plot', plot,
               '--no-progress')
    assert done.returncode == 0, done.stderr
    report = json.loads(out.read_text())
    check_report(report, ['none', 'reactive', 'oracle'], 23)
    assert report['horizon'] == 2 and report['n_users'] == 23
    assert report['timing'] == {'connect': 2.1, 'fetch': 2.1, 'take': 1.0}
    assert report['fetch_times'] == 'constant 4 s'
    # no robot: 12 connections and 9 own fetches for everyone
    assert report['methods']['none']['task_time']['mean'] == pytest.approx(12 * 2.1 + 9 * 2.1)
    assert report['methods']['oracle']['task_time']['mean'] < 12 * 2.1 + 9 * 2.1
    assert plot.stat().st_size > 10_000
    assert 'oracle' in done.stdout and 'wrote' in done.stdout


@pytest.mark.parametrize('args, message', [
    (['--methods', 'none,magic'], "unknown methods ['magic']"),
    (['--horizon', '0'], 'the horizon must be a whole number >= 1'),
    (['--fetch-seconds', '-3'], 'fetch seconds must be a finite number >= 0'),
    (['--take-time', '-1'], 'timing take must be a positive number'),
    (['--plot-user', 'nobody'], "unknown user 'nobody'"),
])
def test_bad_options_are_one_clear_line_and_exit_1(tmp_path, args, message):
    out = tmp_path / 'r.json'
    base = ['--fetch-seconds', '4', '--methods', 'none,oracle']
    done = cli('simulate', *SHELF, *base, *args, '--out', out, '--no-progress')
    assert done.returncode == 1, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('assembly_assist simulate: error: ')
    assert message in lines[0]
    assert not out.exists()


def test_bad_files_are_one_clear_line_and_exit_1(tmp_path):
    bad = tmp_path / 'bad.csv'
    bad.write_text('user,actions\nu1,cl zap\n')
    done = cli('simulate', '--task', ROOT / 'config/tasks/shelf_game.yaml', '--demos', bad,
               '--fetch-seconds', '4', '--methods', 'none', '--out', tmp_path / 'r.json')
    assert done.returncode == 1
    assert "undeclared token 'zap'" in done.stderr and 'Traceback' not in done.stderr
    missing = cli('simulate', '--task', tmp_path / 'none.yaml', '--demos', bad,
                  '--fetch-seconds', '4', '--out', tmp_path / 'r.json')
    assert missing.returncode == 1 and 'cannot read task file' in missing.stderr
    workcell = tmp_path / 'cell.yaml'
    workcell.write_text('home: [1, 2\n')
    cell = cli('simulate', *SHELF, '--workcell', workcell, '--methods', 'none',
               '--out', tmp_path / 'r.json')
    assert cell.returncode == 1 and 'Traceback' not in cell.stderr
    assert not (tmp_path / 'r.json').exists()


def test_workcell_and_fetch_seconds_exclude_each_other(tmp_path):
    done = cli('simulate', *SHELF, '--workcell', 'w.yaml', '--fetch-seconds', '4',
               '--out', tmp_path / 'r.json')
    assert done.returncode == 2 and 'not allowed with argument' in done.stderr


def test_every_method_on_the_bookcase(tmp_path):
    out = tmp_path / 'r.json'
    done = cli('simulate', '--task', ROOT / 'config/tasks/bookcase.yaml', '--demos',
               ROOT / 'data/bookcase/bookcase_users.csv', '--fetch-seconds', '6',
               '--out', out, '--no-progress')
    assert done.returncode == 0, done.stderr
    report = json.loads(out.read_text())
    methods = ['none', 'reactive', 'two-stage', 'event', 'one-stage', 'most-frequent',
               'markov', 'oracle']
    check_report(report, methods, 18)


def test_the_planners_fetch_times(tmp_path):
    out = tmp_path / 'r.json'
    done = cli('simulate', *SHELF, '--methods', 'none,two-stage,oracle', '--out', out,
               '--no-progress')
    assert done.returncode == 0, done.stderr
    report = json.loads(out.read_text())
    check_report(report, ['none', 'two-stage', 'oracle'], 23)
    assert report['fetch_times'] == 'planner (bundled)'
