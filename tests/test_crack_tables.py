"""The θ surface of the crack tables: a thin-plate spline written out in NumPy
(synth.crack_tables.thin_plate_spline), checked against its definition and against
scipy's RBFInterpolator of the same formulation."""

import json

import numpy as np
import pytest
from scipy.interpolate import RBFInterpolator

from synth.crack_tables import theta_surface, thin_plate_spline
from synth.resources import CRACK_TABLES, data_path


def _scattered(n=40, seed=3):
    rng = np.random.default_rng(seed)
    return rng.uniform([0.0, 0.25], [1.0, 1.0], size=(n, 2))


def test_interpolates_its_points_and_keeps_a_plane():
    pts = _scattered()
    vals = np.sin(3 * pts[:, 0]) + pts[:, 1] ** 2
    s = thin_plate_spline(pts, vals)
    np.testing.assert_allclose(s(pts), vals, rtol=0, atol=1e-11)
    # the degree-1 part reproduces a plane exactly (the kernel coefficients vanish)
    plane = 2.0 - 3.0 * pts[:, 0] + 0.5 * pts[:, 1]
    q = _scattered(25, seed=4)
    np.testing.assert_allclose(thin_plate_spline(pts, plane)(q),
                               2.0 - 3.0 * q[:, 0] + 0.5 * q[:, 1], rtol=0, atol=1e-11)


def test_equals_scipys_thin_plate_rbf():
    pts = _scattered()
    vals = np.cos(2 * pts[:, 0] * pts[:, 1])
    q = _scattered(200, seed=5)
    want = RBFInterpolator(pts, vals, kernel="thin_plate_spline")(q)
    np.testing.assert_allclose(thin_plate_spline(pts, vals)(q), want, rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("key", ["theta_deg", "theta_mouth_deg"])
def test_shipped_tables_give_scipys_theta(key):
    q_level = np.array([5.0, 10.0, 20.0, 27.5, 40.0, 50.0])
    q_angle = np.array([10.0, 20.0, 20.0, 33.0, 40.0, 25.0])
    for path in sorted(data_path(CRACK_TABLES).glob("*.json")):
        entries = json.loads(path.read_text())["entries"]
        pts = np.array([[e["level"] / 50.0, e["angle"] / 40.0] for e in entries])
        vals = np.array([e[key] for e in entries])
        want = np.clip(RBFInterpolator(pts, vals, kernel="thin_plate_spline")(
            np.column_stack([q_level / 50.0, q_angle / 40.0])), 0.0, 90.0)
        np.testing.assert_allclose(theta_surface(entries, key)(q_level, q_angle), want,
                                   rtol=1e-12, atol=1e-12, err_msg=path.name)


def test_refuses_bad_shapes_and_collinear_points():
    with pytest.raises(ValueError, match="need"):
        thin_plate_spline(np.zeros((3, 3)), np.zeros(3))
    line = np.column_stack([np.linspace(0, 1, 5), np.linspace(0, 1, 5)])
    with pytest.raises(ValueError, match="collinear"):
        thin_plate_spline(line, np.arange(5.0))
