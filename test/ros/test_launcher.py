"""'ros2 run assembly_assist infer_node' finds the installed launcher, and it runs."""
import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import subprocess  # noqa: E402

import pytest  # noqa: E402
import yaml  # noqa: E402

from helpers import ROOT
from ros_helpers import launcher, module_domain, node_env  # noqa: E402

DOMAIN_ID = module_domain(13)


def test_every_node_has_a_launcher_where_ros2_run_looks():
    for name in ('infer_node', 'fetch_planner_node', 'sim_arm_node', 'assist_bringup'):
        path = launcher(name)
        assert path.is_file() and os.access(path, os.X_OK), f'{path} is not executable'


def test_launcher_runs_with_the_params_file_and_stops_on_sigint(start_node, probe, model_path,
                                                                 tmp_path):
    params = yaml.safe_load((ROOT / 'config/infer_node.yaml').read_text())
    values = params['infer_node']['ros__parameters']
    values.update(model=str(model_path), confidence_threshold=0.99)
    params_file = tmp_path / 'infer_node.yaml'
    params_file.write_text(yaml.safe_dump(params))
    node = start_node('--ros-args', '--params-file', str(params_file))
    assert probe.spin_until(lambda: probe.predictions, 20), node.output()
    assert probe.predictions == ['']       # abstains: the file's threshold is above 0.45
    assert node.stop() == 0
    assert 'Traceback' not in node.output()


@pytest.mark.parametrize('name, parameter', [('infer_node', 'seed:=abc'),
                                             ('sim_arm_node', 'workcell:=5')])
def test_a_parameter_of_the_wrong_type_is_one_line_and_exit_code_1(name, parameter):
    result = subprocess.run([str(launcher(name)), '--ros-args', '-p', parameter],
                            env=node_env(DOMAIN_ID), capture_output=True, text=True, timeout=60,
                            start_new_session=True)
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'{name}: error: '), result.stderr
    assert parameter.split(':=')[0] in result.stderr


@pytest.mark.parametrize('node', ['infer_node', 'fetch_planner_node', 'sim_arm_node'])
def test_each_params_file_sets_every_parameter_of_its_node(node):
    """config/<node>.yaml lists every declared parameter with its default (infer_node: not the
    model, left to the bundled one)."""
    import importlib

    module = importlib.import_module(f'assembly_assist.ros.{node}')
    name = {'fetch_planner_node': 'fetch_planner', 'sim_arm_node': 'sim_arm'}.get(node, node)
    values = yaml.safe_load((ROOT / f'config/{name}.yaml').read_text())[node]['ros__parameters']
    declared = set(module.PARAMETERS) - ({'model'} if node == 'infer_node' else set())
    assert set(values) == declared
    for key, value in values.items():
        assert value == module.PARAMETERS[key].default, key
