"""Analysis of recorded touchdown experiments (rosbag2): the summary of ``amb sim`` and the paper's figures.

A bag is read once, streaming, in memory that does not grow with its length: running peak and maximum,
contact episodes from the per-tick contact share, a ring buffer of the last ``sim.window`` seconds for
the end-window quantities, the phase lag of the synchronous vector per window of ``sim.window`` seconds,
and a trace for the figures of at most ``TRACE_POINTS`` buckets (the bucket doubles when full).

What is read: amb/contact (one message per tick: f_c, peak force over the tick, share of the tick in
contact), amb/state (true rotor and bearing positions, possibly every Nth tick) and amb/config (the
plant's parameters as JSON). Times come from the header stamps: tick k = ``interface.tick_of(stamp)``.

Relation to ``SimResult.summary()`` for the same run, recorded at every tick:
- peak_contact_force_N, steady_contact_force_N, outcome, phase_lag_deg, orbit_radius_m,
  sync_amplitude_m, max_displacement_m, ticks, sim_time_s: the same numbers (the same samples and
  the same formulas; differences are floating-point summation order only).
- contact_episodes: counted at tick resolution from the contact share (an episode starts at a tick with
  share > 0 after one with share 0 and ends at the next tick with share 0). The kernel detects contact
  at substep starts and interpolates onset and end between them, so two kernel episodes separated by
  less than a whole free tick are one episode here: the count is at most the kernel's (equal for the
  case study), and every kernel episode lies inside one of these, its onset at most one substep before.
  start_s is the start of the first tick in contact, end_s the end of the last one (None if ongoing).
- in_contact_at_end: the last tick is in contact for all of it, or contact began during it.
- friction_energy_J: null (the bag has the contact force, not the slip speed it did its work at).
- stator_contact, stator_contact_time_s: the first amb/state sample at c_m or beyond, its time interpolated
  from the sample before as results.stator_crossing does on the record (the same number when amb/state has
  every tick; between the samples kept otherwise).
- wall_time_s and realtime_factor: a bag holds logical time only, so both are NaN (null in JSON).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from . import interface as I
from .bag import BagError, BagReader, stamp_of
from .cli_options import config_path, default_config, warn
from .events import classify
from .frames import phase_lag_deg, synchronous_vector
from .jsonio import finite
from .params import BY_KEY, Config, ParameterError, parse_overrides
from .results import crossing_time, race_spinup, validity_flags

TRACE_POINTS = 20000  # bound on the figure trace (buckets)
MAX_EPISODES = 100000  # episodes kept in the list (all are counted)
TOPIC_KEYS = {"contact": I.CONTACT, "state": I.STATE, "config": I.CONFIG}

def parse_topics(items: Iterable[str] | Mapping[str, str] | None) -> dict[str, str]:
    """Topic names by key (contact, state, config), defaults from interface.py; ``KEY=NAME`` strings or a
    mapping override them. Unknown keys raise ParameterError."""
    topics = dict(TOPIC_KEYS)
    if items is None:
        return topics
    pairs = items.items() if isinstance(items, Mapping) else [s.partition("=")[::2] for s in items]
    for key, name in pairs:
        key = key.strip()
        if key not in TOPIC_KEYS or not name:
            raise ParameterError(f"--topics {key}={name}: allowed KEY=NAME with KEY one of {', '.join(TOPIC_KEYS)}")
        topics[key] = name.strip()
    return topics


class TouchdownStream:
    """The streaming state of one bag's analysis; feed ``contact()`` and ``state()`` in time order."""

    def __init__(self, cfg: Config, trace_points: int = TRACE_POINTS):
        self.cfg = cfg
        self.rate = float(cfg["sim.rate_hz"])
        self.dt = 1.0 / self.rate  # as the kernel: t_k = k * dt
        self.omega, self.phi = float(cfg["Omega"]), float(cfg["phi"])
        self.window = float(cfg["sim.window"])
        ring = int(math.ceil(self.window * self.rate)) + 4
        self.c_k = np.full(ring, -1, dtype=np.int64)
        self.c_f = np.zeros(ring)
        self.c_share = np.zeros(ring)
        self.s_k = np.full(ring, -1, dtype=np.int64)
        self.s_pos = np.zeros((ring, 4))
        self.n_contact = self.n_state = 0
        self.peak = -math.inf
        self.max_disp = -math.inf
        self.c_m = float(cfg["c_m"])
        self.stator_t = math.nan  # first time [s] the rotor reached c_m
        self.first_k: int | None = None
        self.last_k = -1
        # episodes
        self.in_ep, self.ep_start, self.ep_peak = False, 0, 0.0
        self.episodes: list[dict] = []
        self.episode_count = 0
        self.prev_share = 0.0
        self.last_share = 0.0
        # phase lag per window of W ticks
        self.win_ticks = max(1, int(round(self.window * self.rate)))
        self.win_index: int | None = None
        self.win_u = self.win_v = 0.0
        self.win_n = 0
        self.lag_over_time: list[tuple[float, float]] = []
        # trace: bucket i covers ticks first_k + i * stride ... + stride - 1
        self.trace_points = int(trace_points) - int(trace_points) % 2
        self.stride = 1
        self.tr_f = np.full(self.trace_points, np.nan)
        self.tr_txy = np.full((self.trace_points, 4), np.nan)   # t, x_r, y_r, race speed
        # rolling model: the race's last speed and first time at 90 % of the rolling speed
        self.rolling = cfg["bearing.model"] == "rolling"
        self.race_w = math.nan
        self.race_t90 = math.nan
        self._race_prev = (math.nan, math.nan)   # time [s] and race speed of the previous state sample

    # ------------------------------------------------------------------ feeding
    def _bucket(self, k: int) -> int:
        if self.first_k is None:
            self.first_k = k
        i = max(0, k - self.first_k) // self.stride
        while i >= self.trace_points:
            self._halve()
            i = max(0, k - self.first_k) // self.stride
        return i

    def _halve(self) -> None:
        h = self.trace_points // 2
        f = np.fmax(self.tr_f[0::2], self.tr_f[1::2])
        a, b = self.tr_txy[0::2], self.tr_txy[1::2]
        txy = np.where(np.isnan(a[:, :1]), b, a)
        self.tr_f[:h], self.tr_f[h:] = f, np.nan
        self.tr_txy[:h], self.tr_txy[h:] = txy, np.nan
        self.stride *= 2

    def contact(self, k: int, f_c: float, f_peak: float, share: float) -> None:
        j = self.n_contact % len(self.c_k)
        self.c_k[j], self.c_f[j], self.c_share[j] = k, f_c, share
        self.n_contact += 1
        if f_peak > self.peak:
            self.peak = f_peak
        if k > self.last_k:
            self.last_k = k
        if share > 0.0:
            if not self.in_ep:
                self.in_ep, self.ep_start, self.ep_peak = True, k, f_peak
            elif f_peak > self.ep_peak:
                self.ep_peak = f_peak
        elif self.in_ep:
            self._close_episode(k * self.dt)
        self.prev_share, self.last_share = self.last_share, share
        i = self._bucket(k)
        if not f_c <= self.tr_f[i]:  # nan (empty) or larger
            self.tr_f[i] = f_c

    def _close_episode(self, end_s: float | None) -> None:
        self.in_ep = False
        self.episode_count += 1
        if len(self.episodes) < MAX_EPISODES:
            self.episodes.append({"start_s": self.ep_start * self.dt, "end_s": end_s, "peak_force_N": self.ep_peak})

    def state(self, k: int, x_r: float, y_r: float, x_b: float, y_b: float, race: float = math.nan) -> None:
        """A state sample of tick k: positions [m] and the race speed [rad/s] (nan if the bag has none)."""
        if self.rolling and math.isnan(self.race_t90) and not math.isnan(race):
            self.race_t90 = race_spinup(self.cfg, np.array([k * self.dt]), np.array([race]), *self._race_prev)
        self.race_w = race
        self._race_prev = (k * self.dt, race)
        j = self.n_state % len(self.s_k)
        self.s_k[j] = k
        self.s_pos[j] = (x_r, y_r, x_b, y_b)
        self.n_state += 1
        r = math.hypot(x_r, y_r)
        if r > self.max_disp:
            self.max_disp = r
            if r >= self.c_m and self.stator_t != self.stator_t:  # the first sample at the stator (nan: none yet)
                self._stator(k, r)
        if k > self.last_k:
            self.last_k = k
        t = k * self.dt
        w = k // self.win_ticks
        if w != self.win_index:
            self._emit_window()
            self.win_index, self.win_u, self.win_v, self.win_n = w, 0.0, 0.0, 0
        c, s = math.cos(self.omega * t), math.sin(self.omega * t)
        self.win_u += c * x_r + s * y_r
        self.win_v += -s * x_r + c * y_r
        self.win_n += 1
        i = self._bucket(k)
        if math.isnan(self.tr_txy[i, 0]):
            self.tr_txy[i] = (t, x_r, y_r, race)

    def _stator(self, k: int, r: float) -> None:
        """The rotor reached c_m at the state sample of tick k (just stored): the crossing time from the one before."""
        t0 = r0 = math.nan
        if self.n_state >= 2:
            j = (self.n_state - 2) % len(self.s_k)
            t0, r0 = self.s_k[j] * self.dt, math.hypot(self.s_pos[j, 0], self.s_pos[j, 1])
        self.stator_t = crossing_time(t0, r0, k * self.dt, r, self.c_m)

    def _emit_window(self, final: bool = False) -> None:
        if self.win_index is None or self.win_n == 0:
            return
        end_k = (self.win_index + 1) * self.win_ticks
        if final and self.last_k + 1 < end_k:  # a partial last window: kept if it spans half a window
            if self.last_k + 1 - self.win_index * self.win_ticks < self.win_ticks / 2:
                return
            end_k = self.last_k + 1
        angle = math.atan2(self.win_v / self.win_n, self.win_u / self.win_n)
        self.lag_over_time.append((end_k * self.dt, phase_lag_deg(self.phi, angle, self.omega)))

    # ------------------------------------------------------------------ results
    def finish(self) -> None:
        self._emit_window(final=True)
        self.win_index = None
        if self.in_ep:
            self._close_episode(None)
            self.in_ep = True  # still in contact: the episode is ongoing

    def _ring(self, keys: np.ndarray, *cols: np.ndarray):
        """The ring's rows in the end window (t >= t_last - window + dt / 2, as SimResult.end_window)."""
        valid = keys >= 0
        order = np.argsort(keys[valid], kind="stable")
        k = keys[valid][order]
        t = k * self.dt
        m = t >= self.last_k * self.dt - self.window + 0.5 / self.rate
        return (t[m],) + tuple(c[valid][order][m] for c in cols)

    def race_trace(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t [s], race speed [rad/s], f_c [N]) per bucket whose first state sample carried a race speed;
        f_c as in ``trace`` (nan where the bucket has no contact message)."""
        n = 0 if self.first_k is None else (self.last_k - self.first_k) // self.stride + 1
        tw, f = self.tr_txy[:n], self.tr_f[:n]
        ok = ~np.isnan(tw[:, 0]) & ~np.isnan(tw[:, 3])
        return tw[ok, 0], tw[ok, 3], f[ok]

    def trace(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(t [s], x_r [m], y_r [m], f_c [N]) per bucket that has both a state sample and a contact force;
        f_c is the largest over the bucket, t, x_r, y_r the bucket's first state sample."""
        n = 0 if self.first_k is None else (self.last_k - self.first_k) // self.stride + 1
        txy, f = self.tr_txy[:n], self.tr_f[:n]
        ok = ~np.isnan(txy[:, 0]) & ~np.isnan(f)
        return txy[ok, 0], txy[ok, 1], txy[ok, 2], f[ok]

    def summary(self) -> dict:
        nan = math.nan
        tc, fc, share = self._ring(self.c_k, self.c_f, self.c_share)
        ts, pos = self._ring(self.s_k, self.s_pos)
        if len(ts):
            sv = synchronous_vector(ts, pos[:, 0], pos[:, 1], self.omega, self.phi)
            lag, amp = sv.phase_lag_deg, sv.amplitude
            radius = float(np.mean(np.hypot(pos[:, 0], pos[:, 1])))
            dt_state = float((ts[-1] - ts[0]) / (len(ts) - 1)) if len(ts) > 1 else self.dt
            outcome = classify(share, pos[:, 0] - pos[:, 2], pos[:, 1] - pos[:, 3], dt_state, self.omega)
        else:
            lag = amp = radius = nan
            outcome = classify(share, np.zeros(1), np.zeros(1), self.dt, self.omega) if len(share) else "free"
        last, prev = self.last_share, self.prev_share
        return {
            "peak_contact_force_N": float(self.peak) if self.n_contact else nan,
            "steady_contact_force_N": float(np.mean(fc)) if len(fc) else nan,
            "contact_episodes": self.episode_count,
            "in_contact_at_end": bool(last >= 1.0 or (last > 0.0 and prev == 0.0)),
            "outcome": outcome,
            "phase_lag_deg": lag,
            "orbit_radius_m": radius,
            "sync_amplitude_m": amp,
            "max_displacement_m": float(self.max_disp) if self.n_state else nan,
            "ticks": self.n_contact,
            "sim_time_s": self.n_contact / self.rate,
            "wall_time_s": nan,
            "realtime_factor": nan,
            "friction_energy_J": nan,     # a bag has the normal force but not the slip speed
            **({"race_speed_end_rad_s": self.race_w, "race_spinup_time_s": self.race_t90} if self.rolling else {}),
            **self.flags(),
        }

    def flags(self) -> dict:
        """``amb sim``'s flags from the run-wide peak force and displacement, with a warning line each;
        a bag records neither how the run ended nor a divergence time (``end``, ``diverged_at_s`` None)."""
        # no state or contact messages: no displacement or force to flag
        flags, warnings = validity_flags(self.cfg, self.peak if self.n_contact else 0.0,
                                         self.max_disp if self.n_state else 0.0, self.stator_t)
        return {"diverged_at_s": None, **flags, "warnings": warnings, "end": None,
                "controller_law": self.cfg["controller.law"]}


class BagAnalysis:
    """The analysis of one bag: ``summary()`` in the keys of ``SimResult.summary()``, ``episodes``
    (start_s, end_s or None if ongoing, peak_force_N), ``phase_lag_over_time`` [(t_s, lag_deg)] per window
    of sim.window seconds (t_s = the window's end), ``counts`` (messages per bag topic, from the bag's
    metadata), ``read`` (messages analysed per key), ``non_finite`` (messages skipped per key because a
    value is NaN or infinite), ``warnings`` (one line each: a bag that was not closed, skipped samples;
    the summary's ``warnings`` add the flags' lines), the run's ``cfg`` and where it came from."""

    def __init__(self, path: Path, cfg: Config, config_source: str, topics: dict[str, str],
                 counts: dict[str, int], stream: TouchdownStream, read: dict[str, int],
                 non_finite: dict[str, int], warnings: list[str]):
        self.path = path
        self.non_finite = non_finite
        self.warnings = warnings
        self.name = path.stem if path.is_file() else path.name
        self.cfg = cfg
        self.config_source = config_source
        self.topics = topics
        self.counts = counts
        self.read = read
        self.stream = stream
        self._summary = stream.summary()
        self._summary["warnings"] = warnings + self._summary["warnings"]

    def summary(self) -> dict:
        return {**self._summary, "warnings": list(self._summary["warnings"])}

    @property
    def episodes(self) -> list[dict]:
        return list(self.stream.episodes)

    @property
    def phase_lag_over_time(self) -> list[tuple[float, float]]:
        return list(self.stream.lag_over_time)

    def trace(self):
        return self.stream.trace()

    def race_trace(self):
        return self.stream.race_trace()

    def as_dict(self) -> dict:
        return {
            "bag": str(self.path),
            "summary": finite(self.summary()),
            "episodes": self.episodes,
            "phase_lag_over_time": [{"t_s": t, "lag_deg": lag} for t, lag in self.phase_lag_over_time],
            "counts": self.counts,
            "non_finite_samples": self.non_finite,
            "topics": self.topics,
            "config_source": self.config_source,
            "trace_stride_ticks": self.stream.stride,
        }

    def plot(self, path: str | Path | None = None, title: str = ""):
        """Figure 2/3 panels from the trace; saved to ``path`` (PNG) if given, else returned."""
        from .plots import save, touchdown_figure

        c = self.cfg
        t, x, y, f = self.trace()
        fig = touchdown_figure(t, x, y, f, omega=c["Omega"], phi=c["phi"], eccentricity=c["e"], c_r=c["c_r"],
                               c_m=c["c_m"], window=c["sim.window"], title=title or self.name,
                               stator_time=self._summary["stator_contact_time_s"])
        if path is None:
            return fig
        save(fig, path)
        return None


def _bag_config(bag: BagReader, topic: str | None) -> Config | None:
    if topic is None:
        return None
    for m in bag.messages([topic]):
        try:
            values = json.loads(m.msg.data)
            if not isinstance(values, dict):
                raise ValueError("not a JSON object")
            return Config({k: v for k, v in values.items() if k in BY_KEY})
        except (ValueError, ParameterError) as exc:
            raise BagError(f"bag {str(bag.path)!r}: {topic} is not a valid configuration: "
                           f"{' '.join(str(exc).split())}") from None
    return None


def analyze_bag(path: str | Path, cfg: Config | None = None, topics: Mapping[str, str] | Iterable[str] | None = None,
                progress: bool = False, overrides: Iterable[str] = (), trace_points: int = TRACE_POINTS) -> BagAnalysis:
    """Analyse one bag, streaming.

    The run's parameters come from the bag's amb/config; a bag without it (a foreign recording) uses
    ``cfg`` (default config/case_study.yaml). ``overrides`` (``key=value``, as --set) apply on top of
    either, e.g. ``sim.window=0.05`` for another end window. ``topics`` maps contact/state/config to the
    bag's topic names (KEY=NAME strings or a mapping); a name matches exactly, with or without the leading
    "/", or as the only topic ending in "/NAME" (a namespaced recording). Messages with a NaN or
    infinite value (contact force or share, a state position) are skipped and counted, with a warning.
    A bag without metadata.yaml is read as far as it is recoverable, with a warning.
    """
    from tqdm import tqdm

    path = Path(path)
    names = parse_topics(topics)
    overrides = list(overrides)
    with BagReader(path) as bag:
        found = {key: bag.find(name) for key, name in names.items()}
        for key in ("contact", "state"):
            if found[key] is None:
                raise BagError(f"bag {str(path)!r} has no {names[key]} topic (topics: "
                               f"{', '.join(sorted(bag.topics)) or 'none'}); name it with --topics {key}=NAME")
        contact_topic, state_topic = str(found["contact"]), str(found["state"])
        want = {contact_topic: "geometry_msgs/msg/Vector3Stamped", state_topic: "sensor_msgs/msg/JointState"}
        for topic, msgtype in want.items():
            if bag.topics[topic].msgtype != msgtype:
                raise BagError(f"bag {str(path)!r}: {topic} is {bag.topics[topic].msgtype}, expected {msgtype}")
        bag_cfg = _bag_config(bag, found["config"])
        source = "bag" if bag_cfg is not None else "argument" if cfg is not None else "default"
        run_cfg: Config = (bag_cfg if bag_cfg is not None else cfg if cfg is not None
                           else Config.load(default_config()))
        if overrides:
            run_cfg = run_cfg.with_values(parse_overrides(overrides))
        rate = run_cfg["sim.rate_hz"]
        stream = TouchdownStream(run_cfg, trace_points)
        total = bag.topics[contact_topic].msgcount + bag.topics[state_topic].msgcount
        bar = tqdm(total=total, unit="msg", desc=path.name, disable=not progress, leave=False, mininterval=0.5)
        idx = None
        n = 0
        skipped = {"contact": 0, "state": 0}
        isfinite = math.isfinite
        try:
            for topic, _, msg in bag.messages([contact_topic, state_topic]):
                k = I.tick_of(stamp_of(msg), rate)
                if topic == contact_topic:
                    v = msg.vector
                    if isfinite(v.x) and isfinite(v.y) and isfinite(v.z):
                        stream.contact(k, v.x, v.y, v.z)
                    else:
                        skipped["contact"] += 1
                else:
                    if idx is None:
                        idx = _joint_index(msg.name, path, topic)
                    p = msg.position
                    x_r, y_r, x_b, y_b = p[idx[0]], p[idx[1]], p[idx[2]], p[idx[3]]
                    race = math.nan if idx[4] is None else msg.velocity[idx[4]]
                    if isfinite(x_r) and isfinite(y_r) and isfinite(x_b) and isfinite(y_b):
                        stream.state(k, x_r, y_r, x_b, y_b, race)
                    else:
                        skipped["state"] += 1
                n += 1
                if n & 4095 == 0:
                    bar.update(4096)
        finally:
            bar.update(n - bar.n)
            bar.close()
        stream.finish()
        for key, topic, got in (("contact", contact_topic, stream.n_contact), ("state", state_topic, stream.n_state)):
            if got == 0:
                bad = f" with finite values ({skipped[key]} non-finite)" if skipped[key] else ""
                raise BagError(f"bag {str(path)!r} has no messages on {topic}{bad}")
        counts = {t: info.msgcount for t, info in bag.topics.items()}
        warnings = [bag.warning] if bag.warning else []
    if skipped["contact"] or skipped["state"]:
        warnings.append(f"bag {str(path)!r}: skipped {skipped['contact'] + skipped['state']} messages with NaN or "
                        f"infinite values ({skipped['contact']} on {contact_topic}, {skipped['state']} on "
                        f"{state_topic}); analysed the finite ones")
    read = {"contact": stream.n_contact, "state": stream.n_state}
    return BagAnalysis(path, run_cfg, source, {k: v for k, v in found.items() if v}, counts, stream, read, skipped,
                       warnings)


def _joint_index(names, path: Path, topic: str) -> tuple[int, int, int, int, int | None]:
    """Indices of the body joints (interface.BODY_JOINTS) and of race_spin (None: a bag without it)."""
    names = list(names)
    try:
        body = tuple(names.index(j) for j in I.BODY_JOINTS)
    except ValueError:
        raise BagError(f"bag {str(path)!r}: {topic} joints {names} lack one of {list(I.BODY_JOINTS)}") from None
    race = names.index("race_spin") if "race_spin" in names else None
    return (*body, race)


# ------------------------------------------------------------------------------------------------ many bags

def _fmt(v: Any) -> str:
    """3e8 for 3e+08, 2e-4 for 2e-04, 135 for 135.0."""
    if not isinstance(v, float):
        return str(v)
    mant, e, exp = f"{v:.4g}".partition("e")
    return mant + (f"e{int(exp)}" if e else "")


def bag_labels(analyses: list[BagAnalysis]) -> list[str]:
    """Legend labels: the parameters that differ between the bags ("k_b = 3e+08"), else the bag names."""
    if len(analyses) > 1:
        keys = [k for k in BY_KEY if len({_fmt(a.cfg[k]) for a in analyses}) > 1 and not k.startswith("sim.")]
        if keys:
            labels = []
            for a in analyses:
                parts = [f"{BY_KEY[k].symbol or k} = {_fmt(a.cfg[k])}" for k in keys[:3]]
                labels.append(", ".join(parts))
            if len(set(labels)) == len(labels):
                return labels
    return [a.name for a in analyses]


def _unique_names(analyses: list[BagAnalysis]) -> list[str]:
    seen: dict[str, int] = {}
    out = []
    for a in analyses:
        n = seen.get(a.name, 0)
        seen[a.name] = n + 1
        out.append(a.name if n == 0 else f"{a.name}_{n + 1}")
    return out


MIN_SLIP = 1e-3   # m/s: a rolling bag's race slips slower than this at the end: no flash profile


def analyze(paths: Iterable[str | Path], out_dir: str | Path, cfg: Config | None = None,
            topics: Mapping[str, str] | Iterable[str] | None = None, progress: bool = False,
            overrides: Iterable[str] = ()) -> dict:
    """Analyse bags into ``out_dir``: per bag ``<name>.png`` (figure 2/3 panels) and ``<name>.json``,
    ``fig4_contact_force.png`` (overlay), ``fig5_flash.png`` (flash temperature at each non-zero steady
    contact force), ``fig_race.png`` (rolling-model bags: race speed against the rolling speed, and the
    contact force), ``summary.json`` (all bags) and ``report.md``. Returns what summary.json holds."""
    from .plots import contact_overlay_figure, flash_figure, race_figure, save
    from .results import rolling_speed
    from .thermal import flash_temperature

    paths = [Path(p) for p in paths]
    if not paths:
        raise ParameterError("no bag given")
    analyses = [analyze_bag(p, cfg, topics, progress, overrides) for p in paths]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = _unique_names(analyses)
    labels = bag_labels(analyses)
    bags: dict[str, dict] = {}
    for a, name, label in zip(analyses, names, labels):
        a.plot(out / f"{name}.png", title=f"{name}: {label}" if label != a.name else name)
        d = {**a.as_dict(), "label": label, "figure": f"{name}.png"}
        (out / f"{name}.json").write_text(json.dumps(finite(d), indent=1))
        bags[name] = d
    series = []
    for a, label in zip(analyses, labels):
        t, _, _, f = a.trace()
        series.append((label, t, f))
    save(contact_overlay_figure(series, "Contact force (figure 4 style)"), out / "fig4_contact_force.png")
    figures = {"fig4": "fig4_contact_force.png"}
    races = [(label, *a.race_trace()) for a, label in zip(analyses, labels) if a.cfg["bearing.model"] == "rolling"]
    if races:
        rolling = rolling_speed(next(a.cfg for a in analyses if a.cfg["bearing.model"] == "rolling"))
        save(race_figure(races, rolling), out / "fig_race.png")
        figures["race"] = "fig_race.png"
    profiles, flash, which = [], {}, []
    for a, name in zip(analyses, names):
        s = a.summary()
        f_ss = s["steady_contact_force_N"]
        if isinstance(f_ss, float) and math.isfinite(f_ss) and f_ss > 0:
            omega_c = None          # the bush: flash.omega_c, else Omega
            if a.cfg["bearing.model"] == "rolling":     # the race's slip at the end, not Omega R_r
                race = s.get("race_speed_end_rad_s")
                slip = abs(a.cfg["Omega"] * a.cfg["R_r"] - (race if race is not None else 0.0) * a.cfg["R_b"])
                if not slip > MIN_SLIP:
                    flash[name] = {"f_c_N": f_ss, "max_rise_K": 0.0, "slip_speed_m_s": slip}   # rolling: no flash
                    continue
                omega_c = slip / a.cfg["R_r"]
            res = flash_temperature(a.cfg, f_c=f_ss, omega_c=omega_c)
            profiles.append((res.f_c, res.s_over_a, res.temperature_rise_K))
            which.append(name)
            flash[name] = {"f_c_N": res.f_c, "max_rise_K": res.max_rise_K, "max_at_s_over_a": res.max_at_s_over_a}
    if profiles:
        save(flash_figure(profiles, labels=which), out / "fig5_flash.png")
        figures["fig5"] = "fig5_flash.png"
    combined = {"bags": bags, "figures": figures, "flash": flash, "report": "report.md"}
    (out / "summary.json").write_text(json.dumps(finite(combined), indent=1))
    (out / "report.md").write_text(report_markdown(analyses, names, labels, figures, flash))
    return finite(combined)


REPORT_COLUMNS = (("outcome", "outcome", None), ("peak [kN]", "peak_contact_force_N", 1e-3),
                  ("steady [kN]", "steady_contact_force_N", 1e-3), ("episodes", "contact_episodes", None),
                  ("in contact at end", "in_contact_at_end", None), ("lag [deg]", "phase_lag_deg", 1.0),
                  ("orbit radius [mm]", "orbit_radius_m", 1e3), ("sync amplitude [mm]", "sync_amplitude_m", 1e3),
                  ("max displacement [mm]", "max_displacement_m", 1e3),
                  ("stator contact at [s]", "stator_contact_time_s", 1.0), ("ticks", "ticks", None),
                  ("time [s]", "sim_time_s", 1.0))


def report_markdown(analyses, names, labels, figures, flash) -> str:
    lines = ["# Touchdown bags", "", "| bag | label | " + " | ".join(c for c, _, _ in REPORT_COLUMNS) + " |",
             "|---|---|" + "---|" * len(REPORT_COLUMNS)]
    for a, name, label in zip(analyses, names, labels):
        s = a.summary()
        cells = []
        for _, key, scale in REPORT_COLUMNS:
            v = s[key]
            cells.append("never" if v is None and key == "stator_contact_time_s"
                         else "n/a" if v is None or isinstance(v, float) and not math.isfinite(v)
                         else f"{v * scale:.4g}" if scale is not None else str(v))
        lines.append(f"| [{name}]({name}.json) | {label} | " + " | ".join(cells) + " |")
    lines += ["", "wall time is not recorded in a bag (logical time only): see each bag's JSON for its episodes "
              "and the phase lag over time.", ""]
    for name in names:
        lines += [f"## {name}", "", f"![{name}]({name}.png)", ""]
    lines += ["## Contact force, all bags (figure 4 style)", "", f"![contact force]({figures['fig4']})", ""]
    lines += ["## Flash temperature at the steady contact forces (figure 5 style)", ""]
    if "fig5" in figures:
        lines += [f"![flash temperature]({figures['fig5']})", ""]
        lines += [f"- {n}: f_c = {v['f_c_N'] / 1e3:.4g} kN, max rise {v['max_rise_K']:.4g} K at s/a = "
                  f"{v['max_at_s_over_a']:.3g}" for n, v in flash.items()]
    else:
        lines += ["No bag ends in steady contact (steady contact force 0): no profile."]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------------------ command line

def cmd_analyze(args) -> int:
    try:
        fallback = Config.load(config_path(args))
        result = analyze(args.bags, args.out, cfg=fallback, topics=args.topics or None,
                         progress=sys.stderr.isatty() and not args.json, overrides=args.set or ())
    except (BagError, ParameterError) as exc:
        print(f"amb: error: {exc}", file=sys.stderr)
        return 2
    for d in result["bags"].values():
        for line in d["summary"]["warnings"]:
            warn(line)
    if args.json:
        print(json.dumps(result))
        return 0
    rows = [(name, d["summary"]) for name, d in result["bags"].items()]
    head = ("bag", "outcome", "peak kN", "steady kN", "episodes", "lag deg", "radius mm", "stator ms", "ticks")
    table = [head] + [(n, s["outcome"], _num(s["peak_contact_force_N"], 1e-3), _num(s["steady_contact_force_N"], 1e-3),
                       str(s["contact_episodes"]), _num(s["phase_lag_deg"]), _num(s["orbit_radius_m"], 1e3),
                       _num(s["stator_contact_time_s"], 1e3) if s["stator_contact"] else "never",
                       str(s["ticks"])) for n, s in rows]
    widths = [max(len(r[i]) for r in table) for i in range(len(head))]
    for r in table:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
    print(f"wrote {Path(args.out) / 'report.md'} and {len(result['figures']) + len(rows)} figures")
    return 0


def _num(v, scale: float = 1.0) -> str:
    return "n/a" if v is None else f"{v * scale:.4g}"


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``amb analyze BAG [BAG ...] [--out DIR] [--json] [--topics KEY=NAME ...] [--config F]
    [--set k=v ...]`` on an argparse subparsers object; returns the subparser (func = cmd_analyze)."""
    p = subparsers.add_parser("analyze", help="analyse recorded bags: summaries, figures 2-5, report.md",
                              description="Analyse rosbag2 recordings of touchdown experiments (streaming).")
    p.add_argument("bags", nargs="+", type=Path, metavar="BAG", help="rosbag2 bag directory (or .mcap/.db3 file)")
    p.add_argument("--out", type=Path, default=Path("out/analysis"), help="output directory (default out/analysis)")
    p.add_argument("--json", action="store_true", help="print the combined JSON instead of a table")
    p.add_argument("--topics", nargs="+", action="extend", metavar="KEY=NAME",
                   help=f"topic names for {', '.join(TOPIC_KEYS)} (defaults {', '.join(TOPIC_KEYS.values())}); "
                        "repeatable")
    p.add_argument("--config", type=Path,
                   help="parameters for bags without amb/config (default config/case_study.yaml)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a parameter (also over a bag's amb/config, e.g. sim.window); repeatable")
    p.set_defaults(func=cmd_analyze)
    return p
