"""The simulated twin's dynamic profile (learn.twin) and the twin-referenced residual."""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from learn.baseline import HealthyBaseline, crack_profile
from learn.twin import TwinDescription, add_twin_columns, bearing_force_spectra, dynamic_profile


def _description(hertz: str = "load-dependent", band_hz: float = 12800.0) -> TwinDescription:
    from synth.chain import RecordRequest
    from synth.tvms import MeshModel

    req = RecordRequest(mesh_model=MeshModel(body="rigid", hertz=hertz))
    return replace(TwinDescription.from_request(req), band_hz=band_hz)


def _static_profile(desc: TwinDescription, harmonics: int) -> tuple[np.ndarray, np.ndarray]:
    """|ΔC_hz|² / |C_hz|² of the static compliance 1/k(θ) (the curve resampled on 2^16
    points of a revolution: its piecewise-linear shape, no dynamics), and which harmonics
    the static profile keeps."""
    from learn.baseline import REFERENCE_CRACK
    from synth.crack import Crack
    from synth.tvms import mesh_stiffness

    level, angle, line = REFERENCE_CRACK
    grid = np.arange(2 ** 16) * 2 * np.pi / 2 ** 16
    spectra = []
    for crack in (None, Crack(level_percent=level, angle_deg=angle, limiting_line=line)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            c = mesh_stiffness(desc.pair, crack, torque=10.0,
                               positions_per_period=desc.positions_per_period,
                               model=desc.mesh_model)
        spectra.append(np.fft.rfft(1.0 / np.interp(grid, c.pinion_angle, c.stiffness,
                                                   period=2 * np.pi)))
    o = int(desc.pair.pinion.teeth) * np.arange(1, harmonics + 1)
    return np.abs(spectra[1][o] - spectra[0][o]) ** 2 / np.abs(spectra[0][o]) ** 2, \
        crack_profile(harmonics)[2]


def test_the_dynamic_profile_is_the_static_compliance_profile_at_low_speed():
    """At 5 rpm (mesh frequency 3 Hz, the 12th harmonic 36 Hz, far below the rig's modes:
    dynamic terms ~(36 Hz / f_mode)² < 1e-3) the bearing force is the inertial image of the
    static transmission error, harmonic by harmonic, so φ^dyn_h = |ΔC_hz|²/|C_hz|² of the
    static compliance (a load-independent Hertz term: then the load slope is C itself).
    Tolerance 1 %: what remains is the harmonic balance's truncation of the stiffness's
    jumps (measured: 2-4 % with a 100 Hz band, ≤ 0.4 % with 200 Hz).  At 1200 rpm the
    factors are the dynamics', not 1."""
    desc = _description("constant", band_hz=200.0)
    static, kept = _static_profile(desc, 12)
    kept = kept[:12]
    phi, beta = dynamic_profile(desc, 5.0, 10.0, (6.0, 14.0), 12)
    assert phi[kept] / static[kept] == pytest.approx(np.ones(kept.sum()), rel=0.01)
    assert np.all(beta[kept] >= phi[kept])          # the band holds its mesh order
    fast, _ = dynamic_profile(_description("constant"), 1200.0, 10.0, (6.0, 14.0), 12)
    assert np.max(np.abs(np.log(fast[kept] / static[kept]))) > np.log(2)


def test_the_healthy_reference_is_the_static_profile_at_the_records_own_load():
    """With the load-dependent Hertz term the compliance's harmonics grow less than in
    proportion to the load, so the load slope T·S over 6-14 N m is not the healthy harmonic
    at 10 N m: at 5 rpm (quasi-static, as above) ``reference="healthy"`` reads
    |ΔC_hz(T)|²/|C_hz(T)|² of the static compliance at the record's own 10 N m (the
    independent figure, ``_static_profile``) within the same 1 %, where the slope reads
    about 10 % above it (measured 1.10-1.12); with a constant Hertz term the two agree.
    The healthy reference needs one load only."""
    desc = _description("load-dependent", band_hz=200.0)
    static, kept = _static_profile(desc, 12)
    kept = kept[:12]
    own, own_beta = dynamic_profile(desc, 5.0, 10.0, (), 12, None, "healthy")
    assert own[kept] / static[kept] == pytest.approx(np.ones(kept.sum()), rel=0.01)
    assert np.all(own_beta[kept] >= own[kept])
    slope, _ = dynamic_profile(desc, 5.0, 10.0, (6.0, 14.0), 12)
    assert np.all(slope[kept] / static[kept] > 1.05)
    flat = _description("constant", band_hz=200.0)
    assert dynamic_profile(flat, 5.0, 10.0, (10.0,), 12, None, "healthy")[0][kept] == \
        pytest.approx(dynamic_profile(flat, 5.0, 10.0, (6.0, 14.0), 12)[0][kept], rel=1e-3)
    with pytest.raises(ValueError, match="reference"):
        dynamic_profile(flat, 5.0, 10.0, (10.0,), 12, None, "secant")


def test_the_profile_is_nan_above_the_band_and_needs_two_loads():
    desc = _description(band_hz=2000.0)             # 1000 rpm: mesh 600 Hz, 3 bands
    phi, beta = dynamic_profile(desc, 1000.0, 10.0, (6.0, 14.0), 6)
    assert np.isfinite(phi[:2]).all() and np.isnan(phi[3:]).all() and np.isnan(beta[3:]).all()
    with pytest.raises(ValueError, match="two loads"):
        dynamic_profile(desc, 1000.0, 10.0, (10.0,), 6)


def _twin_table(desc, gain_of_order, errors, p=2048, h=20, mesh_errors=None):
    """Records of one machine at 1000 rpm made of the twin's own pinion bearing force
    (perfect gears) through a transfer path ``gain_of_order`` (complex gain per order) plus
    a load-independent error spectrum: healthy at 6 / 10 / 14 N m (repeat 0, the baseline),
    healthy and with the reference crack at 10 N m (repeat 1).  ``mesh_errors``
    (:class:`synth.errors.MeshErrors`): gears with those errors instead, their loaded mesh
    (:func:`learn.twin.bearing_force_spectra` ``errors``)."""
    from learn.baseline import REFERENCE_CRACK
    from synth.crack import Crack

    level, angle, line = REFERENCE_CRACK
    crack = Crack(level_percent=level, angle_deg=angle, limiting_line=line)
    cases = [(6.0, None, 0), (10.0, None, 0), (14.0, None, 0), (10.0, None, 1), (10.0, crack, 1)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        F, P = bearing_force_spectra(desc, 1000.0, [c for _, c, _ in cases],
                                     [t for t, _, _ in cases], mesh_errors)
    assert P == 1                                   # 36:36: errors too repeat every turn
    size = p // 2 + 1
    rows = []
    for i, (T, c, rep) in enumerate(cases):
        spec = np.zeros(size, dtype=complex)
        m = min(size, F.shape[1])
        spec[:m] = F[i, :m]
        spec = gain_of_order * spec + errors
        rows.append({"scenario_id": f"r{i}", "seed": i, "repeat": rep, "machine_id": "m0",
                     "rpm": 1000.0, "torque_nm": T, "crack_level_pct": 0.0 if c is None else 30.0,
                     "ord_tsa": np.fft.irfft(spec, n=p), "ord_tsa_noise": np.full(h, 1e-30),
                     "f0": 1.0})
    return pd.DataFrame(rows)


def test_the_twin_feature_reads_one_for_the_twin_whatever_the_path():
    """Records that are the twin's own response seen through two transfer paths (a random
    gain per order; the second hardly passes the third harmonic, whose resonance at 1000 rpm
    dominates the static version's least-squares weights on the first) with gear-error
    lines: ``b_resid_twin`` reads the reference crack as 1 and a healthy record as 0 on
    both (path and errors cancel at each mesh order, the dynamic factor is the twin's),
    where the static profile's ``b_resid_stiffness`` reads another value on each path.
    With a path flat within each band (one gain per band) the band version reads 1 too."""
    desc = _description()
    rng = np.random.default_rng(3)
    size, z = 1025, 36
    o = np.arange(size)
    errors = 1e-3 * (rng.standard_normal(size) + 1j * rng.standard_normal(size))
    errors[0] = 0
    readings = []
    for seed in (1, 2):
        g = np.random.default_rng(seed)
        per_order = g.lognormal(0, 1, size) * np.exp(2j * np.pi * g.random(size))
        if seed == 2:           # a path that hardly passes the third mesh harmonic
            per_order[(o >= 2.5 * z) & (o < 3.5 * z)] *= 1e-3
        t = _twin_table(desc, per_order, errors * per_order)
        base, rest = t[t.repeat == 0], t[t.repeat == 1]
        rest = add_twin_columns(rest, base, desc)
        got = HealthyBaseline.from_table(base, ["f0"]).reference(rest, noise=True,
                                                                  stiffness=True, twin=True)
        assert got["b_resid_twin"].to_numpy() == pytest.approx([0.0, 1.0], abs=1e-6)
        readings.append(got["b_resid_stiffness"].iloc[1])
        per_band = g.lognormal(0, 1, 30)[np.floor(o / z + 0.5).astype(int)]
        t = _twin_table(desc, per_band, errors * per_band)
        base, rest = t[t.repeat == 0], t[t.repeat == 1]
        got = HealthyBaseline.from_table(base, ["f0"]).reference(
            add_twin_columns(rest, base, desc), noise=True, twin=True)
        assert got["b_resid_twin_band"].to_numpy() == pytest.approx([0.0, 1.0], abs=1e-6)
    assert abs(np.log(readings[0] / readings[1])) > 0.1


# sklearn's univariate F-test divides by a zero within-class variance on this tiny table
@pytest.mark.filterwarnings("ignore:divide by zero:RuntimeWarning")
def test_the_twin_feature_set_trains_and_says_what_it_needs():
    """``resid-snr-twin``: the ``resid-snr`` design plus the twin features; a table without
    the twin column gets a clear error, not a traceback."""
    from learn import baseline as bl
    from learn.models import train
    from synth.exceptions import InputError

    desc = _description()
    t = _twin_table(desc, np.ones(1025), np.zeros(1025))
    t = pd.concat([t, t.iloc[3:].assign(repeat=2, seed=[7, 8], scenario_id=["a", "b"])],
                  ignore_index=True)
    rng = np.random.default_rng(0)          # a residual of healthy records that is not 0
    t["ord_tsa"] = [a + 1e-9 * rng.standard_normal(a.size) for a in t["ord_tsa"]]
    base, rest = t[t.repeat == 0], t[t.repeat > 0]
    rest_t = add_twin_columns(rest, base, desc)
    model = train(rest_t, kind="rf-balanced", search=False, mode="baseline", baseline=base,
                  features=["f0"], feature_set="resid-snr-twin")
    assert model.reads_twin and model.design_names[-2:] == list(bl.TWIN_FEATURES)
    hb = HealthyBaseline.from_table(base, ["f0"])
    assert model.predict_class(rest_t, hb).shape == (len(rest_t),)
    with pytest.raises(InputError, match="twin_profile"):
        model.predict_class(rest, hb)


def test_gearcm_run_refuses_the_twin_set_on_a_one_load_baseline():
    """The quick spec has one load: the twin's slope cannot be fitted, and the run says so
    before training instead of failing on NaN features."""
    from learn.commands.run import _with_twin
    from synth.app.cli import UserError

    t = _twin_table(_description(), np.ones(1025), np.zeros(1025))
    one_load = t[t.torque_nm == 10.0]
    with pytest.raises(UserError, match="two loads") as err:
        _with_twin(one_load, _description())
    # the message names the point to commission again, as predict's does
    assert "rpm: 10 N m only" in str(err.value)


def test_the_description_is_plain_data_and_comes_back_equal():
    """A gearbox unlike the defaults (elastic body with bores, another rig, another mesh
    model) survives to_dict / from_dict equal (so the cached profiles are shared), holds
    builtins only, and a damaged one is a clear error."""
    from synth.chain import RecordRequest
    from synth.dynamics import DynamicsParams
    from synth.exceptions import InputError
    from synth.params import paper_pair
    from synth.tvms import MeshModel

    pair = paper_pair(teeth=31, face_width=12e-3)
    req = RecordRequest(pair=pair, mesh_model=MeshModel(body="elastic", hertz="constant"),
                        dynamics=DynamicsParams.from_pair(pair, bearing_stiffness=5e7))
    desc = TwinDescription.from_request(req)
    d = desc.to_dict()

    def builtins_only(v) -> bool:
        if isinstance(v, dict):
            return all(isinstance(k, str) and builtins_only(x) for k, x in v.items())
        return v is None or type(v) in (str, int, float, bool)

    assert builtins_only(d)
    back = TwinDescription.from_dict(d)
    assert back == desc and hash(back) == hash(desc)
    assert back.pair.pinion.teeth == 31 and back.dynamics.bearing_stiffness == 5e7
    with pytest.raises(InputError, match="twin description"):
        TwinDescription.from_dict({**d, "dynamics": {**d["dynamics"], "mass": 1.0}})
    with pytest.raises(InputError, match="twin description"):
        TwinDescription.from_dict({k: v for k, v in d.items() if k != "pair"})


def _twin_model_table():
    """The records of :func:`_twin_table` with two more scored ones, a residual that is not
    0 on healthy records, and machine 'm0' commissioned at 6 / 10 / 14 N m (repeat 0)."""
    t = _twin_table(_description(), np.ones(1025), np.zeros(1025))
    t = pd.concat([t, t.iloc[3:].assign(repeat=2, seed=[7, 8], scenario_id=["a", "b"])],
                  ignore_index=True)
    rng = np.random.default_rng(0)
    t["ord_tsa"] = [a + 1e-9 * rng.standard_normal(a.size) for a in t["ord_tsa"]]
    t["scenario_index"] = np.arange(len(t))
    return t


@pytest.mark.filterwarnings("ignore:divide by zero:RuntimeWarning")
def test_a_twin_model_file_predicts_a_table_without_the_twin_column(tmp_path):
    """A model of ``resid-snr-twin`` keeps its twin through a skops file (no new trusted
    type) and ``gearcm predict`` on a table without the twin column gives what it gives
    on the table with the column as ``gearcm run`` adds it; a baseline with one load at
    the records' speed is a clear error, not a NaN feature."""
    from learn.baseline import TWIN_COLUMN, HealthyBaseline, split_baseline
    from learn.commands.predict import predict_files
    from learn.commands.run import _with_twin
    from learn.models import train
    from learn.persist import load_model, save_model, untrusted_types
    from synth.exceptions import InputError

    desc = _description()
    t = _twin_model_table()
    with_cols = _with_twin(t, desc)                        # gearcm run's path
    base, rest = split_baseline(with_cols, "repeat0")
    model = train(rest, kind="rf-balanced", search=False, mode="baseline", baseline=base,
                  features=["f0"], feature_set="resid-snr-twin", twin=desc)
    path = save_model(model, tmp_path / "twin.skops")
    assert untrusted_types(path) == []
    loaded = load_model(path)
    assert loaded.twin == desc.to_dict() and loaded.twin_description == desc

    # the design itself: the twin columns computed from the file's description are the run's
    hb = HealthyBaseline.from_table(base, ["f0"])
    plain = rest.drop(columns=[TWIN_COLUMN])
    X = loaded.design_matrix(plain, hb)
    np.testing.assert_array_equal(X, model.design_matrix(rest, hb))
    twin_cols = [loaded.design_names.index(n) for n in ("b_resid_twin", "b_resid_twin_band")]
    assert np.isfinite(X[:, twin_cols]).all()
    cracked = rest["crack_level_pct"].to_numpy() > 0
    assert X[cracked, twin_cols[0]] == pytest.approx(1.0, abs=0.05)   # the twin's own crack

    # gearcm predict MODEL DATA: the same predictions with and without the column
    t.to_parquet(tmp_path / "plain.parquet")
    with_cols.to_parquet(tmp_path / "with.parquet")
    got = predict_files(path, tmp_path / "plain.parquet", tmp_path / "p1")
    ref = predict_files(path, tmp_path / "with.parquet", tmp_path / "p2")
    assert got["n_records"] == ref["n_records"] == len(rest)
    pd.testing.assert_frame_equal(pd.read_parquet(got["predictions"]),
                                  pd.read_parquet(ref["predictions"]))

    # a baseline with one load at the records' speed: the twin has no slope to read
    with pytest.raises(InputError, match=r"two loads or more.*1000 rpm: 10 N m only"):
        predict_files(path, tmp_path / "plain.parquet", tmp_path / "p3",
                      baseline=_one_load(base, tmp_path))
    # records of another gearbox or sampling rate than the twin's are refused
    with pytest.raises(InputError, match="pinion_teeth 31 against 36"):
        loaded.design_matrix(plain.assign(pinion_teeth=31), hb)
    with pytest.raises(InputError, match="fs_hz 51200 against 25600"):
        loaded.design_matrix(plain.assign(fs_hz=51200.0), hb)
    np.testing.assert_array_equal(loaded.design_matrix(plain.assign(fs_hz=25600.0), hb), X)
    # a model without a stored twin says what the table lacks
    model.twin = None
    with pytest.raises(InputError, match="no 'twin_profile' column"):
        model.design_matrix(plain, hb)


def _one_load(base, tmp_path):
    path = tmp_path / "one-load.parquet"
    base[base.torque_nm == 10.0].drop(columns=["twin_profile"]).to_parquet(path)
    return path


def test_an_old_model_file_without_a_twin_still_reads():
    """Model dicts written before the twin was stored (no ``twin`` key) load with none, and
    models of other feature sets write no key (their files are as before)."""
    from learn.models import TrainedModel

    t = _twin_model_table()
    base, rest = t[t.repeat == 0], t[t.repeat > 0]
    from learn.models import train

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        model = train(rest, kind="rf", search=False, mode="baseline", baseline=base,
                      features=["f0"], feature_set="resid-snr")
    d = model.to_dict()
    assert "twin" not in d
    assert TrainedModel.from_dict(d).twin is None


@pytest.mark.filterwarnings("ignore:divide by zero:RuntimeWarning")
def test_gearcm_evaluate_computes_the_twin_column_as_gearcm_run_does(tmp_path):
    """``gearcm evaluate`` of a twin model on a table without the column: the column it
    computes (the refitted recipes of the splits read the table's) is the run's, value for
    value, and the saved model's scores are those on the run's table."""
    from learn.baseline import TWIN_COLUMN, split_baseline
    from learn.commands import evaluate as ev
    from learn.commands.run import _with_twin
    from learn.models import train
    from learn.persist import save_model

    desc = _description()
    t = _twin_model_table()
    with_cols = _with_twin(t, desc)
    base, rest = split_baseline(with_cols, "repeat0")
    model = train(rest, kind="rf-balanced", search=False, mode="baseline", baseline=base,
                  features=["f0"], feature_set="resid-snr-twin", twin=desc)
    got = ev._with_twin(model, t, "auto")
    assert np.array_equal(np.stack(got[TWIN_COLUMN]), np.stack(with_cols[TWIN_COLUMN]),
                          equal_nan=True)
    path = save_model(model, tmp_path / "twin.skops")
    t.to_parquet(tmp_path / "plain.parquet")
    with_cols.to_parquet(tmp_path / "with.parquet")
    reports = [ev.evaluate_files(path, tmp_path / f"{name}.parquet", tmp_path / f"r-{name}",
                                 split="none", importance_repeats=0)
               for name in ("plain", "with")]
    for key in ("n", "macro_f1", "mae_pct", "confusion"):
        assert reports[0][key] == reports[1][key]


@pytest.mark.filterwarnings("ignore:divide by zero:RuntimeWarning")
def test_gearcm_train_stores_the_twin_of_its_spec(tmp_path):
    """``gearcm train --feature-set resid-snr-twin --twin-spec SPEC`` on a table without the
    twin column: the model holds the spec's twin and predicts the table; the option with
    another feature set is refused."""
    from learn.commands.predict import predict_files
    from learn.commands.train import train_features
    from learn.persist import load_model
    from synth.dataset.spec import load_spec
    from synth.exceptions import InputError
    from synth.resources import QUICK_RUN_SPEC, data_path

    spec = data_path(QUICK_RUN_SPEC)
    _twin_model_table().to_parquet(tmp_path / "plain.parquet")
    kw = dict(mode="baseline", feature_list=["f0"], search=False, baseline_select="repeat0",
              group_by="rpm", twin_spec=spec)
    train_features(tmp_path / "plain.parquet", tmp_path / "m",
                   feature_set="resid-snr-twin", **kw)
    model = load_model(tmp_path / "m")
    assert model.twin_description == TwinDescription.from_spec(load_spec(spec))
    got = predict_files(tmp_path / "m", tmp_path / "plain.parquet", tmp_path / "p")
    assert got["n_records"] == 4
    with pytest.raises(InputError, match="--twin-spec goes with"):
        train_features(tmp_path / "plain.parquet", tmp_path / "n",
                       feature_set="resid-snr", **kw)
    # --twin-reference is stored with the twin, and needs one
    train_features(tmp_path / "plain.parquet", tmp_path / "h", feature_set="resid-path-twin",
                   twin_reference="healthy", **kw)
    assert load_model(tmp_path / "h").twin_description.reference == "healthy"
    with pytest.raises(InputError, match="--twin-reference goes with --twin-spec"):
        train_features(tmp_path / "plain.parquet", tmp_path / "k", feature_set="resid-path",
                       twin_reference="healthy", **{**kw, "twin_spec": None})


def _machine_errors(grade: float = 6.0, seed: int = 5):
    from synth.errors import MeshErrors, draw_gear_errors

    pair = _description().pair
    rng = np.random.default_rng(seed)
    return MeshErrors(draw_gear_errors(pair.pinion, grade, rng),
                      draw_gear_errors(pair.gear, grade, rng))


def test_a_twin_told_the_machines_errors_reads_its_crack_as_the_reference():
    """Records of gears with ISO grade 6 errors (their loaded mesh, harmonic balance) through
    a random path: the twin told those errors (``add_twin_columns`` ``errors``) reads the
    reference crack 1 and the healthy record 0, to the solver's precision, where the
    perfect-gear twin reads it otherwise (the errors change how the mesh turns the crack
    into force: 0.80 here); a machine the mapping does not name gets the perfect
    twin, bit for bit."""
    desc = _description()
    errors = _machine_errors()
    g = np.random.default_rng(1)
    path = g.lognormal(0, 1, 1025) * np.exp(2j * np.pi * g.random(1025))
    t = _twin_table(desc, path, np.zeros(1025), mesh_errors=errors)
    base, rest = t[t.repeat == 0], t[t.repeat == 1]
    told = add_twin_columns(rest, base, desc, errors={"m0": errors})
    ref = HealthyBaseline.from_table(base, ["f0"])
    got = ref.reference(told, noise=True, twin=True)["b_resid_twin"].to_numpy()
    assert got == pytest.approx([0.0, 1.0], abs=1e-6)
    perfect = ref.reference(add_twin_columns(rest, base, desc), noise=True, twin=True)
    assert abs(np.log(perfect["b_resid_twin"].iloc[1])) > np.log(1.1)
    other = add_twin_columns(rest, base, desc, errors={"m9": errors})
    assert np.array_equal(np.stack(other["twin_profile"]),
                          np.stack(add_twin_columns(rest, base, desc)["twin_profile"]))


def test_the_twin_of_a_gearbox_spec_refuses_records_of_another_rig(tmp_path):
    """A twin made from a spec with a ``[gearbox]`` keeps that gearbox's fingerprint (and
    files written before it kept one still read, with none); records whose
    ``gearbox_hash`` is another rig's — same tooth counts and rate, other dynamics — are
    refused, the twin's own rig's are read."""
    from learn.baseline import TWIN_COLUMN, split_baseline
    from learn.twin import ensure_twin_columns
    from synth.dataset import loads_spec
    from synth.exceptions import InputError

    spec = loads_spec('gearbox = ["paper"]\n[dataset]\nname = "one rig"\nseed = 7\n'
                      '[parameters]\ncrack_level_pct = [0]\nrpm = [1000]\ntorque_nm = [10]\n')
    desc = TwinDescription.from_spec(spec)
    assert desc.gearbox_hash == spec.scenarios()[0].gearbox.fingerprint != ""
    assert TwinDescription.from_dict(desc.to_dict()) == desc
    old = {k: v for k, v in desc.to_dict().items() if k != "gearbox_hash"}
    assert TwinDescription.from_dict(old) == replace(desc, gearbox_hash="")

    t = _twin_model_table()
    assert TWIN_COLUMN not in t.columns
    base, rest = split_baseline(t, "repeat0")
    own = ensure_twin_columns(rest.assign(gearbox_hash=desc.gearbox_hash), base, desc)
    assert np.isfinite(np.stack(own[TWIN_COLUMN].to_numpy())).all()
    with pytest.raises(InputError, match=f"gearbox_hash 0123456789abcdef against "
                                         f"{desc.gearbox_hash}"):
        ensure_twin_columns(rest.assign(gearbox_hash="0123456789abcdef"), base, desc)
    # a twin without a fingerprint (a spec without [gearbox]) cannot tell: tooth counts only
    ensure_twin_columns(rest.assign(gearbox_hash="0123456789abcdef"), base,
                        replace(desc, gearbox_hash=""))


@pytest.mark.filterwarnings("ignore:divide by zero:RuntimeWarning")
def test_the_path_twin_feature_set_is_resid_path_with_its_column_and_keeps_its_twin(tmp_path):
    """``resid-path-twin``: the ``resid-path`` design plus ``b_resid_path_twin`` (last), none
    of the mesh-order twin features; the model stores its twin, so a table without the twin
    column gives the same design after a skops round trip; a model without a stored twin
    says what the table lacks."""
    from learn import baseline as bl
    from learn.baseline import TWIN_COLUMN, split_baseline
    from learn.commands.run import _with_twin
    from learn.models import train
    from learn.persist import load_model, save_model
    from synth.exceptions import InputError

    desc = _description()
    t = _twin_model_table()
    with_cols = _with_twin(t, desc, "resid-path-twin")
    base, rest = split_baseline(with_cols, "repeat0")
    model = train(rest, kind="rf-balanced", search=False, mode="baseline", baseline=base,
                  features=["f0"], feature_set="resid-path-twin", twin=desc)
    path = train(rest, kind="rf-balanced", search=False, mode="baseline", baseline=base,
                 features=["f0"], feature_set="resid-path")
    assert model.design_names == path.design_names + list(bl.PATH_TWIN_FEATURES)
    assert model.reads_twin and model.reads_path_twin and not model.reads_twin_residual
    assert not path.reads_twin
    loaded = load_model(save_model(model, tmp_path / "m.skops"))
    hb = HealthyBaseline.from_table(base, ["f0"])
    plain = rest.drop(columns=[TWIN_COLUMN])
    X = loaded.design_matrix(plain, hb)
    np.testing.assert_array_equal(X, model.design_matrix(rest, hb))
    col = X[:, model.design_names.index("b_resid_path_twin")]
    cracked = rest["crack_level_pct"].to_numpy() > 0
    assert col[cracked].min() > 1e6 * np.abs(col[~cracked]).max()
    model.twin = None
    with pytest.raises(InputError, match="no 'twin_profile' column"):
        model.design_matrix(plain, hb)


def test_the_path_twin_feature_reads_one_for_the_twin_through_any_band_flat_path():
    """The twin's own records (perfect gears, a load-independent Hertz term, so that the
    bearing force is proportional to the load and T S^tw_hz = F_hz(T)) through two paths
    flat within each band: the crack's excess in band h is |g_h|² Σ_o |ΔF_o|² and the
    template β^dyn_h B_h the same, so ``b_resid_path_twin`` reads the reference crack as 1 and
    a healthy record as 0 on both, where ``b_resid_path_ls`` (the template B_h alone) reads
    another value on each path."""
    desc = _description("constant")
    o, z = np.arange(1025), 36
    ls = []
    for seed in (1, 2):
        per_band = np.random.default_rng(seed).lognormal(0, 1, 30)[
            np.floor(o / z + 0.5).astype(int)]
        t = _twin_table(desc, per_band, np.zeros(1025))
        base, rest = t[t.repeat == 0], t[t.repeat == 1]
        got = HealthyBaseline.from_table(base, ["f0"]).reference(
            add_twin_columns(rest, base, desc), noise=True, path=True, path_twin=True)
        assert got["b_resid_path_twin"].to_numpy() == pytest.approx([0.0, 1.0], abs=1e-9)
        ls.append(got["b_resid_path_ls"].iloc[1])
    assert abs(np.log(ls[0] / ls[1])) > 0.1


def test_the_healthy_reference_reads_one_for_the_twin_on_a_baseline_at_one_load():
    """With the load-dependent Hertz term (the default mesh) the twin's bearing force is not
    proportional to the load, so the load slope's T S^tw_hz is not F_hz(T) and the slope
    reference reads the twin's own reference crack off 1 (measured about 0.9); the healthy
    reference divides by F^0_hz(T) itself, the same healthy harmonic the record's baseline
    holds through the path, and reads it as 1 (and a healthy record as 0) through any
    band-flat path, with the baseline commissioned at the record's load only, where the
    slope reference has no reading."""
    from learn.twin import ensure_twin_columns
    from synth.exceptions import InputError

    slope = _description()
    healthy = replace(slope, reference="healthy")
    o, z = np.arange(1025), 36
    for seed in (1, 2):
        per_band = np.random.default_rng(seed).lognormal(0, 1, 30)[
            np.floor(o / z + 0.5).astype(int)]
        t = _twin_table(slope, per_band, np.zeros(1025))
        base, rest = t[t.repeat == 0], t[t.repeat == 1]
        one = base[base.torque_nm == 10.0]
        got = HealthyBaseline.from_table(one, ["f0"]).reference(
            ensure_twin_columns(rest, one, healthy), noise=True, path=True, path_twin=True)
        assert got["b_resid_path_twin"].to_numpy() == pytest.approx([0.0, 1.0], abs=1e-9)
        off = HealthyBaseline.from_table(base, ["f0"]).reference(
            add_twin_columns(rest, base, slope), noise=True, path=True, path_twin=True)
        assert abs(off["b_resid_path_twin"].iloc[1] - 1.0) > 0.05
    with pytest.raises(InputError, match="two loads.*--twin-reference healthy"):
        ensure_twin_columns(rest, one, slope)
    # the mesh-order twin residual reads the baseline's measured slope: two loads still
    with pytest.raises(InputError, match="two loads") as err:
        ensure_twin_columns(rest, one, healthy, measured_slope=True)
    assert "--twin-reference" not in str(err.value)


def test_gearcm_run_takes_the_healthy_twin_on_a_one_load_baseline():
    """``--twin-reference healthy``: resid-path-twin's column on a one-load baseline (the
    quick spec's, the held-out SNR and crack-model sets', a user's); resid-snr-twin, which
    reads the baseline's own slope, is still refused; the reference goes with a twin set."""
    from learn.baseline import TWIN_COLUMN
    from learn.commands.run import _with_twin, main_job
    from synth.app.cli import UserError

    healthy = replace(_description(), reference="healthy")
    t = _twin_table(healthy, np.ones(1025), np.zeros(1025))
    one_load = t[t.torque_nm == 10.0]
    got = _with_twin(one_load, healthy, "resid-path-twin")
    assert np.isfinite(np.stack(got[TWIN_COLUMN].to_numpy())[:, :3]).all()
    with pytest.raises(UserError, match="two loads"):
        _with_twin(one_load, healthy, "resid-snr-twin")
    with pytest.raises(UserError, match="--twin-reference goes with"):
        main_job(None, Path("unused"), feature_set="resid-path", twin_reference="healthy")


def test_the_twin_reference_is_stored_with_the_description():
    desc = replace(_description(), reference="healthy")
    assert TwinDescription.from_dict(desc.to_dict()) == desc
    old = {k: v for k, v in desc.to_dict().items() if k != "reference"}
    assert TwinDescription.from_dict(old).reference == "slope"
    with pytest.raises(ValueError, match="twin reference"):
        replace(desc, reference="secant")
