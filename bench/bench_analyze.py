"""Bag analysis throughput on a long synthetic bag, against reading the same bag with no analysis.

    python bench/bench_analyze.py [--seconds 60] [--storage mcap|sqlite3] [--keep DIR]

Writes a bag of SECONDS at 10 kHz as the plant records it (amb/config, then per tick amb/sensor,
amb/command, amb/state, amb/contact: 4 messages a tick), built from a 0.5 s headless case-study run
repeated with shifted stamps (the CDR bytes are serialized once by the Jazzy typestore and only the header
stamps are patched, so writing is quick). Then, each in a fresh process so that peak RSS belongs to it:

- baseline: rosbags Reader over the two topics the analysis reads (amb/contact, amb/state), every message
  deserialized with the Jazzy typestore, nothing else;
- analysis: ``analyze_bag`` (config, streaming summary, episodes, phase lag windows, bounded trace).

It prints messages per second of each and their ratio, and the peak RSS growth of each process over its
start, for the full bag and for a bag a tenth as long: memory that does not grow with the bag shows as
the same growth for both. A benchmark reports; it asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import resource
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def rss_mb() -> float:
    """Peak resident set size of this process so far [MB]."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def current_rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def write_long_bag(path: Path, seconds: float, storage: str) -> tuple[int, float]:
    """The synthetic bag; returns (messages written, seconds taken)."""
    from amb_plant import Config, simulate
    from amb_plant.hil import interface as I
    from amb_plant.bag import BagReader, BagWriter, bag_topic, config_message, write_result_bag

    cfg = Config.load(ROOT / "config" / "case_study.yaml", ["sim.duration=0.5", "sim.window=0.1"])
    base = simulate(cfg)
    rate = cfg["sim.rate_hz"]
    period = base.ticks
    with tempfile.TemporaryDirectory() as tmp:
        seed = write_result_bag(base, Path(tmp) / "seed")
        with BagReader(seed) as bag:
            per_tick: dict[int, list[tuple[str, bytes]]] = {}
            for m in bag.messages([bag_topic(n) for n in (I.SENSOR, I.COMMAND, I.STATE, I.CONTACT)], raw=True):
                per_tick.setdefault(I.tick_of(m.log_time_ns, rate), []).append((m.topic, bytes(m.msg)))
    n_ticks = int(round(seconds * rate))
    full = cfg.with_values({"sim.duration": n_ticks / rate})
    start = time.perf_counter()
    count = 0
    pack = struct.Struct("<iI").pack_into
    with BagWriter(path, storage=storage, force=True) as out:
        for name in (I.CONFIG, I.SENSOR, I.COMMAND, I.STATE, I.CONTACT):
            out.topic(bag_topic(name))
        out.write_msg(bag_topic(I.CONFIG), 0, config_message(full))
        count += 1
        for k in range(n_ticks):
            ns = I.stamp_ns(k, rate)
            sec, nsec = divmod(ns, 1_000_000_000)
            for topic, raw in per_tick.get(k % period, ()):
                buf = bytearray(raw)
                pack(buf, 4, sec, nsec)  # header.stamp follows the 4-byte CDR encapsulation header
                out.write(topic, ns, buf)
                count += 1
    return count, time.perf_counter() - start


def child(path: str, mode: str) -> None:
    """One measurement in this (fresh) process; prints a JSON line."""
    from amb_plant.hil import interface as I
    from amb_plant.bag import TYPESTORE, BagReader

    rss0, cur0 = rss_mb(), current_rss_mb()
    start = time.perf_counter()
    if mode == "baseline":
        from rosbags.rosbag2 import Reader

        deser = TYPESTORE.deserialize_cdr
        with BagReader(path) as bag:
            topics = [bag.find(I.CONTACT), bag.find(I.STATE)]
        n = 0
        with Reader(path) as reader:
            conns = [c for c in reader.connections if c.topic in topics]
            for conn, _, raw in reader.messages(connections=conns):
                deser(raw, conn.msgtype)
                n += 1
        extra = {}
    else:
        from amb_plant.analysis import analyze_bag

        a = analyze_bag(path)
        n = a.read["contact"] + a.read["state"]
        s = a.summary()
        extra = {"outcome": s["outcome"], "episodes": s["contact_episodes"], "trace": len(a.trace()[0]),
                 "lag_windows": len(a.phase_lag_over_time)}
    wall = time.perf_counter() - start
    print(json.dumps({"mode": mode, "messages": n, "wall_s": wall, "rss_growth_mb": rss_mb() - rss0,
                      "peak_rss_mb": rss_mb(), "rss_start_mb": cur0, "rss_end_mb": current_rss_mb(), **extra}))


def measure(path: Path, mode: str) -> dict:
    proc = subprocess.run([sys.executable, __file__, "--child", str(path), mode], capture_output=True, text=True,
                          check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="bag length in simulated seconds (default 60)")
    ap.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    ap.add_argument("--keep", type=Path, help="write the bags here and keep them (default: a temporary directory)")
    ap.add_argument("--child", nargs=2, metavar=("BAG", "MODE"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(*args.child)
        return
    with tempfile.TemporaryDirectory() as tmp:
        where = args.keep or Path(tmp)
        where.mkdir(parents=True, exist_ok=True)
        results = {}
        for label, seconds in (("short", args.seconds / 10), ("long", args.seconds)):
            path = where / f"synthetic_{seconds:g}s"
            written, wall = write_long_bag(path, seconds, args.storage)
            size = sum(p.stat().st_size for p in path.iterdir()) / 1e6
            print(f"{label}: wrote {written} messages ({seconds:g} s at 10 kHz, {size:.0f} MB {args.storage}) "
                  f"in {wall:.1f} s")
            base, ana = measure(path, "baseline"), measure(path, "analysis")
            results[label] = (base, ana)
            rb, ra = base["messages"] / base["wall_s"], ana["messages"] / ana["wall_s"]
            print(f"  baseline read + deserialize: {base['messages']} msgs in {base['wall_s']:.2f} s = {rb:,.0f} msg/s,"
                  f" peak RSS {base['peak_rss_mb']:.0f} MB (+{base['rss_growth_mb']:.1f} over its start)")
            print(f"  analysis:                    {ana['messages']} msgs in {ana['wall_s']:.2f} s = {ra:,.0f} msg/s,"
                  f" peak RSS {ana['peak_rss_mb']:.0f} MB (+{ana['rss_growth_mb']:.1f};"
                  f" RSS {ana['rss_start_mb']:.0f} -> "
                  f"{ana['rss_end_mb']:.0f} MB) ({ana['outcome']}, {ana['episodes']} episodes,"
                  f" trace {ana['trace']} points, {ana['lag_windows']} lag windows)")
            print(f"  ratio analysis / baseline: {ra / rb:.2f}")
        (_, a_s), (_, a_l) = results["short"], results["long"]
        print(f"analysis peak RSS: {a_s['peak_rss_mb']:.0f} MB for {args.seconds / 10:g} s, "
              f"{a_l['peak_rss_mb']:.0f} MB for {args.seconds:g} s (10x the messages); growth over process start "
              f"{a_s['rss_growth_mb']:.1f} and {a_l['rss_growth_mb']:.1f} MB")


if __name__ == "__main__":
    main()
