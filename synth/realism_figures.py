"""Figures of realistic against ideal records (``gearcm simulate --realism``).

- :func:`comparison_figure`: for a healthy and a cracked pinion, the time
  record, the spectrum and the order spectrum (computed order tracking: the
  record resampled at equal pinion-angle steps from its own tachometer) of
  the ideal and the realistic record;
- :func:`runup_waterfall`: order-tracked spectra of a realistic run-up,
  slice by slice against speed.
"""

from __future__ import annotations

import math

import numpy as np

from synth.files import save_figure


def angle_from_tach(pulses: np.ndarray, n: int, fs: float) -> np.ndarray:
    """Pinion angle at the samples from once-per-revolution pulse times (cubic between
    pulses, linear extrapolation at the ends) [rad]."""
    from scipy.interpolate import CubicSpline

    t = np.arange(n) / fs
    k = 2 * math.pi * np.arange(pulses.size)
    if pulses.size < 4:
        w = k[-1] / (pulses[-1] - pulses[0]) if pulses.size > 1 else 2 * math.pi
        return w * (t - pulses[0])
    spline = CubicSpline(pulses, k, extrapolate=True)
    return spline(t)


def order_spectrum(signal: np.ndarray, pulses: np.ndarray, fs: float,
                   per_rev: int = 512) -> tuple[np.ndarray, np.ndarray]:
    """Orders and amplitude of the signal resampled at ``per_rev`` points per revolution."""
    x = np.asarray(signal, dtype=float)
    theta = angle_from_tach(pulses, x.size, fs)
    revs = int(math.floor((theta[-1] - max(theta[0], 0.0)) / (2 * math.pi)))
    if revs < 1:
        return np.zeros(1), np.zeros(1)
    start = max(theta[0], 0.0)
    grid = start + 2 * math.pi * np.arange(revs * per_rev) / per_rev
    y = np.interp(grid, theta, x)
    y = y - y.mean()
    spec = np.abs(np.fft.rfft(y * np.hanning(y.size))) * 2 / (0.5 * y.size)
    orders = np.arange(spec.size) / revs
    return orders, spec


def _spectrum(x: np.ndarray, fs: float):
    x = x - x.mean()
    w = np.hanning(x.size)
    return np.fft.rfftfreq(x.size, 1 / fs), np.abs(np.fft.rfft(x * w)) * 2 / w.sum()


#: How the ideal record's quantity (:data:`synth.dynamics.QUANTITIES`) is named in the legend.
IDEAL_NAMES = {"pinion_accel": "pinion ÿ1", "gear_accel": "gear ÿ2",
               "transmission_error": "transmission error", "mesh_force": "mesh force"}


def comparison_figure(cases: dict, fs: float, teeth: int, path,
                      quantity: str = "pinion_accel") -> None:
    """``cases``: label → (ideal signal, ideal tach times, realistic signal, realistic tach);
    ``quantity``: what the ideal signal is (the gearbox's sensor: a gear-side accelerometer's
    ideal trace was labelled the pinion's)."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(cases), 3, figsize=(15, 3.6 * len(cases)), squeeze=False)
    for row, (label, (xi, ti, xr, tr)) in enumerate(cases.items()):
        ax = axes[row]
        n = min(xi.size, int(0.12 * fs))
        t = np.arange(n) / fs
        ax[0].plot(t, xr[:n], lw=0.6, label="realistic (housing)")
        ax[0].plot(t, xi[:n], lw=0.6, label=f"ideal ({IDEAL_NAMES.get(quantity, quantity)})")
        ax[0].set(xlabel="time [s]", ylabel="acceleration [m/s²]", title=f"{label}: time")
        ax[0].legend(fontsize=8)
        for x, name in ((xr, "realistic"), (xi, "ideal")):
            f, a = _spectrum(np.asarray(x, float), fs)
            ax[1].semilogy(f, np.maximum(a, 1e-9), lw=0.5, label=name)
            o, s = order_spectrum(np.asarray(x, float), tr if name == "realistic" else ti, fs)
            ax[2].semilogy(o, np.maximum(s, 1e-9), lw=0.5, label=name)
        ax[1].set(xlabel="frequency [Hz]", ylabel="amplitude [m/s²]", title=f"{label}: spectrum")
        ax[2].set(xlabel="order [× pinion speed]", xlim=(0, 4 * teeth + 5),
                  title=f"{label}: order spectrum (computed order tracking)")
        for k in range(1, 5):
            ax[2].axvline(k * teeth, color="0.8", lw=0.5, zorder=0)
        ax[1].legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def runup_waterfall(signal: np.ndarray, pulses: np.ndarray, fs: float, teeth: int, path,
                    slice_revs: int = 8) -> None:
    """Order spectra of consecutive slices of ``slice_revs`` revolutions against speed."""
    import matplotlib.pyplot as plt

    x = np.asarray(signal, dtype=float)
    fig = plt.figure(figsize=(10, 6))
    ax = fig.add_subplot(projection="3d")
    i = 0
    count = 0
    while i + slice_revs < pulses.size:
        a = int(pulses[i] * fs)
        b = int(pulses[i + slice_revs] * fs)
        seg = x[a:b]
        local = pulses[i:i + slice_revs + 1] - pulses[i]
        o, s = order_spectrum(seg, local, fs, per_rev=256)
        rpm = 60.0 * slice_revs / (pulses[i + slice_revs] - pulses[i])
        keep = o <= 3 * teeth + 5
        ax.plot(o[keep], np.full(keep.sum(), rpm), s[keep], lw=0.6)
        i += slice_revs
        count += 1
    ax.set(xlabel="order [× pinion speed]", ylabel="speed [rpm]", zlabel="amplitude [m/s²]",
           title=f"realistic run-up, {count} slices of {slice_revs} revolutions")
    save_figure(fig, path, dpi=110)
    plt.close(fig)
