"""Figures in the paper's style, drawn from plain arrays (so simulations and recorded bags share them)."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .frames import synchronous_vector, to_rotating  # noqa: E402

MM = 1e3


def touchdown_figure(t, x, y, f_c, *, omega: float, phi: float, eccentricity: float, c_r: float, c_m: float,
                     window: float, title: str = ""):
    """Figures 2/3: (a) fixed-frame orbit with the c_r and c_m circles, (b) rotating-frame orbit (eq 9)
    with the unbalance vector and the steady synchronous response vector, (c) contact force vs time."""
    t, x, y, f_c = map(np.asarray, (t, x, y, f_c))
    fig, (ax_a, ax_b, ax_c) = plt.subplots(1, 3, figsize=(15, 4.8), gridspec_kw={"width_ratios": [1, 1, 1.6]})
    circle = np.linspace(0, 2 * math.pi, 361)
    for ax in (ax_a, ax_b):
        for radius, style, label in ((c_r, "k--", "c_r"), (c_m, "r:", "c_m")):
            ax.plot(radius * MM * np.cos(circle), radius * MM * np.sin(circle), style, lw=1, label=label)
        ax.set_aspect("equal")
        ax.set_xlim(-c_m * MM * 1.1, c_m * MM * 1.1)
        ax.set_ylim(-c_m * MM * 1.1, c_m * MM * 1.1)
    ax_a.plot(x * MM, y * MM, lw=0.6)
    ax_a.set(xlabel="x_r [mm]", ylabel="y_r [mm]", title="(a) fixed frame")
    u, v = to_rotating(t, x, y, omega)
    ax_b.plot(u * MM, v * MM, lw=0.6, color="C1")
    end = t >= t[-1] - window
    sv = synchronous_vector(t[end], x[end], y[end], omega, phi)
    ax_b.annotate("", xy=(eccentricity * MM * math.cos(phi), eccentricity * MM * math.sin(phi)), xytext=(0, 0),
                  arrowprops=dict(arrowstyle="->", color="k", lw=2))
    ax_b.annotate("", xy=(sv.u * MM, sv.v * MM), xytext=(0, 0), arrowprops=dict(arrowstyle="->", color="C3", lw=2))
    ax_b.plot([], [], "k-", lw=2, label="unbalance")
    ax_b.plot([], [], "-", color="C3", lw=2, label=f"response, lag {sv.phase_lag_deg:.0f} deg")
    ax_b.set(xlabel="u_r [mm]", ylabel="v_r [mm]", title="(b) rotating frame")
    ax_b.legend(loc="lower left", fontsize=7)
    ax_c.plot(t, f_c / 1e3, lw=0.7)
    ax_c.set(xlabel="t [s]", ylabel="contact force f_c [kN]", title="(c) contact force")
    ax_c.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def flash_figure(profiles, title: str = "Surface temperature rise around the contact zone", labels=None):
    """Figure 5: temperature rise [K] over s/a for several (f_c [N], s_over_a, rise [K]) profiles; legend
    entries "f_c = ... kN", after ``labels`` (e.g. the bag each force comes from) when given."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i, (f_c, s_over_a, rise) in enumerate(profiles):
        prefix = f"{labels[i]}: " if labels else ""
        ax.plot(s_over_a, rise, label=f"{prefix}f_c = {f_c / 1e3:.4g} kN")
    ax.set(xlabel="s/a", ylabel="temperature rise [K]", title=title, xlim=(-1, 1))
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return fig


def save(fig, path) -> None:
    fig.savefig(path, dpi=110)
    plt.close(fig)


def contact_overlay_figure(series, title: str = "Contact force"):
    """Figure 4 style: contact force [kN] against time for several runs, ``series`` of (label, t [s], f_c [N])."""
    fig, ax = plt.subplots(figsize=(10, 4.5))
    for label, t, f_c in series:
        ax.plot(np.asarray(t), np.asarray(f_c) / 1e3, lw=0.7, label=label)
    ax.set(xlabel="t [s]", ylabel="contact force f_c [kN]", title=title)
    ax.grid(alpha=0.3)
    if series:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
