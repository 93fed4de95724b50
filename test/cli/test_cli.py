"""The assembly_assist command line, run as a user runs it."""
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SHELF = ['--task', str(ROOT / 'config/tasks/shelf_game.yaml'),
         '--demos', str(ROOT / 'data/shelf_game/shelf_game_demonstrations.csv')]


def cli(*args):
    return subprocess.run([sys.executable, '-m', 'assembly_assist.cli.main', *map(str, args)],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)


def test_train_predict_and_plot(tmp_path):
    model = tmp_path / 'shelf.json'
    done = cli('train', *SHELF, '--out', model, '--plots', tmp_path / 'plots')
    assert done.returncode == 0, done.stderr
    assert 'trained on 23 demonstrations' in done.stdout
    assert (tmp_path / 'plots' / 'high_level_dendrogram.png').stat().st_size > 10_000
    assert (tmp_path / 'plots' / 'event_sequences.png').exists()
    first = cli('predict', '--model', model)
    assert first.returncode == 0 and first.stdout.splitlines()[0] == 'long_column,short_column'
    after = cli('predict', '--model', model, 'lr_left', 'sm_left', 'cl', 'lr_right', 'sm_right',
                'cr')
    assert after.stdout.splitlines()[0] == 'shelf'
    assert 'posterior' in after.stdout


def test_evaluate_writes_the_report_and_plot(tmp_path):
    report_path, plot = tmp_path / 'r.json', tmp_path / 'acc.png'
    done = cli('evaluate', *SHELF, '--methods', 'two-stage,markov', '--trials', '2',
               '--out', report_path, '--plot', plot, '--no-progress')
    assert done.returncode == 0, done.stderr
    report = json.loads(report_path.read_text())
    assert report['n_users'] == 23 and set(report['methods']) == {'two-stage', 'markov'}
    assert set(report['tests']['two-stage vs markov']) == {'t', 'p'}
    assert plot.stat().st_size > 10_000


def test_evaluate_horizon_adds_the_accuracy_k_steps_ahead(tmp_path):
    report_path, plot = tmp_path / 'r.json', tmp_path / 'acc.png'
    done = cli('evaluate', *SHELF, '--methods', 'two-stage,event', '--trials', '2',
               '--horizon', '3', '--out', report_path, '--plot', plot, '--no-progress')
    assert done.returncode == 0, done.stderr
    report = json.loads(report_path.read_text())
    for method in ('two-stage', 'event'):
        result = report['methods'][method]
        assert {'mean', 'se', 'per_user', 'per_timestep'} <= set(result)
        assert list(result['horizon']) == ['1', '2', '3']
        assert result['horizon']['1']['mean'] == result['mean']
        assert set(result['horizon']['3']) == {'mean', 'se', 'per_user', 'per_timestep'}
    lines = done.stdout.splitlines()
    header = next(i for i, line in enumerate(lines) if 'k steps ahead' in line)
    assert lines[header].split()[-3:] == ['1', '2', '3']
    assert lines[header + 1].split()[0] == 'two-stage:' and len(lines[header + 1].split()) == 4
    assert plot.stat().st_size > 30_000                  # a panel per k and the means
    too_far = cli('evaluate', *SHELF, '--horizon', '13', '--out', tmp_path / 'x.json')
    assert too_far.returncode == 2 and 'longer than task shelf_game' in too_far.stderr
    assert not (tmp_path / 'x.json').exists()


def test_predict_horizon_prints_the_steps_and_their_probabilities():
    model = ROOT / 'models/shelf_game.json'
    tokens = ['lr_left', 'sm_left', 'cl']
    plain = cli('predict', '--model', model, *tokens).stdout.splitlines()
    done = cli('predict', '--model', model, '--horizon', '4', *tokens)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == plain[0]                          # the single step, unchanged
    steps = lines[1].split(';')
    assert len(steps) == 4 and steps[0] == lines[0]
    assert all(step == 'NOOP' or step.replace(',', '').replace('_', '').isalpha()
               for step in steps)
    label, numbers = lines[2].split(': ')
    probabilities = [float(p) for p in numbers.split(';')]
    assert label == 'probabilities' and len(probabilities) == 4
    assert probabilities == sorted(probabilities, reverse=True) and 0 < probabilities[-1] <= 1
    assert lines[3:] == plain[1:]
    # Near the end, fewer steps than asked for: the shelf game has 12 connections.
    connections = ['cl', 'cr', 's1l', 's1r', 's2l', 's2r', 's3l', 's3r', 's4l', 's4r']
    late = cli('predict', '--model', model, '--horizon', '5', *connections).stdout.splitlines()
    assert len(late[1].split(';')) == 2 and len(late[2].split(';')) == 2
    done = cli('predict', '--model', model, '--horizon', '5', *connections, 's5l', 's5r')
    assert done.stdout.splitlines()[:3] == ['', '', 'probabilities: 1.000']   # complete
    bad = cli('predict', '--model', model, '--horizon', '0')
    assert bad.returncode == 2 and 'positive integer' in bad.stderr


def test_bad_input_is_one_clear_line_and_a_non_zero_exit(tmp_path):
    bad = tmp_path / 'bad.csv'
    bad.write_text('user,actions\nu1,cl zap\n')
    done = cli('train', '--task', ROOT / 'config/tasks/shelf_game.yaml', '--demos', bad,
               '--out', tmp_path / 'm.json')
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"assembly_assist: error: {bad}:2: undeclared token 'zap' (task shelf_game)"]
    assert not (tmp_path / 'm.json').exists()
    missing = cli('predict', '--model', tmp_path / 'none.json', 'cl')
    assert missing.returncode == 2 and 'cannot read model' in missing.stderr
    assert 'Traceback' not in missing.stderr
    token = cli('predict', '--model', ROOT / 'models/shelf_game.json', 'cl', 'cl')
    assert token.returncode == 2 and "'cl' was already performed" in token.stderr
    methods = cli('evaluate', *SHELF, '--methods', 'magic', '--out', tmp_path / 'r.json')
    assert methods.returncode == 2 and 'unknown methods' in methods.stderr
    one = tmp_path / 'one.csv'
    one.write_text('user,actions\nu1,lr_left cl lr_right cr\n')
    alone = cli('evaluate', '--task', ROOT / 'config/tasks/shelf_game.yaml', '--demos', one,
                '--out', tmp_path / 'r.json')
    assert alone.returncode == 2 and 'at least two users' in alone.stderr
    unwritable = cli('train', *SHELF, '--out', tmp_path / 'no' / 'such' / 'm.json')
    assert unwritable.returncode == 2 and 'No such file' in unwritable.stderr
    for result in (alone, unwritable):
        assert len(result.stderr.strip().splitlines()) == 1, result.stderr


def test_generate(tmp_path):
    out = tmp_path / 'users.csv'
    assert cli('generate', '--users', 5, '--seed', 2, '--out', out).returncode == 0
    assert len(out.read_text().splitlines()) == 6
