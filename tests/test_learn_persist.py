"""skops persistence (learn.persist): round trip, refusal of untrusted types."""

import os
import zipfile

import numpy as np
import pandas as pd
import pytest
import skops.io as sio

from learn.baseline import split_baseline
from learn.models import MODEL_KINDS, train
from learn.persist import TRUSTED_TYPES, UntrustedModelError, load_model, save_model
from learn.synthetic import feature_table

EXECUTED = []


class Payload:
    """Stands for a malicious object: building it from a file records that it ran."""

    def __init__(self):
        self.x = 1

    def __setstate__(self, state):
        EXECUTED.append("setstate")
        self.__dict__.update(state)


@pytest.fixture(scope="module")
def table():
    return feature_table(rpm=(800, 1000, 1200), repeats=2, snr_db=(None, 20.0))


@pytest.mark.parametrize("kind, mode", [(k, "plain") for k in MODEL_KINDS]
                         + [("ordinal", "baseline")])
def test_round_trip_identical_predictions(table, tmp_path, kind, mode):
    base = None
    data = table
    if mode == "baseline":
        base, data = split_baseline(table)
    # few boosting iterations / trees: the round trip is under test, not the fit
    small = {"ordinal": ({"model__estimator__max_iter": 10}, {"model__max_iter": 10}),
             "ordinal-rf": ({"model__estimator__n_estimators": 5},
                            {"model__n_estimators": 5}),
             "hgb": ({"model__max_iter": 10}, {"model__max_iter": 10}),
             "rf": ({"model__n_estimators": 5}, {"model__n_estimators": 5}),
             "rf-balanced": ({"model__n_estimators": 5}, {"model__n_estimators": 5})
             }.get(kind)
    model = train(data, kind=kind, search=False, mode=mode, baseline=base,
                  context=mode == "baseline", params=small)
    if base is not None:
        from learn.baseline import HealthyBaseline

        base = HealthyBaseline.from_table(base, model.feature_names)
    path = save_model(model, tmp_path / "sub" / "m.skops")
    assert zipfile.is_zipfile(path)
    assert [p.name for p in path.parent.iterdir()] == ["m.skops"]   # no temporary left
    back = load_model(path)
    np.testing.assert_array_equal(back.predict_class(data, base), model.predict_class(data, base))
    np.testing.assert_array_equal(back.regress_level(data, base), model.regress_level(data, base))
    pd.testing.assert_frame_equal(back.predict_table(data, base), model.predict_table(data, base))
    assert back.feature_names == model.feature_names and back.bins == model.bins
    assert (back.mode, back.context, back.design_names) == (model.mode, model.context,
                                                           model.design_names)
    assert back.info == model.info
    # the trusted list is what the file needs, explicitly (skops' defaults aside)
    assert set(sio.get_untrusted_types(file=path)) <= set(TRUSTED_TYPES)


def _crafted(tmp_path, table, extra):
    d = train(table, kind="svm", search=False).to_dict()
    d["info"] = dict(d["info"], **extra)
    path = tmp_path / "crafted.skops"
    sio.dump(d, path)
    return path


def test_object_of_unknown_class_is_refused_not_built(table, tmp_path):
    path = _crafted(tmp_path, table, {"payload": Payload()})
    EXECUTED.clear()
    with pytest.raises(UntrustedModelError, match=r"refusing to load .*Payload.*Nothing in it "
                                                  r"was executed"):
        load_model(path)
    assert EXECUTED == []
    # positive control: trusting the type does build the object (so the check above means it)
    sio.load(path, trusted=sio.get_untrusted_types(file=path))
    assert EXECUTED == ["setstate"]


def test_function_reference_is_refused(table, tmp_path):
    path = _crafted(tmp_path, table, {"hook": os.system})
    with pytest.raises(UntrustedModelError, match="system"):
        load_model(path)


def test_not_a_model_file(tmp_path, table):
    junk = tmp_path / "junk.skops"
    junk.write_bytes(b"definitely not a zip")
    with pytest.raises(ValueError, match="not a gearcm model file"):
        load_model(junk)
    with pytest.raises(ValueError, match="no such model file"):
        load_model(tmp_path / "missing.skops")
    other = tmp_path / "other.skops"
    sio.dump({"a": 1}, other)
    with pytest.raises(ValueError, match="not a gearcm severity model"):
        load_model(other)
