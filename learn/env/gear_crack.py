"""``gearcm/GearCrack-v0``: keep, inspect or replace a pinion whose root crack you only hear.

A hidden root crack on a pinion tooth grows over operating intervals by the
stochastic Paris law of :mod:`learn.env.growth`.  Every step is one interval
of ``interval_hours`` at an operating point (rpm, torque) of the grid
``rpms`` × ``torques``; at the end of an interval the operating point tries,
with probability ``drift``, a move of one grid step in speed or in torque
(:func:`drift_matrix`), else it stays.  The agent sees the
features of a vibration record taken at the current crack and at the
operating point of the coming interval (:mod:`learn.env.surface`: simulated
through the record simulator and the feature stage in ``mode="exact"``,
sampled from a cached response surface in ``mode="fast"``).

Actions (``Discrete(3)``):

- 0 keep running: the interval is run (reward ``revenue``) and the crack grows
  by N = rpm · 60 · ``interval_hours`` load cycles at the interval's torque;
  a crack reaching ``critical_level_pct`` breaks the tooth: reward
  ``-failure_cost`` on top, and the episode terminates (the gearbox is
  wrecked); :meth:`GearCrackEnv.step` then raises until :meth:`reset`;
- 1 inspect: the interval is lost (no revenue, no growth), reward
  ``-inspect_cost``; the observation's ``revealed_level_pct`` is the crack
  level plus a Gaussian error of ``inspect_sd_pct`` (clipped at 0);
- 2 replace: the interval is lost, reward ``-replace_cost``; a new gear with
  a new initial flaw and Paris coefficient is fitted.

Maintenance windows (``window_every`` > 0): intervals t = 0, W, 2W, … since
the reset are planned stops; an inspection or replacement in any other
interval costs ``off_window_factor`` times its cost.

Episodes end by termination (breakage) or by the ``TimeLimit`` of the
registration (``max_episode_steps``, 200 intervals: a few gear lives); the
environment itself never truncates.

Observation (``Box`` float32, finite bounds): the record features (names in
:attr:`GearCrackEnv.observation_names`, clipped to
:data:`learn.env.surface.FEATURE_BOUNDS`), then ``rpm`` [rpm] (bounds 0 … 1e4),
``torque_nm`` [N m] (0 … 1e3) of the coming interval, ``age`` (intervals run
since the last replacement, clipped at :data:`AGE_CAP`), ``revealed_level_pct``
(result of the last inspection since the last replacement [%], -1 if none),
``since_inspection`` (intervals run since that inspection, -1 if none) and
``to_window`` (intervals until the next window, 0 in a window or without
windows).

``reset(seed=..., options=...)`` options (all optional): ``crack_level_pct``
(initial crack level of the first gear [%], in (0, critical)),
``paris_c`` (its Paris coefficient C, > 0), ``rpm`` and ``torque_nm`` (the
first operating point, a grid point).  Other keys raise.

``info`` holds the hidden state (``crack_level_pct``, ``paris_c``, ``op_index``,
``t``) for analysis, rendering and the oracle; a policy that reads it is
cheating.  Presets of the constructor values: :mod:`learn.env.presets`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from synth.exceptions import InputError
from synth.params import check_range

from .growth import ParisGrowth, cycles_per_interval
from .presets import preset_values
from .surface import (
    RecordSettings,
    RecordSimulator,
    ResponseSurface,
    SurfaceGrid,
    default_simulator,
    feature_bounds,
    level_steps,
    load_surface,
    simulate_features,
)

KEEP, INSPECT, REPLACE = 0, 1, 2
ACTION_NAMES = ("keep", "inspect", "replace")
MODES = ("fast", "exact")
MAX_RPM, MAX_TORQUE = 1e4, 1e3  # operating-point ranges [rpm], [N m]
AGE_CAP = 10000  # bound of the age observations [intervals]
MIN_REVOLUTIONS = 3.0  # per record: two whole revolutions between pulses whatever the phase
STATE_NAMES = ("rpm", "torque_nm", "age", "revealed_level_pct", "since_inspection",
               "to_window")
RESET_OPTIONS = ("crack_level_pct", "paris_c", "rpm", "torque_nm")
_SURFACES: dict[tuple[str, str], ResponseSurface] = {}  # in-process memo of loaded surfaces


def _axis(name: str, values, low: float, high: float) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise InputError(f"GearCrackEnv.{name} = {values!r} must be a sequence of "
                         "numbers") from None
    if not vals:
        raise InputError(f"GearCrackEnv.{name} is empty; give at least one value")
    for i, v in enumerate(vals):
        check_range("GearCrackEnv", f"{name}[{i}]", v, low, high, low_open=True)
    if any(b <= a for a, b in zip(vals, vals[1:], strict=False)):
        raise InputError(f"GearCrackEnv.{name} = {values!r} must be strictly increasing")
    return vals


def drift_matrix(n_rpm: int, n_torque: int, drift: float) -> np.ndarray:
    """Transition matrix P[o, o'] of the operating point (index o = i_rpm · n_torque + i_torque).

    With probability ``drift`` the point tries a move one grid step up or down
    in speed or in torque (direction uniform among the axes with more than one
    value); a move off the grid stays.  P is symmetric, so the uniform start
    stays the stationary law.  A single point stays.
    """
    n = n_rpm * n_torque
    p = np.zeros((n, n))
    dirs = [d for d, ok in (((-1, 0), n_rpm > 1), ((1, 0), n_rpm > 1), ((0, -1), n_torque > 1),
                            ((0, 1), n_torque > 1)) if ok]
    for i in range(n_rpm):
        for j in range(n_torque):
            o = i * n_torque + j
            p[o, o] = 1.0
            for a, b in dirs:
                if 0 <= i + a < n_rpm and 0 <= j + b < n_torque:
                    step = drift / len(dirs)
                    p[o, (i + a) * n_torque + (j + b)] += step
                    p[o, o] -= step
    return p


def _checked_settings(v: dict) -> dict:
    """The environment's settings (a preset's values overridden by the given ones),
    each checked against its allowed range: InputError naming the one that is not."""
    check_range("GearCrackEnv", "interval_hours", v["interval_hours"], 0.0, 1000.0,
                low_open=True)
    if not isinstance(v["growth"], ParisGrowth):
        raise InputError(f"GearCrackEnv.growth must be a ParisGrowth, got {v['growth']!r}")
    check_range("GearCrackEnv", "critical_level_pct", v["critical_level_pct"],
                v["growth"].initial_level_pct[1], 50.0, low_open=True)
    for name in ("revenue", "inspect_cost", "replace_cost", "failure_cost"):
        check_range("GearCrackEnv", name, v[name], 0.0, 1e9)
    check_range("GearCrackEnv", "drift", v["drift"], 0.0, 1.0)
    check_range("GearCrackEnv", "inspect_sd_pct", v["inspect_sd_pct"], 0.0, 50.0)
    w = v["window_every"]
    if isinstance(w, bool) or int(w) != w or not 0 <= w <= 100000:
        raise InputError(f"GearCrackEnv.window_every = {w!r} must be a whole number in "
                         "[0, 100000]")
    check_range("GearCrackEnv", "off_window_factor", v["off_window_factor"], 1.0, 1e6)
    if not isinstance(v["record"], RecordSettings):
        raise InputError(f"GearCrackEnv.record must be a RecordSettings, got {v['record']!r}")
    return v


class GearCrackEnv(gym.Env):
    """Maintenance decisions for a pinion with a growing root crack (see the module doc).

    Every keyword left at None takes the ``preset``'s value
    (:mod:`learn.env.presets`).

    Parameters
    ----------
    mode : ``"fast"`` (response surface, cached) or ``"exact"`` (simulate every record)
    render_mode : None, ``"ansi"`` (one text line of the state) or ``"rgb_array"``
    preset : name of a preset in :data:`learn.env.presets.PRESETS`
    interval_hours : length of one interval [h], in (0, 1000]
    critical_level_pct : crack level that breaks the tooth [%], above the
        initial flaws and at most 50 (the simulator's range)
    rpms, torques : grid of operating points [rpm], [N m]
    drift : probability of a move of the operating point per interval, [0, 1]
        (:func:`drift_matrix`)
    growth : crack growth law and its scatter
    record : how records are simulated and which features are observed
    revenue : reward of a running interval [-], >= 0
    inspect_cost, replace_cost, failure_cost : costs [-] (same unit), >= 0
    inspect_sd_pct : standard deviation of an inspection's error [%], in [0, 50]
    window_every : maintenance window every this many intervals (0: no windows)
    off_window_factor : cost factor of inspecting / replacing outside a window, >= 1
    surface_levels : crack-level grid of the fast-mode surface [%] (must span
        0 … ``critical_level_pct``; default every 2 %)
    surface_repeats : records per surface node
    cache_dir : surface cache folder (default :func:`learn.env.surface.default_cache_dir`)
    surface : a prebuilt :class:`ResponseSurface` to use instead (its grid must
        hold the operating points and use ``record``)
    simulator : record simulator of the exact mode and of surface builds
        (default :func:`learn.env.surface.default_simulator`)
    surface_progress : ``progress(done, total)`` over the surface's nodes while a
        fast-mode surface that is not cached is built (minutes; the env prints nothing)
    """

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}

    def __init__(self, mode: str = "fast", render_mode: str | None = None, *,
                 preset: str = "default", interval_hours: float | None = None,
                 critical_level_pct: float | None = None, rpms=None, torques=None,
                 drift: float | None = None, growth: ParisGrowth | None = None,
                 record: RecordSettings | None = None, revenue: float | None = None,
                 inspect_cost: float | None = None, replace_cost: float | None = None,
                 failure_cost: float | None = None, inspect_sd_pct: float | None = None,
                 window_every: int | None = None, off_window_factor: float | None = None,
                 surface_levels=None, surface_repeats: int | None = None, cache_dir=None,
                 surface: ResponseSurface | None = None,
                 simulator: RecordSimulator | None = None,
                 surface_progress: Callable[[int, int], None] | None = None):
        if mode not in MODES:
            raise InputError(f"GearCrackEnv.mode = {mode!r}; allowed: {MODES}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InputError(f"GearCrackEnv.render_mode = {render_mode!r}; allowed: None, "
                             f"{self.metadata['render_modes']}")
        given = {k: v for k, v in dict(
            interval_hours=interval_hours, critical_level_pct=critical_level_pct, rpms=rpms,
            torques=torques, drift=drift, growth=growth, record=record, revenue=revenue,
            inspect_cost=inspect_cost, replace_cost=replace_cost, failure_cost=failure_cost,
            inspect_sd_pct=inspect_sd_pct, window_every=window_every,
            off_window_factor=off_window_factor).items() if v is not None}
        v = _checked_settings({**preset_values(preset), **given})
        self.preset = preset
        self.growth = v["growth"]
        self.record = v["record"]
        self.mode = mode
        self.render_mode = render_mode
        self.interval_hours = float(v["interval_hours"])
        self.critical_level_pct = float(v["critical_level_pct"])
        self.rpms = _axis("rpms", v["rpms"], 100.0, MAX_RPM)
        self.torques = _axis("torques", v["torques"], 0.0, MAX_TORQUE)
        self.drift = float(v["drift"])
        self.revenue = float(v["revenue"])
        self.inspect_cost = float(v["inspect_cost"])
        self.replace_cost = float(v["replace_cost"])
        self.failure_cost = float(v["failure_cost"])
        self.inspect_sd_pct = float(v["inspect_sd_pct"])
        self.window_every = int(v["window_every"])
        self.off_window_factor = float(v["off_window_factor"])
        self.simulator = simulator
        revs = self.record.duration_s * self.rpms[0] / 60.0
        if revs < MIN_REVOLUTIONS:
            raise InputError(f"GearCrackEnv.record.duration_s = {self.record.duration_s:g} s holds "
                             f"{revs:.2f} revolutions at {self.rpms[0]:g} rpm; the gear metrics "
                             f"(time-synchronous average) need >= {MIN_REVOLUTIONS:g}")
        self.operating_points = tuple((n, t) for n in self.rpms for t in self.torques)
        self.op_transition = drift_matrix(len(self.rpms), len(self.torques), self.drift)
        self._op_cdf = np.cumsum(self.op_transition, axis=1).tolist()
        self._cycles = [float(cycles_per_interval(n, self.interval_hours))
                        for n, _ in self.operating_points]

        self.surface = None
        if mode == "fast":
            levels = level_steps(top_pct=50.0) if surface_levels is None else surface_levels
            self.surface = surface if surface is not None else self._load_surface(
                levels, surface_repeats, cache_dir, surface_progress)
            self._check_surface(self.surface)
            self._samplers = [self.surface.node_sampler(n, t) for n, t in self.operating_points]

        self._build_spaces()
        self.action_space = spaces.Discrete(3)
        self._history: list[dict] = []
        self._level = math.nan
        self._done = False

    # -- set-up ---------------------------------------------------------------------
    def _build_spaces(self) -> None:
        """The observation space: the record's features, then the state variables."""
        self.feature_names = list(self.record.features)
        self.observation_names = self.feature_names + list(STATE_NAMES)
        f_lo, f_hi = feature_bounds(self.feature_names)
        # Operating-point bounds: the allowed ranges, not the grid's (a one-point grid
        # would give an empty interval).
        self._low = np.concatenate([f_lo, [0.0, 0.0, 0.0, -1.0, -1.0, 0.0]]).astype(np.float32)
        self._high = np.concatenate([f_hi, [MAX_RPM, MAX_TORQUE, AGE_CAP, 100.0, AGE_CAP,
                                            max(self.window_every, 1)]]).astype(np.float32)
        self._low64, self._high64 = self._low.astype(float), self._high.astype(float)
        self._obs = np.empty(len(self._low))  # work buffer of _observe
        self.observation_space = spaces.Box(self._low, self._high, dtype=np.float32)

    def _load_surface(self, levels, repeats, cache_dir, progress=None) -> ResponseSurface:
        kw = {} if repeats is None else {"repeats": repeats}
        grid = SurfaceGrid(levels_pct=tuple(levels), rpms=self.rpms, torques=self.torques,
                           record=self.record, **kw,
                           simulator=getattr(self.simulator or default_simulator(self.record),
                                             "name", repr(self.simulator)))
        memo = (grid.key(), str(cache_dir))
        if memo not in _SURFACES:
            _SURFACES[memo] = load_surface(grid, cache_dir, self.simulator, progress)
        return _SURFACES[memo]

    def _check_surface(self, surf: ResponseSurface) -> None:
        g = surf.grid
        if g.record != self.record:
            raise InputError("GearCrackEnv.surface was built with other record settings "
                             f"({g.record}) than the environment's ({self.record})")
        if g.levels_pct[0] > 0.0 or g.levels_pct[-1] < self.critical_level_pct:
            raise InputError(f"GearCrackEnv.surface_levels {g.levels_pct} must span 0 … "
                             f"critical_level_pct = {self.critical_level_pct:g} %")
        for n, t in self.operating_points:
            if not (np.isclose(g.rpms, n).any() and np.isclose(g.torques, t).any()):
                raise InputError(f"GearCrackEnv.surface grid (rpm {g.rpms}, torque {g.torques})"
                                 f" does not hold the operating point ({n:g} rpm, {t:g} N m)")

    # -- costs (shared with the oracle and the belief policy) ---------------------------
    def in_window(self, t: int) -> bool:
        """Whether interval ``t`` (counted from the reset) is a maintenance window."""
        return self.window_every == 0 or t % self.window_every == 0

    def action_cost(self, action: int, t: int) -> float:
        """Cost of inspecting (1) or replacing (2) in interval ``t`` (0 for keep)."""
        if action == KEEP:
            return 0.0
        base = self.inspect_cost if action == INSPECT else self.replace_cost
        return base if self.in_window(t) else base * self.off_window_factor

    # -- gymnasium API --------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode with a new gear; ``options`` as in the module doc."""
        super().reset(seed=seed)
        opts = dict(options or {})
        bad = sorted(set(opts) - set(RESET_OPTIONS))
        if bad:
            raise InputError(f"GearCrackEnv.reset options {bad} are unknown; allowed: "
                             f"{RESET_OPTIONS}")
        self._t = 0
        self._counts = {"inspections": 0, "replacements": 0, "failures": 0}
        self._new_gear()
        if "crack_level_pct" in opts:
            check_range("GearCrackEnv.reset", "options['crack_level_pct']",
                        opts["crack_level_pct"], 0.0, self.critical_level_pct,
                        low_open=True, high_open=True)
            self._level = float(opts["crack_level_pct"])
        if "paris_c" in opts:
            check_range("GearCrackEnv.reset", "options['paris_c']", opts["paris_c"], 0.0,
                        None, low_open=True)
            self._gear_c = float(opts["paris_c"])
        self._op = int(self.np_random.integers(len(self.operating_points)))
        if "rpm" in opts or "torque_nm" in opts:
            n = float(opts.get("rpm", self.operating_points[self._op][0]))
            t = float(opts.get("torque_nm", self.operating_points[self._op][1]))
            hits = [i for i, (a, b) in enumerate(self.operating_points)
                    if math.isclose(a, n) and math.isclose(b, t)]
            if not hits:
                raise InputError(f"GearCrackEnv.reset options: ({n:g} rpm, {t:g} N m) is not "
                                 f"a grid operating point (rpms {self.rpms}, torques "
                                 f"{self.torques})")
            self._op = hits[0]
        self._done = False
        self._history = []
        obs = self._observe()
        self._log(None, 0.0, obs)
        return obs, self._info()

    def step(self, action):
        if self._level != self._level:  # NaN: never reset
            raise RuntimeError("GearCrackEnv.step called before reset()")
        if self._done:
            raise RuntimeError("GearCrackEnv.step called after the episode terminated (the "
                               "tooth broke); call reset() first")
        if action.__class__ is not int:
            if not self.action_space.contains(action):
                try:
                    ok = int(action) == action and self.action_space.contains(int(action))
                except (TypeError, ValueError):
                    ok = False
                if not ok:
                    raise InputError(f"action {action!r} is invalid; allowed: 0 (keep), "
                                     "1 (inspect), 2 (replace)")
            action = int(action)
        elif not 0 <= action <= 2:
            raise InputError(f"action {action!r} is invalid; allowed: 0 (keep), 1 (inspect), "
                             "2 (replace)")
        reward = 0.0
        terminated = False
        rng = self.np_random
        if action == KEEP:
            c = self._gear_c * math.exp(self.growth.interval_log_sd * rng.standard_normal())
            self._level = self.growth.grow_one(self._level, self._cycles[self._op],
                                               self.operating_points[self._op][1], c)
            self._age += 1
            if self._revealed >= 0:
                self._since += 1
            reward += self.revenue
            if self._level >= self.critical_level_pct:
                reward -= self.failure_cost
                self._counts["failures"] += 1
                terminated = True
        elif action == INSPECT:
            reward -= self.action_cost(INSPECT, self._t)
            err = self.inspect_sd_pct * rng.standard_normal() if self.inspect_sd_pct else 0.0
            self._revealed = max(self._level + err, 0.0)
            self._since = 0
            self._counts["inspections"] += 1
        else:
            reward -= self.action_cost(REPLACE, self._t)
            self._counts["replacements"] += 1
            self._new_gear()
        self._t += 1
        u = rng.random()
        row = self._op_cdf[self._op]
        j = 0
        while j < len(row) - 1 and u >= row[j]:
            j += 1
        self._op = j
        obs = self._observe()
        self._done = terminated
        self._log(action, reward, obs)
        return obs, reward, terminated, False, self._info()

    def render(self):
        if self.render_mode == "ansi":
            n, t = self.operating_points[self._op]
            rev = "-" if self._revealed < 0 else f"{self._revealed:.1f} %"
            return (f"t {self._t:4d}  crack {self._level:6.2f} % (hidden)  {n:6.0f} rpm "
                    f"{t:5.1f} N m  age {self._age:4d}  inspected {rev}  "
                    f"failures {self._counts['failures']}  replacements "
                    f"{self._counts['replacements']}  inspections "
                    f"{self._counts['inspections']}\n")
        if self.render_mode == "rgb_array":
            from .render import render_history

            return render_history(self._history, self.critical_level_pct, self.feature_names)
        return None

    # -- internals ------------------------------------------------------------------
    def _new_gear(self) -> None:
        self._level, self._gear_c = self.growth.new_gear(self.np_random)
        self._age = 0
        self._revealed = -1.0
        self._since = -1

    def _features(self) -> np.ndarray:
        level = min(self._level, self.critical_level_pct)  # a broken tooth reads as critical
        if self.mode == "fast":
            z = self.np_random.standard_normal(len(self.feature_names))
            return self._samplers[self._op](level, z)
        rpm, torque = self.operating_points[self._op]
        seed = int(self.np_random.integers(2 ** 63))
        return simulate_features([level], [rpm], [torque], self.record, [seed],
                                 self.simulator)[0]

    def _observe(self) -> np.ndarray:
        rpm, torque = self.operating_points[self._op]
        w = self.window_every
        obs = self._obs
        k = len(self.feature_names)
        obs[:k] = self._features()
        obs[k:] = (rpm, torque, min(self._age, AGE_CAP), min(self._revealed, 100.0),
                   min(self._since, AGE_CAP), (-self._t) % w if w else 0)
        # np.clip's values (NaN kept too) at half its cost: its Python wrapper was ~1.3 µs
        # of a ~30 µs step, run ~500 000 times by gearcm env evaluate
        np.minimum(np.maximum(obs, self._low64, out=obs), self._high64, out=obs)
        return obs.astype(np.float32)

    def _info(self) -> dict:
        rpm, torque = self.operating_points[self._op]
        return {"crack_level_pct": self._level, "paris_c": self._gear_c, "op_index": self._op,
                "t": self._t, "rpm": rpm, "torque_nm": torque, "age": self._age,
                **self._counts}

    def _log(self, action, reward, obs) -> None:
        if self.render_mode != "rgb_array":
            return
        self._history.append({"step": self._t, "action": action, "reward": reward,
                              "level": self._level, "features": obs[:len(self.feature_names)]})
