"""Leave-one-user-out accuracy several steps ahead (``evaluate(..., horizon=K)``), shelf game."""
import pytest

from assembly_assist.io.demonstrations import load_demonstrations
from assembly_assist.io.task_file import load_task
from assembly_assist.method.evaluation import evaluate

from helpers import DEMOS, TASK

METHODS = ['two-stage', 'most-frequent', 'markov']
K = 3


@pytest.fixture(scope='module')
def shelf():
    task = load_task(TASK)
    return task, load_demonstrations([DEMOS], task)


@pytest.fixture(scope='module')
def reports(shelf):
    task, demos = shelf
    return (evaluate(task, demos, METHODS, trials=5, progress=False),
            evaluate(task, demos, METHODS, trials=5, progress=False, horizon=K))


def _common(result, k):
    """The accuracy k steps ahead over the time steps every k up to K predicts (t >= K)."""
    curve = result['horizon'][str(k)]['per_timestep'][K - 1:]
    return sum(curve) / len(curve)


def test_one_step_ahead_is_the_next_step_accuracy_exactly(reports):
    plain, ahead = reports
    for method in METHODS:
        result = ahead['methods'][method]
        assert {k: v for k, v in result.items() if k != 'horizon'} == plain['methods'][method]
        assert result['horizon']['1'] == plain['methods'][method]
    assert ahead['tests'] == plain['tests']
    assert 'horizon' not in plain['methods']['two-stage']


def test_report_keys_for_every_k(reports, shelf):
    _, ahead = reports
    for method in METHODS:
        horizon = ahead['methods'][method]['horizon']
        assert list(horizon) == [str(k) for k in range(1, K + 1)]
        for k, result in horizon.items():
            assert set(result) == {'mean', 'se', 'per_user', 'per_timestep'}
            assert len(result['per_user']) == 23 and 0 <= result['mean'] <= 1
            curve = result['per_timestep']
            assert len(curve) == 12                     # the time steps predicted
            assert curve[:int(k) - 1] == [None] * (int(k) - 1)
            assert all(0 <= a <= 1 for a in curve[int(k) - 1:])


def test_accuracy_ahead_is_sensible(reports):
    _, ahead = reports
    results = ahead['methods']
    two_stage, frequent, markov = (results[m] for m in METHODS)
    for k in range(1, K + 1):
        # Over the same time steps, predicting further ahead helps the two-stage method little
        # (it does a bit at time steps 3 and 4: 0.87 from one step before, 0.96 from two; the
        # README's loss of two-stage at t = 3), and its rollout stays at least as good as the
        # majority step of each time step.
        assert _common(two_stage, k) <= _common(two_stage, 1) + 0.03
        assert _common(two_stage, k) >= _common(frequent, k) - 1e-9
        assert (two_stage['horizon'][str(k)]['mean']
                >= frequent['horizon'][str(k)]['mean'] - 1e-9)
    # The majority of a time step does not depend on where it is predicted from.
    assert _common(frequent, K) == pytest.approx(_common(frequent, 1))
    # A first-order chain run on forgets: its accuracy falls with k.
    assert markov['horizon'][str(K)]['mean'] < markov['horizon']['1']['mean']


def test_horizon_is_validated(shelf):
    task, demos = shelf
    for horizon in (0, 2.0, 13):
        with pytest.raises(ValueError, match='horizon'):
            evaluate(task, demos, ['markov'], trials=1, progress=False, horizon=horizon)
