"""Leave-one-user-out evaluation (paper Sec. V, Experiment details).

For each user, the model is trained on everyone else; then, for every time step t of each of the
user's demonstrations, the true history up to primary action t is given and the step set before
primary action t + 1 is predicted. A prediction is right when it equals the true step set. This is
repeated for N trials of the random tie-breaks. Reported per method: the mean over users of each
user's accuracy, its standard error, each user's accuracy and the accuracy at each time step; and a
paired t-test on the users' accuracies between every two methods.

With a horizon K > 1, the prediction k steps ahead (k = 2..K, ``Predictor.predict_steps``) made
after the same history is scored against the true s_{t+k} likewise, for every t with t + k <= T;
its accuracy per time step is indexed by the time step predicted, t + k - 1 (None before k - 1).
The rollout draws its tie-breaks from a copy of the generator, so the next-step predictions, and
k = 1, are exactly those of the evaluation without a horizon.
"""
from __future__ import annotations

import itertools
import math
import random

import numpy as np
from scipy import stats
from tqdm import tqdm

from assembly_assist.method.demonstration import DemoError
from assembly_assist.method.index import build_index
from assembly_assist.method.model import person_of, train
from assembly_assist.method.predictors import make_predictor
from assembly_assist.method.steps import StepSequence


def _folds(demos):
    users = list(dict.fromkeys(d.user for d in demos))
    for user in users:
        yield user, [d for d in demos if d.user != user], [d for d in demos if d.user == user]


def _finite(value):
    return None if value is None or not math.isfinite(value) else float(value)


def _summary(per_user, hits):
    """Mean, standard error and per-user accuracies, and the accuracy at each time step."""
    accuracies = np.array(per_user)
    steps = max(hits) + 1 if hits else 0
    return {
        'mean': float(accuracies.mean()),
        'se': float(accuracies.std(ddof=1) / math.sqrt(len(accuracies))),
        'per_user': accuracies.tolist(),
        'per_timestep': [hits[t][0] / hits[t][1] if t in hits else None for t in range(steps)],
    }


def _count(hits, t, correct):
    slot = hits.setdefault(t, [0, 0])
    slot[0] += correct
    slot[1] += 1


def evaluate(task, demos, methods, trials=100, seed=0, options=None, progress=True, horizon=1):
    """Cross-validate ``methods`` leaving one user out at a time; returns the report dict.

    Parameters
    ----------
    task : Task
        The task of the demonstrations.
    demos : list of Demonstration
        At least two users' demonstrations.
    methods : list of str
        Names from ``METHODS``.
    trials : int
        Trials of the random tie-breaks.
    seed : int
        Seed of the tie-breaks.
    options : dict, optional
        Training options (``model.train``).
    progress : bool
        Show a progress bar.
    horizon : int
        With K > 1, also the accuracy of the prediction k steps ahead, k = 1..K
        (``Predictor.predict_steps`` after each history, compared with the true s_{t+k}), as
        ``methods.<m>.horizon.<k>``; k = 1 is the next-step accuracy itself.

    Returns
    -------
    dict
        The report (keys in the module docstring and the README).

    Raises
    ------
    DemoError
        If the demonstrations are of fewer than two users.
    ValueError
        If ``horizon`` is not a positive int or is longer than the task.
    """
    if isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 1:
        raise ValueError(f'horizon must be a positive int, not {horizon!r}')
    if horizon > len(task.primary_actions):
        raise ValueError(f'horizon {horizon} is longer than the task '
                         f'({len(task.primary_actions)} primary actions)')
    options = options or {}
    folds = list(_folds(demos))
    if len(folds) < 2:
        raise DemoError('leave-one-user-out needs demonstrations of at least two users')
    per_user = {m: [] for m in methods}
    hits = {m: {} for m in methods}
    ahead_per_user = {m: {k: [] for k in range(2, horizon + 1)} for m in methods}
    ahead_hits = {m: {k: {} for k in range(2, horizon + 1)} for m in methods}
    bar = tqdm(total=len(folds) * len(methods), desc='evaluate', unit='fold',
               disable=not progress)
    for fold, (_user, training, held_out) in enumerate(folds):
        model = train(task, training, **options)
        people = [person_of(d.tokens, task, model.options['abstraction'],
                            model.options['events_from']) for d in held_out]
        index = build_index(model)
        for method in methods:
            predictor = make_predictor(model, method, index)
            right = total = 0
            ahead = {k: [0, 0] for k in range(2, horizon + 1)}
            rollout_rng = random.Random()
            for trial in range(trials):
                rng = random.Random(seed * 1_000_003 + fold * 1009 + trial)
                for person in people:
                    for t in range(len(person.steps)):
                        history = StepSequence(person.primaries[:t], person.steps[:t],
                                               person.part_steps[:t])
                        if horizon > 1:
                            # The rollout from the same generator state, on a copy, so that
                            # the next-step predictions draw the same tie-breaks as without it.
                            rollout_rng.setstate(rng.getstate())
                            later = predictor.predict_steps(history, horizon, rollout_rng)[1:]
                            for k, prediction in enumerate(later, start=2):
                                correct = prediction.step == person.steps[t + k - 1]
                                ahead[k][0] += correct
                                ahead[k][1] += 1
                                _count(ahead_hits[method][k], t + k - 1, correct)
                        predicted = predictor.predict(history, rng).step
                        correct = predicted == person.steps[t]
                        right += correct
                        total += 1
                        _count(hits[method], t, correct)
            per_user[method].append(right / total)
            for k, (k_right, k_total) in ahead.items():
                ahead_per_user[method][k].append(k_right / k_total)
            bar.update(1)
    bar.close()
    report = {'n_users': len(folds), 'trials': trials, 'users': [u for u, _, _ in folds],
              'options': dict(options), 'methods': {}, 'tests': {}}
    for method in methods:
        result = report['methods'][method] = _summary(per_user[method], hits[method])
        if horizon > 1:
            result['horizon'] = {'1': _summary(per_user[method], hits[method])}
            for k in range(2, horizon + 1):
                result['horizon'][str(k)] = _summary(ahead_per_user[method][k],
                                                     ahead_hits[method][k])
    for first, second in itertools.combinations(methods, 2):
        a, b = np.array(per_user[first]), np.array(per_user[second])
        if np.allclose(a, b):
            t_value, p_value = 0.0, 1.0
        else:
            result = stats.ttest_rel(a, b)
            t_value, p_value = result.statistic, result.pvalue
        report['tests'][f'{first} vs {second}'] = {'t': _finite(t_value), 'p': _finite(p_value)}
    return report

