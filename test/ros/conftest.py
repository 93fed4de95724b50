"""Fixtures of the ROS tests: infer_node processes and a DDS probe (see ros_helpers)."""
import pytest

from ros_helpers import NodeProcess, Probe


@pytest.fixture
def start_node(tmp_path, request):
    """Start node processes (``start_node(*ros_args)``); all are stopped afterwards."""
    domain_id = request.module.DOMAIN_ID
    started = []

    def start(*args, name='infer_node'):
        node = NodeProcess(name, args, domain_id, tmp_path / f'{name}_{len(started)}.log')
        started.append(node)
        return node

    yield start
    for node in started:
        node.stop()


@pytest.fixture
def probe(request):
    probe = Probe(request.module.DOMAIN_ID)
    yield probe
    probe.close()
