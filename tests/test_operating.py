"""Operating variability (synth.operating): profiles, the angle as the integral of speed,
the tachometer from the angle, fluctuation statistics, untrusted CSV profiles."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from synth.operating import (
    Fluctuation,
    OperatingPoint,
    SpeedProfile,
    read_profile_csv,
    tachometer_pulses,
)

W = 2 * math.pi / 60


def test_ramp_tachometer_pulses_at_the_integral_of_speed():
    """Linear ramp Ω = Ω0 + αt: θ = Ω0 t + αt²/2, so pulse k is at
    t_k = (−Ω0 + √(Ω0² + 4παk)) / α (closed form)."""
    prof = SpeedProfile("ramp", 600, 1800, 0.0, 2.0)
    op = OperatingPoint(prof, 10.0)
    t = tachometer_pulses(op, 1.9)
    w0, a = 600 * W, 1200 * W / 2.0
    k = np.arange(t.size)
    expect = (-w0 + np.sqrt(w0**2 + 4 * math.pi * a * k)) / a
    np.testing.assert_allclose(t, expect, rtol=0, atol=1e-9)
    assert t.size == int(op.angle(1.9) // (2 * math.pi)) + 1
    # the constant-speed assumption would be far off by the end
    assert abs(t[-1] - (t.size - 1) * 60 / 600) > 0.5


@pytest.mark.parametrize("prof", [SpeedProfile("sweep", 500, 2000, 0.2, 1.2),
                                  SpeedProfile("table", times=(0, 0.4, 1.0, 1.3),
                                               rpms=(600, 1200, 900, 900))])
def test_angle_is_the_integral_of_the_speed(prof):
    for t in (0.1, 0.5, 1.1, 1.6):
        knots = [k for k in (prof.times or (prof.t0, prof.t1)) if 0 < k < t]
        ref = quad(lambda x: float(prof.rpm(x)) * W, 0, t, limit=200, points=knots or None,
                   epsabs=0, epsrel=1e-13)[0]
        assert float(prof.angle(t)) == pytest.approx(ref, rel=1e-11)
        eps = 1e-6
        d = (float(prof.rpm(t + eps)) - float(prof.rpm(t - eps))) * W / (2 * eps)
        assert float(prof.acceleration(t)) == pytest.approx(d, rel=1e-5, abs=1e-6)


def test_fluctuation_rms_band_and_angle():
    rng = np.random.default_rng(4)
    fl = Fluctuation(0.5, 3.0).draw(rng)
    assert fl.rms == pytest.approx(0.005, rel=1e-12, abs=0)
    assert fl.freq.max() <= 3.0
    op = OperatingPoint(SpeedProfile.constant(1200), 10.0, fl)
    t = np.linspace(0, 60, 600001)
    u = op.speed(t) / (1200 * W) - 1
    assert np.sqrt(np.mean(u**2)) == pytest.approx(0.005, rel=0.05)
    for tt in (0.3, 2.7):
        ref = quad(lambda x: float(op.speed(x)), 0, tt, limit=200)[0]
        assert float(op.angle(np.array([tt]))[0]) == pytest.approx(ref, rel=1e-9)
    d = (op.speed(1.0 + 1e-6) - op.speed(1.0 - 1e-6)) / 2e-6
    assert float(op.acceleration(1.0)) == pytest.approx(float(d), rel=1e-5)


def test_csv_profile_is_validated(tmp_path):
    good = tmp_path / "p.csv"
    good.write_text("# run-up\ntime_s,rpm\n0,600\n1.0,1200\n2.0,1200\n")
    prof = read_profile_csv(good)
    assert prof.kind == "table" and float(prof.rpm(0.5)) == pytest.approx(900)
    bad = {"header": "t,speed\n0,1\n", "order": "time_s,rpm\n1,600\n0.5,700\n",
           "value": "time_s,rpm\n0,600\n1,abc\n", "range": "time_s,rpm\n0,600\n1,2e6\n",
           "cells": "time_s,rpm\n0,600,3\n"}
    messages = {"header": "header", "order": "increase", "value": "not a number",
                "range": "rpm must lie", "cells": "cells"}
    for name, text in bad.items():
        p = tmp_path / f"{name}.csv"
        p.write_text(text)
        with pytest.raises(ValueError, match=messages[name]):
            read_profile_csv(p)
    big = tmp_path / "big.csv"
    big.write_bytes(b"time_s,rpm\n" + b"0,600\n" * 1_400_000)
    with pytest.raises(ValueError, match="bytes"):
        read_profile_csv(big)
    with pytest.raises(ValueError, match="cannot read"):
        read_profile_csv(tmp_path / "missing.csv")


@pytest.mark.parametrize("theta0", [0.7, 5.0])
def test_ramp_tachometer_pulses_with_a_start_angle(theta0):
    """θ(t) + θ0 = 2πk on the ramp Ω0 t + αt²/2: t_k = (−Ω0 + √(Ω0² + 2α(2πk − θ0))) / α for
    k = 1 … ⌊(θ(T) + θ0) / 2π⌋ (θ0 < 2π: none at t = 0), every one of them."""
    prof = SpeedProfile("ramp", 600, 1800, 0.0, 2.0)
    op = OperatingPoint(prof, 10.0)
    t = tachometer_pulses(op, 1.9, start_angle=theta0)
    w0, a = 600 * W, 1200 * W / 2.0
    last = int((op.angle(1.9) + theta0) // (2 * math.pi))
    k = np.arange(1, last + 1)
    expect = (-w0 + np.sqrt(w0**2 + 2 * a * (2 * math.pi * k - theta0))) / a
    assert t.size == expect.size
    np.testing.assert_allclose(t, expect, rtol=0, atol=1e-9)
