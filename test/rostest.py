"""Helpers for tests that start ROS nodes: DDS kept on loopback, a fresh domain per test, every process
started here stopped by its own pid, and a small client node for services, topics and parameters."""

from __future__ import annotations

import itertools
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
_BASE = int(os.environ.get("ROS_DOMAIN_ID") or random.randint(1, 100))
_NEXT = itertools.count(1)


def new_domain() -> int:
    """A domain ID for one test: the run's ROS_DOMAIN_ID moved on per test, kept in 1..101."""
    return 1 + (_BASE + next(_NEXT)) % 101


def ros_env(domain: int) -> dict:
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED="1")
    return env


class Processes:
    """Processes started by one test; ``stop_all`` ends each by its pid (SIGINT, then SIGKILL)."""

    def __init__(self, domain: int, tmp: Path):
        self.domain, self.tmp, self.procs = domain, tmp, []

    def start(self, argv: list[str], name: str, env: dict | None = None, cwd: Path = ROOT) -> subprocess.Popen:
        log = open(self.tmp / f"{name}.log", "w")
        p = subprocess.Popen(argv, env={**ros_env(self.domain), **(env or {})}, stdout=log, stderr=subprocess.STDOUT,
                             cwd=cwd)
        p.log_path = self.tmp / f"{name}.log"
        self.procs.append(p)
        return p

    def node(self, which: str, params: dict, name: str | None = None) -> subprocess.Popen:
        """Start amb_plant's plant or controller node with ``params`` (a params file for /**)."""
        path = self.tmp / f"{name or which}.yaml"
        path.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}))
        return self.start([sys.executable, "-m", f"amb_plant.nodes.{which}_node", "--ros-args", "--params-file",
                           str(path)], name or which)

    def stop_all(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in self.procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def log_of(p: subprocess.Popen) -> str:
    return Path(p.log_path).read_text()


def wait_exit(p: subprocess.Popen, timeout: float) -> int:
    try:
        return p.wait(timeout)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"process did not end within {timeout} s; log:\n{log_of(p)[-3000:]}") from None


def read_json(path: Path, timeout: float = 30.0) -> dict:
    end = time.time() + timeout
    while not path.is_file():
        if time.time() > end:
            raise AssertionError(f"{path} was not written")
        time.sleep(0.05)
    return json.loads(path.read_text())


class Client:
    """An rclpy node in the test's domain (its own context) to call services and set parameters."""

    def __init__(self, domain: int):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = rclpy.create_node("amb_test_client", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def call(self, srv_type, name: str, request=None, timeout: float = 20.0, attempts: int = 3):
        """Call and wait for the answer. The request is sent again (``attempts`` in all) if no answer comes
        within ``timeout`` / ``attempts``: on a loaded machine DDS may not have matched the server's reply
        writer to this client's reader when the (fast) answer goes out, and rmw_fastrtps then drops it.
        The services called here can take the same request twice."""
        client = self.node.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise AssertionError(f"service {name} not available within {timeout} s")
            for _ in range(attempts):
                future = client.call_async(request or srv_type.Request())
                self.executor.spin_until_future_complete(future, timeout_sec=timeout / attempts)
                if future.done():
                    return future.result()
                client.remove_pending_request(future)
            raise AssertionError(f"service {name} did not answer within {timeout} s ({attempts} requests)")
        finally:
            self.node.destroy_client(client)

    def set_parameters(self, node: str, values: dict, timeout: float = 20.0):
        from rclpy.parameter import Parameter
        from rclpy.parameter_client import AsyncParameterClient

        client = AsyncParameterClient(self.node, node)
        if not client.wait_for_services(timeout_sec=timeout):
            raise AssertionError(f"parameter services of {node} not available")
        future = client.set_parameters([Parameter(k, value=v) for k, v in values.items()])
        self.executor.spin_until_future_complete(future, timeout_sec=timeout)
        return future.result().results

    def plant_statuses(self) -> list:
        """The plant's /diagnostics statuses (DiagnosticStatus), appended as the client spins."""
        from diagnostic_msgs.msg import DiagnosticArray

        seen = []

        def on_diagnostics(msg):
            seen.extend(s for s in msg.status if s.name.endswith(": plant"))

        self.node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 10)
        return seen

    def spin_until(self, predicate, timeout: float, what: str):
        end = time.time() + timeout
        while time.time() < end:
            value = predicate()
            if value:
                return value
            self.executor.spin_once(timeout_sec=0.05)
        raise AssertionError(f"timed out after {timeout} s waiting for {what}")

    def close(self) -> None:
        self.node.destroy_node()
        self.context.try_shutdown()
