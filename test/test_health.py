"""The plant's /diagnostics level and message (amb_plant.hil.health), with plain calls."""

from amb_plant.hil.health import health


def test_a_healthy_run_says_what_it_is_doing():
    assert health("running") == ("OK", "running")


def test_failure_outranks_everything():
    assert health("running", failed="diverged at t = 0.2 s", timing=("ERROR", "cannot keep up"), lost_policy="hold",
                  dropped=3, interference=True) == ("ERROR", "diverged at t = 0.2 s")


def test_a_loop_that_cannot_keep_up_is_an_error_and_keeps_the_warnings():
    level, text = health("running", timing=("ERROR", "cannot keep up: 6000 ticks/s"), dropped=2)
    assert level == "ERROR" and text == "cannot keep up: 6000 ticks/s; bag writer behind: 2 messages dropped"


def test_warnings_are_listed_together():
    level, text = health("running", timing=("WARN", "3 % of ticks late"), lost_policy="zero", interference=True)
    assert level == "WARN"
    assert text == ("controller lost: policy zero; interference: more than one controller or plant on the topics; "
                    "3 % of ticks late")
    assert health("paused", dropped=1) == ("WARN", "bag writer behind: 1 messages dropped")
