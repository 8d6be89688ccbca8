"""Can a machine's gear errors be identified from its healthy baseline? (issue #18; measured: no)

The simulated twin (:mod:`learn.twin`) knows the gearbox's description but not each
machine's gear errors, and those errors change how the mesh turns a crack into force
(README, "A simulated twin per record"; ``benchmarks/twin_errors.py`` measures what the
twin gains when told the realised errors).  The healthy commissioning records hold them:
with tooth errors of several µm against a static mesh deflection below 1 µm the loaded
mesh shares the load differently at each torque, so the *shape over the loads* of each
order of the records carries the errors, while the transfer path and the mesh dynamics
multiply each order by a factor that does not depend on the load.

Model (quasi-static; docs/features.md §8): at speed n, torque T and pinion order o the
baseline's order spectrum is X_o(n, T) = c_o(n) δ_o(T; e), δ the loaded static
transmission error of the pair with errors e (:func:`synth.static_te.loaded_mesh`, the
chain's own linearisation) and c_o(n) one complex factor per order and speed (path times
the mesh's dynamic factor, linear and load-independent).  Eliminating c_o(n) by least
squares (variable projection) leaves, per order and speed,

.. math:: J_{o,n}(e) = \\frac{1}{v_{o,n}} \\Big( \\lVert X_{o,n} \\rVert^2 -
          \\frac{|\\langle δ_o(e), X_{o,n} \\rangle|^2}{\\lVert δ_o(e) \\rVert^2} \\Big)

over the loads (X_{o,n}, δ_o: vectors over the baseline's torques; v the noise per
order of the records, ``ord_tsa_noise``), the part of the records' load pattern that the
errors e do not explain; e minimises Σ J over the orders of the first bands and the
baseline's speeds.  No path, no label and no realised error enters.  ``--smooth K``: the
factor is instead H(f) W_o(n, T), W the rig's bearing force per unit transmission error
(:func:`mesh_response`) and H one polynomial of degree K − 1 in ln f for every speed (the
housing a smooth function of frequency).

What it prints per machine of a ``gearcm run`` folder: Σ J with perfect gears, at the fit
and at the machine's realised errors (drawn from the spec as the chain draws them: the
check, never an input), the data's energy over its noise, and the fitted pair pitch values'
correlation with the realised ones (pinion + gear pitch and run-out at each pair) and their
peak-to-peak against the realised.  README, "A twin told the machine's gear errors".

    python benchmarks/identify_errors.py OUT --spec SPEC [--bands 1] [--smooth 6]

Parametrisation (36:36 and any pair whose teeth meet the same partner every hunting
period only through the *pair*): the pinion carries the pair's combined deviations —
what matters for the load sharing is the gap of each pair, −(a₁ + a₂) — one pitch value a
pair (the first fixed at 0: a common offset moves every pair alike), one profile slope
and the three form coefficients common to all teeth.  Run-out is a sinusoid over the
pairs' pitch values, so it is in them.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd

from synth.exceptions import InputError

#: Mesh-harmonic bands (h = 1 … IDENTIFY_BANDS) whose orders the fit reads.
IDENTIFY_BANDS = 6
#: Bound of every identified deviation [m] (ten times ISO 1328 grade 8's pitch tolerance
#: of the paper's pair is ~150 µm; the chain's grades 3–8 draw a few µm).
ERROR_BOUND_M = 50e-6


@dataclass(frozen=True)
class IdentifiedErrors:
    """The fit of :func:`identify_errors`: ``errors`` (:class:`synth.errors.MeshErrors`,
    the pair's combined deviations on the pinion), ``cost`` (Σ J at the solution),
    ``cost_perfect`` (Σ J with perfect gears), ``terms`` (number of (order, speed) terms)."""

    errors: object
    cost: float
    cost_perfect: float
    terms: int


def pair_errors(pair, x: np.ndarray):
    """:class:`synth.errors.MeshErrors` of the parameter vector ``x`` [m]: z − 1 pitch
    values (pair 0 at 0), a profile slope, three form coefficients (module docstring)."""
    from synth.errors import FORM_ORDERS, GearErrors, MeshErrors

    z = int(pair.pinion.teeth)
    x = np.asarray(x, dtype=float)
    if x.size != z + len(FORM_ORDERS):
        raise ValueError(f"{x.size} parameters, expected {z + len(FORM_ORDERS)}")
    pitch = np.concatenate([[0.0], x[:z - 1]])
    slope = np.full(z, x[z - 1])
    form = np.tile(x[z:], (z, 1))
    return MeshErrors(GearErrors(pitch=pitch, profile_slope=slope, profile_form=form), None)


def static_te_orders(curves: dict, errors, orders: np.ndarray) -> np.ndarray:
    """(T, O) complex order spectrum of the loaded static transmission error δ = F/k + e
    over one pinion revolution (:func:`synth.static_te.loaded_mesh`) at each torque of
    ``curves`` (torque → healthy :class:`synth.tvms.MeshStiffnessCurve`), at ``orders``."""
    from synth.static_te import loaded_mesh

    out = []
    for torque in sorted(curves):
        lm = loaded_mesh(curves[torque], errors)
        if lm.revolutions != 1:
            raise InputError("the identification reads one pinion revolution; this pair's "
                             f"hunting period is {lm.revolutions} revolutions")
        te = lm.static_te
        out.append(np.fft.rfft(te - te.mean())[orders] / te.size)
    return np.array(out)


def projection_residual(X: np.ndarray, d: np.ndarray, v: np.ndarray,
                        basis: np.ndarray | None = None) -> np.ndarray:
    """Real residual vector of the variable projection (module docstring): per speed the
    records' ``X`` (S, T, O) minus the least-squares fit c_o d_o over the loads, over √v
    (S, O), as real and imaginary parts.  ``basis`` None: c_o free per order and speed;
    (O, K): c_o = Σ_k a_k basis[o, k] per speed (a path and dynamics smooth over the
    orders: K complex values a speed)."""
    w = 1.0 / np.sqrt(v)[:, None, :]                               # (S, 1, O)
    if basis is None:
        den = np.sum(np.abs(d) ** 2, axis=0)                       # (O,)
        c = np.einsum("to,sto->so", d.conj(), X) / np.where(den > 0, den, 1.0)
        r = (X - c[:, None, :] * d[None]) * w
    else:
        r = np.empty_like(X)
        for s in range(X.shape[0]):
            M = (basis[None, :, :] * d[:, :, None] * w[s, :, :, None]).reshape(-1, basis.shape[1])
            y = (X[s] * w[s]).ravel()
            a, *_ = np.linalg.lstsq(M, y, rcond=None)
            r[s] = (y - M @ a).reshape(X.shape[1:])
    return np.concatenate([r.real.ravel(), r.imag.ravel()])


def mesh_response(dynamics, freq_hz: np.ndarray, mean_stiffness: float) -> np.ndarray:
    """W(f): the pinion bearing force (k_b + iωc_b) y₁ per unit static transmission error
    at frequency f of the rig with its mean mesh stiffness k̄ (the linear time-invariant
    part of seed paper Eqs. (30)–(35): [−ω²M + iω(C₀ + βk̄ggᵀ) + K₀ + k̄ggᵀ] x =
    g k̄ (1 + iωβ) e, :mod:`synth.dynamics`)."""
    from synth.dynamics import damping_matrix, mass_matrix, mesh_vector, stiffness_matrix

    p = dynamics
    M, K0, C0, g = mass_matrix(p), stiffness_matrix(p), damping_matrix(p), mesh_vector(p)
    gg = np.outer(g, g)
    k, beta = float(mean_stiffness), float(p.mesh_damping_coef)
    w = 2 * np.pi * np.ravel(np.asarray(freq_hz, dtype=float))
    A = (-w[:, None, None] ** 2 * M + 1j * w[:, None, None] * (C0 + beta * k * gg)
         + K0 + k * gg)
    rhs = g[None, :] * (k * (1 + 1j * w * beta))[:, None]
    x = np.linalg.solve(A, rhs[..., None])[..., 0]
    return ((p.bearing_stiffness + 1j * w * p.bearing_damping) * x[:, 0]).reshape(
        np.shape(freq_hz))


def smooth_path_residual(X: np.ndarray, d_full: np.ndarray, v: np.ndarray,
                         basis: np.ndarray) -> np.ndarray:
    """Real residual of X (S, T, O) against H(f) d_full (S, T, O) over √v (S, O), the path
    H = Σ_k a_k basis[..., k] one smooth function of frequency for every speed (``basis``
    (S, O, K): the functions at each speed's orders), a by least squares."""
    w = 1.0 / np.sqrt(v)[:, None, :]
    M = (basis[:, None, :, :] * d_full[..., None] * w[..., None]).reshape(-1, basis.shape[-1])
    y = (X * w).ravel()
    a, *_ = np.linalg.lstsq(M, y, rcond=None)
    r = y - M @ a
    return np.concatenate([r.real, r.imag])


def _machine_data(baseline: pd.DataFrame, teeth: int, bands: int
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[float]]:
    """(X (S, T, O), v (S, O), orders, torques) of one machine's baseline records: every
    speed with all the torques (one record each, the mean where several)."""
    from learn.baseline import AVERAGE_COLUMN, NOISE_COLUMN

    torques = sorted(set(baseline["torque_nm"].astype(float)))
    speeds = sorted(set(baseline["rpm"].astype(float)))
    orders = np.arange(int(np.ceil(teeth / 2)), int(np.ceil((bands + 0.5) * teeth)))
    band = np.floor(orders / teeth + 0.5).astype(int) - 1
    X, V, kept = [], [], []
    for n in speeds:
        at = baseline[baseline["rpm"].astype(float) == n]
        if sorted(set(at["torque_nm"].astype(float))) != torques:
            continue
        rows, noise = [], np.zeros(orders.size)
        for t in torques:
            sel = at[at["torque_nm"].astype(float) == t]
            spec = np.mean([np.fft.rfft(np.asarray(a, dtype=float))
                            for a in sel[AVERAGE_COLUMN]], axis=0)
            rows.append(spec[orders])
            nz = np.mean([np.asarray(a, dtype=float) for a in sel[NOISE_COLUMN]], axis=0)
            noise += nz[np.minimum(band, nz.size - 1)] / len(sel)
        X.append(rows)
        V.append(noise)
        kept.append(n)
    if len(torques) < 2 or not X:
        raise InputError("identifying the gear errors needs the baseline at two loads or "
                         "more at some speed")
    return np.array(X), np.array(V), orders, torques, kept


def baseline_cost(baseline: pd.DataFrame, desc, bands: int = IDENTIFY_BANDS,
                  smooth: int | None = None):
    """(J of a :class:`synth.errors.MeshErrors` as a residual vector, number of (order,
    speed) terms) for one machine's healthy baseline records (module docstring; ``smooth``
    None: a free factor per order and speed, K: the smooth path over the rig's response)."""
    from synth.realistic import mesh_curve

    teeth = int(desc.pair.pinion.teeth)
    X, V, orders, torques, speeds = _machine_data(baseline, teeth, bands)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        curves = {t: mesh_curve(desc.pair, None, desc.mesh_model, float(t),
                                desc.positions_per_period) for t in torques}
    # the path a polynomial of ln f shared by the speeds, the rig's response W computed
    f = np.array([orders * n / 60.0 for n in speeds])                  # (S, O)
    u = (np.log(f) - np.log(f).mean()) / max(float(np.ptp(np.log(f))), 1e-9)
    basis = np.stack([u ** k for k in range(smooth or 1)], axis=-1).astype(complex)
    W = np.array([[mesh_response(desc.dynamics, f[s], float(np.mean(curves[t].stiffness)))
                   for t in torques] for s in range(len(speeds))])      # (S, T, O)

    def residual(errors) -> np.ndarray:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            d = static_te_orders(curves, errors, orders)
        if smooth is None:
            return projection_residual(X, d, V)
        return smooth_path_residual(X, W * d[None], V, basis)

    return residual, int(X.shape[0] * orders.size)


def identify_errors(baseline: pd.DataFrame, desc, bands: int = IDENTIFY_BANDS,
                    max_nfev: int = 60, smooth: int | None = None) -> IdentifiedErrors:
    """The pair's combined gear errors of one machine from its healthy baseline records
    (columns ``rpm``, ``torque_nm``, ``ord_tsa``, ``ord_tsa_noise``) and the gearbox
    description ``desc`` (:class:`learn.twin.TwinDescription`): the least-squares e of the
    module docstring from perfect gears on (scipy's trust-region reflective solver,
    ``max_nfev`` evaluations of the Jacobian's worth)."""
    from scipy.optimize import least_squares

    teeth = int(desc.pair.pinion.teeth)
    residual, terms = baseline_cost(baseline, desc, bands, smooth)
    scale = 1e-6                                   # parameters in µm for the solver

    def of(x: np.ndarray) -> np.ndarray:
        return residual(pair_errors(desc.pair, x * scale))

    x0 = np.zeros(teeth + 3)
    # perfect gears have no shaft orders: start from a small deterministic spread instead
    # of a point where the off-mesh orders of δ vanish and the projection has no gradient
    x0[:teeth - 1] = 1e-3 * np.sin(np.arange(1, teeth))
    cost0 = 0.5 * float(np.sum(of(np.zeros_like(x0)) ** 2))
    bound = ERROR_BOUND_M / scale
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fit = least_squares(of, x0, bounds=(-bound, bound), x_scale=1.0,
                            diff_step=1e-3, max_nfev=max_nfev)
    return IdentifiedErrors(pair_errors(desc.pair, fit.x * scale), float(fit.cost), cost0,
                            terms)


def identify_machines(baseline: pd.DataFrame, desc, **kw) -> dict:
    """:func:`identify_errors` per machine id of ``baseline`` (column ``machine_id``; one
    machine without it, id '')."""
    ids = baseline["machine_id"].astype(str) if "machine_id" in baseline.columns \
        else pd.Series([""] * len(baseline), index=baseline.index)
    return {m: identify_errors(baseline[ids == m], desc, **kw) for m in sorted(set(ids))}


def desc_of(spec):
    from learn.twin import TwinDescription
    from synth.dataset.spec import load_spec

    return TwinDescription.from_spec(load_spec(spec))


def model_records(base: pd.DataFrame, desc, errors: dict, seed: int = 0) -> pd.DataFrame:
    """``base`` with each record's ``ord_tsa`` replaced by c_o(n) δ_o(T; e) of its machine's
    ``errors`` (a random lognormal complex c per order and speed) and a negligible noise:
    the model's own records (``--synthetic``)."""
    from synth.realistic import mesh_curve

    rng = np.random.default_rng(seed)
    out = base.copy()
    size = len(np.asarray(base["ord_tsa"].iloc[0])) // 2 + 1
    orders = np.arange(size)
    factors: dict = {}
    tsa, noise = [], []
    for _, row in base.iterrows():
        m, n, t = str(row["machine_id"]), float(row["rpm"]), float(row["torque_nm"])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            curve = mesh_curve(desc.pair, None, desc.mesh_model, t, desc.positions_per_period)
        d = static_te_orders({t: curve}, errors[m], orders)[0]
        if (m, n) not in factors:
            factors[(m, n)] = rng.lognormal(0, 1, size) * np.exp(2j * np.pi * rng.random(size))
        tsa.append(np.fft.irfft(factors[(m, n)] * d, n=2 * (size - 1)))
        noise.append(np.full(np.asarray(row["ord_tsa_noise"]).size, 1e-30))
    out["ord_tsa"], out["ord_tsa_noise"] = tsa, noise
    return out


def main() -> int:
    import argparse
    import time
    from pathlib import Path

    from twin_errors import machine_errors

    from learn.baseline import split_baseline
    from learn.commands.run import BASELINE_SELECT
    from learn.data import read_feature_table
    from learn.twin import TwinDescription
    from synth.dataset.spec import load_spec
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folder", type=Path, help="a gearcm run output folder")
    ap.add_argument("--spec", type=Path, required=True)
    ap.add_argument("--bands", type=int, default=1)
    ap.add_argument("--smooth", type=int, default=None)
    ap.add_argument("--max-nfev", type=int, default=40)
    ap.add_argument("--synthetic", action="store_true",
                    help="fit records made by the model itself from the realised errors "
                         "(noise-free, a random complex factor per order and speed) in place "
                         "of the run's baseline: can the fit find errors that are there?")
    args = ap.parse_args()
    table = read_feature_table(args.folder / "features")
    base, _ = split_baseline(table, BASELINE_SELECT)
    if args.synthetic:
        base = model_records(base, desc_of(args.spec), machine_errors(args.spec, "realised"))
    desc = TwinDescription.from_spec(load_spec(args.spec))
    true = machine_errors(args.spec, "realised")
    z = int(desc.pair.pinion.teeth)
    angle = 2 * np.pi * np.arange(z) / z
    for m in sorted(set(base["machine_id"].astype(str))):
        rows = base[base["machine_id"].astype(str) == m]
        t0 = time.process_time()
        fit = identify_errors(rows, desc, bands=args.bands, smooth=args.smooth,
                              max_nfev=args.max_nfev)
        cpu = time.process_time() - t0
        X, V, _, _, _ = _machine_data(rows, z, args.bands)
        e = true[m]
        residual, _ = baseline_cost(rows, desc, args.bands, args.smooth)
        at_truth = 0.5 * float(np.sum(residual(e) ** 2))
        tp = e.pinion.pitch + e.gear.pitch + e.pinion.runout_excess(angle) + \
            e.gear.runout_excess(angle)
        tp = tp - tp[0]
        got = fit.errors.pinion.pitch
        print(f"{m}: cost perfect {fit.cost_perfect:.4g}, fit {fit.cost:.4g}, realised errors "
              f"{at_truth:.4g} ({fit.terms} order x speed terms; energy over noise "
              f"{0.5 * float(np.sum(np.abs(X) ** 2 / V[:, None, :])):.4g}); pitch correlation "
              f"{np.corrcoef(got, tp)[0, 1]:.2f}, peak-to-peak {np.ptp(got) * 1e6:.2f} um "
              f"against {np.ptp(tp) * 1e6:.2f} um; CPU {cpu:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    import sys

    sys.exit(main())
