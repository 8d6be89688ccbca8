"""A simulated twin of a machine's mesh: the dynamic factor of each mesh harmonic (issue #18).

The stiffness-referenced residual (:func:`learn.baseline.stiffness_referenced`) reads a
crack's change of each mesh harmonic against the baseline's load-proportional part T·S_o.
At a mesh order both pass through the same transfer path, so their ratio is free of it;
but the gear dynamics make the ratio differ from the static compliance profile φ_h of
:func:`learn.baseline.crack_profile` by a factor that depends on the harmonic and the
speed (0.1–3 and more, README "Why one crack level reads differently on each machine"),
and a machine's path weights those factors.  The twin replaces the static profile by the
dynamic one of the machine's *description*, at the record's operating point:

.. math:: φ^{dyn}_h = \\frac{|ΔF_{hz}|^2}{|T S^{tw}_{hz}|^2}, \\qquad
          β^{dyn}_h = \\frac{\\sum_{o \\in h} |ΔF_o|^2}{|T S^{tw}_{hz}|^2}

with F_o the pinion bearing force harmonic of pinion order o (the input of the housing
path, :func:`synth.realistic._steady_channels`: (k_b + iωc_b) y_1) of the steady response
(harmonic balance, :func:`synth.harmonic_balance.simulate_harmonic`, seed paper Eqs.
(30)–(35)) of the rig with perfect gears, ΔF = F(reference crack, T) − F(healthy, T),
S^tw the least-squares load slope of the healthy F over the loads of the machine's
baseline at that speed (the same fit as :func:`learn.baseline.load_slope` makes on the
records), h = 1 … H and o ∈ h the orders (h − ½)z ≤ o < (h + ½)z.  Quasi-statically
F_o ∝ ω_o² δ_o with δ the static transmission error T/(r k(θ)) (inertial forces), so
φ^dyn_h → |ΔC_hz|² / |C_hz|², the static profile (with a load-independent Hertz term;
the test's limiting case).

``reference = "healthy"`` (:data:`learn.choices.TWIN_REFERENCES`) divides by the twin's
healthy harmonic at the record's own load instead, |F^0_hz(T)|² in place of |T S^tw_hz|²:
the healthy harmonic the record's baseline at that point holds through the path, so that
q_h = β^dyn_h B_h of :func:`learn.baseline.path_twin_referenced` is the crack's excess the
twin predicts there, with one baseline load a speed.  With the load-dependent Hertz term
the two differ (the compliance's harmonics grow less than in proportion to the load: about
10 % at 10 N m on the paper's pair, the tests); with a load-independent one they agree.

What the twin knows is what a user knows: the gear pair, the rig's dynamics, the mesh
model (:class:`TwinDescription`, from the spec of ``gearcm run``), the record's speed and
stated load and the loads of its commissioning baseline.  Never the realised gear errors,
transfer path or noise of a machine, nor a label: its gears are perfect and its output is
the bearing force, before any path.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from functools import lru_cache

import numpy as np
import pandas as pd

from learn.baseline import REFERENCE_CRACK, TWIN_COLUMN
from learn.choices import TWIN_REFERENCES
from synth.exceptions import InputError

#: Mesh harmonics of the twin's profile (those of ``ord_tsa_noise``, features.table).
TWIN_HARMONICS = 20


@dataclass(frozen=True)
class TwinDescription:
    """What the twin simulates: the machine's gearbox as its user describes it.

    ``pair`` (:class:`synth.params.GearPair`), ``dynamics``
    (:class:`synth.dynamics.DynamicsParams`), ``mesh_model`` (:class:`synth.tvms.MeshModel`),
    ``positions_per_period`` (TVMS positions per mesh period), ``band_hz`` (the highest
    frequency resolved: the records' fs / 2), ``gearbox_hash`` (the fingerprint of the
    spec's ``[gearbox]``, :attr:`synth.gearbox.Gearbox.fingerprint`, that records of such a
    dataset carry in their ``gearbox_hash`` column; '' for a spec without one) and
    ``reference`` (:data:`TWIN_REFERENCES`: what its profile divides the crack's change by;
    ``healthy`` needs one baseline load a speed, not two).
    """

    pair: object
    dynamics: object
    mesh_model: object
    positions_per_period: int
    band_hz: float
    gearbox_hash: str = ""
    reference: str = "slope"

    def __post_init__(self) -> None:
        if self.reference not in TWIN_REFERENCES:
            raise ValueError(f"twin reference {self.reference!r}: one of {TWIN_REFERENCES}")

    @classmethod
    def from_request(cls, request) -> TwinDescription:
        """The description of a :class:`synth.chain.RecordRequest` (its rig, pair and mesh
        model; none of its realism draws)."""
        return cls(request.pair, request.dynamics, request.mesh_model,
                   int(request.positions_per_period), float(request.fs_hz) / 2)

    @classmethod
    def from_spec(cls, spec) -> TwinDescription:
        """The description of a dataset spec's scenarios (one rig, pair, model and rate)."""
        from synth.dataset.simulate import request_for

        found = {replace(cls.from_request(request_for(sc)),
                         gearbox_hash="" if sc.gearbox is None else sc.gearbox.fingerprint)
                 for sc in spec.scenarios()}
        if len(found) != 1:
            raise ValueError(f"the spec describes {len(found)} gearboxes / sampling rates; "
                             "the twin columns are made for one")
        return found.pop()

    def to_dict(self) -> dict:
        """The description as plain data (str, int, float, bool, None and dicts of them):
        what a model file of the feature set ``resid-snr-twin`` stores, so that predict
        and evaluate rebuild the twin without the spec and skops needs no new type."""
        return {"pair": asdict(self.pair), "dynamics": asdict(self.dynamics),
                "mesh_model": asdict(self.mesh_model),
                "positions_per_period": int(self.positions_per_period),
                "band_hz": float(self.band_hz), "gearbox_hash": str(self.gearbox_hash),
                "reference": str(self.reference)}

    @classmethod
    def from_dict(cls, d: dict) -> TwinDescription:
        """The inverse of :meth:`to_dict` (the dataclasses' own checks run again: a model
        file is input)."""
        from synth.dynamics import DynamicsParams
        from synth.params import Gear, GearPair, Material
        from synth.tvms import MeshModel

        def gear(g: dict) -> Gear:
            return Gear(**{**g, "material": Material(**g["material"])})

        try:
            pair = d["pair"]
            return cls(GearPair(gear(pair["pinion"]), gear(pair["gear"])),
                       DynamicsParams(**d["dynamics"]), MeshModel(**d["mesh_model"]),
                       int(d["positions_per_period"]), float(d["band_hz"]),
                       # files written before the fingerprint / reference was stored
                       str(d.get("gearbox_hash", "")), str(d.get("reference", "slope")))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"the model's twin description is not readable "
                             f"({type(exc).__name__}: {exc})") from None


def _stiffness(desc: TwinDescription, crack, torque: float, errors=None):
    """The twin's mesh at ``torque``: the TVMS of perfect gears, or with ``errors``
    (:class:`synth.errors.MeshErrors`) the loaded mesh of :func:`synth.static_te.loaded_mesh`
    (the chain's own linearisation, ``synth.realistic._prepare``)."""
    from synth.mesh_input import PeriodicStiffness
    from synth.realistic import mesh_curve
    from synth.static_te import loaded_mesh

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        curve = mesh_curve(desc.pair, crack, desc.mesh_model, float(torque),
                           desc.positions_per_period)
        if errors is not None:
            return loaded_mesh(curve, errors).periodic()
    return PeriodicStiffness.from_curve(curve)


def bearing_force_spectra(desc: TwinDescription, rpm: float, cracks: Sequence,
                          torques: Sequence[float], errors=None) -> tuple[np.ndarray, int]:
    """(F (B, K+1) complex pinion bearing force per span harmonic, revolutions P of the
    span) of the steady responses of perfect gears (or gears with ``errors``,
    :func:`_stiffness`) with ``cracks[b]`` at ``torques[b]`` (one harmonic-balance batch;
    span harmonic q is pinion order q / P)."""
    from synth.harmonic_balance import simulate_harmonic

    stiff = [_stiffness(desc, c, t, errors) for c, t in zip(cracks, torques, strict=True)]
    res = simulate_harmonic(desc.dynamics, stiff, np.full(len(stiff), float(rpm)),
                            np.asarray(torques, dtype=float), band=desc.band_hz)
    X = res.coefficients                                              # (B, K+1, 6)
    w = 2 * np.pi * np.arange(X.shape[1]) / float(res.span[0])
    dyn = desc.dynamics
    return (dyn.bearing_stiffness + 1j * w * dyn.bearing_damping) * X[:, :, 0], \
        int(res.revolutions)


@lru_cache(maxsize=256)
def dynamic_profile(desc: TwinDescription, rpm: float, torque: float,
                    loads: tuple[float, ...], harmonics: int = TWIN_HARMONICS,
                    crack=None, reference: str = "slope") -> tuple[np.ndarray, np.ndarray]:
    """(φ^dyn_h, β^dyn_h) of the perfect-gear twin (:func:`profile_with_errors`, cached)."""
    return profile_with_errors(desc, rpm, torque, loads, harmonics, crack, None, reference)


def profile_with_errors(desc: TwinDescription, rpm: float, torque: float,
                        loads: tuple[float, ...], harmonics: int = TWIN_HARMONICS,
                        crack=None, errors=None, reference: str = "slope"
                        ) -> tuple[np.ndarray, np.ndarray]:
    """(φ^dyn_h, β^dyn_h), h = 1 … ``harmonics`` (module docstring), of the twin at
    ``rpm`` and ``torque`` with its load slope fitted over ``loads`` (two or more distinct
    loads); NaN for harmonics whose band reaches above ``desc.band_hz``.  ``crack``: the
    reference crack (default :data:`learn.baseline.REFERENCE_CRACK`).  ``reference``
    (:data:`TWIN_REFERENCES`): ``healthy`` divides the crack's change by the twin's healthy
    harmonic at ``torque`` instead of T·S^tw, |F^0_hz(T)|² in place of |T S^tw_hz|² in the
    module docstring's φ and β (``loads`` is then not read: one load is enough).  Cached
    per operating point (a few harmonic-balance solves, ~0.03 s of CPU each)."""
    from synth.crack import Crack

    if reference not in TWIN_REFERENCES:
        raise ValueError(f"reference {reference!r}: one of {TWIN_REFERENCES}")
    torque = float(torque)
    loads = (torque,) if reference == "healthy" else tuple(sorted({float(t) for t in loads}))
    if reference == "slope" and len(loads) < 2:
        raise ValueError(f"the twin's load slope needs two loads or more, got {loads}")
    if crack is None:
        level, angle, line = REFERENCE_CRACK
        crack = Crack(level_percent=level, angle_deg=angle, limiting_line=line)
    healthy_t = [*loads] + ([] if torque in loads else [torque])
    F, P = bearing_force_spectra(desc, rpm, [None] * len(healthy_t) + [crack],
                                 [*healthy_t, torque], errors)
    z = int(desc.pair.pinion.teeth)
    K = F.shape[1] - 1
    h = np.arange(1, harmonics + 1)
    top = (h + 0.5) * z * P                    # a band must lie below the twin's K
    mesh = np.minimum(h * z * P, K)
    healthy = F[healthy_t.index(torque)]
    delta = F[-1] - healthy
    if reference == "healthy":
        power = np.abs(healthy[mesh]) ** 2
    else:
        T = np.asarray(loads)
        tc = T - T.mean()
        Fl = F[:len(loads)][:, mesh]
        slope = (tc @ (Fl - Fl.mean(axis=0))) / float(tc @ tc)
        power = np.abs(torque * slope) ** 2
    # pinion orders o (span harmonics o·P) of each band (h − ½)z ≤ o < (h + ½)z
    o = np.arange(K // P + 1)
    band = np.floor(o / z + 0.5).astype(int) - 1
    inband = (o >= np.ceil(z / 2)) & (band < harmonics)
    spread = np.bincount(band[inband], np.abs(delta[o[inband] * P]) ** 2,
                         minlength=harmonics)[:harmonics]
    # bands above the description's band (the records' fs / 2) are not measured
    ok = (top <= K) & ((h + 0.5) * z * float(rpm) / 60 <= desc.band_hz) & (power > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = np.where(ok, np.abs(delta[mesh]) ** 2 / power, np.nan)
        beta = np.where(ok, spread / power, np.nan)
    phi.flags.writeable = beta.flags.writeable = False     # shared by the cache
    return phi, beta


def _machine_ids(df: pd.DataFrame) -> np.ndarray:
    return df["machine_id"].astype(str).to_numpy() if "machine_id" in df.columns \
        else np.zeros(len(df), dtype=str)


def _baseline_points(table: pd.DataFrame,
                     baseline: pd.DataFrame) -> list[tuple[str, float, tuple[float, ...]]]:
    """Per record of ``table``: (machine, its machine's baseline speed nearest the record's
    own, the baseline's loads there)."""
    mach, bmach = _machine_ids(table), _machine_ids(baseline)
    b_rpm = baseline["rpm"].to_numpy(dtype=float)
    b_tq = baseline["torque_nm"].to_numpy(dtype=float)
    out = []
    for m, n in zip(mach, table["rpm"].to_numpy(dtype=float), strict=True):
        own = bmach == m
        if not own.any():
            raise InputError(f"machine {m!r}: no baseline record for the twin's load slope")
        speeds = b_rpm[own]
        near = float(speeds[np.argmin(np.abs(np.log(speeds / n)))])
        out.append((str(m), near, tuple(sorted(set(b_tq[own & (b_rpm == near)].tolist())))))
    return out


def baseline_loads(table: pd.DataFrame, baseline: pd.DataFrame) -> list[tuple[float, ...]]:
    """Per record of ``table``: the loads of its machine's baseline at the baseline speed
    nearest its own (the loads :meth:`learn.baseline.HealthyBaseline.reference` fits the
    measured slope over)."""
    return [loads for _, _, loads in _baseline_points(table, baseline)]


def add_twin_columns(table: pd.DataFrame, baseline: pd.DataFrame, desc: TwinDescription,
                     harmonics: int = TWIN_HARMONICS,
                     errors: dict | None = None, reference: str | None = None
                     ) -> pd.DataFrame:
    """``table`` with :data:`TWIN_COLUMN`: each record's twin profile at its stated speed
    and load (columns ``rpm``, ``torque_nm``), its slope over its baseline's loads
    (:func:`baseline_loads`); the feature set ``resid-snr-twin`` reads it.  A record whose
    baseline has one load at that speed gets NaN (no slope).  ``errors``: per machine id
    the gear errors (:class:`synth.errors.MeshErrors`) its twin is given
    (:func:`profile_with_errors`; ``benchmarks/twin_errors.py``: the realised ones, a
    bound); a machine not in it gets the perfect-gear twin.  ``reference``
    (:data:`TWIN_REFERENCES`; default ``desc.reference``): ``healthy`` reads the crack's
    change against the twin's healthy harmonic at the record's own load, no slope, so one
    load a speed is enough."""
    reference = desc.reference if reference is None else reference
    points = _baseline_points(table, baseline)
    own: dict = {}
    rows = []
    for n, t, (m, _, ld) in zip(table["rpm"].to_numpy(dtype=float),
                                table["torque_nm"].to_numpy(dtype=float), points, strict=True):
        if reference == "healthy":
            ld = ()          # not read: one cache entry per operating point
        elif len(ld) < 2:
            rows.append(np.full(2 * harmonics, np.nan))
            continue
        if errors is not None and errors.get(m) is not None:
            key = (m, float(n), float(t), ld)
            if key not in own:
                own[key] = profile_with_errors(desc, float(n), float(t), ld, harmonics,
                                               None, errors[m], reference)
            phi, beta = own[key]
        else:
            phi, beta = dynamic_profile(desc, float(n), float(t), ld, harmonics, None,
                                        reference)
        rows.append(np.concatenate([phi, beta]))
    out = table.copy()
    out[TWIN_COLUMN] = rows
    return out


def one_load_points(table: pd.DataFrame, baseline: pd.DataFrame) -> list[str]:
    """The (machine, baseline speed, load) of each record of ``table`` whose baseline has a
    single load at the speed it is read at (the twin's load slope needs two), once each."""
    found = [f"machine {m!r} at {near:g} rpm: {ld[0]:g} N m only" if m else
             f"{near:g} rpm: {ld[0]:g} N m only"
             for m, near, ld in _baseline_points(table, baseline) if len(ld) < 2]
    return list(dict.fromkeys(found))


def _other_gearbox(table: pd.DataFrame, desc: TwinDescription) -> str:
    """What the table's own columns say differs from the twin (tooth counts, sampling
    rate and, where both carry one, the gearbox's fingerprint: a rig that differs in its
    dynamics alone), or ''."""
    said = {"pinion_teeth": int(desc.pair.pinion.teeth), "gear_teeth": int(desc.pair.gear.teeth),
            "fs_hz": 2 * float(desc.band_hz)}
    out = []
    for col, value in said.items():
        if col in table.columns:
            seen = sorted(set(pd.to_numeric(table[col], errors="coerce").dropna().tolist()))
            if any(not np.isclose(v, value, rtol=1e-9) for v in seen):
                out.append(f"{col} {', '.join(f'{v:g}' for v in seen)} against {value:g}")
    if desc.gearbox_hash and "gearbox_hash" in table.columns:
        seen = sorted(set(table["gearbox_hash"].dropna().astype(str).tolist()) - {""})
        if any(h != desc.gearbox_hash for h in seen):
            out.append(f"gearbox_hash {', '.join(seen)} against {desc.gearbox_hash}")
    return "; ".join(out)


def needs_two_loads(desc: TwinDescription, measured_slope: bool = False) -> bool:
    """Whether a twin feature needs the baseline at two loads a speed: the twin's own load
    slope (``desc.reference`` ``slope``), or the baseline's measured one that the
    stiffness-referenced twin residual of ``resid-snr-twin`` reads (``measured_slope``)."""
    return measured_slope or desc.reference == "slope"


def ensure_twin_columns(table: pd.DataFrame, baseline: pd.DataFrame,
                        desc: TwinDescription | None,
                        measured_slope: bool = False) -> pd.DataFrame:
    """``table`` with :data:`TWIN_COLUMN` (:func:`add_twin_columns` over ``baseline``'s
    loads) unless it has it already; what predict and evaluate do for a model of the
    feature set ``resid-snr-twin`` (``desc``: the twin the model stores; ``measured_slope``:
    the model reads the baseline's own load slope too, :func:`needs_two_loads`).

    Raises :class:`synth.exceptions.InputError` where ``desc`` is None (a model without a
    stored twin) or, where :func:`needs_two_loads`, the baseline has one load at a record's
    speed, instead of the NaN feature the record would get."""
    if TWIN_COLUMN in table.columns:
        return table
    if desc is None:
        raise InputError(f"the table has no {TWIN_COLUMN!r} column and the model stores no "
                         "twin description to compute it (a model trained before it did, or "
                         "by gearcm train without --twin-spec): add the column with "
                         "learn.twin.add_twin_columns, or train the model again")
    for col in ("rpm", "torque_nm"):
        if col not in table.columns or col not in baseline.columns:
            raise InputError(f"the twin columns need each record's stated {col!r} and its "
                             "baseline's; the table or the baseline has no such column")
    if len(baseline) == 0:
        raise InputError("the twin columns need the machine's healthy baseline records")
    other = _other_gearbox(table, desc)
    if other:
        raise InputError(f"the records are not of the gearbox the model's twin describes "
                         f"({other}): a twin of another gearbox would read them wrong; add "
                         f"their own twin column (learn.twin.add_twin_columns)")
    bad = one_load_points(table, baseline) if needs_two_loads(desc, measured_slope) else []
    if bad:
        raise InputError("the twin's load slope needs the baseline at two loads or more at "
                         "each speed it reads a record against; the baseline has "
                         + "; ".join(bad[:5]) + (f" (and {len(bad) - 5} more)"
                                                  if len(bad) > 5 else "")
                         + ": commission the machine at a second load there"
                         + ("" if measured_slope else " (or train the resid-path-twin model "
                            "with --twin-reference healthy, which reads one load)"))
    return add_twin_columns(table, baseline, desc)
