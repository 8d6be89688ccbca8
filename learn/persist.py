"""Saving and loading severity models with skops, never pickle.

A model file is a skops archive (``skops.io.dump``) of
:meth:`learn.models.TrainedModel.to_dict`.  Loading first lists the types the
file would instantiate that skops does not trust by default
(``skops.io.get_untrusted_types``); if any is not on :data:`TRUSTED_TYPES`, the
explicit list of what ``gearcm train`` writes, the file is refused before
anything in it is built, so a crafted file cannot run code.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import skops.io as sio

from learn.models import TrainedModel
from synth.exceptions import InputError
from synth.files import atomic_write_bytes

#: Types beyond skops' defaults that a gearcm model file may hold (and nothing else).
TRUSTED_TYPES: tuple[str, ...] = (
    "learn.ordinal.EnvelopeDetector",
    "learn.ordinal.OrdinalClassifier",
    "sklearn.calibration._CalibratedClassifier",
    "sklearn.calibration._SigmoidCalibration",
    "sklearn.ensemble._hist_gradient_boosting.predictor.TreePredictor",
    "sklearn.feature_selection._univariate_selection.f_classif",
    "sklearn.feature_selection._univariate_selection.f_regression",
    "sklearn.tree._tree.Tree",
)


class UntrustedModelError(InputError):
    """A model file holds types gearcm does not trust; it was not loaded."""


#: The model's file name in a ``gearcm train --out`` folder (and in a ``gearcm run`` folder).
MODEL_FILE = "model.skops"


def model_path(path: str | Path) -> Path:
    """The model file that ``path`` names: the file itself, or ``path/model.skops`` when
    ``path`` is a folder (``gearcm train --out``, ``gearcm run --out``)."""
    path = Path(path)
    if path.is_dir():
        if not (path / MODEL_FILE).is_file():
            raise InputError(f"{path} is a folder without {MODEL_FILE}; give a gearcm train "
                             "--out folder or a model file")
        return path / MODEL_FILE
    return path


def save_model(model: TrainedModel, path: str | Path) -> Path:
    """Write a model with skops (to a temporary name, then renamed into place)."""
    path = check_model_path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # Deflate: tree ensembles are mostly small arrays that compress 5-10x.
    data = sio.dumps(model.to_dict(), compression=zipfile.ZIP_DEFLATED)
    return atomic_write_bytes(path, data)


def check_model_path(path: str | Path) -> Path:
    """``path`` as a place to save a model: refuses a folder and a file that is not a model."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"--out {path} is a folder; give the model file's name, e.g. "
                         f"{path / 'model.skops'}")
    if path.exists() and not is_model_file(path):
        raise InputError(f"--out {path} exists and is not a gearcm model file; refusing to "
                         "replace it (give another name)")
    return path


def untrusted_types(path: str | Path) -> list[str]:
    """Types in a model file that are neither skops defaults nor on :data:`TRUSTED_TYPES`."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such model file")
    try:
        listed = sio.get_untrusted_types(file=path)
    except OSError:
        raise
    except Exception as exc:  # an untrusted file: whatever skops cannot parse is bad input
        raise InputError(f"{path}: not a gearcm model file ({type(exc).__name__}: "
                         f"{str(exc).strip()[:160]})") from None
    return [t for t in listed if t not in TRUSTED_TYPES]


def is_model_file(path: str | Path) -> bool:
    """True when ``path`` is a skops archive written by :func:`save_model` (so it may be
    replaced by a new model; anything else at that path is never overwritten)."""
    try:
        with zipfile.ZipFile(path) as z:
            return b'"gearcm-severity-model' in z.read("schema.json")
    except (OSError, KeyError, zipfile.BadZipFile, ValueError):
        return False


def load_model(path: str | Path) -> TrainedModel:
    """Load a model written by :func:`save_model`, refusing files with untrusted types.

    Raises
    ------
    UntrustedModelError : the file would build a type not on the trusted list
        (nothing from the file is instantiated in that case).
    ValueError : the file is not a skops archive or not a gearcm model.
    """
    path = model_path(path)
    bad = untrusted_types(path)
    if bad:
        raise UntrustedModelError(
            f"refusing to load {path}: it holds types gearcm does not trust: {bad}. "
            "A model written by 'gearcm train' holds none; this file was made elsewhere or "
            "altered. Nothing in it was executed.")
    allowed = [t for t in sio.get_untrusted_types(file=path) if t in TRUSTED_TYPES]
    try:
        obj = sio.load(path, trusted=allowed)
        return TrainedModel.from_dict(obj)
    except OSError:
        raise
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    except Exception as exc:  # an untrusted file: whatever does not load is bad input
        raise InputError(f"{path}: cannot read the model ({type(exc).__name__}: "
                         f"{str(exc).strip()[:160]})") from None
