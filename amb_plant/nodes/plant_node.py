"""The plant node: amb_plant.Plant at a fixed logical rate, its sensors, shocks and contact over ROS 2.

Topics, types and units: amb_plant.interface (and the README's interface contract). Sync modes:

- lockstep: publish sample k, then wait for the command stamped with sample k. With
  controller.delay_samples = 1 the wait overlaps the integration of tick k, which uses the answer to
  sample k - 1, exactly as ``amb sim``. A command missing after ``command_timeout`` s applies
  ``timeout_policy``; the plant then runs on without waiting until a controller answers again
  (amb_plant.commands: the protocol, its counts and the controller's losses).
- realtime: paced to the wall clock, holds the newest command; measures its age and the tick lateness.
- internal: the configured controller law runs in-process (the compiled PID when it is exactly the law,
  amb_controller.laws.compiled); topics are still published.

Lockstep and realtime start (and start again after ~/reset) once a controller reads amb/sensor and
writes amb/command. A second publisher on amb/command or a second plant on amb/sensor is warned
about, counted and flagged in the summary (``interference``).
"""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, Temperature
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger

from amb_controller import laws
from amb_controller.pid import STATE_SIZE, PIDGains

from .. import interface as I
from .. import kernel as K
from ..bag import BagError, BagWriter, bag_topic
from ..commands import POLICIES, CommandProtocol
from ..events import episodes_as_dicts
from ..jsonio import dumps
from ..params import ParameterError
from ..plant import Plant, shock_text
from ..preflight import check as preflight
from ..results import RunningRecord, window_outcome
from ..simulator import controller_label, schedule_shock
from ..thermal import MaxRiseTable
from .parameters import NodeParam, NodeParameters
from .runtime import LATCHED, RELIABLE, STOP, run_node, running

MODES = ("lockstep", "realtime", "internal")
OWN = (
    NodeParam("mode", "lockstep", "", "sync mode, read at start", choices=MODES, read_only=True),
    NodeParam("command_timeout", 1.0, "s", "lockstep: wall time to wait for the command answering a sample; "
              "realtime: wall time without a valid command after which the controller counts as lost",
              lo=1e-4, hi=3600.0),
    NodeParam("timeout_policy", "hold", "", "command missing: hold the last one, zero (AMB off: the "
              "rotor drops) or stop the run", choices=POLICIES),
    NodeParam("state_decimation", 1, "ticks", "publish amb/state every N ticks", lo=1, hi=10**6),
    NodeParam("publish_decimation", 1, "ticks", "internal mode: publish amb/sensor and amb/contact every N ticks",
              lo=1, hi=10**6),
    NodeParam("flash_decimation", 100, "ticks", "publish amb/flash_temperature every N ticks in contact",
              lo=1, hi=10**6),
    NodeParam("flash_ambient", 20.0, "degC", "ambient temperature under the flash rise", lo=-273.15, hi=1e4),
    NodeParam("sensor_noise", 0.0, "m", "standard deviation of white sensor noise", lo=0.0, hi=0.01),
    NodeParam("sensor_quantum", 0.0, "m", "sensor resolution (0 = continuous)", lo=0.0, hi=0.01, smallest=1e-12),
    NodeParam("sensor_offset_x", 0.0, "m", "sensor offset on x", lo=-0.01, hi=0.01),
    NodeParam("sensor_offset_y", 0.0, "m", "sensor offset on y", lo=-0.01, hi=0.01),
    NodeParam("sensor_seed", 0, "", "seed of the sensor noise", lo=0, hi=2**31 - 1),
    NodeParam("start_paused", False, "", "start paused (resume with ~/pause false)"),
    NodeParam("exit_at_end", False, "", "exit after sim.duration instead of staying up, finished"),
    NodeParam("summary_path", "", "", "write the run's JSON summary here at the end (empty = do not)"),
    NodeParam("diagnostics_period", 1.0, "s", "wall time between /diagnostics messages", lo=0.01, hi=3600.0),
    NodeParam("bag", "", "", "record every plant and controller topic to this rosbag2 directory (empty = do not); "
              "after ~/reset the next run goes to <bag>_1, <bag>_2, ...", read_only=True),
    NodeParam("bag_storage", "mcap", "", "rosbag2 storage of the recording", choices=("mcap", "sqlite3"),
              read_only=True),
    NodeParam("bag_force", False, "", "overwrite an existing bag", read_only=True),
)
# The nodes spin rclpy's EventsExecutor (dispatch in C++; bench/bench_ros.py prints its round-trip rate
# next to the SingleThreadedExecutor's). It must always be spun with a timeout.
INTERNAL_CHUNK = 200  # ticks per compiled call in internal mode
TIMING_TICKS = 2**20  # realtime mode: lateness and command age statistics over the last this many ticks
WAIT_SLICE = 0.1      # s: longest single spin, so that a stop request is seen promptly
NOTE_EVERY = 5.0      # s between "waiting for a controller" log lines




class PlantNode(Node):
    """Thin ROS shell over amb_plant.Plant; ``run()`` drives it until the run ends or ROS shuts down."""

    def __init__(self, **kwargs):
        super().__init__(I.PLANT_NODE, allow_undeclared_parameters=True, **kwargs)
        self.params = NodeParameters(self, OWN)
        self.params.listeners.append(self._on_parameters)
        self.mode = self.params.values["mode"]
        self.executor_ = EventsExecutor(context=self.context)
        self.executor_.add_node(self)
        self.pub_clock = self.create_publisher(Clock, I.CLOCK, qos_profile_sensor_data)
        self.pub_sensor = self.create_publisher(JointState, I.SENSOR, RELIABLE)
        self.pub_contact = self.create_publisher(Vector3Stamped, I.CONTACT, RELIABLE)
        self.pub_state = self.create_publisher(JointState, I.STATE, RELIABLE)
        self.pub_flash = self.create_publisher(Temperature, I.FLASH, RELIABLE)
        self.pub_config = self.create_publisher(String, I.CONFIG, LATCHED)
        self.pub_diag = self.create_publisher(DiagnosticArray, I.DIAGNOSTICS, 10)
        self.sub_command = self.create_subscription(Vector3Stamped, I.COMMAND, self._on_command, RELIABLE)
        self.create_service(Trigger, "~/" + I.INJECT_SHOCK, self._srv_shock)
        self.create_service(Trigger, "~/" + I.CONTACT_STATE, self._srv_contact)
        self.create_service(Trigger, "~/" + I.RESET, self._srv_reset)
        self.create_service(SetBool, "~/" + I.PAUSE, self._srv_pause)
        self.msg_sensor = JointState(name=list(I.SENSOR_JOINTS))
        self.msg_sensor.header.frame_id = I.FRAME_ID
        self.msg_state = JointState(name=list(I.STATE_JOINTS))
        self.msg_state.header.frame_id = I.FRAME_ID
        self.msg_contact = Vector3Stamped()
        self.msg_contact.header.frame_id = I.FRAME_ID
        self.msg_clock = Clock()
        self.status_name = f"{self.get_fully_qualified_name()}: plant"
        self.paused = self.params.values["start_paused"]
        self._flash_key = None
        self.bag = None
        self.failed = ""           # set when the run failed (bag write, divergence): exit code FAILED
        self.received: list = []   # commands to record: (stamp [ns], message)
        self.runs = 0
        if self.params.values["bag"]:
            # controller topics and /diagnostics reach the bag through subscriptions, as raw CDR
            for msg_type, topic in ((Vector3Stamped, I.SYNCHRONOUS), (Vector3Stamped, I.HARMONIC),
                                    (DiagnosticArray, I.DIAGNOSTICS)):
                name = bag_topic(topic)
                self.create_subscription(msg_type, topic,
                                         lambda data, name=name: self._record(name, self._now_ns(), data),
                                         100, raw=True)
        self.start_run()

    # ---------------------------------------------------------------- run set-up
    def start_run(self) -> None:
        """(Re)start at tick 0 from the current parameters; counters, episodes and the bag are per run."""
        cfg = self.cfg = self.params.config
        self.notes = [*cfg.notes, *preflight(cfg)]
        for note in self.notes:
            self.get_logger().warning(note)
        self.plant = Plant(cfg)
        self.n = int(round(cfg["sim.duration"] * cfg["sim.rate_hz"]))
        self.rate = cfg["sim.rate_hz"]
        self.record = RunningRecord(cfg)   # the last sim.window of rows: memory does not grow with the run
        self.kick_tick, self.kick = schedule_shock(cfg, self.plant)
        self.delay = cfg["controller.delay_samples"]
        self.protocol = CommandProtocol(cfg["amb.bias_voltage"], lockstep=self.mode == "lockstep",
                                        policy=self.params.values["timeout_policy"])
        self.counts = {"rejected_service_calls": 0, "shocks": 0}
        self.interference = {"command_publishers_max": 0, "sensor_publishers_max": 0}
        self.pending = (0.0, 0.0)       # delay 1: the answer to the previous sample
        self.finished = False
        self.end_reason = ""
        self.queued_shock = None
        self.reset_requested = False
        self.waiting = self.mode != "internal"   # for a controller, before the first tick
        self.wait_since = time.perf_counter()
        self.last_note = self.wait_since
        if self.mode == "realtime":     # timing of the last TIMING_TICKS ticks
            self.lateness = np.full(min(self.n, TIMING_TICKS), np.nan)
            self.command_age = np.full(min(self.n, TIMING_TICKS), np.nan)
        self.wall = 0.0
        self.rng = np.random.default_rng(self.params.values["sensor_seed"])
        self.law = None
        if self.mode == "internal":
            self._build_law(cfg)
            self.chunk = np.full((INTERNAL_CHUNK, len(K.REC_COLUMNS)), np.nan)
            self.window = None          # the publish_decimation window being gathered (internal mode)
        key = tuple(cfg[k] for k in ("R_r", "R_b", "l_b", "E_r", "E_b", "nu_r", "nu_b", "K_r", "K_b",
                                      "kappa_r", "kappa_b", "mu", "Omega", "flash.omega_c"))
        if key != self._flash_key:      # built again only when what it depends on changed (0.5 s)
            self.flash_table = MaxRiseTable(cfg) if cfg["flash.omega_c"] or cfg["Omega"] else None
            self._flash_key = key
        self._open_bag()
        config = String(data=json.dumps(dict(cfg.items())))
        self.pub_config.publish(config)
        self._record_msg(I.CONFIG, 0, config)
        self.get_logger().info(f"{self.mode} run: {self.n} ticks at {self.rate:g} Hz ({cfg['sim.duration']:g} s), "
                               f"controller law {self.law_name()}" + (", paused" if self.paused else ""))

    def _build_law(self, cfg) -> None:
        """Internal mode: the compiled PID when it is exactly the configured law, else the law itself."""
        if laws.compiled(cfg):
            self.law = None
            self.gains = np.array(PIDGains.from_config(cfg).vector())
            self.pid_x, self.pid_y = np.zeros(STATE_SIZE + 1), np.zeros(STATE_SIZE + 1)
        else:
            self.law = laws.build(cfg)

    def law_name(self) -> str:
        """The law in internal mode (simulator.controller_label); in lockstep and realtime the plant does not
        know who answers (amb experiment fills in the law of the controller it started)."""
        return controller_label(self.cfg) if self.mode == "internal" else "external"

    def _on_parameters(self, names: set) -> None:
        """Internal mode: controller gains apply at the next chunk (state kept); the law by name, or
        switching harmonic compensation on or off, at ~/reset (logged)."""
        if self.mode != "internal" or not any(n.startswith("controller.") for n in names):
            return
        new = self.params.config
        if laws.compiled(new) != laws.compiled(self.cfg) or new["controller.law"] != self.cfg["controller.law"]:
            self.get_logger().info("controller law or harmonic switch changed: takes effect on ~/reset")
            return
        if self.law is None:
            self.gains[:] = PIDGains.from_config(new).vector()
        else:
            self.law.retune(new)
        self.get_logger().info(f"controller gains changed: {', '.join(sorted(names))} from tick {self.plant.tick}")

    # ---------------------------------------------------------------- main loop
    def run(self) -> None:
        spin = self.executor_.spin_once
        next_diag = time.perf_counter()
        started = None
        while running():
            if self.reset_requested:
                self.start_run()
                started = None
            if self.paused or self.finished or self.waiting:
                if self.finished and self.params.values["exit_at_end"]:
                    break
                spin(timeout_sec=0.05)
                if self.waiting:
                    self._check_controller()
                started = None
            else:
                if started is None:     # (re)started: wall time goes on from where it was, realtime re-paces
                    started = time.perf_counter() - self.wall
                    self.rt_origin = (time.perf_counter(), self.plant.tick)
                    self.last_command_wall = time.perf_counter()
                if self.mode == "internal":
                    self._internal_chunk()
                elif self.mode == "lockstep":
                    self._lockstep_tick()
                else:
                    self._realtime_tick()
                self.wall = time.perf_counter() - started
                if not self.finished:
                    if math.isfinite(self.plant.diverged_at):
                        self.failed = f"diverged at t = {self.plant.diverged_at:.6g} s"
                        self.get_logger().error(f"integration diverged at t = {self.plant.diverged_at:.6g} s "
                                                "(non-finite or runaway state): run stopped")
                        self.finish(self.failed)
                    elif self.plant.tick >= self.n:
                        self.finish("completed")
            now = time.perf_counter()
            if now >= next_diag:
                self._check_interference()
                self.publish_diagnostics()
                next_diag = now + self.params.values["diagnostics_period"]

    def _check_controller(self) -> None:
        """Lockstep and realtime start once a controller reads amb/sensor and writes amb/command."""
        if self.pub_sensor.get_subscription_count() and self.sub_command.get_publisher_count():
            self.waiting = False
            return
        now = time.perf_counter()
        if now - self.last_note > NOTE_EVERY:
            self.last_note = now
            self.get_logger().info(f"{self.mode}: waiting for a controller on {self.pub_sensor.topic_name} / "
                                   f"{self.sub_command.topic_name} ({now - self.wait_since:.0f} s)")

    def _check_interference(self) -> None:
        """Warn, count and flag a second publisher on amb/command or a second plant on amb/sensor."""
        commands = self.count_publishers(self.sub_command.topic_name)
        sensors = self.count_publishers(self.pub_sensor.topic_name)
        seen = self.interference
        if (commands > 1 and commands > seen["command_publishers_max"]) or \
                (sensors > 1 and sensors > seen["sensor_publishers_max"]):
            self.get_logger().warning(f"interference: {commands} publishers on {self.sub_command.topic_name} and "
                                      f"{sensors} on {self.pub_sensor.topic_name} (expected 1 each): another "
                                      "controller or plant on this ROS domain and namespace (or a controller "
                                      "that died recently, until its DDS lease expires)")
        seen["command_publishers_max"] = max(seen["command_publishers_max"], commands)
        seen["sensor_publishers_max"] = max(seen["sensor_publishers_max"], sensors)

    def _begin_tick(self) -> np.ndarray:
        """Shocks due now, the record row of this tick, and the sensor sample published."""
        k = self.plant.tick
        if k == self.kick_tick:
            self.plant.add_velocity(*self.kick)
        if self.queued_shock is not None:
            self._apply_shock(self.queued_shock)
        row = self.record.row(k)
        self.plant.record(row)
        self._drain_commands()
        self.publish_sample()
        self.protocol.published(k)
        return row

    def _drain_commands(self) -> None:
        """Take every command received so far (a non-blocking take, ~4 us when there is none), so that
        each is judged against the samples published before it arrived: an answer to sample k that came
        before sample k went out is rejected, however late the executor would have dispatched it."""
        handle = self.sub_command.handle
        while (taken := handle.take_message(Vector3Stamped, False)) is not None:
            self._on_command(taken[0])

    def _end_tick(self, row: np.ndarray, command: tuple[float, float]) -> None:
        self.plant.step_recorded(row, *command)
        self.record.commit(self.plant.tick - 1)
        self.publish_outputs(self.plant.tick - 1, row, row[K.R_FPEAK], row[K.R_CONTACT])

    def _lockstep_tick(self) -> None:
        k = self.plant.tick
        row = self._begin_tick()
        if self.delay:
            self._end_tick(row, self.pending)
            answer = self._await(k)
            if answer is not None:
                self.pending = answer
        else:
            answer = self._await(k)
            if answer is not None:
                self._end_tick(row, answer)

    def _await(self, k: int) -> tuple[float, float] | None:
        """The command answering sample k, or the timeout policy's (None: the run stops or is stopped).
        While the controller is lost the plant does not wait, until a controller answers a sample of the
        loss (``resync``): then it waits for this sample's answer again."""
        p = self.protocol
        was_lost = p.lost
        answer = p.take(k)
        waited = False
        if answer is None and p.lost and not p.resync:
            self.executor_.spin_once(timeout_sec=0.0)
            answer = p.take(k)
        elif answer is None:
            waited = True
            deadline = time.perf_counter() + self.params.values["command_timeout"]
            while answer is None and running() and not self.reset_requested:
                remaining = deadline - time.perf_counter()
                if remaining <= 0.0:
                    break
                self.executor_.spin_once(timeout_sec=min(remaining, WAIT_SLICE))
                answer = p.take(k)
        if answer is None:
            return None if STOP.is_set() or self.reset_requested else self._missing(k, waited)
        if was_lost and not p.lost:
            self.get_logger().info(f"controller answering again at tick {k}: lockstep resumed")
        return answer

    def _missing(self, k: int, waited: bool) -> tuple[float, float] | None:
        p = self.protocol
        p.policy = policy = self.params.values["timeout_policy"]
        if not p.lost:
            self.get_logger().warning(f"no command for tick {k} within {self.params.values['command_timeout']:g} s: "
                                      f"controller lost, policy {policy}")
        command = p.missing(k, waited)
        if command is None:
            self.finish(f"stopped: no command for tick {k}")
        return command

    def _realtime_tick(self) -> None:
        k = self.plant.tick
        t0, k0 = self.rt_origin
        due = t0 + (k - k0) / self.rate
        now = time.perf_counter()
        while now < due:
            self.executor_.spin_once(timeout_sec=due - now)
            now = time.perf_counter()
        self.lateness[k % len(self.lateness)] = now - due
        row = self._begin_tick()
        self.executor_.spin_once(timeout_sec=0.0)
        p = self.protocol
        p.policy = self.params.values["timeout_policy"]
        was_lost = p.lost
        timeout = self.params.values["command_timeout"]
        command = p.newest(k, time.perf_counter() - self.last_command_wall, timeout)
        if p.lost and not was_lost:
            self.get_logger().warning(f"no valid command for {timeout:g} s at tick {k}: controller lost, "
                                      f"policy {p.policy}")
            if p.policy == "stop":
                self.finish(f"stopped: no command for {timeout:g} s at tick {k}")
                return
        elif was_lost and not p.lost:
            self.get_logger().info(f"controller answering again at tick {k}")
        age = p.age(k)
        if age is not None:
            self.command_age[k % len(self.command_age)] = age / self.rate
        self._end_tick(row, command)

    def _internal_chunk(self) -> None:
        k = self.plant.tick
        if self.queued_shock is not None:
            self._apply_shock(self.queued_shock)
        m = min(len(self.chunk), self.n - k)
        rows = self.chunk[:m]
        if self.law is None:   # the compiled loop stops early at a diverged tick: it returns the ticks done
            m = K.run_pid(self.plant.state, self.plant.p, self.gains, self.pid_x, self.pid_y, self.delay, k, m,
                          self.kick_tick, self.kick[0], self.kick[1], self.plant.monitor, self.plant.episodes, rows)
            self.plant.tick = k + m
        else:
            for j in range(m):
                if k + j == self.kick_tick:
                    self.plant.add_velocity(*self.kick)
                command = self.law(self.plant.sample())
                if self.delay:
                    command, self.pending = self.pending, command
                self.plant.record(rows[j])
                self.plant.step_recorded(rows[j], *command)
                if math.isfinite(self.plant.diverged_at):
                    m = j + 1
                    break
        rows = rows[:m]
        if not m:
            return
        self.record.commit_rows(k, rows)
        self._publish_windows(k, rows)
        self.executor_.spin_once(timeout_sec=0.0)

    def _publish_windows(self, k0: int, rows: np.ndarray) -> None:
        """Internal mode: sensor and contact once per ``publish_decimation`` ticks, for the window's first
        tick, with the window's largest peak force and mean contact share (windows may span chunks)."""
        dec = self.params.values["publish_decimation"]
        j, m = 0, len(rows)
        while j < m:
            k = k0 + j
            if self.window is None or k % dec == 0:
                self.window = [k, rows[j].copy(), 0.0, 0.0, 0]   # first tick, its row, peak, share sum, ticks
            w = self.window
            end = min(m, j + dec - (k - w[0]))
            seg = rows[j:end]
            w[2] = max(w[2], float(seg[:, K.R_FPEAK].max()))
            w[3] += float(seg[:, K.R_CONTACT].sum())
            w[4] += len(seg)
            j = end
            if (k0 + end - w[0]) >= dec or k0 + end >= self.n:
                first, row = w[0], w[1]
                self.publish_sample(first, row[K.R_XR], row[K.R_YR])
                self.publish_outputs(first, row, w[2], w[3] / w[4])
                self.window = None

    # ---------------------------------------------------------------- recording
    def _open_bag(self) -> None:
        """One bag per run: the plant writes what it publishes and receives, stamped with logical time,
        under the interface's names (/amb/sensor, ...) whatever the node's namespace."""
        v = self.params.values
        if not v["bag"]:
            return
        if self.bag is not None:
            self._close_bag()
        self.received.clear()
        path = v["bag"] if self.runs == 0 else f"{v['bag']}_{self.runs}"
        self.runs += 1
        try:
            self.bag = BagWriter(path, v["bag_storage"], force=v["bag_force"])
        except BagError as exc:
            if self.runs == 1:
                raise                # at start: the node stops with the reason
            self.get_logger().error(f"not recording this run: {exc}")   # after ~/reset: the plant runs on
            return
        for key in (I.SENSOR, I.COMMAND, I.CONTACT, I.STATE, I.FLASH, I.CONFIG, I.CLOCK, I.SYNCHRONOUS, I.HARMONIC,
                    I.DIAGNOSTICS):
            self.bag.topic(bag_topic(key), I.TYPES[key])
        self.get_logger().info(f"recording to {path} ({v['bag_storage']})")

    def _close_bag(self) -> None:
        """Close the bag, reporting (not raising) a failure to finish it: what was written stays readable
        as far as the storage allows (``amb bag reindex`` repairs a bag that could not be closed)."""
        try:
            self._flush_received()
        except BagError as exc:
            self.get_logger().error(str(exc))
        bag, self.bag = self.bag, None
        try:
            bag.close()
            self.get_logger().info(f"bag {bag.path} closed")
        except BagError as exc:
            self.get_logger().error(f"{exc}: run `amb bag reindex {bag.path}`")

    def _now_ns(self) -> int:
        return I.stamp_ns(self.plant.tick, self.rate)

    def _record(self, topic: str, t_ns: int, data: bytes) -> None:
        if self.bag is not None:
            self.bag.write(topic, t_ns, data)

    def _flush_received(self) -> None:
        for ns, msg in self.received:
            self._record_msg(I.COMMAND, ns, msg)
        self.received.clear()

    def _record_msg(self, key: str, t_ns: int, msg) -> None:
        if self.bag is not None:
            self.bag.write(bag_topic(key), t_ns, serialize_message(msg))

    # ---------------------------------------------------------------- publishing
    def _stamp(self, msg, k: int) -> int:
        """Stamp ``msg`` with sample k's logical time; returns it [ns]."""
        ns = I.stamp_ns(k, self.rate)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        return ns

    def publish_sample(self, k: int | None = None, x: float | None = None, y: float | None = None) -> None:
        """Clock and sensor message of sample k (default: the current tick and state)."""
        plant = self.plant
        if k is None:
            k, x, y = plant.tick, float(plant.state[K.XR]), float(plant.state[K.YR])
        v = self.params.values
        x, y = x + v["sensor_offset_x"], y + v["sensor_offset_y"]
        if v["sensor_noise"]:
            x += v["sensor_noise"] * self.rng.standard_normal()
            y += v["sensor_noise"] * self.rng.standard_normal()
        if v["sensor_quantum"] and math.isfinite(x) and math.isfinite(y):
            q = v["sensor_quantum"]
            x, y = round(x / q) * q, round(y / q) * q
        msg = self.msg_sensor
        ns = self._stamp(msg, k)
        msg.position = [x, y, plant.spin_angle(k / self.rate)]
        msg.velocity = [math.nan, math.nan, float(plant.p[K.OMEGA])]
        self.pub_sensor.publish(msg)     # first: the controller's answer is the critical path
        self.msg_clock.clock = msg.header.stamp
        self.pub_clock.publish(self.msg_clock)
        if self.bag is not None:    # off the critical path: the controller is computing its answer now
            self._flush_received()
            self._record_msg(I.SENSOR, ns, msg)
            self._record_msg(I.CLOCK, ns, self.msg_clock)

    def publish_outputs(self, k: int, row: np.ndarray, peak: float, share: float) -> None:
        """amb/contact, and amb/state and amb/flash_temperature when due, for tick k."""
        c = self.msg_contact
        ns = self._stamp(c, k)
        c.vector.x, c.vector.y, c.vector.z = float(row[K.R_FC]), float(peak), float(share)
        self.pub_contact.publish(c)
        self._record_msg(I.CONTACT, ns, c)
        v = self.params.values
        if k % v["state_decimation"] == 0:
            s = self.msg_state
            s.header.stamp = c.header.stamp
            s.position = [float(row[K.R_XR]), float(row[K.R_YR]), float(row[K.R_XB]), float(row[K.R_YB])]
            s.velocity = [float(row[K.R_VXR]), float(row[K.R_VYR]), float(row[K.R_VXB]), float(row[K.R_VYB])]
            self.pub_state.publish(s)
            self._record_msg(I.STATE, ns, s)
        if share > 0.0 and self.flash_table is not None and k % v["flash_decimation"] == 0:
            t = Temperature(temperature=v["flash_ambient"] + self.flash_table(float(row[K.R_FC])), variance=0.0)
            t.header = c.header
            self.pub_flash.publish(t)
            self._record_msg(I.FLASH, ns, t)

    # ---------------------------------------------------------------- commands
    def _on_command(self, msg: Vector3Stamped) -> None:
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if self.bag is not None:   # as received, bad ones included; written after the next sample is out
            self.received.append((ns, msg))
        k = I.tick_of(ns, self.rate)
        vx, vy = msg.vector.x, msg.vector.y
        verdict = self.protocol.receive(k, vx, vy)
        if verdict in ("accepted", "clamped"):
            self.last_command_wall = time.perf_counter()
        elif verdict in ("rejected", "duplicate"):
            n = self.protocol.counts[f"{verdict}_commands"]
            if n in (1, 10, 100, 1000):
                why = ("non-finite, or a sample not yet published (newest out: "
                       f"{self.protocol.newest_published}); holding the last valid one" if verdict == "rejected" else
                       "a second answer to a sample already answered: is another controller publishing on "
                       f"{self.sub_command.topic_name}? The first answer stands")
                self.get_logger().warning(f"{verdict} command #{n} for tick {k} ({vx!r}, {vy!r}): {why}")

    # ---------------------------------------------------------------- services
    def _srv_shock(self, request, response):
        cfg = self.params.config
        refusal = ("shock.kind is none: set it to velocity or pulse first" if cfg["shock.kind"] == "none" else
                   f"run finished ({self.end_reason}): call ~/reset first" if self.finished else "")
        if refusal:
            self.counts["rejected_service_calls"] += 1
            response.success, response.message = False, refusal
            return response
        self.queued_shock = cfg
        response.success = True
        when = ("paused: queued, applied when the run resumes" if self.paused else
                "waiting for a controller: queued, applied at the first tick" if self.waiting else "queued")
        response.message = f"{shock_text(cfg)}: {when}, at tick {self.plant.tick} (t = {self.plant.t:.6f} s)"
        return response

    def _apply_shock(self, cfg) -> None:
        self.queued_shock = None
        self.counts["shocks"] += 1
        self.get_logger().info(f"shock at tick {self.plant.tick}: {self.plant.apply_shock(cfg)}")

    def _srv_contact(self, request, response):
        response.success = self.plant.in_contact
        response.message = dumps(self.contact_state())
        return response

    def _srv_reset(self, request, response):
        try:
            preflight(self.params.config)
        except ParameterError as exc:
            self.counts["rejected_service_calls"] += 1
            response.success, response.message = False, f"not reset: {exc}"
            return response
        self.reset_requested = True
        response.success = True
        response.message = ("reset to tick 0 with the current parameters before the next tick"
                            + ("; the run starts once a controller is connected" if self.mode != "internal" else ""))
        return response

    def _srv_pause(self, request, response):
        if self.finished and not request.data:
            self.counts["rejected_service_calls"] += 1
            response.success, response.message = False, f"run finished ({self.end_reason}): call ~/reset first"
            return response
        self.paused = bool(request.data)
        response.success = True
        response.message = f"{'paused' if self.paused else 'running'} at tick {self.plant.tick}"
        return response

    # ---------------------------------------------------------------- reporting
    def contact_state(self) -> dict:
        p = self.plant
        last_end = p.last_contact_end
        window = int(round(self.cfg["sim.window"] * self.rate))
        k = p.tick
        if k >= window:
            outcome = window_outcome(self.record.last(window), self.cfg)
        else:
            outcome = "undetermined"
        return {
            "in_contact": p.in_contact,
            "contact_episodes": p.episode_count,
            "peak_contact_force_N": p.peak_force,
            "contact_force_N": p.contact_force,
            "time_since_last_contact_s": 0.0 if p.in_contact else (None if math.isnan(last_end) else p.t - last_end),
            "outcome": outcome,
            "t_s": p.t,
            "tick": k,
        }

    def summary(self) -> dict:
        """``amb sim``'s summary of the run so far, plus mode, the controller law, ticks_per_s, the command
        counts and controller losses, and interference from other endpoints."""
        out = {"mode": self.mode, "end": self.end_reason or "running", "controller_law": self.law_name()}
        p = self.plant
        if p.tick:
            out.update(self.record.summary(p.episode_count, p.in_contact, self.wall, diverged_at=p.diverged_at,
                                           notes=self.notes))
            out["episodes"] = episodes_as_dicts(p.episode_table())
        out["ticks_per_s"] = self.plant.tick / self.wall if self.wall > 0 else 0.0
        out.update(self.protocol.report(self.rate))
        out.update(self.counts)
        out.update(self.interference)
        # a killed controller's publisher stays in the DDS graph until its lease expires, so more than one
        # publisher on amb/command alone is a warning; answers twice to one sample, or a second plant, are not
        out["interference"] = (self.interference["sensor_publishers_max"] > 1
                               or self.protocol.counts["duplicate_commands"] > 0)
        if self.mode == "realtime" and self.plant.tick:
            late = self.lateness[np.isfinite(self.lateness)]
            age = self.command_age[np.isfinite(self.command_age)]
            out.update({"lateness_p50_s": float(np.percentile(late, 50)),
                        "lateness_p99_s": float(np.percentile(late, 99)),
                        "late_share": float(np.mean(late > 1.0 / self.rate)),
                        "command_age_p50_s": float(np.percentile(age, 50)) if len(age) else None,
                        "command_age_p99_s": float(np.percentile(age, 99)) if len(age) else None})
        return out

    def finish(self, reason: str) -> None:
        """End the run: log and write the summary (also on Ctrl-C, with what was computed); close the bag."""
        if self.finished:
            return
        self.finished, self.end_reason = True, reason
        if reason.startswith("failed") and not self.failed:
            self.failed = reason
        summary = self.summary()
        path = self.params.values["summary_path"]
        if path:
            try:
                with open(path, "w") as f:
                    f.write(dumps(summary))
            except OSError as exc:
                self.get_logger().error(f"summary_path {path!r} cannot be written: {exc}")
        self.get_logger().info(f"run {reason} at tick {self.plant.tick}: "
                               + ", ".join(f"{k} {summary[k]:.6g}" for k in ("peak_contact_force_N",
                                           "steady_contact_force_N", "ticks_per_s") if k in summary))
        self.publish_diagnostics()
        if self.bag is not None:
            self._close_bag()

    def publish_diagnostics(self) -> None:
        c = self.protocol.counts
        lost = self.protocol.lost
        if self.failed or (self.finished and self.end_reason.startswith("stopped")):
            level, text = DiagnosticStatus.ERROR, self.failed or self.end_reason
        elif lost:
            level, text = DiagnosticStatus.WARN, f"controller lost: policy {self.params.values['timeout_policy']}"
        elif self.interference["command_publishers_max"] > 1 or self.interference["sensor_publishers_max"] > 1:
            level, text = DiagnosticStatus.WARN, "interference: more than one controller or plant on the topics"
        else:
            text = self.end_reason or ("paused" if self.paused else
                                       "waiting for a controller" if self.waiting else "running")
            level = DiagnosticStatus.OK
        sim_t = self.plant.t
        values = {"mode": self.mode, "tick": self.plant.tick, "sim_time_s": sim_t,
                  "realtime_factor": sim_t / self.wall if self.wall > 0 else 0.0,
                  "ticks_per_s": self.plant.tick / self.wall if self.wall > 0 else 0.0,
                  "in_contact": self.plant.in_contact, "contact_episodes": self.plant.episode_count,
                  "peak_contact_force_N": self.plant.peak_force, "controller_lost": lost,
                  "controller_lost_ticks": sum(loss.ticks for loss in self.protocol.losses),
                  "waiting_for_controller": self.waiting, **c, **self.counts, **self.interference}
        status = DiagnosticStatus(level=level, name=self.status_name, message=text, hardware_id="amb_plant",
                                  values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(msg)


def main(args: list[str] | None = None) -> int:
    """``ros2 run amb_plant plant [--ros-args ...]``."""
    return run_node(PlantNode, sys.argv if args is None else args)


if __name__ == "__main__":
    sys.exit(main())
