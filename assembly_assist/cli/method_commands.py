"""The method's subcommands: train, evaluate, predict, plot, generate (argument parsing in cli)."""
from __future__ import annotations

import json
import sys

from assembly_assist.io.demonstrations import load_demonstrations, write_csv
from assembly_assist.io.model_file import ModelError, load_model, save_model
from assembly_assist.io.task_file import load_task
from assembly_assist.method.demonstration import DemoError
from assembly_assist.method.model import train as train_model
from assembly_assist.method.predictors import METHODS, format_steps
from assembly_assist.method.session import OnlineSession, SessionError
from assembly_assist.method.task import TaskError

# The project's own errors, raised where a user's input enters, and OSError, which here can only
# come from writing an output path the user gave (reading errors are DemoError, ModelError, ...).
# Anything else is a bug and prints its traceback.
ERRORS = (TaskError, DemoError, ModelError, SessionError, OSError)


def _fail(error):
    print(f'assembly_assist: error: {error}', file=sys.stderr)
    return 2


def _options(args):
    return {'abstraction': args.abstraction, 'events_from': args.events_from,
            'linkage': args.linkage,
            'zero_dispersion': args.zero_dispersion, 'low_level_context': args.low_level_context}


def _load(args):
    task = load_task(args.task)
    demos = load_demonstrations(args.demos, task, args.format, args.rounds)
    return task, demos


def train(args):
    """assembly_assist train: learn the model and write its JSON (and plots)."""
    try:
        task, demos = _load(args)
        model = train_model(task, demos, **_options(args))
        save_model(model, args.out)
        sizes = model.high.cluster_sizes().tolist()
        print(f'trained on {len(demos)} demonstrations of task {task.name}: '
              f'{len(sizes)} high-level clusters {sizes} at threshold {model.high.threshold:g} '
              f'({len(model.high.dominant())} dominant), {len(model.low)} events with '
              f'low-level clusters; wrote {args.out}')
        dominant = set(model.high.dominant())
        outliers = [d.user for d, c in zip(model.demos, model.high.person_cluster)
                    if c not in dominant]
        print(f'outliers (in no dominant high-level cluster, left out of inference): '
              f'{", ".join(outliers) or "none"}')
        if args.plots:
            from assembly_assist.cli.plots import plot_model
            for path in plot_model(model, args.plots):
                print(f'wrote {path}')
    except ERRORS as error:
        return _fail(error)
    return 0


def evaluate(args):
    """assembly_assist evaluate: leave-one-user-out report (and accuracy plot)."""
    from assembly_assist.method.evaluation import evaluate as cross_validate
    unknown = [m for m in args.methods if m not in METHODS]
    if unknown:
        return _fail(f'unknown methods {unknown} (use {",".join(METHODS)})')
    try:
        task, demos = _load(args)
        if args.horizon > len(task.primary_actions):
            return _fail(f'--horizon {args.horizon} is longer than task {task.name} '
                         f'({len(task.primary_actions)} primary actions)')
        report = cross_validate(task, demos, args.methods, args.trials, args.seed,
                                _options(args), progress=not args.no_progress,
                                horizon=args.horizon)
        with open(args.out, 'w') as stream:
            json.dump(report, stream, indent=1)
        if args.plot:
            from assembly_assist.cli.plots import plot_accuracy
            plot_accuracy(report, args.plot, f'{task.name}: leave-one-user-out, '
                                              f"{report['n_users']} users, {args.trials} trials")
    except ERRORS as error:
        return _fail(error)
    for method, result in report['methods'].items():
        print(f"{method:>14}: {result['mean']:.3f} +/- {result['se']:.3f}")
    if args.horizon > 1:
        ks = range(1, args.horizon + 1)
        print(f"{'k steps ahead':>14}: " + '  '.join(f'{k:>5}' for k in ks))
        for method, result in report['methods'].items():
            print(f'{method:>14}: ' + '  '.join(f"{result['horizon'][str(k)]['mean']:.3f}"
                                                for k in ks))
    for pair, test in report['tests'].items():
        if test['p'] is not None:
            print(f'{pair:>30}: t = {test["t"]:.2f}, p = {test["p"]:.3g}')
    print(f'wrote {args.out}' + (f' and {args.plot}' if args.plot else ''))
    return 0


def predict(args):
    """assembly_assist predict: the next step after a history; first line in topic format.

    With ``--horizon K``, the second line is the next K steps as ``/assembly/predicted_steps``
    carries them (``OnlineSession.steps``) and the third their probabilities, in the same
    order; the first step is the first line.
    """
    try:
        model = load_model(args.model)
        session = OnlineSession(model, args.method, args.seed, assume_prediction_accepted=False,
                                restart=False, horizon=args.horizon or 1)
        for token in args.tokens:
            session.add(token)
    except ERRORS as error:
        return _fail(error)
    prediction = session.prediction
    print(prediction.text())
    if args.horizon is not None:
        print(format_steps(session.steps))
        print('probabilities: ' + ';'.join(f'{p.confidence:.3f}' for p in session.steps))
    print(f'time_step: {prediction.time_step}  confidence: {prediction.confidence:.3f}  '
          f'explained: {prediction.explained}')
    print(f'high_cluster: {prediction.high_cluster}  posterior: '
          + json.dumps({k: round(v, 4) for k, v in prediction.posterior.items()}))
    if prediction.event is not None:
        print(f'event: {"+".join(prediction.event[0])} #{prediction.event[1] + 1}  '
              f'low_cluster: {prediction.low_cluster}  posterior: '
              + json.dumps({k: round(v, 4) for k, v in prediction.low_posterior.items()}))
    return 0


def plot(args):
    """assembly_assist plot: dendrograms and event sequences of a trained model."""
    from assembly_assist.cli.plots import plot_model
    try:
        for path in plot_model(load_model(args.model), args.out_dir):
            print(f'wrote {path}')
    except ERRORS as error:
        return _fail(error)
    return 0


def generate(args):
    """assembly_assist generate: synthetic bookcase users as a demonstration CSV."""
    from assembly_assist.method.bookcase import generate_users
    if args.users < 1:
        return _fail('--users must be at least 1')
    write_csv(args.out, generate_users(args.users, args.seed))
    print(f'wrote {args.users} bookcase users (seed {args.seed}) to {args.out}')
    return 0
