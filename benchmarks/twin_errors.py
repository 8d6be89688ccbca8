"""What is the simulated twin worth once it knows a machine's gear errors? (issue #18)

The twin of :mod:`learn.twin` simulates perfect gears; what it cannot know, each machine's
own gear errors, is what README "A simulated twin per record" says is left of the machine
split.  This script scores the ``resid-snr-twin`` pipeline of a ``gearcm run`` folder with
each machine's twin given gear errors (:func:`learn.twin.add_twin_columns` ``errors``):

- ``perfect``: none (the run's own twin: the same figures as ``gearcm run --feature-set
  resid-snr-twin``, a check of this script);
- ``realised``: the machine's realised errors, drawn from the spec as the chain draws them
  (``synth.realistic._draw_errors``): **a bound, not a method** — a user does not have
  them; it says what identifying the errors from the healthy baseline could give at most
  through the twin's linearised mesh (:func:`synth.static_te.loaded_mesh`, harmonic
  balance without tooth separation);
- ``systematic``: the realised errors' part common to all teeth (each gear's mean profile
  slope and form; no pitch, no run-out): what an identification from the mesh harmonics
  alone could reach at most;
- ``pitch``: the per-tooth part only (pitch and run-out; no profile deviation);
- ``identified``: the errors identified from each machine's healthy baseline records
  (``benchmarks/identify_errors.py``: the quasi-static load pattern of the first
  mesh band; a method: no realised error and no label enters).

Same table, baseline, folds and recipe as ``gearcm run`` (``learn.commands.evaluate.
shift_files``, no detectability map); prints macro-F1 per split, pooled and the model's
AUC healthy vs 20 %.

    python benchmarks/twin_errors.py OUT --spec SPEC [--errors realised] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

SPLITS = ("speed", "load", "angle", "machine", "quality", "transfer-path")
ERROR_PARTS = ("perfect", "realised", "systematic", "pitch", "identified")


def part_of(errors, part: str):
    """The ``part`` (:data:`ERROR_PARTS`) of a :class:`synth.errors.MeshErrors`."""
    if errors is None or part == "perfect":
        return None
    if part == "realised":
        return errors

    def gear(g):
        if g is None:
            return None
        z = g.teeth
        if part == "systematic":
            return replace(g, pitch=np.zeros(z), eccentricity=0.0,
                           profile_slope=np.full(z, g.profile_slope.mean()),
                           profile_form=np.tile(g.profile_form.mean(axis=0), (z, 1)))
        return replace(g, profile_slope=np.zeros(z), profile_form=np.zeros_like(g.profile_form))

    return replace(errors, pinion=gear(errors.pinion), gear=gear(errors.gear))


def machine_errors(spec_path: Path, part: str) -> dict:
    """Per machine id of the spec: the ``part`` of its realised gear errors."""
    from synth.dataset.simulate import request_for
    from synth.dataset.spec import load_spec
    from synth.realistic import _draw_errors

    first = {}
    for sc in load_spec(spec_path).scenarios():
        first.setdefault(str(sc.machine_id or ""), sc)
    out = {}
    for m, sc in first.items():
        req = request_for(sc)
        out[m] = part_of(_draw_errors(req.realism, req.pair, req.machine_seed, {}), part)
    return out


def score(folder: Path, spec_path: Path, part: str) -> dict:
    from learn.baseline import split_baseline
    from learn.commands.evaluate import shift_files
    from learn.commands.run import BASELINE_SELECT, headline
    from learn.data import read_feature_table
    from learn.models import train
    from learn.twin import TwinDescription, add_twin_columns
    from synth.dataset.spec import load_spec

    t0 = time.process_time()
    table = read_feature_table(folder / "features")
    desc = TwinDescription.from_spec(load_spec(spec_path))
    base, _ = split_baseline(table, BASELINE_SELECT)
    if part == "identified":
        from identify_errors import identify_machines

        found = identify_machines(base, desc, bands=1)
        errors = {m: f.errors for m, f in found.items()}
    else:
        errors = machine_errors(spec_path, part)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        table = add_twin_columns(table, base, desc, errors=errors)
    t_twin = time.process_time() - t0
    baseline, scored = split_baseline(table, BASELINE_SELECT)
    model = train(scored, kind="rf-balanced", search=False, mode="baseline",
                  baseline=baseline, feature_set="resid-snr-twin", twin=desc)
    with tempfile.TemporaryDirectory() as tmp:
        report = shift_files(model, table, Path(tmp), detectability=False,
                             baseline_select=BASELINE_SELECT, say=lambda m: None)
    head = headline(report)
    out = {s: head[s]["macro_f1"] for s in SPLITS if s in head and "macro_f1" in head[s]}
    out["pooled"] = head["pooled"]["macro_f1"]
    out["auc_20pct"] = head["pooled"]["auc_20pct"]
    out["twin_cpu_s"] = t_twin
    out["cpu_s"] = time.process_time() - t0
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folder", type=Path, help="a gearcm run output folder")
    ap.add_argument("--spec", type=Path, required=True, help="the run's spec")
    ap.add_argument("--errors", choices=ERROR_PARTS, nargs="+", default=["realised"])
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    result = {}
    for part in args.errors:
        result[part] = score(args.folder, args.spec, part)
        r = result[part]
        print(f"{part}: " + "  ".join(f"{k} {v:.3f}" for k, v in r.items()), flush=True)
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
