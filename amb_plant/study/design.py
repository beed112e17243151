"""Each sample's inputs, from (study seed, cell, sample index) only.

The unit point of sample i of cell c (one coordinate per varied key, in spec order) comes from a generator
seeded by numpy's SeedSequence(seed, spawn_key=(c,)), or (c, i) for plain Monte Carlo; it is mapped to the
key's distribution by its inverse CDF (spec.Distribution.ppf). Which worker computes a sample, in which
batch, and whether the study was resumed cannot change it:

- ``mc``: point i is the first draw of its own generator, SeedSequence(seed, spawn_key=(c, i));
- ``sobol``: point i of the cell's scrambled Sobol' sequence (scipy.stats.qmc.Sobol, fast-forwarded to i):
  the first n points of a cell are the same whatever n;
- ``lhs``: row i of the cell's Latin hypercube of ``samples`` rows (scipy.stats.qmc.LatinHypercube): a
  hypercube is stratified as a whole, so its rows depend on the study's sample count too.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.stats import qmc

from .spec import StudySpec


def unit_points(spec: StudySpec, cell: int, start: int, stop: int) -> np.ndarray:
    """(stop - start, len(spec.vary)) unit points of samples start .. stop - 1 of ``cell``."""
    d = len(spec.vary)
    if spec.sampler == "mc":
        return np.array([np.random.default_rng(np.random.SeedSequence(spec.seed, spawn_key=(cell, i))).random(d)
                         for i in range(start, stop)]).reshape(stop - start, d)
    rng = np.random.default_rng(np.random.SeedSequence(spec.seed, spawn_key=(cell,)))
    if spec.sampler == "lhs":
        return qmc.LatinHypercube(d, rng=rng).random(spec.samples)[start:stop]
    engine = qmc.Sobol(d, scramble=True, rng=rng)
    if start:
        engine.fast_forward(start)
    with warnings.catch_warnings():  # balance needs 2^m points from 0; a study takes any count (module doc)
        warnings.filterwarnings("ignore", message=".*balance properties of Sobol.*")
        return engine.random(stop - start)


def inputs(spec: StudySpec, cell: int, start: int, stop: int) -> list[dict[str, float]]:
    """The values of the cell's axes and varied keys [SI] for samples start .. stop - 1 of ``cell``."""
    grid = spec.cells[cell]
    if not spec.vary:
        return [dict(grid) for _ in range(start, stop)]
    u = unit_points(spec, cell, start, stop)
    columns = [dist.ppf(u[:, j]) for j, (_, dist) in enumerate(spec.vary)]
    return [{**grid, **{k: float(col[i]) for (k, _), col in zip(spec.vary, columns)}} for i in range(stop - start)]
