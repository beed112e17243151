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
def client(domain):
    c = Client(domain)
    yield c
    c.close()
