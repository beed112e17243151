"""Fixtures for tests that start ROS nodes (see rostest.py)."""

import pytest

import rostest
from rostest import Client, Processes, new_domain, use_domain


@pytest.fixture
def domain() -> int:
    """The test's own ROS domain (rostest: from the run's ROS_DOMAIN_ID)."""
    if rostest.BLOCK is None:
        pytest.exit(rostest.BLOCK_ERROR, returncode=pytest.ExitCode.USAGE_ERROR)
    return new_domain()


@pytest.fixture
def in_domain(domain, monkeypatch) -> int:
    """The test's domain in this process's environment (and DDS on loopback), for run_experiment."""
    return use_domain(monkeypatch, domain)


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


def pytest_report_header(config):
    if rostest.BLOCK is None:
        return f"ROS domains: {rostest.BLOCK_ERROR}"
    return f"ROS domains: {rostest.BLOCK[0]}-{rostest.BLOCK[-1]} (rostest.py)"


# Tests that start ROS nodes (or colcon) are marked "ros"; `make test-fast` runs the rest (-m "not ros"):
# the physics, the controller laws, the protocol, bags and analysis, in about a minute.
ROS_MODULES = {"test_nodes.py", "test_node_failures.py", "test_recording.py", "test_packaging.py"}
ROS_FIXTURES = {"procs", "client", "domain"}


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.path.name in ROS_MODULES or ROS_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.ros)
