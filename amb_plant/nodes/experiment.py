"""``amb experiment``: plant and controller as separate processes over DDS, run, stop, summarise.

The plant runs ``sim.duration`` of logical time from eq 8's initial conditions and applies the
configured shock (shock.kind at shock.time), exactly as ``amb sim``; it writes its summary as JSON and
exits. The controller is stopped by pid afterwards. Progress comes from the plant's /diagnostics.

Recording (``bag``) is done by the plant node itself rather than by a recorder node: it writes each
message it publishes or receives in the same step, stamped with logical time, so in lockstep the bag
holds exactly one sensor and one command message per tick whatever the load (a separate subscriber can
fall behind or drop), and no third process competes for this machine's two cores.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from ..bag import STORAGES, BagError
from ..params import Config, ParameterError
from .plant_node import MODES

STOP_WAIT = 10.0  # s to wait for a process to end after SIGINT before SIGKILL


def params_file(cfg: Config, plant: dict, path: Path) -> Path:
    """A ROS 2 params file: the Config for every node (/**), then the plant's own settings."""
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": dict(cfg.items())},
                                    "plant": {"ros__parameters": plant}}, sort_keys=False))
    return path


def node_command(name: str, params: Path) -> list[str]:
    return [sys.executable, "-m", f"amb_plant.nodes.{name}_node", "--ros-args", "--params-file", str(params)]


def stop(proc: subprocess.Popen, sig: int = signal.SIGINT) -> int:
    """Stop one started process by its own pid: ``sig``, then SIGKILL after STOP_WAIT s."""
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(STOP_WAIT)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def run_experiment(cfg: Config, mode: str = "lockstep", plant_params: dict | None = None,
                   progress: bool = False, workdir: Path | None = None, bag: str | Path | None = None,
                   storage: str = "mcap", force: bool = False) -> dict:
    """Run one experiment and return the plant's summary (``amb sim``'s keys, plus mode and ticks_per_s).

    plant_params: extra plant node parameters (e.g. {"timeout_policy": "zero"}). bag: record every
    topic there (rosbag2, ``storage`` mcap or sqlite3; an existing bag only with ``force``). ROS_DOMAIN_ID
    and ROS_AUTOMATIC_DISCOVERY_RANGE are taken from the environment (range LOCALHOST unless set).
    """
    if mode not in MODES:
        raise ParameterError(f"--mode {mode!r} is not allowed: one of {', '.join(MODES)}")
    recording = {}
    if bag is not None:
        bag = Path(bag).resolve()
        if storage not in STORAGES:
            raise ParameterError(f"--storage {storage!r} is not allowed: one of {', '.join(STORAGES)}")
        if bag.exists() and not force:
            raise BagError(f"bag {str(bag)!r} exists already: not overwriting it without --force")
        if not bag.parent.is_dir():
            raise BagError(f"bag {str(bag)!r}: directory {str(bag.parent)!r} does not exist")
        recording = {"bag": str(bag), "bag_storage": storage, "bag_force": force}
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    with tempfile.TemporaryDirectory(prefix="amb_experiment_", dir=workdir) as tmp:
        tmp = Path(tmp)
        summary_path = tmp / "summary.json"
        own = {"mode": mode, "exit_at_end": True, "summary_path": str(summary_path), "diagnostics_period": 0.5,
               **recording, **(plant_params or {})}
        params = params_file(cfg, own, tmp / "params.yaml")
        logs = {n: open(tmp / f"{n}.log", "w+") for n in ("plant", "controller")}
        procs: dict[str, subprocess.Popen] = {}
        previous = signal.signal(signal.SIGTERM, _interrupt)   # SIGTERM ends the run like Ctrl-C
        try:
            if mode != "internal":
                procs["controller"] = subprocess.Popen(node_command("controller", params), env=env,
                                                       stdout=logs["controller"], stderr=subprocess.STDOUT)
            procs["plant"] = subprocess.Popen(node_command("plant", params), env=env,
                                              stdout=logs["plant"], stderr=subprocess.STDOUT)
            _follow(procs["plant"], cfg, progress)
        except KeyboardInterrupt:
            print("amb: interrupted: stopping the plant (it writes what it has)", file=sys.stderr)
        finally:
            signal.signal(signal.SIGTERM, previous)
            code = stop(procs["plant"]) if "plant" in procs else None
            if "controller" in procs:
                stop(procs["controller"])
            logs["plant"].seek(0)
            tail = logs["plant"].read()[-2000:]
            for f in logs.values():
                f.close()
        if not summary_path.is_file():
            raise RuntimeError(f"the plant ended (exit code {code}) without a summary; its log ends:\n{tail}")
        return json.loads(summary_path.read_text())


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _follow(plant: subprocess.Popen, cfg: Config, progress: bool) -> None:
    """Wait for the plant to exit; with ``progress``, a bar of logical time from its /diagnostics."""
    if not progress:
        plant.wait()
        return
    from tqdm import tqdm

    bar = tqdm(total=round(cfg["sim.duration"], 6), unit="s", desc="experiment", leave=False,
               bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s logical [{elapsed}]")
    watcher = _DiagnosticsWatcher()
    try:
        while plant.poll() is None:
            t = watcher.sim_time(0.2)
            if t is not None:
                bar.update(max(0.0, t - bar.n))
    finally:
        watcher.close()
        bar.close()


class _DiagnosticsWatcher:
    """A small rclpy node reading the plant's sim_time_s from /diagnostics."""

    def __init__(self):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor

        from .. import interface as I

        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = rclpy.create_node("amb_experiment", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.latest = None
        self.node.create_subscription(DiagnosticArray, I.DIAGNOSTICS, self._on_diag, 10)

    def _on_diag(self, msg) -> None:
        for status in msg.status:
            if status.name.endswith(": plant"):
                values = {kv.key: kv.value for kv in status.values}
                self.latest = float(values.get("sim_time_s", "nan"))

    def sim_time(self, timeout: float) -> float | None:
        end = time.perf_counter() + timeout
        while time.perf_counter() < end:
            self.executor.spin_once(timeout_sec=max(0.0, end - time.perf_counter()))
        return self.latest

    def close(self) -> None:
        self.node.destroy_node()
        self.context.try_shutdown()
