"""The plant node: amb_plant.Plant at a fixed logical rate, its sensors, shocks and contact over ROS 2.

Topics, types and units: amb_plant.interface (and the README's interface contract). Sync modes:

- lockstep: publish sample k, then wait for the command stamped with sample k. With
  controller.delay_samples = 1 the wait overlaps the integration of tick k, which uses the answer to
  sample k - 1, exactly as ``amb sim``. A command missing after ``command_timeout`` s applies
  ``timeout_policy``; the plant then runs on without waiting until a controller answers again.
- realtime: paced to the wall clock, holds the latest command; measures its age and the tick lateness.
- internal: the amb_controller PID runs in the compiled loop; topics are still published.
"""

from __future__ import annotations

import json
import math
import signal
import sys
import threading
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, Temperature
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger

from amb_controller.pid import STATE_SIZE, PIDGains

from .. import interface as I
from .. import kernel as K
from ..bag import BagError, BagWriter
from ..events import episodes_as_dicts
from ..params import ParameterError
from ..plant import Plant, shock_text
from ..results import RunningRecord, window_outcome
from ..simulator import schedule_shock
from ..thermal import MaxRiseTable
from .parameters import NodeParam, NodeParameters

MODES = ("lockstep", "realtime", "internal")
POLICIES = ("hold", "zero", "stop")
OWN = (
    NodeParam("mode", "lockstep", "", "sync mode, read at start", choices=MODES, read_only=True),
    NodeParam("command_timeout", 1.0, "s", "lockstep: wall time to wait for the command answering a sample",
              lo=1e-4, hi=3600.0),
    NodeParam("timeout_policy", "hold", "", "lockstep, command missing: hold the last one, zero (AMB off: the "
              "rotor drops) or stop the run", choices=POLICIES),
    NodeParam("state_decimation", 1, "ticks", "publish amb/state every N ticks", lo=1, hi=10**6),
    NodeParam("publish_decimation", 1, "ticks", "internal mode: publish amb/sensor and amb/contact every N ticks",
              lo=1, hi=10**6),
    NodeParam("flash_decimation", 100, "ticks", "publish amb/flash_temperature every N ticks in contact", lo=1, hi=10**6),
    NodeParam("flash_ambient", 20.0, "degC", "ambient temperature under the flash rise", lo=-273.15, hi=1e4),
    NodeParam("sensor_noise", 0.0, "m", "standard deviation of white sensor noise", lo=0.0, hi=0.01),
    NodeParam("sensor_quantum", 0.0, "m", "sensor resolution (0 = continuous)", lo=0.0, hi=0.01),
    NodeParam("sensor_offset_x", 0.0, "m", "sensor offset on x", lo=-0.01, hi=0.01),
    NodeParam("sensor_offset_y", 0.0, "m", "sensor offset on y", lo=-0.01, hi=0.01),
    NodeParam("sensor_seed", 0, "", "seed of the sensor noise", lo=0, hi=2**31 - 1),
    NodeParam("start_paused", False, "", "start paused (resume with ~/pause false)"),
    NodeParam("exit_at_end", False, "", "exit after sim.duration instead of staying up, finished"),
    NodeParam("summary_path", "", "", "write the run's JSON summary here at the end (empty = do not)"),
    NodeParam("diagnostics_period", 1.0, "s", "wall time between /diagnostics messages", lo=0.01, hi=3600.0),
    NodeParam("bag", "", "", "record every plant and controller topic to this rosbag2 directory (empty = do not); "
              "after ~/reset the next run goes to <bag>_1, <bag>_2, ...", read_only=True),
    NodeParam("bag_storage", "mcap", "", "rosbag2 storage of the recording", choices=("mcap", "sqlite3"), read_only=True),
    NodeParam("bag_force", False, "", "overwrite an existing bag", read_only=True),
)
# The nodes spin rclpy's EventsExecutor (dispatch in C++; bench/bench_ros.py prints its round-trip rate
# next to the SingleThreadedExecutor's). It must always be spun with a timeout.
RELIABLE = QoSProfile(depth=1000, reliability=QoSReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=QoSReliabilityPolicy.RELIABLE, durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
INTERNAL_CHUNK = 200  # ticks per compiled call in internal mode
TIMING_TICKS = 2**20  # realtime mode: lateness and command age statistics over the last this many ticks
WAIT_SLICE = 0.1      # s: longest single spin, so that a stop request is seen promptly
# Set by SIGINT / SIGTERM (run_node). A KeyboardInterrupt cannot be relied on: raised inside a callback
# that the EventsExecutor dispatches, it is swallowed there. Loops check the flag and the run ends cleanly.
STOP = threading.Event()


def running() -> bool:
    return rclpy.ok() and not STOP.is_set()


class PlantNode(Node):
    """Thin ROS shell over amb_plant.Plant; ``run()`` drives it until the run ends or ROS shuts down."""

    def __init__(self, **kwargs):
        super().__init__(I.PLANT_NODE, **kwargs)
        self.params = NodeParameters(self, OWN)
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
        self.paused = self.params.values["start_paused"]
        self.counts = dict.fromkeys(("commands", "late_commands", "missing_commands", "rejected_commands",
                                     "clamped_commands", "rejected_service_calls", "shocks"), 0)
        self._flash_key = None
        self.bag = None
        self.received: list = []   # commands to record: (stamp [ns], message)
        self.runs = 0
        if self.params.values["bag"]:
            # controller topics and /diagnostics reach the bag through subscriptions, as raw CDR
            for msg_type, topic in ((Vector3Stamped, I.SYNCHRONOUS), (Vector3Stamped, I.HARMONIC),
                                    (DiagnosticArray, I.DIAGNOSTICS)):
                name = self.resolve_topic_name(topic)
                self.create_subscription(msg_type, topic, lambda data, name=name: self._record(name, self._now_ns(), data),
                                         100, raw=True)
        self.start_run()

    # ---------------------------------------------------------------- run set-up
    def start_run(self) -> None:
        """(Re)start at tick 0 from the current parameters."""
        cfg = self.cfg = self.params.config
        self.plant = Plant(cfg)
        self.n = int(round(cfg["sim.duration"] * cfg["sim.rate_hz"]))
        self.rate = cfg["sim.rate_hz"]
        self.record = RunningRecord(cfg)   # the last sim.window of rows: memory does not grow with the run
        self.kick_tick, self.kick = schedule_shock(cfg, self.plant)
        self.delay = cfg["controller.delay_samples"]
        self.pending = (0.0, 0.0)       # lockstep, delay 1: the answer to the previous sample
        self.latest = None              # realtime: (tick, v_cx, v_cy) of the newest valid command
        self.answers: dict[int, tuple[float, float]] = {}
        self.last_valid = (0.0, 0.0)
        self.controller_lost = False
        self.finished = False
        self.end_reason = ""
        self.queued_shock = None
        self.reset_requested = False
        if self.mode == "realtime":     # timing of the last TIMING_TICKS ticks
            self.lateness = np.full(min(self.n, TIMING_TICKS), np.nan)
            self.command_age = np.full(min(self.n, TIMING_TICKS), np.nan)
        self.wall = 0.0
        self.rng = np.random.default_rng(self.params.values["sensor_seed"])
        if self.mode == "internal":
            self.chunk = np.full((INTERNAL_CHUNK * self.params.values["publish_decimation"], len(K.REC_COLUMNS)), np.nan)
            self.gains = np.array(PIDGains.from_config(cfg).vector())
            self.pid_x, self.pid_y = np.zeros(STATE_SIZE + 1), np.zeros(STATE_SIZE + 1)
        key = tuple(cfg[k] for k in ("R_r", "R_b", "l_b", "E_r", "E_b", "nu_r", "nu_b", "K_r", "K_b",
                                      "kappa_r", "kappa_b", "mu", "Omega", "flash.omega_c"))
        if key != self._flash_key:      # built again only when what it depends on changed (0.5 s)
            self.flash_table = MaxRiseTable(cfg) if cfg["flash.omega_c"] or cfg["Omega"] else None
            self._flash_key = key
        self._open_bag()
        config = String(data=json.dumps(dict(cfg.items())))
        self.pub_config.publish(config)
        self._record_msg(self.pub_config, 0, config)
        self.get_logger().info(f"{self.mode} run: {self.n} ticks at {self.rate:g} Hz ({cfg['sim.duration']:g} s)"
                               + (", paused" if self.paused else ""))

    # ---------------------------------------------------------------- main loop
    def run(self) -> None:
        spin = self.executor_.spin_once
        if self.mode == "lockstep":
            self._wait_for_controller()
        next_diag = time.perf_counter()
        started = None
        while running():
            if self.reset_requested:
                self.start_run()
                started = None
            if self.paused or self.finished:
                if self.finished and self.params.values["exit_at_end"]:
                    break
                spin(timeout_sec=0.05)
                started = None
            else:
                if started is None:     # (re)started: wall time goes on from where it was, realtime re-paces
                    started = time.perf_counter() - self.wall
                    self.rt_origin = (time.perf_counter(), self.plant.tick)
                if self.mode == "internal":
                    self._internal_chunk()
                elif self.mode == "lockstep":
                    self._lockstep_tick()
                else:
                    self._realtime_tick()
                self.wall = time.perf_counter() - started
                if self.plant.tick >= self.n and not self.finished:
                    self.finish("completed")
            now = time.perf_counter()
            if now >= next_diag:
                self.publish_diagnostics()
                next_diag = now + self.params.values["diagnostics_period"]

    def _wait_for_controller(self) -> None:
        """Lockstep starts once a controller reads amb/sensor and writes amb/command (both matched)."""
        t0 = last_note = time.perf_counter()
        while running() and not (self.pub_sensor.get_subscription_count() and self.sub_command.get_publisher_count()):
            self.executor_.spin_once(timeout_sec=0.05)
            if time.perf_counter() - last_note > 5.0:
                last_note = time.perf_counter()
                self.get_logger().info(f"lockstep: waiting for a controller on {I.SENSOR} / {I.COMMAND} "
                                       f"({last_note - t0:.0f} s)")

    def _begin_tick(self) -> np.ndarray:
        """Shocks due now, the record row of this tick, and the sensor sample published."""
        k = self.plant.tick
        if k == self.kick_tick:
            self.plant.add_velocity(*self.kick)
        if self.queued_shock is not None:
            self._apply_shock(self.queued_shock)
        row = self.record.row(k)
        self.plant.record(row)
        self.publish_sample()
        return row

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
        """The command answering sample k, or the timeout policy's (None: the run stops or is stopped). Once a command
        has gone missing, the plant runs on without waiting until the controller answers in time again."""
        answer = self.answers.pop(k, None)
        if answer is None and self.controller_lost:
            self.executor_.spin_once(timeout_sec=0.0)
            answer = self.answers.pop(k, None)
        elif answer is None:
            deadline = time.perf_counter() + self.params.values["command_timeout"]
            while answer is None and running():
                remaining = deadline - time.perf_counter()
                if remaining <= 0.0:
                    break
                self.executor_.spin_once(timeout_sec=min(remaining, WAIT_SLICE))
                answer = self.answers.pop(k, None)
        if answer is None:
            return None if STOP.is_set() else self._missing(k)
        if self.controller_lost:
            self.controller_lost = False
            self.get_logger().info(f"controller answering again at tick {k}")
        return answer

    def _missing(self, k: int) -> tuple[float, float] | None:
        self.counts["missing_commands"] += 1
        policy = self.params.values["timeout_policy"]
        if not self.controller_lost:
            self.controller_lost = True
            self.get_logger().warning(f"no command for tick {k} within {self.params.values['command_timeout']:g} s: "
                                      f"policy {policy}")
        if policy == "stop":
            self.finish(f"stopped: no command for tick {k}")
            return None
        return self.last_valid if policy == "hold" else (0.0, 0.0)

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
        if self.latest is None:
            command = (0.0, 0.0)
        else:
            tick, vx, vy = self.latest
            self.command_age[k % len(self.command_age)] = (k - tick) / self.rate
            command = (vx, vy)
        self._end_tick(row, command)

    def _internal_chunk(self) -> None:
        k = self.plant.tick
        if self.queued_shock is not None:
            self._apply_shock(self.queued_shock)
        m = min(len(self.chunk), self.n - k)
        rows = self.chunk[:m]
        K.run_pid(self.plant.state, self.plant.p, self.gains, self.pid_x, self.pid_y, self.delay, k, m,
                  self.kick_tick, self.kick[0], self.kick[1], self.plant.monitor, self.plant.episodes, rows)
        self.plant.tick = k + m
        self.record.commit_rows(k, rows)
        dec = self.params.values["publish_decimation"]
        for j in range(0, m, dec):
            row, window = rows[j], rows[j:j + dec]
            self.publish_sample(k + j, row[K.R_XR], row[K.R_YR])
            self.publish_outputs(k + j, row, float(window[:, K.R_FPEAK].max()), float(window[:, K.R_CONTACT].mean()))
        self.executor_.spin_once(timeout_sec=0.0)

    # ---------------------------------------------------------------- recording
    def _open_bag(self) -> None:
        """One bag per run: the plant writes what it publishes and receives, stamped with logical time."""
        v = self.params.values
        if not v["bag"]:
            return
        if self.bag is not None:
            self._flush_received()
            self.bag.close()
            self.bag = None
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
        for endpoint, key in ((self.pub_sensor, I.SENSOR), (self.sub_command, I.COMMAND),
                              (self.pub_contact, I.CONTACT), (self.pub_state, I.STATE), (self.pub_flash, I.FLASH),
                              (self.pub_config, I.CONFIG), (self.pub_clock, I.CLOCK)):
            self.bag.topic(endpoint.topic_name, I.TYPES[key])
        for key in (I.SYNCHRONOUS, I.HARMONIC, I.DIAGNOSTICS):
            self.bag.topic(self.resolve_topic_name(key), I.TYPES[key])
        self.get_logger().info(f"recording to {path} ({v['bag_storage']})")

    def _now_ns(self) -> int:
        return I.stamp_ns(self.plant.tick, self.rate)

    def _record(self, topic: str, t_ns: int, data: bytes) -> None:
        if self.bag is not None:
            self.bag.write(topic, t_ns, data)

    def _flush_received(self) -> None:
        for ns, msg in self.received:
            self._record_msg(self.sub_command, ns, msg)
        self.received.clear()

    def _record_msg(self, endpoint, t_ns: int, msg) -> None:
        if self.bag is not None:
            self.bag.write(endpoint.topic_name, t_ns, serialize_message(msg))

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
            x, y = x + v["sensor_noise"] * self.rng.standard_normal(), y + v["sensor_noise"] * self.rng.standard_normal()
        if v["sensor_quantum"]:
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
            self._record_msg(self.pub_sensor, ns, msg)
            self._record_msg(self.pub_clock, ns, self.msg_clock)

    def publish_outputs(self, k: int, row: np.ndarray, peak: float, share: float) -> None:
        """amb/contact, and amb/state and amb/flash_temperature when due, for tick k."""
        c = self.msg_contact
        ns = self._stamp(c, k)
        c.vector.x, c.vector.y, c.vector.z = float(row[K.R_FC]), float(peak), float(share)
        self.pub_contact.publish(c)
        self._record_msg(self.pub_contact, ns, c)
        v = self.params.values
        if k % v["state_decimation"] == 0:
            s = self.msg_state
            s.header.stamp = c.header.stamp
            s.position = [float(row[K.R_XR]), float(row[K.R_YR]), float(row[K.R_XB]), float(row[K.R_YB])]
            s.velocity = [float(row[K.R_VXR]), float(row[K.R_VYR]), float(row[K.R_VXB]), float(row[K.R_VYB])]
            self.pub_state.publish(s)
            self._record_msg(self.pub_state, ns, s)
        if share > 0.0 and self.flash_table is not None and k % v["flash_decimation"] == 0:
            t = Temperature(temperature=v["flash_ambient"] + self.flash_table(float(row[K.R_FC])), variance=0.0)
            t.header = c.header
            self.pub_flash.publish(t)
            self._record_msg(self.pub_flash, ns, t)

    # ---------------------------------------------------------------- commands
    def _on_command(self, msg: Vector3Stamped) -> None:
        self.counts["commands"] += 1
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if self.bag is not None:   # as received, bad ones included; written after the next sample is out
            self.received.append((ns, msg))
        k = I.tick_of(ns, self.rate)
        vx, vy = msg.vector.x, msg.vector.y
        now = self.plant.tick
        awaited = now - 1 if self.delay else now    # lockstep: the sample whose answer is due
        if not (math.isfinite(vx) and math.isfinite(vy)) or k > now or k < 0:
            self.counts["rejected_commands"] += 1
            if self.counts["rejected_commands"] in (1, 10, 100, 1000):
                self.get_logger().warning(f"rejected command for tick {k} ({vx!r}, {vy!r}): non-finite, or a "
                                          f"sample not yet published (now {now}); holding the last valid one")
            if self.mode == "lockstep" and k == awaited:
                self.answers[k] = self.last_valid
            return
        v0 = self.cfg["amb.bias_voltage"]
        if abs(vx) > v0 or abs(vy) > v0:
            self.counts["clamped_commands"] += 1
            vx, vy = min(max(vx, -v0), v0), min(max(vy, -v0), v0)
        self.last_valid = (vx, vy)
        if self.mode == "lockstep":
            if k < awaited:
                self.counts["late_commands"] += 1
                return
            self.answers[k] = (vx, vy)
        elif self.latest is None or k >= self.latest[0]:
            self.latest = (k, vx, vy)

    # ---------------------------------------------------------------- services
    def _srv_shock(self, request, response):
        cfg = self.params.config
        if cfg["shock.kind"] == "none":
            self.counts["rejected_service_calls"] += 1
            response.success, response.message = False, "shock.kind is none: set it to velocity or pulse first"
            return response
        self.queued_shock = cfg
        response.success = True
        response.message = f"{shock_text(cfg)}: applied at tick {self.plant.tick} (t = {self.plant.t:.6f} s)"
        return response

    def _apply_shock(self, cfg) -> None:
        self.queued_shock = None
        self.counts["shocks"] += 1
        self.get_logger().info(f"shock at tick {self.plant.tick}: {self.plant.apply_shock(cfg)}")

    def _srv_contact(self, request, response):
        response.success = self.plant.in_contact
        response.message = json.dumps(self.contact_state())
        return response

    def _srv_reset(self, request, response):
        self.reset_requested = True
        response.success, response.message = True, "reset to tick 0 with the current parameters before the next tick"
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
        """``amb sim``'s summary of the run so far, plus mode, ticks_per_s and the command counts."""
        out = {"mode": self.mode, "end": self.end_reason or "running"}
        p = self.plant
        if p.tick:
            out.update(self.record.summary(p.episode_count, p.in_contact, self.wall))
            out["episodes"] = episodes_as_dicts(p.episode_table())
        out["ticks_per_s"] = self.plant.tick / self.wall if self.wall > 0 else 0.0
        out.update(self.counts)
        if self.mode == "realtime" and self.plant.tick:
            late = self.lateness[np.isfinite(self.lateness)]
            age = self.command_age[np.isfinite(self.command_age)]
            out.update({"lateness_p50_s": float(np.percentile(late, 50)), "lateness_p99_s": float(np.percentile(late, 99)),
                        "late_share": float(np.mean(late > 1.0 / self.rate)),
                        "command_age_p50_s": float(np.percentile(age, 50)) if len(age) else None,
                        "command_age_p99_s": float(np.percentile(age, 99)) if len(age) else None})
        return out

    def finish(self, reason: str) -> None:
        """End the run: log and write the summary (also on Ctrl-C, with what was computed)."""
        if self.finished:
            return
        self.finished, self.end_reason = True, reason
        summary = self.summary()
        path = self.params.values["summary_path"]
        if path:
            with open(path, "w") as f:
                json.dump(summary, f)
        self.get_logger().info(f"run {reason} at tick {self.plant.tick}: "
                               + ", ".join(f"{k} {summary[k]:.6g}" for k in ("peak_contact_force_N",
                                           "steady_contact_force_N", "ticks_per_s") if k in summary))
        self.publish_diagnostics()
        if self.bag is not None:
            self._flush_received()
            self.bag.close()
            self.get_logger().info(f"bag {self.bag.path} closed")
            self.bag = None

    def publish_diagnostics(self) -> None:
        c = self.counts
        if self.finished and self.end_reason.startswith("stopped"):
            level, text = DiagnosticStatus.ERROR, self.end_reason
        elif self.controller_lost:
            level, text = DiagnosticStatus.WARN, f"controller lost: policy {self.params.values['timeout_policy']}"
        else:
            level, text = DiagnosticStatus.OK, self.end_reason or ("paused" if self.paused else "running")
        sim_t = self.plant.t
        values = {"mode": self.mode, "tick": self.plant.tick, "sim_time_s": sim_t,
                  "realtime_factor": sim_t / self.wall if self.wall > 0 else 0.0,
                  "ticks_per_s": self.plant.tick / self.wall if self.wall > 0 else 0.0,
                  "in_contact": self.plant.in_contact, "contact_episodes": self.plant.episode_count,
                  "peak_contact_force_N": self.plant.peak_force, "controller_lost": self.controller_lost, **c}
        status = DiagnosticStatus(level=level, name=f"{self.get_name()}: plant", message=text, hardware_id="amb_plant",
                                  values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(msg)


def run_node(node_class, args: list[str] | None = None) -> int:
    """Init ROS, run ``node_class`` until it ends, Ctrl-C or SIGTERM (both end the run cleanly), shut down."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: STOP.set())
    rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = None
    try:
        node = node_class()
        node.run()
    except (ParameterError, BagError) as exc:
        print(f"amb: error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.finish("interrupted")
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main(args: list[str] | None = None) -> int:
    """``ros2 run amb_plant plant [--ros-args ...]``."""
    return run_node(PlantNode, sys.argv if args is None else args)


if __name__ == "__main__":
    sys.exit(main())
