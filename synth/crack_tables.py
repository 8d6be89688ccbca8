"""Where the crack-model calibration tables live, and looking things up in them.

One table per gear pair and body model (:data:`synth.crack.BODY_MODELS`),
made by :func:`synth.calibration.build_table` (``gearcm calibrate``): the FE
crack compliance ΔC over crack level × angle × load position, the limiting
lines' θ fitted on the strict metric (:mod:`synth.crack_metric`) and every
model's errors.  :mod:`synth.crack_map` interpolates its ΔC (the ``fe-map``
crack model); :func:`theta_for_crack` reads its θ (the MLL).

Lookup order for a (pair, body):

1. the user's calibrations: ``crack-tables/`` in gearcm's per-user cache
   folder (:func:`cache_dir`: ``$GEARCM_CACHE_DIR``, else the platform's),
   where ``gearcm calibrate`` writes by default;
2. the tables shipped with gearcm (``data/crack_tables/``), for the seed
   paper's pair and the pairs of the shipped gearbox presets (both bodies).

A table file is named ``<body>-<pair key>.json`` (:func:`table_name`); the
key is a hash of the pair's record (:func:`pair_record`: both gears'
geometry and material, and on the elastic body their bores), and the record
inside the file is compared with the pair's before the table is used; a pair
with no table is refused (:class:`CalibrationMissing`) with the command that
makes one, never given another pair's.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
from functools import lru_cache
from pathlib import Path

import numpy as np

from synth.crack import BODY_MODELS, Crack
from synth.crack_metric import check_body
from synth.exceptions import InputError
from synth.params import GearPair, check_range
from synth.resources import CRACK_TABLES, data_path

#: Table format; a table of another schema is refused.
SCHEMA = "gearcm.crack-calibration/1"
#: What every table is fitted for: cracks from the form point on the generated profile
#: (the defaults of synth.crack.Crack and synth.profile.tooth_profile, used throughout).
TABLE_CRACK_START = "form"
TABLE_PROFILE = "generated"


def shipped_table_dir() -> Path:
    """The folder of the tables shipped with gearcm (``data/crack_tables``, in the wheel
    ``synth/data/crack_tables``; :mod:`synth.resources`)."""
    return data_path(CRACK_TABLES)


#: Environment variable naming gearcm's per-user cache folder.
ENV_VAR = "GEARCM_CACHE_DIR"
#: Expected wall time of one configuration of a calibration (FE and fits) on two idle
#: cores [s]: its CPU time, measured by ``benchmarks/bench_calibration.py`` as the process
#: tree's (the paper's pair about 2.8 s a configuration, the 19:48 ``wu2008`` pair
#: 4.0 s with its table's healthy FE and leave-one-out; ``gearcm calibrate`` under
#: ``/usr/bin/time``: ``wu2008`` 2.7 s rigid / 4.0 s elastic, ``chaari2012`` 2.1 / 2.6 s),
#: over the two workers: the largest, so the estimate is not short.  The FE
#: cost depends little on the pair (the mesh sizes scale with the tooth); a shared
#: machine's load stretches the wall time (README "Calibration tables").
SECONDS_PER_CONFIGURATION = 4.0 / 2


class CalibrationMissing(InputError):
    """No calibration table for this gear pair and body: the message names the command."""


def cache_dir() -> Path:
    """gearcm's per-user cache folder: ``$GEARCM_CACHE_DIR``, else the platform's
    (``$XDG_CACHE_HOME/gearcm`` or ``~/.cache/gearcm`` on Linux,
    ``~/Library/Caches/gearcm`` on macOS, ``%LOCALAPPDATA%\\gearcm\\Cache`` on Windows)."""
    env = os.environ.get(ENV_VAR)
    if env:
        return Path(env).expanduser()
    if sys.platform == "win32":
        base = os.environ.get("LOCALAPPDATA") or str(Path.home() / "AppData" / "Local")
        return Path(base) / "gearcm" / "Cache"
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches" / "gearcm"
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "gearcm"


def user_table_dir() -> Path:
    """The folder of the user's own calibrations (``gearcm calibrate`` writes there; read
    at every lookup, so a table written later or another ``GEARCM_CACHE_DIR`` is seen)."""
    return cache_dir() / "crack-tables"


def estimated_minutes(n_configurations: int = 70) -> float:
    """Expected wall time of a calibration of one body on two idle cores [min]."""
    return n_configurations * SECONDS_PER_CONFIGURATION / 60.0


def pair_record(pair: GearPair, body: str) -> dict:
    """The pair's data a table depends on (the bore radius only for the elastic body)."""
    rec = {}
    for name, g in (("pinion", pair.pinion), ("gear", pair.gear)):
        rec[name] = {"teeth": int(g.teeth), "module": g.module, "face_width": g.face_width,
                     "pressure_angle": g.pressure_angle, "addendum_coef": g.addendum_coef,
                     "clearance_coef": g.clearance_coef, "tip_radius_coef": g.tip_radius_coef,
                     "profile_shift": g.profile_shift,
                     "youngs_modulus": g.material.youngs_modulus,
                     "poisson_ratio": g.material.poisson_ratio, "plane": g.material.plane}
        if check_body(body) == "elastic":
            rec[name]["bore_radius"] = g.bore_radius
    return rec


def pair_key(pair: GearPair, body: str) -> str:
    """Short hash of :func:`pair_record` (file names)."""
    text = json.dumps(pair_record(pair, body), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def table_name(pair: GearPair, body: str) -> str:
    """File name of the table of (pair, body)."""
    return f"{check_body(body)}-{pair_key(pair, body)}.json"


def find_table(pair: GearPair, body: str) -> Path | None:
    """The table file of (pair, body): the user's calibration first, then the shipped one."""
    name = table_name(pair, body)
    for folder in (user_table_dir(), shipped_table_dir()):
        p = folder / name
        if p.is_file():
            return p
    return None


@lru_cache(maxsize=16)
def _read(path: str, mtime_ns: int) -> dict:
    try:
        table = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read the crack calibration table {path}: {exc}") from None
    if not isinstance(table, dict) or table.get("schema") != SCHEMA:
        raise InputError(f"{path} is not a gearcm crack calibration table ({SCHEMA}); "
                         "regenerate it with `gearcm calibrate`")
    return table


#: Largest file :func:`check_replaceable` reads to recognise a table (tables are ~200 kB).
_MAX_TABLE_BYTES = 64 * 2**20


def check_replaceable(path) -> None:
    """Refuse to replace ``path`` unless it is absent or a gearcm crack calibration table (of
    any schema version: recalibrating replaces an outdated table): ``gearcm calibrate
    --out`` writes fixed names into a folder that may be the user's own."""
    p = Path(path)
    if not p.exists() and not p.is_symlink():
        return
    ours = False
    if p.is_file() and not p.is_symlink() and p.stat().st_size <= _MAX_TABLE_BYTES:
        try:
            table = json.loads(p.read_bytes())
        except (OSError, ValueError):
            table = None
        ours = isinstance(table, dict) and str(table.get("schema", "")).startswith(
            SCHEMA.split("/")[0] + "/")
    if not ours:
        raise InputError(f"{p} exists and is not a gearcm crack calibration table: refusing to "
                         "replace it; move it away or give another --out")


def read_table(path) -> dict:
    """A table file (cached while the file is unchanged)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"no crack calibration table at {p}")
    return _read(str(p.resolve()), p.stat().st_mtime_ns)


def load_table(pair: GearPair, body: str, path=None) -> dict:
    """The calibration table of (pair, body), checked to be for that pair and body.

    ``path``: a table file to use instead of the lookup.
    """
    p = Path(path) if path is not None else find_table(pair, body)
    if p is None:
        raise CalibrationMissing(missing_message(pair, body))
    table = read_table(p)
    if table["body"]["label"] != body:
        raise InputError(f"{p} is the table of the {table['body']['label']} body, not {body}")
    if table["pair"] != pair_record(pair, body):
        if path is None:  # a file under this pair's name made for another: never used
            raise CalibrationMissing(missing_message(pair, body) + f" ({p} holds another "
                                     "pair's table)")
        raise InputError(f"{p} was made for another gear pair: run `gearcm calibrate` for "
                         "this pair")
    return table


def missing_message(pair: GearPair, body: str) -> str:
    """What to do about a pair with no table: the command, its time, the file it writes."""
    p, g = pair.pinion, pair.gear
    return (f"no crack calibration table for the {int(p.teeth)}:{int(g.teeth)} pair "
            f"(m = {p.module * 1e3:g} mm, x = {p.profile_shift:g}/{g.profile_shift:g}) on "
            f"the {body} body: run `gearcm calibrate --gearbox PRESET|FILE --body {body}` "
            "with this "
            f"gearbox (or the pair options; about {math.ceil(estimated_minutes())} min on two "
            "cores, longer on a busy machine); it writes "
            f"{user_table_dir() / table_name(pair, body)}.  Or use the "
            "straight or parabolic line, or give the MLL's θ (--theta / Crack.theta_deg)")


def table_hash(pair: GearPair, body: str, path=None) -> str | None:
    """SHA-256 of the table file of (pair, body), or None when there is none."""
    p = Path(path) if path is not None else find_table(pair, body)
    return hashlib.sha256(p.read_bytes()).hexdigest() if p is not None and p.is_file() else None


def check_applies(crack: Crack, table: dict, profile_model: str = TABLE_PROFILE) -> None:
    """Refuse cracks a table was not made for: another start point or profile, angles
    outside its grid, levels above it."""
    if crack.start != TABLE_CRACK_START or profile_model != TABLE_PROFILE:
        raise InputError("the crack calibration tables were fitted for cracks starting at "
                         f"the {TABLE_CRACK_START} point of the {TABLE_PROFILE} profile (this "
                         f"crack: start={crack.start!r}, profile={profile_model!r}): give "
                         "theta_deg or use the straight or parabolic line")
    s = table["settings"]
    check_range("crack calibration table", "level", crack.level_percent, 0, max(s["levels"]))
    if not (min(s["angles"]) <= crack.angle_deg <= max(s["angles"])):
        raise InputError(f"crack angle {crack.angle_deg}° is outside the calibration table's "
                         f"range [{min(s['angles'])}, {max(s['angles'])}]°")


def _tps_kernel(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """φ(|x_i − y_j|) with φ(r) = r² log r, φ(0) = 0: the thin-plate kernel in 2-D."""
    r = np.sqrt(((x[:, None, :] - y[None, :, :]) ** 2).sum(axis=-1))
    with np.errstate(divide="ignore", invalid="ignore"):
        k = r ** 2 * np.log(r)
    k[r == 0.0] = 0.0
    return k


def thin_plate_spline(points: np.ndarray, values: np.ndarray):
    """The thin-plate spline through ``values`` at the 2-D ``points``: a callable of (Q, 2)
    query points.

    s(x) = Σ_i c_i φ(|x − y_i|) + a_0 + a_1 x̂_1 + a_2 x̂_2, φ(r) = r² log r, with
    Σ_i c_i = Σ_i c_i ŷ_i = 0 and s(y_i) = v_i (Duchon 1977; Wendland, *Scattered Data
    Approximation*, 2005, ch. 8), one dense solve of the (P + 3)² system.  The linear
    part is in coordinates shifted and scaled to [−1, 1] over the points (x̂), the
    formulation of ``scipy.interpolate.RBFInterpolator(kernel="thin_plate_spline")``
    (degree 1, no smoothing), which it equals (tests/test_crack_tables.py): written
    out in NumPy so that the dataset workers need not import scipy.interpolate, whose
    package brings scipy.optimize, linalg, sparse and spatial (~28 % of a shard
    worker's imports, on the path to the first shard).
    """
    pts = np.asarray(points, dtype=float)
    vals = np.asarray(values, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or vals.shape != (pts.shape[0],):
        raise ValueError(f"thin_plate_spline: points {pts.shape} and values {vals.shape}: "
                         "need (P, 2) and (P,)")
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    shift, scale = (hi + lo) / 2.0, (hi - lo) / 2.0
    scale[scale == 0.0] = 1.0

    def linear(x: np.ndarray) -> np.ndarray:
        xh = (x - shift) / scale
        return np.column_stack([np.ones(len(x)), xh])

    p = len(pts)
    lhs = np.zeros((p + 3, p + 3))
    lhs[:p, :p] = _tps_kernel(pts, pts)
    lhs[:p, p:] = linear(pts)
    lhs[p:, :p] = lhs[:p, p:].T
    try:
        coeffs = np.linalg.solve(lhs, np.concatenate([vals, np.zeros(3)]))
    except np.linalg.LinAlgError:
        raise ValueError("thin_plate_spline: the points are collinear or repeated (singular "
                         "system)") from None

    def spline(x):
        q = np.asarray(x, dtype=float).reshape(-1, 2)
        return np.column_stack([_tps_kernel(q, pts), linear(q)]) @ coeffs

    return spline


def theta_surface(entries, key: str = "theta_deg"):
    """Thin-plate-spline surface θ(level, angle) through the entries (clipped to [0°, 90°];
    :func:`thin_plate_spline` over level / 50 and angle / 40)."""
    pts = np.array([[e["level"] / 50.0, e["angle"] / 40.0] for e in entries])
    vals = np.array([e[key] for e in entries])
    tps = thin_plate_spline(pts, vals)

    def surface(level, angle):
        q = np.column_stack([np.atleast_1d(level) / 50.0, np.atleast_1d(angle) / 40.0])
        return np.clip(tps(q), 0.0, 90.0)

    return surface


@lru_cache(maxsize=16)
def _surface_of(path: str, mtime_ns: int, key: str):
    return theta_surface(_read(path, mtime_ns)["entries"], key)


def theta_key(mouth_term: bool) -> str:
    """The table's θ of the MLL with (``theta_mouth_deg``) or without (``theta_deg``,
    the paper's model) the crack-mouth term."""
    return "theta_mouth_deg" if mouth_term else "theta_deg"


def theta_for_crack(crack: Crack, pair: GearPair, *, body: str = "rigid",
                    profile_model: str = TABLE_PROFILE, path=None) -> float:
    """θ [deg] of the MLL for ``crack`` from the table of (pair, body).

    Fitted on the strict metric (minimax of e_ΔC and e_Δk over the cracked
    tooth's engagement), with or without the crack-mouth term as the crack
    asks (``Crack.has_mouth_term``).  Refused for cracks the table was not
    fitted for (:func:`check_applies`), another pair, or no table.
    """
    table = load_table(pair, body, path)
    check_applies(crack, table, profile_model)
    p = Path(path) if path is not None else find_table(pair, body)
    p = p.resolve()
    surf = _surface_of(str(p), p.stat().st_mtime_ns, theta_key(crack.has_mouth_term))
    return float(surf(crack.level_percent, crack.angle_deg)[0])


__all__ = ["BODY_MODELS", "SCHEMA", "ENV_VAR", "CalibrationMissing", "cache_dir",
           "estimated_minutes", "missing_message", "find_table", "load_table", "read_table",
           "table_hash",
           "table_name", "pair_record", "pair_key", "user_table_dir", "shipped_table_dir",
           "check_applies", "thin_plate_spline", "theta_surface", "theta_for_crack",
           "theta_key"]
