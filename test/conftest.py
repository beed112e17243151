"""Fixtures for tests that start ROS nodes (see rostest.py)."""

import pytest

from rostest import Client, Processes, new_domain


@pytest.fixture
def domain() -> int:
    return new_domain()


@pytest.fixture
def procs(domain, tmp_path):
    p = Processes(domain, tmp_path)
    yield p
    p.stop_all()


@pytest.fixture
def client(domain, procs):
    c = Client(domain, procs)
    yield c
    c.close()


# Tests that start ROS nodes (or colcon) are marked "ros"; `make test-fast` runs the rest (-m "not ros"):
# the physics, the controller laws, the protocol, bags and analysis, in about a minute.
ROS_MODULES = {"test_nodes.py", "test_node_failures.py", "test_recording.py", "test_packaging.py"}
ROS_FIXTURES = {"procs", "client", "domain"}


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.path.name in ROS_MODULES or ROS_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.ros)
