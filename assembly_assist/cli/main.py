"""The ``assembly_assist`` command line (formats in INTERFACES.md).

Each subcommand parses its arguments here and hands them to the module that does the work, so
that importing the CLI stays cheap (torch and rclpy are only imported by the commands that need
them).
"""
from __future__ import annotations

import argparse
import importlib
import sys

from assembly_assist.interfaces import METHODS


def _csv_list(text):
    return [item.strip() for item in text.split(',') if item.strip()]


def _positive_int(text):
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f'must be a positive integer, not {text!r}')
    return value


def build_parser():
    """Return the argument parser of every subcommand."""
    parser = argparse.ArgumentParser(
        prog='assembly_assist',
        description='Two-stage clustering of human preferences for proactive part fetching.')
    sub = parser.add_subparsers(dest='command', required=True)

    def demos_arguments(p):
        p.add_argument('--task', required=True, help='task definition YAML')
        p.add_argument('--demos', required=True, nargs='+',
                       help='demonstration CSV files or rosbag2 session bags')
        p.add_argument('--format', default='auto', choices=['auto', 'csv', 'shelf-game', 'bag'],
                       help='demonstration format (auto: bag for directories, else csv, '
                            'shelf-game when the header has gameId)')
        p.add_argument('--rounds', default='fastest-5-7',
                       help="shelf-game rounds that count: 'fastest-5-7' (default), 'all', "
                            "or a comma list of round numbers")
        p.add_argument('--abstraction', default='part', choices=['part', 'action'],
                       help='compare step sets by part type (default) or by raw action')
        p.add_argument('--events-from', default='steps', choices=['steps', 'needs'],
                       help="cut events by the parts fetched before each primary action (steps) "
                            "or by the parts each primary action needs (the task's needs key)")
        p.add_argument('--linkage', default='average',
                       choices=['single', 'complete', 'average', 'weighted'],
                       help='hierarchical clustering linkage (scipy)')
        p.add_argument('--zero-dispersion', default='one', choices=['one', 'inf'],
                       help='Calinski-Harabasz score of a partition with no within-cluster '
                            'dispersion (one: scikit-learn convention)')
        p.add_argument('--low-level-context', default='assumed', choices=['assumed', 'literal'],
                       help="where the coming event starts: from the most likely event "
                            "sequence's members (assumed) or the person's own events (literal)")

    p = sub.add_parser('train', help='learn the two-stage model from demonstrations')
    demos_arguments(p)
    p.add_argument('--out', required=True, help='model JSON to write')
    p.add_argument('--plots', help='folder for dendrogram and event-sequence plots')

    p = sub.add_parser('evaluate', help='leave-one-user-out cross-validation')
    demos_arguments(p)
    p.add_argument('--methods', type=_csv_list, default=list(METHODS),
                   help=f'comma list of methods (default {",".join(METHODS)})')
    p.add_argument('--trials', type=int, default=100, help='trials of random tie-breaks')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--out', required=True, help='report JSON to write')
    p.add_argument('--plot', help='accuracy-per-time-step plot (PNG)')
    p.add_argument('--no-progress', action='store_true', help='hide the progress bar')
    p.add_argument('--horizon', type=_positive_int, default=1,
                   help='K > 1: also the accuracy of the prediction k = 1..K steps ahead')

    # simulate (issue 9): leave-one-user-out simulation of assisted sessions
    from assembly_assist.anticipation.methods import DEFAULT_HORIZON, SIMULATION_METHODS
    p = sub.add_parser('simulate', help='simulate assisted sessions: the time a person saves')
    demos_arguments(p)
    arm = p.add_mutually_exclusive_group()
    arm.add_argument('--workcell', help='workcell YAML whose planner times the fetches '
                                        '(default: the bundled one)')
    arm.add_argument('--fetch-seconds', type=float,
                     help='every fetch takes this long instead (a task without a workcell)')
    p.add_argument('--urdf', help='arm URDF (default: bundled j2n6s300)')
    p.add_argument('--tray-slots', type=int, default=3,
                   help='with --fetch-seconds: staging tray slots (default 3)')
    p.add_argument('--methods', type=_csv_list, default=list(SIMULATION_METHODS),
                   help=f'comma list of methods (default {",".join(SIMULATION_METHODS)})')
    p.add_argument('--horizon', type=int, default=DEFAULT_HORIZON,
                   help=f'predicted steps the scheduler sees (default {DEFAULT_HORIZON})')
    p.add_argument('--min-probability', type=float, default=0.0,
                   help='least probability of a predicted step worth staging (default 0)')
    for key in ('connect', 'fetch', 'take'):
        p.add_argument(f'--{key}-time', type=float,
                       help=f'seconds the person takes to {key} (overrides the task timing)')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--out', required=True, help='report JSON to write')
    p.add_argument('--plot', help='timeline and task-time plot (PNG)')
    p.add_argument('--plot-user', help='user whose timeline is drawn (default: the first)')
    p.add_argument('--no-progress', action='store_true', help='hide the progress bar')

    p = sub.add_parser('predict', help='next secondary step after a history of tokens')
    p.add_argument('--model', required=True)
    p.add_argument('--method', default='two-stage', choices=METHODS)
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--horizon', type=_positive_int, default=None,
                   help='also print the next K steps (the /assembly/predicted_steps text)')
    p.add_argument('tokens', nargs='*', help='primary and secondary tokens in the order performed')

    p = sub.add_parser('plot', help='dendrograms and event sequences of a trained model')
    p.add_argument('--model', required=True)
    p.add_argument('--out-dir', required=True)

    p = sub.add_parser('generate', help='synthetic bookcase users (seeded)')
    p.add_argument('--users', type=int, default=18)
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--out', required=True, help='demonstration CSV to write')

    p = sub.add_parser('replay', help='publish a recorded session bag into the live topics')
    p.add_argument('bag', help='rosbag2 directory (MCAP or sqlite3)')
    p.add_argument('--rate', type=float, default=1.0, help='playback rate (2 = twice as fast)')
    p.add_argument('--topics', type=_csv_list, default=None,
                   help='only these topics (default: the action topics)')

    p = sub.add_parser('plan', help='plan a fetch of one part for the Kinova Gen2 arm')
    p.add_argument('part', help='part type to fetch')
    p.add_argument('--from', dest='from_joints', help='start joints: 6 comma-separated radians')
    p.add_argument('--out', required=True, help='plan JSON to write')
    p.add_argument('--plot', help='joint position and velocity plot (PNG)')
    p.add_argument('--workcell', help='workcell YAML (default: bundled)')
    p.add_argument('--urdf', help='arm URDF (default: bundled j2n6s300)')
    p.add_argument('--task', help='task name whose parts are used (default: any)')

    p = sub.add_parser('demo', help='train, bring the nodes up and replay a bundled session')
    p.add_argument('--rate', type=float, default=1.0, help='replay rate (1: the recorded pace)')
    p.add_argument('--work-dir', default='out/demo', help='where the model and recordings go')

    p = sub.add_parser('bag', help='session bag tools')
    bag_sub = p.add_subparsers(dest='bag_command', required=True)
    p = bag_sub.add_parser('recover', help='rewrite unfinished bags (a recorder killed '
                           'mid-session) into complete, indexed ones')
    p.add_argument('bags', nargs='+', metavar='BAG', help='bag directory or MCAP file')

    p = sub.add_parser('bench', help='benchmarks that print numbers')
    p.add_argument('target', choices=list(BENCHES))
    p.add_argument('--sizes', type=lambda s: [int(x) for x in _csv_list(s)],
                   default=[23, 1000, 10000], help='engine: numbers of demonstrations')
    p.add_argument('--count', type=int, default=1000, help='ros: primary actions to time')
    return parser


COMMANDS = {
    'train': 'assembly_assist.cli.method_commands:train',
    'evaluate': 'assembly_assist.cli.method_commands:evaluate',
    'predict': 'assembly_assist.cli.method_commands:predict',
    'plot': 'assembly_assist.cli.method_commands:plot',
    'generate': 'assembly_assist.cli.method_commands:generate',
    'replay': 'assembly_assist.ros.replay:run',
    'plan': 'assembly_assist.cli.plan:run',
    'demo': 'assembly_assist.cli.demo:run',
    'bag': 'assembly_assist.cli.bag:run',
    'simulate': 'assembly_assist.cli.simulate:run',
}
BENCHES = {
    'engine': 'assembly_assist.bench.engine:run',
    'ros': 'assembly_assist.bench.ros:run',
    'planner': 'assembly_assist.bench.planner:run',
    'simulate': 'assembly_assist.bench.simulation:run',
    'collision': 'assembly_assist.bench.collision:run',
}


def _load(target):
    module, function = target.split(':')
    return getattr(importlib.import_module(module), function)


def main(argv=None):
    """Entry point of the ``assembly_assist`` console script; returns the exit code."""
    args = build_parser().parse_args(argv)
    target = BENCHES[args.target] if args.command == 'bench' else COMMANDS[args.command]
    return _load(target)(args)


if __name__ == '__main__':
    sys.exit(main())
