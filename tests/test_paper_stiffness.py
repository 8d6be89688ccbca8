"""The validation study of the crack models against FE (gearcm paper stiffness)."""

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from synth.paper.stiffness import study


@pytest.fixture(scope="module")
def small_study(tmp_path_factory):
    """One CLI run of a CI-sized study (both bodies, two cracks, 9 positions, the mesh twice
    as coarse as the tables'), shared by the tests below so that its FE runs once."""
    from synth.app.cli import main

    out = tmp_path_factory.mktemp("paper-stiffness")
    argv = ["paper", "stiffness", "--levels", "20", "50", "--angles", "30", "--positions", "9",
            "--refine", "2", "--workers", "2", "--json", "--out", str(out)]
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(argv)
    assert rc == 0
    return out, json.loads(buf.getvalue())


def test_small_study_on_the_strict_metric(small_study):
    """20 % and 50 % at 30° (50 %: tip below the root circle), FE at 9 positions off the
    tables' points, both bodies.  The FE map meets 5 % on the strict metric wherever it
    applies; the rigid body refuses it for the crack into the body; the MLL (table θ) misses
    5 % on the elastic body; the crack ignored fails."""
    out, res = small_study
    errors = pd.read_csv(out / "errors.csv")
    per = pd.read_csv(out / "errors_positions.csv")
    assert set(errors["body"]) == {"rigid", "elastic"}
    assert len(per) == len(per.drop_duplicates(["body", "level", "angle", "model", "position"]))
    for body in ("rigid", "elastic"):
        rows = errors[errors["body"] == body].set_index("level")
        assert bool(rows.loc[50.0, "tip_below_root"]) and not bool(rows.loc[20.0,
                                                                           "tip_below_root"])
        fe_map = per[(per["body"] == body) & (per["model"] == "fe-map")]
        assert len(fe_map) == (18 if body == "elastic" else 9)
        assert fe_map["e_delta_c"].max() <= 0.05 and fe_map["e_delta_k"].max() <= 0.05
        ignored = per[(per["body"] == body) & (per["model"] == "no_crack")]
        assert ignored.groupby("level")["e_delta_c"].max().min() == pytest.approx(1.0)
    rigid = errors[errors["body"] == "rigid"].set_index("level")
    assert np.isnan(rigid.loc[50.0, "e_delta_c_fe-map"])           # refused there
    elastic = errors[errors["body"] == "elastic"].set_index("level")
    assert elastic.loc[50.0, "e_delta_c_mll"] > 0.05
    s = res["summary"]
    assert s["elastic"]["fe-map"]["e_delta_c"] <= 0.05
    assert s["elastic"]["mll"]["e_delta_c"] > s["elastic"]["fe-map"]["e_delta_c"]


def test_small_study_writes_the_tables_and_the_figures(small_study):
    out, res = small_study
    files = res["files"]
    expected = {"errors", "errors_positions", "healthy", "crack_mouth", "errors_rigid",
                "errors_elastic", "e_delta_c_rigid", "e_delta_k_elastic", "tvms_rigid_30deg",
                "tvms_elastic_30deg", "theta_rigid", "theta_surface_elastic"}
    assert expected <= set(files)
    for name in expected:
        path = out / files[name].rsplit("/", 1)[-1]
        assert path.stat().st_size > (10_000 if path.suffix == ".png" else 100), name
    assert not list(out.glob("*.tmp*"))
    healthy = pd.read_csv(out / "healthy.csv")
    for body in ("rigid", "elastic"):
        h = healthy[healthy["body"] == body]
        assert np.allclose(h["fe_section"] + h["fe_indentation"], h["fe"], rtol=1e-12, atol=0)
        assert np.all(h["fe"] > h["pe"])       # the FE holds the local indentation
    matrix = res["summary"]["elastic"]["error_matrix"]["fe-map"]
    assert set(matrix) == {"20/30", "50/30"}


def test_bad_study_input():
    with pytest.raises(ValueError, match="at least 9"):
        study(levels=(50.0,), angles=(20.0,), positions=5)


@pytest.mark.slow
def test_full_grid_on_the_strict_metric(tmp_path):
    """The paper's grid on both bodies: the FE map within 5 % at every position wherever it
    applies."""
    r = subprocess.run([sys.executable, "-m", "synth.app.cli", "paper", "stiffness", "--json",
                        "--out", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    for body in ("rigid", "elastic"):
        assert out["summary"][body]["fe-map"]["e_delta_c"] <= 0.05
        assert out["summary"][body]["fe-map"]["e_delta_k"] <= 0.05


def test_the_study_writes_the_names_it_declares(small_study):
    """The pre-flight's list (output_names) is what the study writes: a name missing from it
    would be refused only after the FE work, one too many would refuse a user's file the
    study never touches."""
    from synth.choices import BODY_MODELS
    from synth.folders import MARKER
    from synth.paper.stiffness import output_names

    out, _ = small_study
    written = {p.name for p in out.iterdir()} - {MARKER}
    assert written == set(output_names([20, 50], [30], BODY_MODELS))
