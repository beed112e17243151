"""Realtime: tick k starts at its wall-clock due time t0 + (k - k0) / rate and holds the newest valid command
received (zero-order hold), whatever sample it answers; its age in ticks is measured.

Per tick, on the critical path, only what the closed loop needs: sample k goes out, the commands received so
far are taken (non-blocking), the newest valid one is applied and the physics step runs. Everything else
runs in the slack before the next due time, one short step at a time while the next tick is at least
SERVE_MARGIN away: the tick's other messages (Port.outputs and Port.contact: /clock, amb/state, amb/contact,
amb/flash_temperature, at most a few ticks late), commands taken as they arrive (so that the take at the
tick's start finds little), then service calls, parameters and the bag's hand-off (Port.serve). A tick's
messages wait at most LAG_LIMIT ticks (fewer if the record holds fewer rows): beyond that the oldest goes
out on the critical path. A loop that is behind has no slack: it then serves once every STARVE_LIMIT s of
wall time anyway, on the critical path (that tick is later by the call it serves), so that a call is
answered late rather than never. (t0, k0) are taken when ticking starts or resumes, so start-up and pauses
are not counted as lateness. The controller counts as lost after ``command_timeout`` s of wall time without
a valid command (commands.CommandProtocol.newest); the policy ``stop`` then ends the run. With a ``probe``
(amb_plant.hil.tick_probe.TickProbe) each tick's calls are timed.
"""

from __future__ import annotations

from collections import deque

from .port import Log, Port, Settings
from .window import Window, Windows

SERVE_MARGIN = 30e-6   # s: slack work only while the next tick is at least this far away
STARVE_LIMIT = 0.01    # s: the longest a loop that is behind goes without serving
LAG_LIMIT = 64         # ticks: the most ticks whose messages wait for slack (their rows are in the record)


class Realtime:
    def __init__(self, run, port: Port, settings: Settings, log: Log, probe=None):
        self.run, self.port, self.settings, self.log = run, port, settings, log
        self.probe = probe
        self.windows = Windows(settings.contact_decimation, run.n)
        self.period = 1.0 / run.rate
        self.origin = (0.0, 0)
        self.started = 0.0
        self.last_valid = (0, 0.0)      # protocol.valid count and the wall time it last changed
        self.served = 0.0               # wall time of the last Port.serve
        self.waiting: deque = deque()   # messages not out yet, one slack step each: (k, row) or a Window
        self.lag_limit = min(LAG_LIMIT, len(run.record.rows) - 2)   # a waiting tick's row is still in the record

    def start(self) -> None:
        now = self.settings.clock()
        self.origin = (now, self.run.plant.tick)
        self.started = now - self.run.wall
        self.last_valid = (self.run.protocol.valid, now)
        self.served = now

    def stop(self) -> None:
        """Ticking pauses or the run ends: every tick's messages go out."""
        while self.waiting:
            self._send_one()

    def _send_one(self) -> None:
        item = self.waiting.popleft()
        if isinstance(item, Window):
            self.port.contact(item.first, item.row, item.peak, item.share)
        else:
            self.port.outputs(*item)

    def _slack(self) -> None:
        """One step of slack work (module doc)."""
        if self.waiting:
            self._send_one()
        else:
            self.port.drain()
            self.port.serve()

    def finish(self) -> None:
        """The run ended: the ticks' messages waiting for slack, then the contact window under way go out."""
        self.stop()
        w = self.windows.flush()
        if w is not None:
            self.port.contact(w.first, w.row, w.peak, w.share)

    def step(self) -> None:
        run, port, clock = self.run, self.port, self.settings.clock
        p = run.protocol
        k = run.plant.tick
        t0, k0 = self.origin
        due = t0 + (k - k0) * self.period
        now = clock()
        serve = 0.0                     # the longest slack step of this wait [s]
        while now < due:
            if due - now > SERVE_MARGIN:
                self._slack()
                self.served, now = now, clock()
                serve = max(serve, now - self.served)
            now = clock()
        if now - self.served > STARVE_LIMIT:
            port.serve()
            self.served, now = now, clock()
            serve = max(serve, now - self.served)
        lateness = now - due
        row = run.begin_tick()
        _, x, y = run.measure()
        port.send_sample(k, x, y)
        p.published(k)
        t_sample = clock()
        port.drain()
        t_drain = clock()
        if p.valid != self.last_valid[0]:
            self.last_valid = (p.valid, now)
        p.policy = self.settings.timeout_policy
        was_lost = p.lost
        timeout = self.settings.command_timeout
        command = p.newest(k, now - self.last_valid[1], timeout)
        if p.lost and not was_lost:
            self.log.warning(f"no valid command for {timeout:g} s at tick {k}: controller lost, policy {p.policy}")
            if p.policy == "stop":
                run.end(f"stopped: no command for {timeout:g} s at tick {k}")
                return
        elif was_lost and not p.lost:
            self.log.info(f"controller answering again at tick {k}")
        age = p.age(k)
        run.timing.tick(lateness, age)
        onset = run.end_tick(row, command)
        t_physics = clock()
        self.waiting.append((k, row))
        self.waiting.extend(self.windows.add(k, row, onset))
        if run.finished:
            self.stop()
        else:
            while len(self.waiting) > self.lag_limit:      # a loop without slack: the oldest go out now
                self._send_one()
        end = clock()
        run.wall = end - self.started
        if self.probe is not None:
            self.probe.tick(lateness, serve, t_sample - now, t_drain - t_sample, t_physics - t_drain, end - t_physics)
