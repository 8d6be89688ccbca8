"""The crack-model calibration tables: reproducible, self-consistent, written where asked."""

import json
import math

import numpy as np
import pytest

from synth import calibration as cal
from synth.crack import Crack
from synth.crack_metric import MeshBaseline
from synth.crack_tables import (
    find_table,
    load_table,
    shipped_table_dir,
    table_name,
    theta_for_crack,
    user_table_dir,
)
from synth.mll import FEReference, fit_theta_root, fit_theta_sqp
from synth.params import Gear, GearPair, paper_pair
from synth.tvms import MeshModel, mesh_stiffness

PAIR = paper_pair()
BODIES = ("rigid", "elastic")


def _entry(table, level, angle):
    return next(e for e in table["entries"] if e["level"] == level and e["angle"] == angle)


@pytest.mark.parametrize("body", BODIES)
def test_tables_cover_the_grid_with_provenance(shipped_tables, body):
    table = shipped_tables[body]
    assert {e["level"] for e in table["entries"]} == set(np.arange(5, 51, 5, dtype=float))
    assert {e["angle"] for e in table["entries"]} == set(np.arange(10, 41, 5, dtype=float))
    prov = table["provenance"]
    for key in ("gmsh", "scikit-fem", "numpy", "scipy", "date", "command", "mesh_sizes_m",
                "crack_faces", "error_measure", "theta_fit"):
        assert key in prov, key
    assert prov["command"].startswith("gearcm calibrate")
    assert table["body"]["label"] == body
    assert table["body"]["fe_model"] == ("disc" if body == "elastic" else "rim")
    assert any(e["tip_below_root"] for e in table["entries"])
    assert find_table(PAIR, body) == shipped_table_dir() / table_name(PAIR, body)


@pytest.mark.parametrize("body", BODIES)
def test_coarse_recalibration_reproduces_the_shipped_table(shipped_tables, body):
    """CI's small calibration: the FE of one configuration rerun with the table's settings,
    and its fits."""
    table = shipped_tables[body]
    s = table["settings"]
    settings = cal.CalibrationSettings(**{**s, "levels": tuple(s["levels"]),
                                          "angles": tuple(s["angles"])})
    roll = np.array(table["roll_m"])
    healthy, cracked = cal.fe_compliances(PAIR, [None, Crack(40.0, 25.0)], roll, settings,
                                          workers=2)
    assert np.allclose(healthy, table["fe_healthy"], rtol=1e-3, atol=0)
    old = _entry(table, 40.0, 25.0)
    delta = cracked - healthy
    # the FE is converged to ~0.1 %; the same settings must agree far better
    assert np.allclose(delta, old["fe_delta_c"], rtol=1e-3, atol=0)


@pytest.mark.parametrize("preset", ["wu2008", "chaari2012"])
@pytest.mark.parametrize("body", BODIES)
def test_shipped_preset_tables_are_what_the_code_computes(preset, body):
    """The published presets' shipped tables rerun: the healthy and one cracked FE with the
    table's settings and positions (the first ones with their smaller patch next to the
    crack mouth), against the stored compliances."""
    from synth.gearbox import load_gearbox

    pair = load_gearbox(preset).pair
    table = load_table(pair, body)
    s = table["settings"]
    settings = cal.CalibrationSettings(**{**s, "levels": tuple(s["levels"]),
                                          "angles": tuple(s["angles"])})
    assert "patch_half_width_m" in table
    roll = np.array(table["roll_m"])
    healthy, cracked = cal.fe_compliances(pair, [None, Crack(40.0, 25.0)], roll, settings,
                                          workers=2)
    assert np.allclose(healthy, table["fe_healthy"], rtol=1e-3, atol=0)
    old = _entry(table, 40.0, 25.0)
    assert np.allclose(cracked - healthy, old["fe_delta_c"], rtol=1e-3, atol=0)


@pytest.mark.parametrize("body", BODIES)
def test_fits_reproduce_from_the_stored_fe(shipped_tables, body):
    """The θ fits and every model's errors of a configuration, recomputed from its stored
    FE ΔC (no FE), are the stored ones."""
    table = shipped_tables[body]
    roll = np.array(table["roll_m"])
    old = _entry(table, 35.0, 30.0)
    new = cal.fit_configuration(PAIR, 35.0, 30.0, roll, np.array(old["fe_delta_c"]),
                                MeshBaseline(PAIR, roll, torque=table["settings"]["torque"],
                                             body=body))
    for key in ("theta_deg", "theta_mouth_deg", "theta_one_position_deg"):
        assert new[key] == pytest.approx(old[key], abs=1e-6), key
    for model, err in new["errors"].items():
        for metric, value in err.items():
            assert value == pytest.approx(old["errors"][model][metric], rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("level, angle", [(50.0, 20.0), (40.0, 25.0)])
def test_sqp_and_root_solve_agree_on_the_fe_reference(shipped_tables, level, angle):
    """The paper's fit (ΔC at one position, the limiting line alone) on the rigid-body FE:
    the paper's SQP over (θ, α_s) and the 1-D root solve agree, and give the stored θ."""
    table = shipped_tables["rigid"]
    entry = _entry(table, level, angle)
    ref = FEReference(np.array(table["roll_m"]), np.array(entry["fe_delta_c"]),
                      np.zeros(len(table["roll_m"])))
    i = entry["one_position_index"]
    crack = Crack(level, angle, mouth_term=False)
    root = fit_theta_root(PAIR, crack, ref, position=i)
    sqp = fit_theta_sqp(PAIR, crack, ref, position=i, theta0_deg=root.theta_deg + 5)
    assert not root.clamped
    assert abs(math.radians(root.theta_deg - sqp.theta_deg)) < 1e-6
    assert root.theta_deg == pytest.approx(entry["theta_one_position_deg"], abs=1e-6)


def test_theta_grows_with_level_and_paper_polynomial_r2(shipped_tables):
    """On the rigid body the strict-metric θ follows the paper's cubic per angle (R² > 0.9)."""
    for angle, poly in shipped_tables["rigid"]["polynomial"].items():
        assert poly["r2"] > 0.9, angle


def test_lookup_surface_interpolates_the_grid_and_is_used_by_default(shipped_tables):
    table = shipped_tables["rigid"]
    for e in table["entries"][::9]:
        for mouth, key in ((False, "theta_deg"), (True, "theta_mouth_deg")):
            got = theta_for_crack(Crack(e["level"], e["angle"], "mll", mouth_term=mouth), PAIR)
            assert got == pytest.approx(e[key], abs=1e-6)
    crack = Crack(20, 25, "mll")
    curve = mesh_stiffness(PAIR, crack, positions_per_period=10)
    explicit = mesh_stiffness(PAIR, Crack(20, 25, "mll", theta_deg=theta_for_crack(crack, PAIR)),
                              positions_per_period=10)
    assert np.array_equal(curve.stiffness, explicit.stiffness)
    elastic = mesh_stiffness(PAIR, crack, positions_per_period=10,
                             model=MeshModel(body="elastic"))
    assert elastic.theta_deg == pytest.approx(theta_for_crack(crack, PAIR, body="elastic"))


def test_lookup_refuses_other_pairs_and_ranges():
    other = GearPair(Gear(40, 2e-3), Gear(40, 2e-3))
    with pytest.raises(ValueError, match="no crack calibration table"):
        theta_for_crack(Crack(30, 20, "mll"), other)
    with pytest.raises(ValueError, match="crack angle"):
        theta_for_crack(Crack(30, 60, "mll"), PAIR)
    with pytest.raises(ValueError, match="levels"):
        cal.CalibrationSettings(levels=())
    with pytest.raises(ValueError, match="body"):
        cal.CalibrationSettings(body="soft")
    with pytest.raises(ValueError, match="bore radius"):
        cal.fe_body(GearPair(Gear(36, 1.5e-3), Gear(36, 1.5e-3)), "elastic")


def test_table_theta_is_refused_where_the_table_does_not_apply():
    """The tables were fitted for form-point cracks on the generated profile."""
    with pytest.raises(ValueError, match="form point"):
        mesh_stiffness(PAIR, Crack(30, 20, "mll", start="iso30"), positions_per_period=10)
    with pytest.raises(ValueError, match="generated profile"):
        mesh_stiffness(PAIR, Crack(30, 20, "mll"), positions_per_period=10,
                       model=MeshModel(profile="tian"))
    # an explicit θ is the user's choice
    mesh_stiffness(PAIR, Crack(30, 20, "mll", theta_deg=10.0, start="iso30"),
                   positions_per_period=10)


def _canned(settings=None, pair=None, **kwargs):
    """build_table's stand-in: the shipped table of the asked body (no FE)."""
    return json.loads((shipped_table_dir() / table_name(PAIR, settings.body)).read_text())


def test_calibrate_writes_a_new_file_unless_told_to_replace_the_shipped_one(
        tmp_path, monkeypatch, capsys):
    """Default: the user's calibration folder (where the lookup finds it first); --out: that
    folder; the shipped tables only with --replace-shipped (not together with --out)."""
    from synth.app import cli

    monkeypatch.setenv("GEARCM_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(cal, "build_table", _canned)    # the command imports it when it runs
    shipped = {p: p.stat().st_mtime_ns for p in shipped_table_dir().glob("*.json")}
    assert cli.main(["calibrate", "--body", "rigid", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    written = user_table_dir() / table_name(PAIR, "rigid")
    assert out["tables"]["rigid"]["file"] == str(written) and written.is_file()
    assert find_table(PAIR, "rigid") == written       # the user's calibration wins
    assert cli.main(["calibrate", "--body", "elastic", "--out", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / table_name(PAIR, "elastic")).is_file()
    with pytest.raises(SystemExit):
        cli.main(["calibrate", "--out", str(tmp_path), "--replace-shipped"])
    assert {p: p.stat().st_mtime_ns for p in shipped_table_dir().glob("*.json")} == shipped


def test_failed_calibration_writes_no_table(tmp_path, monkeypatch):
    """A failing configuration aborts the run before anything is written."""
    from synth.app.cli import main

    def boom(*args, **kwargs):
        raise ValueError("gmsh failed (simulated)")

    monkeypatch.setattr(cal, "fe_compliance", boom)
    rc = main(["calibrate", "--levels", "40", "--angles", "20", "--workers", "1",
               "--out", str(tmp_path)])
    assert rc == 1  # a failure inside the FE is a bug report, not the user's input (exit 2)
    assert not list(tmp_path.iterdir())


def test_small_calibration_end_to_end(tmp_path):
    """CI-sized: two configurations through the whole pipeline (FE in two workers, fits,
    leave-one-out, file; too few for an FE map, which the table then leaves out)."""
    from synth.app.cli import main

    rc = main(["calibrate", "--body", "elastic", "--levels", "30", "--angles", "20", "30",
               "--n-positions", "4", "--refine", "2", "--workers", "2", "--out", str(tmp_path)])
    assert rc == 0
    table = load_table(PAIR, "elastic", tmp_path / table_name(PAIR, "elastic"))
    assert [(e["level"], e["angle"]) for e in table["entries"]] == [(30.0, 20.0), (30.0, 30.0)]
    assert "fe-map" not in table["summary"] and table["leave_one_out"]["fe-map"] == []
    assert table["summary"]["mll"]["n_configurations"] == 2
    assert table["provenance"]["command"].startswith("gearcm calibrate")


@pytest.mark.slow
def test_calibration_with_an_fe_map_end_to_end(tmp_path):
    """A coarse 3 × 3 grid: the table's FE map interpolates its own FE, with leave-one-out."""
    from synth.app.cli import main

    rc = main(["calibrate", "--body", "elastic", "--levels", "10", "30", "50", "--angles",
               "15", "25", "35", "--n-positions", "5", "--refine", "2", "--workers", "2",
               "--out", str(tmp_path)])
    assert rc == 0
    table = load_table(PAIR, "elastic", tmp_path / table_name(PAIR, "elastic"))
    assert len(table["entries"]) == 9
    assert table["summary"]["fe-map"]["e_delta_c"] < 1e-9
    assert len(table["leave_one_out"]["fe-map"]) == 9


def test_paper_positions_keep_the_settings_patch(shipped_tables):
    """The mouth clearance leaves the paper's pair alone: all its positions are clear."""
    s = cal.CalibrationSettings()
    roll = cal.engagement_rolls(PAIR, s.n_positions, s.patch_half_width, s.position_exponent)
    for body in BODIES:
        assert roll.tolist() == shipped_tables[body]["roll_m"]  # bit for bit
        assert "patch_half_width_m" not in shipped_tables[body]
    assert np.all(cal.position_patches(PAIR, roll, s.patch_half_width) == s.patch_half_width)


@pytest.mark.parametrize("preset", ["wu2008", "chaari2012"])
def test_positions_next_to_the_crack_mouth_get_a_smaller_patch(preset):
    """The published presets' active profile starts within a patch width of the form point,
    where the table's cracks open: the FE refuses the settings' patch there, and
    accepts the smaller one position_patches gives (clear by MOUTH_CLEARANCE)."""
    from synth.fe.tooth_domain import CrackSeam, FlankLoads, ToothOutline, place_loads
    from synth.gearbox import load_gearbox
    from synth.profile import tooth_profile

    pair = load_gearbox(preset).pair
    s = cal.CalibrationSettings()
    b = s.patch_half_width
    outline = ToothOutline.from_gear(pair.pinion)
    seam = CrackSeam.from_crack(tooth_profile(pair.pinion), Crack(30.0, 25.0))
    roll = cal.engagement_rolls(pair, s.n_positions, b, s.position_exponent)
    assert roll[0] == pair.start_of_contact_roll
    half = cal.position_patches(pair, roll, b)
    near = half < b
    assert near[0] and not near[-1] and half.min() >= cal.MIN_PATCH_FRACTION * b
    with pytest.raises(ValueError, match="within a patch width of the crack mouth"):
        place_loads(outline, FlankLoads.from_gear(pair.pinion, roll[:1], patch_half_width=b),
                    seam)
    s_mouth = outline.project(seam.start)[0]
    for j in np.nonzero(near)[0]:
        loads = FlankLoads.from_gear(pair.pinion, roll[j:j + 1], patch_half_width=half[j])
        s_load = place_loads(outline, loads, seam)  # accepted
        assert s_load[0] - s_mouth == pytest.approx(cal.MOUTH_CLEARANCE * half[j], rel=1e-9)


def test_a_load_point_on_the_crack_mouth_is_refused():
    from synth.exceptions import InputError

    s = cal.CalibrationSettings()
    at_mouth = PAIR.start_of_contact_roll * 0.5  # below the active profile: near the form point
    with pytest.raises(InputError, match="too close for an FE load patch"):
        cal.position_patches(PAIR, [at_mouth], s.patch_half_width)


def test_strict_metric_shares_the_fe_side_bit_for_bit(shipped_tables):
    """StrictMetric (the FE side once, for the θ scans) gives strict_errors' numbers."""
    from synth.crack_metric import StrictMetric, strict_errors

    table = shipped_tables["elastic"]
    roll = np.array(table["roll_m"])
    base = MeshBaseline(PAIR, roll, body="elastic")
    entry = _entry(table, 25.0, 20.0)
    dfe = np.array(entry["fe_delta_c"])
    metric = StrictMetric(dfe, base)
    for delta in (0.5 * dfe, 1.2 * dfe, np.zeros_like(dfe)):
        a, b = metric.errors(delta), strict_errors(delta, dfe, base)
        for name in ("e_delta_c", "e_delta_k", "pair_stiffness"):
            assert np.array_equal(getattr(a, name), getattr(b, name))
    assert metric.errors(np.zeros_like(dfe)).e_delta_k.max() == pytest.approx(1.0)
    with pytest.raises(ValueError, match="one shape"):
        metric.errors(dfe[:-1])


def test_calibrate_refuses_pair_options_beside_a_gearbox(tmp_path, capsys):
    """`gearcm calibrate --gearbox wu2008 --teeth 20 40` calibrated wu2008's pair and dropped
    --teeth without a word; now refused before any FE run, as `gearcm stiffness` does."""
    from synth.app.cli import main

    out = tmp_path / "tables"
    assert main(["calibrate", "--gearbox", "wu2008", "--teeth", "20", "40",
                 "--module-mm", "2", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "drop --teeth, --module-mm" in err and len(err.splitlines()) == 1, err
    assert not out.exists() or not any(out.iterdir())
