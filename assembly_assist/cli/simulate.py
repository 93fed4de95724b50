"""`assembly_assist simulate`: leave-one-user-out simulation of assisted sessions (issue 9).

The rules are in ``anticipation.simulation``; this module reads the files, builds the arm's fetch
times (the planner for a workcell, or ``--fetch-seconds``), runs it, prints the table and writes
the report and the plot.
"""
from __future__ import annotations

import json
import sys

from assembly_assist.anticipation.fetch_times import (
    ConstantFetchTimes,
    FetchTimeError,
    PlannerFetchTimes,
)
from assembly_assist.anticipation.methods import NO_ROBOT, ORACLE
from assembly_assist.anticipation.simulation import (
    MEASURES,
    SimulationError,
    check_methods,
    simulate,
)
from assembly_assist.anticipation.timing import timing_model
from assembly_assist.io.demonstrations import load_demonstrations
from assembly_assist.io.model_file import ModelError
from assembly_assist.io.task_file import load_task
from assembly_assist.method.demonstration import DemoError
from assembly_assist.method.task import TaskError

# Where a user's input enters: the files, the options, the workcell and its plans. OSError can
# only come from writing an output path the user gave. Anything else is a bug.
ERRORS = (TaskError, DemoError, ModelError, SimulationError, FetchTimeError, OSError)


def _fail(error) -> int:
    print(f'assembly_assist simulate: error: {error}', file=sys.stderr)
    return 1


def _options(args) -> dict:
    return {'abstraction': args.abstraction, 'events_from': args.events_from,
            'linkage': args.linkage, 'zero_dispersion': args.zero_dispersion,
            'low_level_context': args.low_level_context}


def fetch_times(args, task):
    """The arm's fetch times: ``--fetch-seconds`` constant, else the planner on the workcell."""
    if args.fetch_seconds is not None:
        return ConstantFetchTimes(args.fetch_seconds, args.tray_slots)
    from assembly_assist.planner.fetch_planner import FetchPlanner, PlanningError
    from assembly_assist.planner.kinematics import KinematicsError
    from assembly_assist.planner.workcell import WorkcellError
    try:
        planner = FetchPlanner.from_files(args.workcell, args.urdf, task.name)
    except (WorkcellError, KinematicsError, PlanningError) as error:
        raise FetchTimeError(str(error)) from None
    return PlannerFetchTimes(planner, task.parts)


def run(args) -> int:
    """Simulate, print the table, write ``--out`` (and ``--plot``); the exit code."""
    try:
        check_methods(args.methods)
        task = load_task(args.task)
        timing = timing_model(task, {'connect': args.connect_time, 'fetch': args.fetch_time,
                                     'take': args.take_time})
        demos = load_demonstrations(args.demos, task, args.format, args.rounds)
        times = fetch_times(args, task)
        report, timelines = simulate(task, demos, args.methods, times, timing, args.horizon,
                                     args.seed, _options(args), args.min_probability,
                                     progress=not args.no_progress,
                                     timeline_user=args.plot_user)
        report['task'] = task.name
        report['fetch_times'] = (f'constant {args.fetch_seconds:g} s' if args.fetch_seconds
                                 is not None else f'planner ({args.workcell or "bundled"})')
        with open(args.out, 'w') as stream:
            json.dump(report, stream, indent=1)
        if args.plot:
            from assembly_assist.cli.simulation_plots import plot_simulation
            plot_simulation(report, timelines, args.plot,
                            f'{task.name}: {report["fetch_times"]}, H = {args.horizon}')
    except ERRORS as error:
        return _fail(error)
    print_table(report)
    print(f'wrote {args.out}' + (f' and {args.plot}' if args.plot else ''))
    return 0


def print_table(report) -> None:
    """The report's means +/- standard errors, one line per method, and the savings."""
    print(f'{report["n_users"]} users, H = {report["horizon"]}, timing (s) '
          + ', '.join(f'{k} {v:g}' for k, v in report['timing'].items()))
    print(f'{"method":>14}' + ''.join(f'{name:>17}' for name in (
        'task time s', 'idle s', 'ready share', 'wasted')) + f' {"saving":>8} {"of oracle":>9}')
    for method, result in report['methods'].items():
        cells = ''.join(f'{result[k]["mean"]:9.2f} +/-{result[k]["se"]:5.2f}' for k in MEASURES)
        saving = report['saving'].get(method)
        extra = ''
        if saving is not None:
            share = saving['share_of_oracle']
            extra = f' {saving["percent"]:7.1f}%' + (f' {share:9.2f}' if share is not None
                                                      and method != ORACLE else '')
        print(f'{method:>14} {cells}{extra}')
    for pair, test in report['tests'].items():
        if NO_ROBOT in pair and test['p'] is not None:
            t = 'inf' if test['t'] is None else f'{test["t"]:.2f}'
            print(f'{pair:>30}: t = {t}, p = {test["p"]:.3g}')
