"""Crack models judged on the crack itself: the strict metric, both bodies, the FE map.

The bounds are the goal of the issue that asked for them: the best model
within e_ΔC ≤ 5 % and e_Δk ≤ 5 % at every position, on both body models,
on the grid, in leave-one-out and on cracks off the grid.
"""

import math
import warnings

import numpy as np
import pytest
from conftest import DEEPEST, HELD_OUT

from synth.calibration import leave_one_out
from synth.crack import Crack, CrackIntoRigidBodyWarning, place_crack
from synth.crack_map import CrackMap, crack_map_for
from synth.crack_metric import MeshBaseline, strict_errors
from synth.mll import PEModel
from synth.params import paper_pair
from synth.profile import tooth_profile
from synth.tvms import MeshModel, mesh_stiffness

PAIR = paper_pair()
PROF = tooth_profile(PAIR.pinion)
GOAL = 0.05
BODIES = ("rigid", "elastic")


def _tip_below(level, angle):
    return place_crack(PROF, Crack(level, angle)).tip_below_root


@pytest.mark.parametrize("body", BODIES)
def test_fe_map_meets_the_strict_bounds_on_cracks_off_the_grid(held_out_fe, body):
    """FE recomputed for a shallow crack, one whose tip lies below the root circle and one at
    40°, none of them a grid configuration, at positions between the table's: the FE map's
    e_ΔC and e_Δk stay within 5 % at every position.  The MLL (θ from the same table) is
    reported beside it, and fails on the elastic body."""
    fe = held_out_fe[body]
    base = MeshBaseline(PAIR, fe["roll"], body=body)
    fe_map = crack_map_for(PAIR, body)
    worst = {}
    for level, angle in HELD_OUT:
        if body == "rigid" and _tip_below(level, angle):
            assert (level, angle) not in fe       # the rigid body refuses it (test below)
            continue
        err = strict_errors(fe_map.delta_c(level, angle, fe["roll"]), fe[level, angle], base)
        assert np.all(err.e_delta_c <= GOAL), (level, angle, err.e_delta_c)
        assert np.all(err.e_delta_k <= GOAL), (level, angle, err.e_delta_k)
        worst[level, angle] = err.worst
    assert _tip_below(*HELD_OUT[1]) and not _tip_below(*HELD_OUT[0])
    assert len(worst) == (3 if body == "elastic" else 2)
    if body == "elastic":
        from synth.crack_tables import theta_for_crack

        level, angle = HELD_OUT[1]
        theta = theta_for_crack(Crack(level, angle, "mll", mouth_term=False), PAIR,
                                body=body)
        d_mll = PEModel(PAIR, Crack(level, angle), fe["roll"]).delta_c(theta, mouth=False)
        assert strict_errors(d_mll, fe[level, angle], base).worst > 4 * worst[level, angle]


def test_crack_compliance_grows_with_level_on_the_elastic_body(shipped_tables, held_out_fe):
    """At 30°, 35° and 40°, levels 5 to 50 %: the elastic-body FE ΔC grows strictly with the
    level at every position (the table's FE, and a recomputed FE of 45 and 50 % at 40° at
    other positions), and so does every model's."""
    table = shipped_tables["elastic"]
    fe_map = CrackMap(table)
    roll = np.array(table["roll_m"])
    fe = held_out_fe["elastic"]
    grow = fe[DEEPEST[1]] / fe[DEEPEST[0]]
    assert np.all(grow > 1.1), grow             # measured 1.17-1.20
    for angle in (30.0, 35.0, 40.0):
        rows = sorted((e for e in table["entries"] if e["angle"] == angle),
                      key=lambda e: e["level"])
        assert [e["level"] for e in rows] == [float(v) for v in range(5, 51, 5)]
        dc = np.array([e["fe_delta_c"] for e in rows])
        assert np.all(np.diff(dc, axis=0) > 0), angle
        levels = np.arange(1.0, 50.01, 0.5)
        dmap = np.array([fe_map.delta_c(lv, angle, roll) for lv in levels])
        assert np.all(np.diff(dmap, axis=0) > 0), angle
        for line in ("straight", "parabolic", "mll", "fe-map"):    # every model, 5..50 %
            curves = [mesh_stiffness(PAIR, Crack(lv, angle, line), positions_per_period=10,
                                     model=MeshModel(body="elastic")) for lv in range(5, 51, 5)]
            k = np.array([c.stiffness[c.cracked] for c in curves])
            assert np.all(np.diff(k, axis=0) < 0), (line, angle)


def test_the_rigid_body_refuses_or_flags_cracks_into_it(shipped_tables):
    """On the rigid body a crack whose tip lies below the root circle adds nothing below
    it (its FE ΔC is the same for deeper levels): the FE map refuses such a crack, the
    limiting lines flag it, and the table marks it."""
    table = shipped_tables["rigid"]
    for angle in (30.0, 35.0, 40.0):
        into = [e for e in table["entries"] if e["angle"] == angle and e["tip_below_root"]]
        assert len(into) >= 3
        dc = np.array([e["fe_delta_c"] for e in into])
        assert np.allclose(dc, dc[0], rtol=5e-3, atol=0)     # the reference cannot tell them apart
        level = into[0]["level"]
        with pytest.raises(ValueError, match="below the root circle"):
            mesh_stiffness(PAIR, Crack(level, angle, "fe-map"), positions_per_period=10)
        for line in ("straight", "mll"):
            with pytest.warns(CrackIntoRigidBodyWarning, match="below the root circle"):
                curve = mesh_stiffness(PAIR, Crack(level, angle, line), positions_per_period=10)
            assert curve.metadata()["tip_below_root"] is True
    # above the root circle the rigid body is fine, without a warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mesh_stiffness(PAIR, Crack(20, 40, "fe-map"), positions_per_period=10)
        mesh_stiffness(PAIR, Crack(20, 40, "mll"), positions_per_period=10)


@pytest.mark.parametrize("body", BODIES)
def test_ignoring_the_crack_fails_the_strict_metric(shipped_tables, body):
    """ΔC = 0 fails e_ΔC and e_Δk (100 %) for every configuration with level ≥ 10 %,
    recomputed from the tables' FE; the diluted pair-stiffness error lets some of them pass
    3 % (which is why it is not the metric)."""
    table = shipped_tables[body]
    base = MeshBaseline(PAIR, np.array(table["roll_m"]), body=body)
    diluted_pass = 0
    for e in table["entries"]:
        if e["level"] < 10:
            continue
        err = strict_errors(np.zeros(base.roll.shape), np.array(e["fe_delta_c"]), base)
        assert np.max(err.e_delta_c) > GOAL and np.max(err.e_delta_k) > GOAL, e
        diluted_pass += np.max(np.abs(err.pair_stiffness)) <= 0.03
    assert diluted_pass > 0


@pytest.mark.parametrize("body", BODIES)
def test_fe_map_on_the_grid_and_in_leave_one_out(shipped_tables, body):
    """Recomputed from the table's FE ΔC (no stored error is trusted): the FE map within 5 %
    on the strict metric at every position of every configuration it covers and with each
    configuration left out; the stored numbers are these."""
    table = shipped_tables[body]
    base = MeshBaseline(PAIR, np.array(table["roll_m"]), body=body)
    fe_map = CrackMap(table)
    covered = [e for e in table["entries"] if fe_map.covers(e)]
    assert len(covered) == (70 if body == "elastic" else 57)
    for e, err in zip(table["entries"], fe_map.errors(PAIR, base), strict=True):
        if err is not None:
            assert err.worst <= 1e-9, e                     # it interpolates its own data
    loo = leave_one_out(table, PAIR, models=("fe-map",))
    assert len(loo["fe-map"]) == len(covered)
    for r in loo["fe-map"]:
        assert r["e_delta_c"] <= GOAL and r["e_delta_k"] <= GOAL, r
    stored = {(r["level"], r["angle"]): r for r in table["leave_one_out"]["fe-map"]}
    for r in loo["fe-map"]:
        assert r["e_delta_c"] == pytest.approx(stored[r["level"], r["angle"]]["e_delta_c"],
                                               rel=1e-9, abs=1e-12)
    # the MLL's leave-one-out on the same metric, stored beside it (much worse)
    assert max(r["e_delta_c"] for r in table["leave_one_out"]["mll"]) > 4 * max(
        r["e_delta_c"] for r in loo["fe-map"])


def test_fe_map_in_the_mesh_stiffness():
    """fe-map in mesh_stiffness: only the cracked tooth's window changes, the reduction is
    what the map's ΔC gives, and the record says which model, body and table."""
    from synth.crack_tables import table_hash

    model = MeshModel(body="elastic")
    healthy = mesh_stiffness(PAIR, positions_per_period=40, model=model)
    curve = mesh_stiffness(PAIR, Crack(32.5, 27.5, "fe-map"), positions_per_period=40,
                           model=model)
    assert np.array_equal(curve.stiffness[~curve.cracked], healthy.stiffness[~curve.cracked])
    assert np.all(curve.stiffness[curve.cracked] < healthy.stiffness[curve.cracked])
    meta = curve.metadata()
    assert meta["crack_model"] == "fe-map" and meta["body"] == "elastic"
    assert meta["calibration_table_sha256"] == table_hash(PAIR, "elastic")
    assert meta["theta_deg"] is None and meta["crack_mouth_term"] is False
    with pytest.raises(ValueError, match="neither theta_deg nor mouth_term"):
        Crack(30, 20, "fe-map", theta_deg=10.0)
    with pytest.raises(ValueError, match="crack angle"):
        mesh_stiffness(PAIR, Crack(30, 50, "fe-map"), model=model)
    with pytest.raises(ValueError, match="another gear pair|no crack calibration table"):
        from synth.params import Gear, GearPair

        g = Gear(40, 2e-3, bore_radius=12e-3)
        mesh_stiffness(GearPair(g, g), Crack(30, 20, "fe-map"), model=model)


def test_fe_map_short_cracks_vanish_like_the_square_of_the_level():
    """Below the table's smallest level (5 %) ΔC ∝ level², positive, → 0."""
    fe_map = crack_map_for(PAIR, "elastic")
    roll = np.linspace(PAIR.start_of_contact_roll, PAIR.end_of_contact_roll, 7)
    d5 = fe_map.delta_c(5.0, 20.0, roll)
    assert np.all(d5 > 0)
    assert fe_map.delta_c(2.5, 20.0, roll) == pytest.approx(d5 / 4, rel=1e-12, abs=0)
    assert np.all(fe_map.delta_c(0.0, 20.0, roll) == 0)
    assert not math.isnan(float(fe_map.delta_c(50.0, 40.0, roll[-1:])[0]))
