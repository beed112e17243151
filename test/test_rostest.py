"""The helpers of the ROS tests (rostest.py): the suite's domains, and a process that dies named with its
signal and its log."""

import sys

import pytest

from rostest import DOMAINS, SAFE_DOMAINS, Processes, domain_block, wait_exit

CRASH = "import ctypes, faulthandler; faulthandler.enable(); print('about to crash', flush=True); ctypes.string_at(0)"


def safe(block: range) -> bool:
    return any(block[0] in r and block[-1] in r for r in SAFE_DOMAINS)


def test_ros_domain_id_n_gives_the_suite_n_to_n_plus_9():
    assert domain_block("0") == range(0, DOMAINS) and domain_block("215") == range(215, 215 + DOMAINS)
    assert domain_block("92")[-1] == 101 and domain_block("223")[-1] == 232


@pytest.mark.parametrize("value", ["93", "100", "150", "214", "224", "-1", "x"])
def test_a_ros_domain_id_whose_block_is_not_safe_is_refused_in_one_line(value):
    with pytest.raises(ValueError) as err:
        domain_block(value)
    assert f"ROS_DOMAIN_ID={value}" in str(err.value).replace("'", "") and "\n" not in str(err.value)


def test_without_ros_domain_id_a_safe_block_is_taken_at_random_never_domain_0():
    blocks = {domain_block(None) for _ in range(200)} | {domain_block("") for _ in range(200)}
    assert len(blocks) > 1 and all(safe(b) and 0 not in b and len(b) == DOMAINS for b in blocks)
    assert len({b[0] % DOMAINS for b in blocks if b[0] < 102}) == 1     # disjoint blocks: two runs share all or none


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
