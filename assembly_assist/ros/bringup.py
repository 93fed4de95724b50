"""assist_bringup: start infer_node and fetch_planner_node (and the simulated arm) together.

Launch is not available, so this plain entry point starts each node as a child process in its
own process group, passes the parameters on, and on Ctrl-C (SIGINT) or SIGTERM stops them all
with SIGINT (SIGKILL after a timeout). When a node exits by itself the others are stopped too.
Every node asked for is started: one that cannot start (its module does not import, a bad
model or workcell) exits non-zero, and then the others are stopped and bringup exits with its code.

    assist_bringup [--model M.json] [--params-file F.yaml ...] [--sim-arm]
                   [-p name:=value ...] [--ros-args ...]

``-p`` parameters and everything after ``--ros-args`` go to every node (parameters are matched by
name, so e.g. a topic name set once reaches all nodes); ``--model`` only to infer_node.
"""
from __future__ import annotations

import argparse
import signal
import sys
import time

from assembly_assist.ros.processes import (
    local_ros_env,
    module_command,
    start_process,
    stop_process,
)

NODES = (  # executable, module, started only with --sim-arm
    ('infer_node', 'assembly_assist.ros.infer_node', False),
    ('fetch_planner_node', 'assembly_assist.ros.fetch_planner_node', False),
    ('sim_arm_node', 'assembly_assist.ros.sim_arm_node', True),
)


def build_parser():
    """The argument parser of assist_bringup (arguments after --ros-args are not parsed)."""
    parser = argparse.ArgumentParser(prog='assist_bringup', description=__doc__.split('\n')[0])
    parser.add_argument('--model', help='model JSON for infer_node (default: bundled)')
    parser.add_argument('--params-file', action='append', default=[],
                        help='ROS parameters YAML for all nodes (repeatable)')
    parser.add_argument('--sim-arm', action='store_true', help='also start sim_arm_node')
    parser.add_argument('-p', '--param', action='append', default=[], metavar='NAME:=VALUE',
                        help='parameter for all nodes (repeatable)')
    parser.add_argument('--stop-timeout', type=float, default=10.0,
                        help='s to wait for a node after SIGINT before SIGKILL')
    return parser


def node_arguments(executable, args, ros_args):
    """The --ros-args of one node."""
    out = ['--ros-args']
    for path in args.params_file:
        out += ['--params-file', path]
    for param in args.param:
        out += ['-p', param]
    if executable == 'infer_node' and args.model:
        out += ['-p', f'model:={args.model}']
    return out + list(ros_args)


def nodes_to_start(sim_arm):
    """[(executable, module)] of the nodes to start: all of NODES, sim_arm_node with sim_arm."""
    return [(executable, module) for executable, module, needs_sim_arm in NODES
            if sim_arm or not needs_sim_arm]


def main(argv=None):
    """Run the nodes until a signal or until one of them exits; the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    split = argv.index('--ros-args') if '--ros-args' in argv else len(argv)
    args = build_parser().parse_args(argv[:split])
    ros_args = argv[split + 1:]

    def log(text):
        print(f'assist_bringup: {text}', file=sys.stderr, flush=True)

    stopping = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda number, frame: stopping.append(number))
    env = local_ros_env()
    children = {}
    for executable, module in nodes_to_start(args.sim_arm):
        command = module_command(module, node_arguments(executable, args, ros_args))
        children[executable] = start_process(command, env=env)
        log(f'started {executable} (pid {children[executable].pid})')
    exited = None
    while not stopping and exited is None:
        exited = next((name for name, child in children.items() if child.poll() is not None),
                      None)
        time.sleep(0.05)
    if exited is not None:
        log(f'{exited} exited with code {children[exited].returncode}; stopping the others')
    codes = {name: stop_process(child, args.stop_timeout) for name, child in children.items()}
    log('stopped: ' + ', '.join(f'{name} ({code})' for name, code in codes.items()))
    if exited is not None:
        return codes[exited] or 1
    return 0 if all(code == 0 for code in codes.values()) else 1


if __name__ == '__main__':
    sys.exit(main())
