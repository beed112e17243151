"""Study throughput: runs/s of one fixed study in this process against a local Dask cluster of 1 and 2 workers.

The study (the paper's case study, 0.6 s per run): beta = -180:135:45 deg, mu ~ uniform(0.05, 0.15) and k_b
~ lognormal(2e8, 0.2), ``--samples`` per cell, Sobol'. Each configuration runs the same samples into its own
directory through amb_plant.study.engine.execute, the function amb sweep uses: in this process (the
baseline: batches one after another, no Dask), then on a LocalCluster of 1 and of 2 worker processes as amb
sweep makes it (cluster.client_for). The clock covers the samples (from the first submission to the last row
on disk), not the cluster's start-up nor the figures; every worker has loaded the kernel before it starts.
Printed: runs/s, and the scaling per worker against the baseline, rate / (workers x baseline rate): 1 is
linear, the target is >= 0.9 (Dask's per-task overhead <= 10 %). The results of the three must be bit-
identical (checked).

    python bench/bench_study.py [--samples N]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from amb_plant.params import Config
from amb_plant.study.cluster import client_for, shutdown
from amb_plant.study.engine import auto_batch, execute
from amb_plant.study.runs import warm_up
from amb_plant.study.spec import build
from amb_plant.study.store import Store, read_samples


def timed(spec, base, root: Path, client) -> tuple[float, list[dict]]:
    store = Store(root, spec, base)
    store.begin()
    if client is None:
        warm_up()
    else:
        client.run(warm_up)
    start = time.perf_counter()
    execute(spec, base, store, client)
    wall = time.perf_counter() - start
    store.release()
    return wall, sorted(read_samples(root), key=lambda r: (r["cell"], r["sample"]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--samples", type=int, default=64, help="samples per cell (8 cells; default 64)")
    parser.add_argument("--rounds", type=int, default=3, help="rounds of the three, the best taken (default 3)")
    args = parser.parse_args()
    n, rounds = args.samples, args.rounds
    if rounds < 1:
        parser.error(f"--rounds {rounds}: allowed an integer >= 1")
    if n < 1:
        parser.error(f"--samples {n}: allowed an integer >= 1")
    spec = build(axes=["beta=-180:135:45"], vary=["mu=uniform:0.05:0.15", "k_b=lognormal:2e8:0.2"], samples=n,
                 sampler="sobol", seed=1)
    base = Config({})
    spec.validate(base)
    print(f"study: {spec.total} runs of {base['sim.duration']:g} s, {len(spec.cells)} cells; "
          f"os.cpu_count() = {os.cpu_count()}; batch {auto_batch(base, spec.total, 2)} samples per task (2 workers)")
    clients = {workers: client_for(None, workers) for workers in (1, 2)}
    walls: dict[int, list[float]] = {0: [], 1: [], 2: []}
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for r in range(rounds):  # in turn, so that the machine's drift hits all three alike
                wall, ref = timed(spec, base, Path(tmp) / f"here{r}", None)
                walls[0].append(wall)
                for workers, client in clients.items():
                    wall, got = timed(spec, base, Path(tmp) / f"dask{workers}_{r}", client)
                    if got != ref:
                        raise SystemExit(f"{workers} Dask workers gave other results than the baseline")
                    walls[workers].append(wall)
    finally:  # the last made first: each restores the log level it found
        for client in reversed(clients.values()):
            shutdown(client)
    rows = [("in this process (baseline)", 1, min(walls[0]))] + [
        (f"LocalCluster, {w} worker{'s' * (w > 1)}", w, min(walls[w])) for w in (1, 2)]
    base_rate = spec.total / rows[0][2]
    print(f"best of {rounds} rounds")
    print(f"{'configuration':<30}{'wall s':>9}{'runs/s':>9}{'scaling per worker':>21}")
    for name, workers, wall in rows:
        rate = spec.total / wall
        print(f"{name:<30}{wall:>9.3f}{rate:>9.2f}{rate / (workers * base_rate):>21.3f}")
    print("results bit-identical across the three: yes")


if __name__ == "__main__":
    main()
