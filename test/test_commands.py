"""The command protocol (amb_plant.hil.commands) with plain calls: every verdict, losses and resynchronisation."""

import math

from amb_plant.hil.commands import CommandProtocol


def lockstep(**kw) -> CommandProtocol:
    return CommandProtocol(v0=10.0, **kw)


def test_an_answer_to_a_sample_not_yet_published_is_rejected():
    """Issue 8.2: with delay 1 the plant steps tick k before it waits for the answer to k; a command
    stamped k + 1 then names a sample nobody has seen yet and must not be applied."""
    p = lockstep()
    p.published(0)
    assert p.receive(0, 1.0, 2.0) == "accepted"
    assert p.receive(1, 9.0, 9.0) == "rejected"     # sample 1 not out
    assert p.take(0) == (1.0, 2.0)
    p.published(1)
    assert p.take(1) is None                        # the bogus one was not kept for sample 1
    assert p.receive(1, 3.0, 4.0) == "accepted" and p.take(1) == (3.0, 4.0)
    assert p.counts["rejected_commands"] == 1 and p.counts["commands"] == 3


def test_every_bad_kind_is_counted_once():
    p = lockstep()
    p.published(0)
    assert p.receive(0, math.nan, 0.0) == "rejected"       # non-finite: the awaited sample holds the last valid
    assert p.take(0) == (0.0, 0.0)
    p.published(1)
    assert p.receive(1, 1e3, -1e3) == "clamped" and p.take(1) == (10.0, -10.0)
    p.published(2)
    assert p.receive(2, 1.0, 1.0) == "accepted"
    assert p.receive(2, 5.0, 5.0) == "duplicate"           # a second controller answering the same sample
    assert p.take(2) == (1.0, 1.0)                          # the first answer stands
    assert p.receive(1, 1.0, 1.0) == "duplicate"            # sample 1 was answered already
    p.published(3)
    assert p.missing(3) == (1.0, 1.0)                       # hold
    assert p.receive(3, 0.5, 0.5) == "late"                 # sample 3 was given up: late
    assert p.receive(-1, 0.0, 0.0) == "rejected"
    c = p.counts
    assert (c["rejected_commands"], c["clamped_commands"], c["duplicate_commands"], c["late_commands"],
            c["missing_commands"], c["commands"]) == (2, 1, 2, 1, 1, 7)


def test_policies():
    for policy, expected in (("hold", (2.0, 3.0)), ("zero", (0.0, 0.0)), ("stop", None)):
        p = lockstep(policy=policy)
        p.published(0)
        p.receive(0, 2.0, 3.0)
        p.take(0)
        p.published(1)
        assert p.missing(1) == expected


def test_a_restarted_controller_resynchronises_and_the_loss_is_reported():
    """Lost at sample 5 for 3 samples; a valid answer to a sample published since the loss sets resync;
    the next answer in time ends the loss."""
    p = lockstep()
    for k in range(5):
        p.published(k)
        p.receive(k, 0.1, 0.1)
        assert p.take(k) == (0.1, 0.1)
    for k in (5, 6, 7):
        p.published(k)
        p.missing(k)
    assert p.lost and not p.resync
    p.published(8)
    assert p.receive(6, 0.2, 0.2) == "late" and p.resync    # the new controller answers an old sample late
    p.receive(8, 0.3, 0.3)
    assert p.take(8) == (0.3, 0.3) and not p.lost
    r = p.report(10_000.0)
    assert r["controller_lost"] and r["controller_lost_ticks"] == 3 and r["missing_commands"] == 3
    assert r["controller_losses"] == [{"start_s": 5e-4, "end_s": 8e-4, "ticks": 3}]


def test_realtime_holds_the_newest_and_loses_a_silent_controller():
    p = CommandProtocol(v0=10.0, lockstep=False, policy="zero")
    for k in range(4):
        p.published(k)
    assert p.receive(2, 1.0, 1.0) == "accepted"
    assert p.receive(1, 2.0, 2.0) == "late"                 # older than the one held
    assert p.newest(3, silent_for=0.0, timeout=0.5) == (1.0, 1.0) and p.age(3) == 1
    assert p.newest(4, silent_for=0.6, timeout=0.5) == (0.0, 0.0) and p.lost   # policy zero once lost
    p.published(5)
    p.receive(5, 3.0, 3.0)
    assert p.newest(6, silent_for=0.0, timeout=0.5) == (3.0, 3.0) and not p.lost
    assert p.report(1e4)["controller_losses"] == [{"start_s": 4e-4, "end_s": 6e-4, "ticks": 1}]


def test_answered_share_counts_the_samples_whose_answer_was_applied():
    """Lockstep: each answer taken. Realtime: each answer held at some tick, once however long it is held;
    an answer superseded before any tick held it is not counted."""
    p = lockstep()
    for k in range(4):
        p.published(k)
        if k != 2:
            p.receive(k, 1.0, 1.0)
            assert p.take(k) == (1.0, 1.0)
        else:
            p.missing(k)
    assert p.report(1e4)["answered_share"] == 0.75
    rt = CommandProtocol(v0=10.0, lockstep=False)
    assert rt.report(1e4)["answered_share"] is None            # nothing published yet
    for k in range(10):
        rt.published(k)
        if k in (1, 2, 5):
            rt.receive(k - 1, 0.5, 0.5)                        # answers to samples 0, 1 and 4
        if k == 5:
            rt.receive(k, 0.7, 0.7)                            # and to 5, in the same tick: 4 is never held
        rt.newest(k, 0.0, 1.0)
    assert rt.answered == 3 and rt.report(1e4)["answered_share"] == 0.3   # 0, 1 and 5 of 10 samples


def test_a_command_stamped_for_no_published_sample_is_recorded_at_the_current_tick():
    """The intake records every decodable command; a negative stamp (the bag writer cannot take a negative
    time: it failed the whole recorded run) or one of a sample not yet published (2^31 - 1 s: a bag of 68
    years) is recorded at the current tick's time, and the run goes on with the command rejected."""
    from amb_plant import Config
    from amb_plant.hil import interface as I
    from amb_plant.hil.cdr import Vector3StampedEncoder
    from amb_plant.nodes.plant_commands import CommandIntake
    from amb_plant.hil.plant_run import PlantRun

    class Recorder:
        def __init__(self):
            self.times = []

        def write(self, topic, ns, data):
            self.times.append((topic, ns))

    class Node:
        def __init__(self):
            self.run_ = PlantRun(Config.load(None, ["sim.duration=0.01"]), "realtime")
            self.recorder = Recorder()
            self.counts = {"undecodable_commands": 0}

        def get_logger(self):
            return type("L", (), {"warning": lambda self, text: None})()

    node = Node()
    for k in range(4):
        node.run_.protocol.published(k)
    intake, enc = CommandIntake(node), Vector3StampedEncoder("")
    node.run_.plant.tick = 3
    for ns in (I.stamp_ns(2, 1e4), -5 * 10**9, (2**31 - 1) * 10**9):
        intake.receive(enc.encode(ns, 1.0, 0.0, 0.0))
    assert node.recorder.times == [(I.COMMAND, I.stamp_ns(2, 1e4)), (I.COMMAND, I.stamp_ns(3, 1e4)),
                                   (I.COMMAND, I.stamp_ns(3, 1e4))]
    assert node.run_.protocol.counts["rejected_commands"] == 2
