"""Real-time scheduling of the plant's loop (nodes.runtime.schedule), reported as granted or refused."""

import os

from amb_plant.nodes.runtime import rt_throttling, schedule


class Log:
    def __init__(self):
        self.warnings, self.infos = [], []

    def warning(self, text):
        self.warnings.append(text)

    def info(self, text):
        self.infos.append(text)


def test_nothing_asked_nothing_done():
    log = Log()
    assert schedule(-1, 0, log) == {"scheduler": "SCHED_OTHER (fifo_priority 0)", "cpu": "not pinned (cpu -1)"}
    assert log.warnings == log.infos == []


def test_a_cpu_the_process_may_not_use_is_refused_in_words():
    before = os.sched_getaffinity(0)
    log = Log()
    out = schedule(4095, 0, log)
    assert out["cpu"].startswith("not pinned to CPU 4095: ") and len(log.warnings) == 1
    assert os.sched_getaffinity(0) == before


def test_rt_throttling_is_read_from_the_kernel():
    """Linux default: 950 000 of every 1 000 000 us, so a SCHED_FIFO loop is stopped 50 ms a second."""
    try:
        with open("/proc/sys/kernel/sched_rt_runtime_us") as f, open("/proc/sys/kernel/sched_rt_period_us") as g:
            runtime, period = int(f.read()), int(g.read())
    except OSError:
        assert rt_throttling() == ""
        return
    if runtime < 0 or runtime >= period:
        assert rt_throttling() == ""
    else:
        assert f"for {(period - runtime) / 1000:g} ms every {period / 1000:g} ms" in rt_throttling()
