"""What both nodes share: QoS profiles, the stop flag set by signals, and ``run_node`` (init, run, exit code).

Exit codes (amb_plant.exitcodes): 0 the run ended (completed, or interrupted by a signal), 2 bad
parameters at start, 3 the run failed (an exception in the run loop, a bag write failure, a diverged
integration), each reported in one line on stderr.
"""

from __future__ import annotations

import signal
import sys
import threading

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy

from ..bag import BagError
from ..exitcodes import BAD_INPUT, FAILED, OK
from ..params import ParameterError

RELIABLE = QoSProfile(depth=1000, reliability=QoSReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=QoSReliabilityPolicy.RELIABLE, durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
# Set by SIGINT / SIGTERM / SIGHUP (run_node). A KeyboardInterrupt cannot be relied on: raised inside a
# callback that the EventsExecutor dispatches, it is swallowed there. Loops check the flag and end cleanly.
STOP = threading.Event()
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def running() -> bool:
    return rclpy.ok() and not STOP.is_set()


def one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if not isinstance(exc, (BagError, ParameterError)) else text


def run_node(node_class, args: list[str] | None = None) -> int:
    """Init ROS, run ``node_class`` until it ends or a stop signal arrives, shut down; returns the exit code.

    The node's ``finish(reason)`` is called on every path (idempotent) so that its summary and bag are
    written; ``node.failed`` (a reason string, or empty) makes the exit code FAILED.
    """
    for sig in STOP_SIGNALS:
        signal.signal(sig, lambda signum, frame: STOP.set())
    rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = None
    code = OK
    try:
        node = node_class()
        node.run()
        if getattr(node, "failed", ""):
            code = FAILED
    except (ParameterError, BagError) as exc:
        if node is None:            # bad settings at start
            print(f"amb: error: {exc}", file=sys.stderr)
            return BAD_INPUT
        code = _failed(node, exc)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:        # noqa: BLE001 - any crash in the run loop is reported, not swallowed
        if node is None:
            raise
        code = _failed(node, exc)
    finally:
        if node is not None:
            node.finish("interrupted")
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def _failed(node, exc: BaseException) -> int:
    reason = one_line(exc)
    print(f"amb: error: {node.get_name()} failed: {reason}", file=sys.stderr)
    node.finish(f"failed: {reason}")
    return FAILED
