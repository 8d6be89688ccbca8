"""Session-wide fixtures: the expensive FE comparisons, computed once per test run."""

from __future__ import annotations

import os
import tempfile

import pytest

from synth.crack import Crack
from synth.params import paper_pair

#: Cracks off the calibration grid (levels 5-50 % step 5, angles 10-40° step 5) for the
#: strict-metric tests: a shallow one, one with its tip below the root circle, one at 40°;
#: and the two deepest at 40° (the elastic body must tell them apart).
HELD_OUT = ((7.5, 12.5), (42.5, 32.5), (27.5, 40.0))
DEEPEST = ((45.0, 40.0), (50.0, 40.0))
#: Load positions between the tables' own (offset half a step from a uniform grid).
N_HELD_OUT_POSITIONS = 9


@pytest.fixture(scope="session")
def held_out_fe():
    """FE ΔC of :data:`HELD_OUT` and :data:`DEEPEST` on both bodies, at positions that are
    not the tables' (rigid body: the cracks above the root circle only).

    Returns {body: {"roll": (n,), (level, angle): ΔC (n,)}}.
    """
    from synth.calibration import CalibrationSettings, fe_compliances
    from synth.crack import place_crack
    from synth.paper.stiffness import validation_rolls
    from synth.profile import tooth_profile

    pair = paper_pair()
    prof = tooth_profile(pair.pinion)
    out = {}
    for body in ("rigid", "elastic"):
        settings = CalibrationSettings(body=body)
        roll = validation_rolls(pair, N_HELD_OUT_POSITIONS, settings.patch_half_width)
        configs = [c for c in HELD_OUT + DEEPEST
                   if body == "elastic" or not place_crack(prof, Crack(*c)).tip_below_root]
        fe = fe_compliances(pair, [None] + [Crack(*c) for c in configs], roll, settings,
                            workers=2)
        out[body] = {"roll": roll, **{c: f - fe[0] for c, f in zip(configs, fe[1:],
                                                                    strict=True)}}
    return out


@pytest.fixture(scope="session")
def shipped_tables():
    """The calibration tables shipped for the paper's pair, per body."""
    from synth.crack_tables import load_table, shipped_table_dir, table_name

    pair = paper_pair()
    return {body: load_table(pair, body, shipped_table_dir() / table_name(pair, body))
            for body in ("rigid", "elastic")}


def pytest_configure(config):
    """Tests see only the shipped calibration tables: the user's calibration folder is an
    empty one of their own (set before any fixture, so that every scope and every
    subprocess sees it)."""
    config._gearcm_cache_dir = tempfile.mkdtemp(prefix="gearcm-test-cache-")
    os.environ["GEARCM_CACHE_DIR"] = config._gearcm_cache_dir


def pytest_unconfigure(config):
    """The session's calibration folder goes with it (each run made one in the temp dir)."""
    import shutil

    folder = getattr(config, "_gearcm_cache_dir", None)
    if folder:
        shutil.rmtree(folder, ignore_errors=True)
