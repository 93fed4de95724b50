"""Fixtures shared by every layer's tests: the shelf-game task, its demonstrations, a model.

Tests under ros/ run over real DDS and are marked ``ros`` (``pytest -m 'not ros'`` runs the rest);
where rclpy is not installed they are not collected.
"""
import os
import sys

import pytest

from assembly_assist.io.demonstrations import load_demonstrations
from assembly_assist.io.model_file import load_model, save_model
from assembly_assist.io.task_file import load_task
from assembly_assist.method.model import train

from helpers import DEMOS, HELD_OUT, TASK

# Every process a test starts keeps DDS on loopback (the ROS tests set their own domain ids).
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', '70')
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)     # the venv, as the Makefile sets it

ROS_TESTS = os.path.join(os.path.dirname(__file__), 'ros')
try:
    import rclpy  # noqa: F401
except ImportError:
    collect_ignore = ['ros']


def pytest_collection_modifyitems(items):
    """Mark every test under ros/ with ``ros``."""
    for item in items:
        if str(item.path).startswith(ROS_TESTS + os.sep):
            item.add_marker(pytest.mark.ros)


@pytest.fixture(scope='session')
def task():
    return load_task(TASK)


@pytest.fixture(scope='session')
def demos(task):
    return load_demonstrations([DEMOS], task)


@pytest.fixture(scope='session')
def held_out(demos):
    """The held-out user's demonstration."""
    return next(d for d in demos if d.user == HELD_OUT)


@pytest.fixture(scope='session')
def model_path(task, demos, tmp_path_factory):
    """A model trained on every shelf-game user but the held-out one."""
    path = tmp_path_factory.mktemp('model') / 'shelf_game.json'
    save_model(train(task, [d for d in demos if d.user != HELD_OUT]), path)
    return path


@pytest.fixture(scope='session')
def model(model_path):
    return load_model(model_path)
