"""The helpers of the ROS tests (rostest.py): a process that dies is named with its signal and its log."""

import sys

import pytest

from rostest import Processes, wait_exit

CRASH = "import ctypes, faulthandler; faulthandler.enable(); print('about to crash', flush=True); ctypes.string_at(0)"


def test_a_crashed_process_is_named_with_its_signal_and_its_log(tmp_path):
    procs = Processes(0, tmp_path)
    p = procs.start([sys.executable, "-c", CRASH], "crasher")
    with pytest.raises(AssertionError) as err:
        wait_exit(p, 60.0)
    text = str(err.value)
    assert "crasher" in text and "killed by SIGSEGV" in text and "about to crash" in text
    assert "Fatal Python error: Segmentation fault" in text     # faulthandler's stack, from the log
    with pytest.raises(AssertionError, match="crasher .*killed by SIGSEGV"):
        procs.stop_all()


def test_an_exit_code_other_than_the_expected_one_is_reported_with_the_log(tmp_path):
    p = Processes(0, tmp_path).start([sys.executable, "-c", "print('bad input'); raise SystemExit(2)"], "bad")
    wait_exit(p, 60.0, 2)
    with pytest.raises(AssertionError, match="(?s)expected exit code 0, but bad .*exit code 2.*bad input"):
        wait_exit(p, 60.0)
