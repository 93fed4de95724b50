"""Start-up checks shared by the nodes (node_util): params files, parameter ranges."""
import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import pytest  # noqa: E402

from assembly_assist.ros.infer_node import PARAMETERS, InferNode  # noqa: E402
from assembly_assist.ros.node_util import (  # noqa: E402
    LogThrottle,
    ParamsFileError,
    check_params_files,
    params_files,
    run_node,
)

from ros_helpers import module_domain  # noqa: E402

DOMAIN_ID = module_domain(15)

PARAMS = {
    'yaml error': ('infer_node:\n  ros__parameters: [\n', 'YAML error at line 3'),
    'a list': ('- seed\n- 3\n', 'not a mapping'),
    'a scalar': ('infer_node\n', 'not a mapping'),
    'empty': ('', 'not a mapping'),
    'no ros__parameters': ('infer_node:\n  seed: 3\n', 'ros__parameters'),
    'another node': ('other_node:\n  ros__parameters:\n    seed: 3\n',
                     'no section for infer_node'),
}


@pytest.mark.parametrize('name', PARAMS)
def test_a_bad_params_file_is_one_line_and_exit_code_1(name, tmp_path, capsys):
    text, message = PARAMS[name]
    path = tmp_path / 'params.yaml'
    path.write_text(text)
    with pytest.raises(ParamsFileError, match=message):
        check_params_files(['infer_node', '--ros-args', '--params-file', str(path)], 'infer_node')
    assert run_node(InferNode, (), 'infer_node',
                    ['infer_node', '--ros-args', '--params-file', str(path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('infer_node: error: params file ')
    assert message in err[0]


@pytest.mark.parametrize('key', ['infer_node', '/infer_node', '/**', '/ns/infer_node', '/*',
                                 'fetch_planner_node'])
def test_a_params_file_for_this_node_or_another_of_ours_is_accepted(key, tmp_path):
    path = tmp_path / 'params.yaml'
    path.write_text(f'{key}:\n  ros__parameters:\n    seed: 3\n')
    check_params_files(['x', '--ros-args', '--params-file', str(path)], 'infer_node')


def test_params_files_are_those_of_the_ros_args():
    assert params_files(['x', '--params-file', 'a', '--ros-args', '--params-file', 'b', '--',
                         '--params-file', 'c', '--ros-args', '-p', 'x:=1',
                         '--params-file', 'd']) == ['b', 'd']


def out_of_range(parameter):
    """Values just outside a ranged parameter's bounds."""
    step = 0.5 if isinstance(parameter.default, float) else 1
    return [parameter.low - step, parameter.high + step]


def ranged(table):
    return [(name, value) for name, parameter in table.items() if parameter.low is not None
            for value in out_of_range(parameter)]


@pytest.mark.parametrize('name, value', ranged(PARAMETERS))
def test_every_ranged_parameter_of_infer_node_is_refused_out_of_range(name, value, capsys,
                                                                        monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', str(DOMAIN_ID))
    assert run_node(InferNode, (), 'infer_node',
                    ['infer_node', '--ros-args', '-p', f'{name}:={value}']) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('infer_node: error: ') and name in err[0], err


def test_log_throttle_logs_a_warning_once_per_interval_and_counts_the_rest():
    throttle = LogThrottle(10.0, max_keys=2)
    assert throttle.allow('a', 0.0) and not throttle.allow('a', 9.9)
    assert throttle.allow('a', 10.0)                     # the next interval
    assert throttle.allow('b', 10.0)
    assert not throttle.allow('c', 15.0)                 # two distinct ones already this interval
    assert throttle.allow('c', 20.1)                     # 'a' and 'b' are old by then
    assert throttle.suppressed == 2


class _Idle:
    """A node stand-in for run_node: nothing to spin."""

    def destroy_node(self):
        pass


def test_a_message_that_cannot_be_taken_while_shutting_down_is_a_clean_stop(monkeypatch,
                                                                            capsys):
    """rclpy can raise RuntimeError from take_message once Ctrl-C shut the context down."""
    import rclpy

    from assembly_assist.ros import node_util
    monkeypatch.setenv('ROS_DOMAIN_ID', str(DOMAIN_ID))

    def interrupted(node):
        rclpy.shutdown()  # what rclpy's SIGINT handler does before the take fails
        raise RuntimeError("Unable to convert call argument '0' to Python object")

    monkeypatch.setattr(node_util.rclpy, 'spin', interrupted)
    assert run_node(_Idle, (), 'infer_node', ['infer_node']) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["infer_node: stopped while taking a message: Unable to convert call "
                   "argument '0' to Python object"]

    def bug(node):
        raise RuntimeError('a bug in a callback')

    monkeypatch.setattr(node_util.rclpy, 'spin', bug)
    with pytest.raises(RuntimeError, match='a bug in a callback'):
        run_node(_Idle, (), 'infer_node', ['infer_node'])
