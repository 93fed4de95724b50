"""Leave-one-user-out evaluation (paper Sec. V, Experiment details).

For each user, the model is trained on everyone else; then, for every time step t of each of the
user's demonstrations, the true history up to primary action t is given and the step set before
primary action t + 1 is predicted. A prediction is right when it equals the true step set. This is
repeated for N trials of the random tie-breaks. Reported per method: the mean over users of each
user's accuracy, its standard error, each user's accuracy and the accuracy at each time step; and a
paired t-test on the users' accuracies between every two methods.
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


def evaluate(task, demos, methods, trials=100, seed=0, options=None, progress=True):
    """Cross-validate ``methods`` leaving one user out at a time; returns the report dict."""
    options = options or {}
    folds = list(_folds(demos))
    if len(folds) < 2:
        raise DemoError('leave-one-user-out needs demonstrations of at least two users')
    per_user = {m: [] for m in methods}
    hits = {m: {} for m in methods}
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
            for trial in range(trials):
                rng = random.Random(seed * 1_000_003 + fold * 1009 + trial)
                for person in people:
                    for t in range(len(person.steps)):
                        history = StepSequence(person.primaries[:t], person.steps[:t],
                                               person.part_steps[:t])
                        predicted = predictor.predict(history, rng).step
                        correct = predicted == person.steps[t]
                        right += correct
                        total += 1
                        slot = hits[method].setdefault(t, [0, 0])
                        slot[0] += correct
                        slot[1] += 1
            per_user[method].append(right / total)
            bar.update(1)
    bar.close()
    report = {'n_users': len(folds), 'trials': trials, 'users': [u for u, _, _ in folds],
              'options': dict(options), 'methods': {}, 'tests': {}}
    for method in methods:
        accuracies = np.array(per_user[method])
        steps = max(hits[method]) + 1 if hits[method] else 0
        report['methods'][method] = {
            'mean': float(accuracies.mean()),
            'se': float(accuracies.std(ddof=1) / math.sqrt(len(accuracies))),
            'per_user': accuracies.tolist(),
            'per_timestep': [hits[method][t][0] / hits[method][t][1] for t in range(steps)],
        }
    for first, second in itertools.combinations(methods, 2):
        a, b = np.array(per_user[first]), np.array(per_user[second])
        if np.allclose(a, b):
            t_value, p_value = 0.0, 1.0
        else:
            result = stats.ttest_rel(a, b)
            t_value, p_value = result.statistic, result.pvalue
        report['tests'][f'{first} vs {second}'] = {'t': _finite(t_value), 'p': _finite(p_value)}
    return report

