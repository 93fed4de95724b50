"""assist_bringup starts the nodes, passes parameters on and stops them all; the demo runs."""

import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import re  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

from assembly_assist.ros.processes import start_process, stop_process  # noqa: E402

from ros_helpers import launcher, module_domain, node_env  # noqa: E402

DOMAIN_ID = module_domain(14)


def started_pids(log):
    return {name: int(pid) for name, pid in re.findall(r'started (\w+) \(pid (\d+)\)', log)}


def test_bringup_passes_parameters_and_stops_every_node(probe, model_path, tmp_path):
    log_path = tmp_path / 'bringup.log'
    with log_path.open('w') as log:
        proc = start_process(
            [
                str(launcher('assist_bringup')),
                '--sim-arm',
                '--model',
                str(model_path),
                '-p',
                'confidence_threshold:=0.99',
                '--ros-args',
                '--log-level',
                'info',
            ],
            env=node_env(DOMAIN_ID),
            stdout=log,
            stderr=log,
        )
        try:
            assert probe.spin_until(lambda: probe.predictions, 30), log_path.read_text()
            assert probe.predictions == ['']  # the -p threshold reached infer_node
            proc.send_signal(signal.SIGTERM)
            assert proc.wait(30) == 0
        finally:
            stop_process(proc)
    output = log_path.read_text()
    pids = started_pids(output)
    assert set(pids) == {'infer_node', 'fetch_planner_node', 'sim_arm_node'}, output
    assert 'skipping' not in output
    stopped = re.search(r'stopped: (.*)', output)
    assert stopped, output
    assert stopped.group(1) == 'infer_node (0), fetch_planner_node (0), sim_arm_node (0)'
    assert all(not Path(f'/proc/{pid}').exists() for pid in pids.values())
    assert 'Traceback' not in output


def test_bringup_stops_when_a_node_cannot_start(tmp_path):
    result = subprocess.run(
        [str(launcher('assist_bringup')), '--model', str(tmp_path / 'missing.json')],
        env=node_env(DOMAIN_ID),
        capture_output=True,
        text=True,
        timeout=60,
        start_new_session=True,
    )
    assert result.returncode != 0
    assert 'infer_node: ' in result.stderr and 'infer_node exited with code 1' in result.stderr
    assert all(not Path(f'/proc/{pid}').exists() for pid in started_pids(result.stderr).values())


def test_demo_runs_end_to_end(tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            '-m',
            'assembly_assist.cli.main',
            'demo',
            '--rate',
            '20',
            '--work-dir',
            str(tmp_path),
        ],
        env=node_env(DOMAIN_ID),
        capture_output=True,
        text=True,
        timeout=120,
        start_new_session=True,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    lines = [line for line in result.stdout.splitlines() if line.strip().startswith('t=')]
    assert len(lines) == 12
    summary = re.search(
        r'demo: (\d+)/12 steps predicted correctly .*bringup exited with code (-?\d+)',
        result.stdout,
    )
    assert summary, result.stdout + result.stderr
    # the held-out user gets 11/12 with the default seed; 9 leaves room, 0/12 does not pass
    assert int(summary.group(1)) >= 9, result.stdout + result.stderr
    assert int(summary.group(2)) == 0, result.stdout + result.stderr
    assert list((tmp_path / 'recordings').iterdir())
