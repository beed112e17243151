"""The plant node: a lifecycle node running amb_plant.Plant at a fixed logical rate, its sensors, shocks
and contact over ROS 2.

Topics, types and units: amb_plant.interface (and the README's interface contract). The pieces, each
testable without DDS: a run (amb_plant.plant_run: plant, record, command protocol, sensor model, tick
timing), its sync mode's runner (amb_plant.runners: lockstep, realtime, internal) and the port that
publishes and receives for it (ros_port: pre-serialized CDR), the recorder (recorder: a writer process),
and the loop that serves services without an executor (poller).

Lifecycle (rclpy.lifecycle; ``autostart`` makes it configure and activate at start): configure builds
the plant and opens the bag, activate ticks, deactivate pauses (``~/pause true`` is the same), cleanup
ends the run (summary written) and closes the bag. Lockstep and realtime start (and start again after
~/reset) once a controller reads amb/sensor and writes amb/command (``wait_for_controller``). A second
publisher on amb/command or a second plant on amb/sensor is warned about, counted and flagged.
"""

from __future__ import annotations

import gc
import json
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from .. import interface as I
from ..bag import bag_topic
from ..cdr import CdrError, decode_vector3_stamped
from ..health import health
from ..jsonio import dumps
from ..plant_run import PlantRun
from ..runners import Settings, build
from ..simulator import compiled_pid, controller_label
from ..timing import Thresholds, assess
from .parameters import NodeParameters
from .plant_params import OWN, REALTIME_DECIMATION
from .plant_services import PlantServices
from .poller import Poller
from .recorder import Recorder
from .ros_port import Decimation, RosPort
from .runtime import LATCHED, Diagnostics, run_node, running, schedule

NOTE_EVERY = 5.0      # s between "waiting for a controller" log lines (the first after FIRST_NOTE s)
FIRST_NOTE = 2.0
IDLE_WAIT = 0.05      # s: longest blocking wait while not ticking
CHECK_EVERY = 5       # diagnostics periods between interference checks while ticking
SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE


class PlantNode(LifecycleNode):
    """Thin ROS shell over a PlantRun; ``run()`` drives it until the run ends or ROS shuts down."""

    def __init__(self, **kwargs):
        super().__init__(I.PLANT_NODE, allow_undeclared_parameters=True, **kwargs)
        self.params = NodeParameters(self, OWN)
        self.params.listeners.append(self._on_parameters)
        v = self.params.values
        self.mode = v["mode"]
        self.port = RosPort(self, self.mode)
        self.pub_config = self.create_publisher(String, I.CONFIG, LATCHED)
        self.services_ = PlantServices(self)
        if v["bag"]:     # controller topics and /diagnostics reach the bag through subscriptions, as raw CDR
            for msg_type, topic in ((Vector3Stamped, I.SYNCHRONOUS), (Vector3Stamped, I.HARMONIC),
                                    (DiagnosticArray, I.DIAGNOSTICS)):
                name = bag_topic(topic)
                self.create_subscription(msg_type, topic, lambda data, name=name: self._record(name, data), 100,
                                         raw=True)
        self.poller = Poller(self, exclude=(self.port.sub_command,))
        self.status_name = f"{self.get_fully_qualified_name()}: plant"
        self.diagnostics = Diagnostics(self, self.status_name)
        self.settings = Settings(clock=time.perf_counter)
        self.run_ = None              # the PlantRun of the current run (None while unconfigured)
        self.runner = None
        self.recorder: Recorder | None = None
        self.active = False
        self.waiting = False
        self.ticking = False
        self.reset_requested = False
        self.failed = ""              # set when the run failed (bag write, divergence): exit code FAILED
        self.reported = False         # the current run's summary is written
        self.runs = 0
        self.counts = {"rejected_service_calls": 0, "undecodable_commands": 0}
        self.interference = {"command_publishers_max": 0, "sensor_publishers_max": 0}
        self.scheduling: dict = {}
        self.bag_stats: dict = {}     # the recorder's counts (recorder.Recorder.stats), kept after it closed
        self.age_noted = False
        self.checks = 0               # periodic jobs started
        self._config_error: Exception | None = None
        self._apply_settings()
        if v["autostart"]:
            if self.trigger_configure() != SUCCESS:
                raise self._config_error or RuntimeError("configure failed")
            if not v["start_paused"]:
                self.trigger_activate()

    # ---------------------------------------------------------------- lifecycle
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self._new_run()
        except Exception as exc:    # noqa: BLE001 - rclpy would swallow it: kept and reported
            self._config_error = exc
            self.get_logger().error(f"configure failed: {exc}")
            return FAILURE
        return SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.run_ is not None and self.run_.finished:
            self.get_logger().warning(f"run finished ({self.run_.end_reason}): call ~/reset to run again")
        self.active = True
        self.get_logger().info("active" + (f" at tick {self.run_.plant.tick}" if self.run_ is not None else ""))
        return SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = False
        self.get_logger().info("inactive (paused)" + (f" at tick {self.run_.plant.tick}" if self.run_ else ""))
        return SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.finish("cleaned up")
        self.run_ = self.runner = None
        return SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.finish("shut down")
        return SUCCESS

    # ---------------------------------------------------------------- run set-up
    def _new_run(self) -> None:
        """(Re)start at tick 0 from the current parameters; counters, episodes and the bag are per run."""
        if self.run_ is not None:
            self.finish("reset")
        cfg = self.params.config
        v = self.params.values
        run = PlantRun(cfg, self.mode, policy=v["timeout_policy"])
        for note in run.notes:
            self.get_logger().warning(note)
        self._open_bag()
        self.run_, self.port.run = run, run
        self._apply_settings()
        self.runner = build(self.mode, run, self.port, self.settings, self.get_logger())
        self.reported = False
        self.reset_requested = False
        self.waiting = self.mode != "internal" and v["wait_for_controller"]
        self.wait_since = time.perf_counter()
        self.last_note = self.wait_since - NOTE_EVERY + FIRST_NOTE
        self.counts = dict.fromkeys(self.counts, 0)
        self.bag_stats = {}
        self.interference = dict.fromkeys(self.interference, 0)
        config = serialize_message(String(data=json.dumps(dict(cfg.items()))))
        self.pub_config.publish(config)
        if self.recorder is not None:
            self.recorder.write(I.CONFIG, 0, config)
        self.get_logger().info(f"{self.mode} run: {run.n} ticks at {run.rate:g} Hz ({cfg['sim.duration']:g} s), "
                               f"controller law {self.law_name()}")

    def _open_bag(self) -> None:
        v = self.params.values
        if v["bag"]:
            self.recorder = Recorder.for_run(v["bag"], self.runs, v["bag_storage"], v["bag_force"],
                                             self.mode == "realtime", self.get_logger())
            self.port.recorder = self.recorder
            self.runs += 1

    def _close_bag(self) -> None:
        rec, self.recorder, self.port.recorder = self.recorder, None, None
        self.failed = self.failed or rec.close_reporting(self.get_logger())

    def _apply_settings(self) -> None:
        """Node parameters into the runner's settings, the port's decimation (0: the mode's default) and the
        diagnostics thresholds (the run's timing counts commands older than command_age_warn)."""
        v, s = self.params.values, self.settings
        s.command_timeout, s.timeout_policy = v["command_timeout"], v["timeout_policy"]
        s.publish_decimation = v["publish_decimation"]
        auto = REALTIME_DECIMATION if self.mode == "realtime" else 1
        s.contact_decimation = v["contact_decimation"] or auto
        self.thresholds = Thresholds(v["late_share_warn"], v["command_age_warn"])
        if self.run_ is not None and self.run_.timing is not None:
            self.run_.timing.age_limit = v["command_age_warn"]
        self.port.every = Decimation(v["clock_decimation"] or auto, v["state_decimation"] or auto,
                                     v["flash_decimation"])
        self.port.flash_ambient = v["flash_ambient"]

    def law_name(self) -> str:
        """The law in internal mode (simulator.controller_label); in lockstep and realtime the plant does not
        know who answers (amb experiment fills in the law of the controller it started)."""
        return controller_label(self.params.config) if self.mode == "internal" else "external"

    def _on_parameters(self, names: set) -> None:
        """Node settings apply at once (contact_decimation from the next run: its windows are per run).
        Internal mode: controller gains apply at the next chunk (state kept); the law by name, or switching
        harmonic compensation on or off, at ~/reset (logged). Other physics keys apply at ~/reset."""
        self._apply_settings()
        if "contact_decimation" in names or "publish_decimation" in names:
            self.get_logger().info("contact_decimation / publish_decimation take effect on ~/reset")
        if self.mode != "internal" or self.run_ is None or not any(n.startswith("controller.") for n in names):
            return
        new, old = self.params.config, self.run_.cfg
        if compiled_pid(new) != compiled_pid(old) or new["controller.law"] != old["controller.law"]:
            self.get_logger().info("controller law or harmonic switch changed: takes effect on ~/reset")
            return
        self.runner.retune(new)
        self.get_logger().info(f"controller gains changed: {', '.join(sorted(names))} from tick "
                               f"{self.run_.plant.tick}")

    # ---------------------------------------------------------------- main loop
    def run(self) -> None:
        """Tick while active; otherwise wait on the node's entities. Every diagnostics_period the interference
        check and /diagnostics are due: as a job of short steps (``_periodic``), one step after each tick,
        so that each fits in the slack before the next tick (in one piece they cost 300-600 us here, which
        would make several ticks late)."""
        for _ in self._periodic():
            pass
        job, due = None, time.perf_counter() + self.params.values["diagnostics_period"]
        while running():
            if self.reset_requested:
                self._stop_ticking()
                self._new_run()
            run = self.run_
            if run is not None and self.active and not run.finished and not self.waiting:
                self._start_ticking()
                self.runner.step()
                for line in run.messages:
                    self.get_logger().info(line)
                run.messages.clear()
                if run.finished:
                    self._stop_ticking()
                    if run.failed:
                        self.get_logger().error(f"run failed: {run.failed}")
                    self.finish(run.end_reason)
            else:
                self._stop_ticking()
                if run is not None and run.finished and self.params.values["exit_at_end"]:
                    break
                self.poller.wait(IDLE_WAIT)
                self.port.drain()
                if self.waiting:
                    self._check_controller()
            if job is not None:
                job = None if next(job, None) is None else job
            elif time.perf_counter() >= due:
                self.checks += 1
                job, due = self._periodic(), time.perf_counter() + self.params.values["diagnostics_period"]

    def _periodic(self):
        """The periodic work as steps (a generator): the interference check (two graph queries; every
        CHECK_EVERY periods while ticking), then /diagnostics (publish_diagnostics' steps)."""
        if not self.ticking or self.checks % CHECK_EVERY == 0:
            self.port.check_interference(self.interference, 0)
            yield True
            self.port.check_interference(self.interference, 1)
            yield True
        yield from self._diagnostics_steps()

    def _start_ticking(self) -> None:
        """Ticking (re)starts: garbage collection out of the loop, scheduling once, the runner's clocks."""
        if self.ticking:
            return
        self.ticking = True
        if self.mode == "realtime" and not self.scheduling:
            v = self.params.values
            self.scheduling = schedule(v["cpu"], v["fifo_priority"], self.get_logger())
        gc.collect()
        gc.freeze()
        gc.disable()
        self.runner.start()

    def _stop_ticking(self) -> None:
        if self.ticking:
            self.ticking = False
            gc.enable()
            gc.unfreeze()
            self.runner.stop()

    def _check_controller(self) -> None:
        """Lockstep and realtime start once a controller reads amb/sensor and writes amb/command."""
        port = self.port
        if port.pub_sensor.get_subscription_count() and port.sub_command.get_publisher_count():
            self.waiting = False
            return
        now = time.perf_counter()
        if now - self.last_note > NOTE_EVERY:
            self.last_note = now
            self.get_logger().info(f"{self.mode}: waiting for a controller on {port.pub_sensor.topic_name} / "
                                   f"{port.sub_command.topic_name} ({now - self.wait_since:.0f} s)"
                                   + port.unmatched())

    # ---------------------------------------------------------------- received messages
    def _record(self, topic: str, data: bytes) -> None:
        if self.recorder is not None and self.run_ is not None:
            self.recorder.write_raw(topic, I.stamp_ns(self.run_.plant.tick, self.run_.rate), data)

    def on_command(self, data: bytes) -> None:
        """A raw amb/command: recorded as received (bad ones included), decoded, judged by the protocol."""
        run = self.run_
        if run is None:
            return
        try:
            ns, vx, vy, _ = decode_vector3_stamped(data)
        except CdrError as exc:
            self.counts["undecodable_commands"] += 1
            if self.counts["undecodable_commands"] in (1, 10, 100, 1000):
                self.get_logger().warning(f"undecodable command #{self.counts['undecodable_commands']}: {exc}")
            return
        if self.recorder is not None:
            self.recorder.write(I.COMMAND, ns, data)
        k = I.tick_of(ns, run.rate)
        verdict = run.protocol.receive(k, vx, vy)
        if verdict in ("rejected", "duplicate"):
            n = run.protocol.counts[f"{verdict}_commands"]
            if n in (1, 10, 100, 1000):
                why = ("non-finite, or a sample not yet published (newest out: "
                       f"{run.protocol.newest_published}); holding the last valid one" if verdict == "rejected" else
                       "a second answer to a sample already answered: is another controller publishing on "
                       f"{self.port.sub_command.topic_name}? The first answer stands")
                self.get_logger().warning(f"{verdict} command #{n} for tick {k} ({vx!r}, {vy!r}): {why}")

    # ---------------------------------------------------------------- reporting
    def summary(self) -> dict:
        """The run's summary (PlantRun.summary) with the controller law, service and decoding counts,
        interference, the recorder's counts and the realtime scheduling."""
        out = self.run_.summary()
        out["controller_law"] = self.law_name()
        out.update(self.counts)
        out.update(self.interference)
        # a killed controller's publisher stays in the DDS graph until its lease expires, so more than one
        # publisher on amb/command alone is a warning; answers twice to one sample, or a second plant, are not
        out["interference"] = (self.interference["sensor_publishers_max"] > 1
                               or self.run_.protocol.counts["duplicate_commands"] > 0)
        if self.recorder is not None:
            self.bag_stats = self.recorder.stats()
        out.update(self.bag_stats)
        if self.mode == "realtime":
            out["scheduling"] = self.scheduling
        return out

    def finish(self, reason: str) -> None:
        """End the run: log and write the summary (also on Ctrl-C, with what was computed); close the bag."""
        run = self.run_
        if run is None or self.reported:
            return
        self.reported = True
        run.end(reason)
        self.failed = self.failed or run.failed
        if self.recorder is not None:
            self.bag_stats = self.recorder.stats()
            self._close_bag()
        summary = self.summary()
        path = self.params.values["summary_path"]
        if path:
            try:
                with open(path, "w") as f:
                    f.write(dumps(summary))
            except OSError as exc:
                self.get_logger().error(f"summary_path {path!r} cannot be written: {exc}")
        self.get_logger().info(f"run {run.end_reason} at tick {run.plant.tick}: "
                               + ", ".join(f"{k} {summary[k]:.6g}" for k in ("peak_contact_force_N",
                                           "steady_contact_force_N", "ticks_per_s") if k in summary))
        self.publish_diagnostics()

    def publish_diagnostics(self) -> None:
        for _ in self._diagnostics_steps():
            pass

    def _diagnostics_steps(self):
        """/diagnostics in steps of at most about 100 us here: the timing window and the level, the values
        as strings, their encoding, the message published."""
        run = self.run_
        if run is None:
            self.diagnostics.publish("OK", "unconfigured", {"mode": self.mode})
            return
        p = run.protocol
        timing = ("OK", "")
        values: dict = {}
        if run.timing is not None:
            window = run.timing.window(run.wall)
            timing = assess(window, run.rate, self.thresholds)
            values.update({f"window_{k}": v for k, v in window.items()})
            beyond = window["beyond_delay_share"]
            if beyond is not None and beyond > 0.5 and not self.age_noted:
                self.age_noted = True
                self.get_logger().warning(f"command age exceeds the controller's designed delay of {run.delay} "
                                          f"(controller.delay_samples) on {100 * beyond:.0f} % of ticks: the closed "
                                          "loop is not the system the gains were designed for")
        dropped = self.recorder.newly_dropped() if self.recorder is not None else 0
        if dropped:
            self.get_logger().warning(f"bag writer behind: {dropped} messages dropped (bag_dropped_messages)")
        state = run.end_reason or ("paused" if not self.active else
                                   "waiting for a controller" if self.waiting else "running")
        failed = self.failed or (run.end_reason if run.end_reason.startswith("stopped") else "")
        level, text = health(state, failed=failed, timing=timing, dropped=dropped,
                             lost_policy=self.settings.timeout_policy if p.lost else "",
                             interference=max(self.interference.values()) > 1)
        yield True
        sim_t = run.plant.t
        values = {"mode": self.mode, "tick": run.plant.tick, "sim_time_s": sim_t,
                  "realtime_factor": sim_t / run.wall if run.wall > 0 else 0.0,
                  "ticks_per_s": run.plant.tick / run.wall if run.wall > 0 else 0.0,
                  "in_contact": run.plant.in_contact, "contact_episodes": run.plant.episode_count,
                  "peak_contact_force_N": run.plant.peak_force, "controller_lost": p.lost,
                  "controller_lost_ticks": sum(loss.ticks for loss in p.losses),
                  "waiting_for_controller": self.waiting, **p.counts, **self.counts, **self.interference, **values}
        values = {k: str(v) for k, v in values.items()}
        yield True
        data = self.diagnostics.encode(level, text, values)
        yield True
        self.diagnostics.send(data)

    def destroy_node(self) -> None:
        self.poller.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """``ros2 run amb_plant plant [--ros-args ...]``."""
    return run_node(PlantNode, sys.argv if args is None else args)


if __name__ == "__main__":
    sys.exit(main())
