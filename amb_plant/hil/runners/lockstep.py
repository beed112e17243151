"""Lockstep: publish sample k, then wait for the command stamped k (amb_plant.hil.commands).

With controller.delay_samples = 1 the wait overlaps the integration of tick k, which holds the answer
to sample k - 1, exactly as ``amb sim`` does; with 0 the answer to sample k is held over tick k. The
wait polls the command subscription without blocking for up to ``BUSY_WAIT`` s (an answer typically
takes 100-300 us), then blocks in slices of ``WAIT_SLICE`` s until ``command_timeout``; when that
passes the timeout policy applies and the plant runs on without waiting until a controller answers
again (commands.CommandProtocol.resync).
"""

from __future__ import annotations

from .port import Log, Port, Settings
from .window import Windows

BUSY_WAIT = 2e-3    # s of non-blocking polling for an answer before blocking waits
WAIT_SLICE = 0.1    # s: longest single blocking wait, so that a stop request is seen promptly
SERVE_EVERY = 16    # polls of the command subscription between two service polls while waiting


class Lockstep:
    def __init__(self, run, port: Port, settings: Settings, log: Log):
        self.run, self.port, self.settings, self.log = run, port, settings, log
        self.windows = Windows(settings.contact_decimation, run.n)
        self.started = 0.0

    def start(self) -> None:
        self.started = self.settings.clock() - self.run.wall

    def stop(self) -> None:
        pass

    def finish(self) -> None:
        """The run ended: the contact window under way goes out."""
        w = self.windows.flush()
        if w is not None:
            self.port.contact(w.first, w.row, w.peak, w.share)

    def step(self) -> None:
        run, port = self.run, self.port
        row = run.begin_tick()
        port.drain()
        k, x, y = run.measure()
        port.send_sample(k, x, y)
        run.protocol.published(k)
        if run.delay:
            self._end_tick(k, row, run.pending)
            answer = self._await(k)
            if answer is not None:
                run.pending = answer
        else:
            answer = self._await(k)
            if answer is not None:
                self._end_tick(k, row, answer)
        run.wall = self.settings.clock() - self.started

    def _end_tick(self, k: int, row, command: tuple[float, float]) -> None:
        onset = self.run.end_tick(row, command)
        self.port.outputs(k, row)
        for w in self.windows.add(k, row, onset):
            self.port.contact(w.first, w.row, w.peak, w.share)

    def _await(self, k: int) -> tuple[float, float] | None:
        """The command answering sample k, or the timeout policy's (None: the run stops or is stopped).
        While the controller is lost the plant does not wait, until a controller answers a sample of the
        loss (``resync``): then it waits for this sample's answer again."""
        p, port, clock = self.run.protocol, self.port, self.settings.clock
        was_lost = p.lost
        answer = p.take(k)
        waited = False
        if answer is None and p.lost and not p.resync:
            port.drain()
            answer = p.take(k)
        elif answer is None:
            waited = True
            now = clock()
            busy_until, deadline = now + BUSY_WAIT, now + self.settings.command_timeout
            polls = 0
            while answer is None and not port.stopping() and now < deadline:
                if now < busy_until:
                    port.drain()
                    polls += 1
                    if polls % SERVE_EVERY == 0:
                        port.serve()
                else:
                    port.wait(min(deadline - now, WAIT_SLICE))
                answer = p.take(k)
                now = clock()
        if answer is None:
            return None if port.stopping() else self._missing(k, waited)
        if was_lost and not p.lost:
            self.log.info(f"controller answering again at tick {k}: lockstep resumed")
        return answer

    def _missing(self, k: int, waited: bool) -> tuple[float, float] | None:
        p = self.run.protocol
        p.policy = policy = self.settings.timeout_policy
        if not p.lost:
            self.log.warning(f"no command for tick {k} within {self.settings.command_timeout:g} s: "
                             f"controller lost, policy {policy}")
        command = p.missing(k, waited)
        if command is None:
            self.run.end(f"stopped: no command for tick {k}")
        return command
