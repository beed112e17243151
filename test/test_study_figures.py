"""A study's figures read at a glance: one colour scale for the peak-force quantiles, an outcome map for one
deterministic run per cell, ticks at the grid values, the events never seen named. Synthetic cells with
known outcomes and forces; the figure objects are inspected (plots.save captured)."""

import numpy as np
import pytest

from amb_plant.study import figures
from amb_plant.study.spec import Distribution, StudySpec
from amb_plant.study.stats import cell_stats


@pytest.fixture
def drawn(monkeypatch):
    out = []
    monkeypatch.setattr("amb_plant.sim.plots.save", lambda fig, path: out.append(fig))
    return out


def _rows(spec, outcome, peak):
    """One row per sample: outcome(cell values) and peak(cell values, i) [N]."""
    rows = []
    for cell, values in enumerate(spec.cells):
        for i in range(spec.samples):
            rows.append({"cell": cell, "outcome": outcome(values), "stator_contact": False,
                         "peak_contact_force_N": peak(values, i), "contact_episodes": 3})
    return rows


def test_peak_force_panels_share_one_colour_scale(drawn, tmp_path):
    spec = StudySpec(axes=(("initial.beta_deg", (-135.0, 135.0)), ("initial.speed", (0.1, 0.2, 0.3))),
                     vary=(("bearing.friction", Distribution("uniform", 0.05, 0.15)),), samples=20)
    rows = _rows(spec, lambda v: "forward rub", lambda v, i: 1e3 * (10 + i) * v["initial.speed"] / 0.1)
    figures.peak_force_figure(spec, cell_stats(spec, rows), tmp_path / "f.png")
    from matplotlib.collections import QuadMesh

    panels = [ax for ax in drawn[0].axes if ax.get_title().startswith("peak contact force")]
    meshes = [c for ax in panels for c in ax.collections if isinstance(c, QuadMesh)]
    assert len(meshes) == 3
    top = np.percentile([1e3 * (10 + i) * 3 for i in range(20)], 95) / 1e3      # p95 of the V = 0.3 cells [kN]
    assert all(m.get_clim() == pytest.approx((0.0, top)) for m in meshes)
    assert "one colour scale" in drawn[0]._suptitle.get_text()
    ax = panels[0]
    assert list(ax.get_yticks()) == [0.1, 0.2, 0.3] and list(ax.get_xticks()) == [-135.0, 135.0]


def test_one_run_per_cell_is_an_outcome_map(drawn, tmp_path):
    spec = StudySpec(axes=(("initial.beta_deg", tuple(float(b) for b in range(-180, 180, 15))),))
    rows = _rows(spec, lambda v: "free" if -90 <= v["initial.beta_deg"] <= -45 else "forward rub", lambda v, i: 4e4)
    figures.probability_figure(spec, cell_stats(spec, rows), tmp_path / "p.png")
    (ax,) = drawn[0].axes
    assert "outcome" in ax.get_title() and "1 sample per cell" in ax.get_title()
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["free", "forward rub"]
    colours = ax.collections[0].get_array().ravel()
    assert list(colours).count(0) == 4 and list(colours).count(1) == 20        # free at -90, -75, -60, -45


def test_sampled_probability_maps_name_the_events_never_seen(drawn, tmp_path):
    spec = StudySpec(axes=(("initial.beta_deg", (-135.0, 135.0)), ("initial.speed", (0.1, 0.2))),
                     vary=(("bearing.friction", Distribution("uniform", 0.05, 0.15)),), samples=5)
    rows = _rows(spec, lambda v: "forward rub", lambda v, i: 4e4)
    figures.probability_figure(spec, cell_stats(spec, rows), tmp_path / "p.png")
    title = drawn[0]._suptitle.get_text()
    assert "never seen (P = 0 in every cell): free, backward whirl, bouncing, diverged, stator contact" in title
    assert "5 samples per cell (mc), varied: mu" in title
