"""Benchmark (not a test): lockstep ticks per second against the raw rclpy round-trip rate, measured in
the same run on this machine (realtime mode: bench/bench_realtime.py).

    python bench/bench_ros.py [--ticks 4000]

Baseline: two processes exchange the plant's message types (sensor_msgs/JointState out,
geometry_msgs/Vector3Stamped back, reliable), one message each way per round trip, both sides
spinning rclpy's EventsExecutor (its fastest executor; the SingleThreadedExecutor's rate is printed
for reference). The nodes themselves spin no executor: they publish pre-serialized CDR and take raw
messages from a wait set (amb_plant.nodes.poller), which is why lockstep can beat this baseline.
DDS stays on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) in a domain of its own.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def executor(kind: str, context=None):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor

    return (EventsExecutor if kind == "events" else SingleThreadedExecutor)(context=context)


def echo(kind: str) -> None:
    """The baseline's far side: answer every JointState with a Vector3Stamped carrying its stamp."""
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from sensor_msgs.msg import JointState

    from amb_plant.nodes.runtime import RELIABLE, STOP, running

    signal.signal(signal.SIGINT, lambda signum, frame: STOP.set())   # as the nodes: a flag, not an exception
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node("bench_echo")
    pub = node.create_publisher(Vector3Stamped, "bench/command", RELIABLE)
    out = Vector3Stamped()

    def on_sample(msg):
        out.header.stamp = msg.header.stamp
        out.vector.x = msg.position[0]
        pub.publish(out)

    node.create_subscription(JointState, "bench/sensor", on_sample, RELIABLE)
    ex = executor(kind)
    ex.add_node(node)
    while running():
        ex.spin_once(timeout_sec=0.1)
    rclpy.try_shutdown()


def raw_round_trips(n: int, kind: str = "events") -> float:
    """Round trips per second over n exchanges with the echo process, both on executor ``kind``."""
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from sensor_msgs.msg import JointState

    from amb_plant.nodes.runtime import RELIABLE

    proc = subprocess.Popen([sys.executable, __file__, "--echo", kind], env=os.environ)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("bench_client", context=ctx)
        pub = node.create_publisher(JointState, "bench/sensor", RELIABLE)
        got = []
        sub = node.create_subscription(Vector3Stamped, "bench/command", lambda m: got.append(m.header.stamp.nanosec),
                                       RELIABLE)
        ex = executor(kind, ctx)
        ex.add_node(node)
        while not (pub.get_subscription_count() and sub.get_publisher_count()):
            ex.spin_once(timeout_sec=0.05)
        msg = JointState(name=["rotor_x", "rotor_y", "rotor_spin"])
        start = None
        for k in range(n + 200):            # the first 200 warm up
            if k == 200:
                start = time.perf_counter()
            msg.header.stamp.nanosec = k
            msg.position = [1e-6 * k, 0.0, 0.0]
            msg.velocity = [float("nan"), float("nan"), 1000.0]
            pub.publish(msg)
            deadline = time.perf_counter() + 10.0
            while not got or got[-1] < k:
                if time.perf_counter() > deadline:
                    raise RuntimeError(f"no echo of round trip {k} within 10 s")
                ex.spin_once(timeout_sec=1.0)
        return n / (time.perf_counter() - start)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(10)
        ctx.try_shutdown()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=4000, help="round trips and lockstep ticks to time")
    ap.add_argument("--repeats", type=int, default=3, help="lockstep runs, each between two raw runs")
    ap.add_argument("--echo", choices=("events", "single"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(1, 100)))
    if args.echo:
        echo(args.echo)
        return
    from amb_plant import Config
    from amb_plant.nodes.experiment import run_experiment

    seconds = args.ticks / 1e4
    cfg = Config.load(None, [f"sim.duration={seconds}", f"sim.window={min(0.1, seconds)}"])
    single = raw_round_trips(args.ticks, "single")
    # raw and lockstep interleaved, each lockstep run against the mean of the raw runs either side of it:
    # the machine is noisy, so the median of the pairs is the figure
    raws = [raw_round_trips(args.ticks)]
    locks = []
    for _ in range(args.repeats):
        locks.append(run_experiment(cfg, "lockstep"))
        raws.append(raw_round_trips(args.ticks))
    ratios = [lk["ticks_per_s"] / (0.5 * (a + b)) for lk, a, b in zip(locks, raws, raws[1:])]
    lock = locks[0]
    print("raw rclpy round trips, EventsExecutor  " + " ".join(f"{r:.0f}" for r in raws)
          + " /s (JointState -> Vector3Stamped)")
    print(f"raw rclpy round trips, SingleThreadedExecutor {single:.0f} /s (reference)")
    print("lockstep plant+controller              " + " ".join(f"{lk['ticks_per_s']:.0f}" for lk in locks)
          + f" ticks/s over {lock['ticks']} ticks")
    print("ratio lockstep / raw, per pair          " + " ".join(f"{r:.2f}" for r in ratios)
          + f"; median {statistics.median(ratios):.2f} (target >= 0.9)")
    with tempfile.TemporaryDirectory() as tmp:
        recorded = [run_experiment(cfg, "lockstep", bag=Path(tmp) / f"bag{i}")["ticks_per_s"] for i in range(2)]
    plain = statistics.median(lk["ticks_per_s"] for lk in locks)
    print("lockstep recording a bag               " + " ".join(f"{r:.0f}" for r in recorded)
          + f" ticks/s, {statistics.median(recorded) / plain:.2f} of the median lockstep rate without")
    internal = run_experiment(cfg, "internal")
    print(f"internal (PID in the compiled loop, all topics published): {internal['ticks_per_s']:.0f} ticks/s")


if __name__ == "__main__":
    main()
