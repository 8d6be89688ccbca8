"""A POMDP-aware policy: a grid Bayes filter over the hidden crack, and QMDP with a look-ahead.

The policy knows the model (growth law and its scatter, the drift of the
operating point, the observation model, the inspection error, the costs) but
not the state.  Its belief b(Φ, C) lives on the grid of the oracle
(:class:`learn.env.oracle.DecisionModel`) and is updated by Bayes' rule
[1, §3] every interval:

- predict, after a running interval at operating point o: each C class's
  belief is shifted by the interval's growth (Gauss–Hermite over ε, linear
  splitting between nodes); mass reaching Φ_c would have broken the tooth,
  and since it did not it is dropped (survival is information too); a
  uniform floor of 1e-6 keeps every state possible;
- correct, with the record's features x at the new operating point o':
  b ∝ b · N(x; μ(q, o'), Σ(q, o') + λ diag Σ), the fast-mode surface's
  Gaussian at every level node (λ = 1e-3 keeps a nearly singular Σ of two
  almost collinear features from making the filter certain);
- with an inspection result y: b ∝ b · N(y; q, σ_I²);
- after a replacement: the prior of a new gear.

Decisions are QMDP [2]: the value of an action under the belief is the
belief's average of the oracle's Q (:class:`learn.env.oracle.OracleDP`).
QMDP assumes the state becomes known after one step, so by itself it never
pays for information; inspections are valued by a one-step look-ahead: after
inspecting, the level is known (the inspection error is small against the
grid's spread) while C is not, so

.. math:: Q^{inspect}_b = -c_I(t) + \\sum_Φ \\max_{a \\in \\{keep, replace\\}}
          \\sum_C b(Φ, C)\\, Q_{t+1}^a(Φ, C, o)

(the operating point of the next interval taken as the current one).  The
filter and the decision cost a few milliseconds a step on the default grid
(``benchmarks/bench_env.py``).

References
----------
[1] S. Thrun, W. Burgard, D. Fox, Probabilistic Robotics, MIT Press, 2005.
[2] M. L. Littman, A. R. Cassandra, L. P. Kaelbling, Learning policies for
    partially observable environments: scaling up, ICML 1995.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .gear_crack import INSPECT, KEEP, REPLACE
from .oracle import DecisionModel, OracleDP

RIDGE = 1e-3
#: Belief mass [-] below which a level node is ignored by the prediction and look-ahead.
SUPPORT = 1e-8
#: Mass [-] spread uniformly over the grid after every prediction, so that a
#: state the model thought impossible (a model error, an unlucky crack) can be
#: found again by an inspection.
FLOOR = 1e-6


class BeliefFilter:
    """Grid Bayes filter over (damage, C) of one environment (module doc)."""

    def __init__(self, model: DecisionModel, surface=None):
        m = self.model = model
        e = m.env
        self.surface = e.surface if surface is None else surface
        if self.surface is None:
            raise ValueError("the belief filter needs the observation model: a fast-mode "
                             "environment or a surface")
        nc = len(m.c_values)
        # prior of a new gear: init nodes split linearly, C classes equally likely
        prior = np.zeros(m.n)
        p = np.clip(m.init_pos, 0.0, m.n - 1.0)
        i0 = np.minimum(p.astype(int), m.n - 2)
        f = p - i0
        np.add.at(prior, i0, 1.0 - f)
        np.add.at(prior, i0 + 1, f)
        self.prior = np.repeat((prior / prior.sum())[:, None] / nc, nc, axis=1)
        # Gaussian observation model at every level node and operating point
        levels = np.minimum(m.levels, e.critical_level_pct)
        self._mu, self._whiten, self._logdet = [], [], []
        for rpm, torque in e.operating_points:
            mu = np.array([self.surface.mean_at(q, rpm, torque) for q in levels])
            root = np.array([self.surface.root_at(q, rpm, torque) for q in levels])
            cov = root @ np.swapaxes(root, 1, 2)
            d = np.einsum("gii->gi", cov)
            cov = cov + (RIDGE * d + 1e-12 * (1.0 + d.max()))[:, :, None] * np.eye(len(d[0]))
            chol = np.linalg.cholesky(cov)
            self._mu.append(mu)
            self._whiten.append(np.linalg.inv(chol))
            self._logdet.append(2.0 * np.log(np.einsum("gii->gi", chol)).sum(axis=1))
        self.k = len(e.feature_names)
        # where a running interval at each operating point takes every (node, C class,
        # quadrature node), as flat (node, C) indices of the lower and upper node: fixed by
        # the grid, so made once here rather than at every prediction and look-ahead
        c = np.arange(nc)[None, :, None]
        self.keep_flat = [(i0 * nc + c, (i0 + 1) * nc + c) for i0, _, _ in m.op_keep]
        # 1 where the tooth survives the interval, as floats: the same products as the
        # boolean (cast to 1.0 / 0.0), without a casting loop
        self.keep_alive = [(~fail).astype(float) for _, _, fail in m.op_keep]
        self.reset()

    def reset(self) -> None:
        self.b = self.prior.copy()

    def support(self) -> np.ndarray:
        """The level nodes where the belief lives (mass above :data:`SUPPORT`)."""
        return np.flatnonzero(self.b.sum(axis=1) > SUPPORT)

    def predict(self, op: int) -> float:
        """Belief after a running interval at ``op``; returns the probability of breakage."""
        m = self.model
        n, nc = self.b.shape
        rows = self.support()
        b = self.b[rows]  # (r, nc)
        lo, hi = self.keep_flat[op]
        f, alive = m.op_keep[op][1][rows], self.keep_alive[op][rows]  # (r, nc, nq)
        w = (b[:, :, None] * m.w_eps[None, None, :]) * alive
        out = np.bincount(lo[rows].ravel(), (w * (1.0 - f)).ravel(), n * nc)
        out += np.bincount(hi[rows].ravel(), (w * f).ravel(), n * nc)
        out = out.reshape(n, nc)
        out[-1] = 0.0  # the last node is the critical level: broken
        survive = out.sum()
        p_fail = 1.0 - survive / b.sum()
        if survive > 0:
            out /= survive
        out[:-1] = (1.0 - FLOOR) * out[:-1] + FLOOR / ((n - 1) * nc)
        self.b = out
        return float(p_fail)

    def correct_features(self, x: np.ndarray, op: int) -> None:
        """Bayes' rule with the record's features ``x`` at ``op``."""
        r = np.einsum("gij,gj->gi", self._whiten[op], np.asarray(x, float)[None, :] -
                      self._mu[op])
        loglik = -0.5 * (r * r).sum(axis=1) - 0.5 * self._logdet[op]
        self._apply(loglik)

    def correct_inspection(self, revealed_pct: float, sd_pct: float) -> None:
        """Bayes' rule with an inspection result [%] of error sd ``sd_pct``."""
        sd = max(sd_pct, 0.05)  # an exact inspection: a narrow likelihood, not a delta
        loglik = -0.5 * ((self.model.levels - revealed_pct) / sd) ** 2
        self._apply(loglik)

    def _apply(self, loglik: np.ndarray) -> None:
        lik = np.exp(loglik - loglik.max())
        b = self.b * lik[:, None]
        s = b.sum()
        if s > 0 and np.isfinite(s):
            self.b = b / s
        # else: the observation is impossible under the belief; keep the prediction

    def level_mean(self) -> float:
        """Posterior mean crack level [%]."""
        return float(self.b.sum(axis=1) @ self.model.levels)


class _KeepTerms(NamedTuple):
    """The grid's terms of Q_keep on level nodes ``rows`` at one operating point, each
    (r, nc, nq): the flat (node, C) indices of the lower and upper node a running interval
    reaches, their weights 1 − f and f, and whether the tooth breaks."""

    rows: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    stay: np.ndarray
    f: np.ndarray
    fail: np.ndarray


class BeliefPolicy:
    """QMDP with a one-step inspection look-ahead on a :class:`BeliefFilter` (module doc).

    Reads only the observation (and counts the steps itself); ``info`` is ignored.
    """

    name = "pomdp-belief"
    uses_info = False

    def __init__(self, env, dp: OracleDP | None = None, surface=None):
        e = env.unwrapped
        self.env = e
        self.dp = OracleDP(DecisionModel(env)) if dp is None else dp
        self.filter = BeliefFilter(self.dp.model, surface)
        names = e.observation_names
        self._k = len(e.feature_names)
        self._col = {n: names.index(n) for n in ("rpm", "torque_nm", "revealed_level_pct",
                                                 "since_inspection")}
        self._ops = {op: i for i, op in enumerate(e.operating_points)}
        self.reset()

    def reset(self) -> None:
        self.filter.reset()
        self._t = 0
        self._last = None  # (action, op) of the previous step

    def _op(self, obs) -> int:
        key = (float(obs[self._col["rpm"]]), float(obs[self._col["torque_nm"]]))
        op = self._ops.get(key)
        if op is None:  # float32 rounding of the observation
            op = min(self._ops.items(), key=lambda kv: abs(kv[0][0] - key[0]) +
                     abs(kv[0][1] - key[1]))[1]
        return op

    def _q_under_belief(self, t: int, op: int, terms: _KeepTerms) -> np.ndarray:
        dp, m, e = self.dp, self.dp.model, self.env
        b = self.filter.b
        if t >= m.horizon:
            return np.array([e.revenue, -e.action_cost(INSPECT, t),
                             -e.action_cost(REPLACE, t)])
        q_keep = self._q_keep(t, op, terms)
        w = dp.w_next[t, :, :, op]
        return np.array([float((b[terms.rows] * q_keep).sum()),
                         -e.action_cost(INSPECT, t) + float((b * w).sum()),
                         -e.action_cost(REPLACE, t) + dp.replace_value[t, op]])

    def _keep_terms(self, op: int, rows: np.ndarray) -> _KeepTerms:
        """What :meth:`_q_keep` reads of the grid at ``op`` on the level nodes ``rows``."""
        _, k_f, k_fail = self.dp.model.op_keep[op]
        lo, hi = self.filter.keep_flat[op]
        f = k_f[rows]
        return _KeepTerms(rows, lo[rows], hi[rows], 1.0 - f, f, k_fail[rows])

    def _q_keep(self, t: int, op: int, terms: _KeepTerms) -> np.ndarray:
        """Q_keep(Φ, C) at interval t and operating point op on the level nodes of
        ``terms`` (:meth:`_keep_terms`, shared by the decision at t and the look-ahead at
        t + 1: the same nodes and operating point)."""
        m, e = self.dp.model, self.env
        # (n·nc,), widened once (exactly): float64 gathers, no mixed-type loops below
        wf = self.dp.w_next[t, :, :, op].astype(np.float64).ravel()
        cont = wf[terms.lo] * terms.stay + wf[terms.hi] * terms.f
        cont[terms.fail] = -e.failure_cost
        return e.revenue + cont @ m.w_eps

    def __call__(self, obs, info=None) -> int:
        e, f = self.env, self.filter
        op = self._op(obs)
        if self._last is not None:
            action, prev_op = self._last
            if action == KEEP:
                f.predict(prev_op)
            elif action == REPLACE:
                f.reset()
            if action == INSPECT and obs[self._col["since_inspection"]] == 0:
                f.correct_inspection(float(obs[self._col["revealed_level_pct"]]),
                                     e.inspect_sd_pct)
        f.correct_features(obs[:self._k], op)
        t = self._t
        terms = self._keep_terms(op, f.support())
        q = self._q_under_belief(t, op, terms)
        a = int(np.argmax(q))
        if t + 1 < self.dp.model.horizon:
            # value of inspecting now: the level is known next interval, C is not
            e_cost = -e.action_cost(INSPECT, t)
            b = f.b[terms.rows]
            keep_g = (b * self._q_keep(t + 1, op, terms)).sum(axis=1)
            rep_g = b.sum(axis=1) * (-e.action_cost(REPLACE, t + 1) +
                                     self.dp.replace_value[t + 1, op])
            q_info = e_cost + float(np.maximum(keep_g, rep_g).sum())
            if q_info > q[a]:
                a = INSPECT
        self._t += 1
        self._last = (a, op)
        return a
