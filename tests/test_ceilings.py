"""The oracle scripts of "What limits the severity classes" (benchmarks/ceilings.py,
benchmarks/learning_curve.py): their rules against hand-worked cases."""

import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def _load(name):
    spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_nearest_in_log_matches_zero_only_to_zero():
    c = _load("ceilings")
    train = np.array([0.0, 2.0, 7.0, 12.0])
    levels = np.array([0, 1, 2, 3])
    got = c.nearest_in_log(np.array([0.0, 1e-9, 2.5, 9.0, 11.0, 100.0]), train, levels)
    # 9 is nearer 7 than 12 in log (9/7 = 1.29 < 12/9 = 1.33); a tiny value is still a crack
    assert got.tolist() == [0, 1, 1, 2, 3, 3]


def _angle_table(loss: dict) -> tuple[pd.DataFrame, np.ndarray]:
    rows, vals = [], []
    for ang, per in loss.items():
        for lv, v in per.items():
            rows.append({"torque_nm": 10.0, "crack_angle_deg": ang, "crack_level_pct": lv})
            vals.append(v)
    return pd.DataFrame(rows), np.array(vals)


def test_leave_angle_out_of_the_rigid_body_losses_is_the_hand_worked_figure():
    """The README's stiffness losses (MLL, rigid body): held out 40 deg, its 30/40/50 %
    (11.4-11.8 %) all fall nearest 20 deg's 30 % (12.4 %); held out 20 deg, its 30/40/50 %
    all above 40 deg's largest (50 %, 11.8 %).  Either way levels 0-20 are right and of
    30/40/50 one class holds all three: F1 (3 + 0.5) / 6."""
    c = _load("ceilings")
    table, val = _angle_table({20.0: {0: 0.0, 10: 1.9, 20: 6.6, 30: 12.4, 40: 19.8, 50: 29.0},
                               40.0: {0: 0.0, 10: 2.4, 20: 7.2, 30: 11.4, 40: 11.7, 50: 11.8}})
    r = c.leave_angle_out(table, val, ["torque_nm"], np.ones(len(table)))
    assert r["held out 20"] == pytest.approx(3.5 / 6)
    assert r["held out 40"] == pytest.approx(3.5 / 6)
    c40 = np.array(r["confusion"]["40"])
    assert c40[3:, 3].tolist() == [1, 1, 1]
    c20 = np.array(r["confusion"]["20"])
    assert c20[3:, 5].tolist() == [1, 1, 1]
    # a geometry whose levels keep their order and spacing at both angles scores 1
    table, val = _angle_table({20.0: {0: 0.0, 10: 2.0, 20: 6.0, 30: 12.0},
                               40.0: {0: 0.0, 10: 2.2, 20: 6.5, 30: 13.0}})
    assert c.leave_angle_out(table, val, ["torque_nm"], np.ones(len(table)))["pooled"] == 1.0


def test_angle_from_shape_tells_two_shapes_apart_and_not_one():
    c = _load("ceilings")
    rng = np.random.default_rng(0)
    a, b = rng.standard_normal(8) + 1j * rng.standard_normal(8), \
        rng.standard_normal(8) + 1j * rng.standard_normal(8)
    rows, res = [], []
    for ang, shape in ((20.0, a), (40.0, b)):
        for lv in (0, 10, 20, 30):
            rows.append({"machine_id": "m0", "rpm": 1000.0, "torque_nm": 10.0,
                         "crack_angle_deg": ang, "crack_level_pct": lv})
            res.append(lv * shape * np.exp(1j * lv))       # one shape per angle, any phase
    labels, res = pd.DataFrame(rows), np.array(res)
    w = np.ones(len(labels))
    assert c.angle_from_shape(labels, res, None, w)["accuracy"] == 1.0
    band = np.repeat([0, 1], 4)
    same = np.array([lv * a for lv in (0, 10, 20, 30)] * 2)
    got = c.angle_from_shape(labels, same, band, w)
    # both angles' residuals alike: the nearest other level is at distance 0 on both
    # angles, the first one found (argmin) wins, so half the records are wrong
    assert got["accuracy"] == 0.5


def test_machine_subsets_hold_each_machine_out_and_train_on_k_others():
    lc = _load("learning_curve")
    table = pd.DataFrame({"machine_id": [f"m{i % 5}" for i in range(40)]})
    for k in (1, 3, 4):
        folds = lc.MachineSubsets(k, draw=1).folds(table)
        assert len(folds) == 5
        for train, test, _ in folds:
            held = set(table["machine_id"].iloc[test])
            trained = set(table["machine_id"].iloc[train])
            assert len(held) == 1 and len(trained) == k and not held & trained
    again = lc.MachineSubsets(3, draw=1).folds(table)
    assert all(np.array_equal(x[0], y[0]) for x, y in zip(
        lc.MachineSubsets(3, draw=1).folds(table), again, strict=True))
    with pytest.raises(ValueError, match="training machines"):
        lc.MachineSubsets(5, draw=0).folds(table)
