"""The named choices and defaults of the learning stage, in a module with no dependencies.

The modules that implement them (:mod:`learn.models`, :mod:`learn.data`,
:mod:`learn.splits`) import them from here, so each is written once, and the
``gearcm train`` / ``gearcm evaluate`` parsers offer them without importing
scikit-learn, pandas or pyarrow: ``gearcm COMMAND --help`` stays fast.
"""

#: Estimator families of :func:`learn.models.train`.
#: ``rf-balanced``: a random forest with balanced class weights and leaves of at least 3
#: records (gearcm run's pipeline; README, Learning).
MODEL_KINDS = ("hgb", "rf", "rf-balanced", "svm", "logreg", "ordinal", "ordinal-rf",
               "ordinal-logreg")
DEFAULT_KIND = "hgb"
#: Training modes (:func:`learn.models.train`): plain features, or referenced to a baseline.
MODES = ("plain", "baseline")
#: Named feature sets (:func:`learn.models.select_features`).
#: ``core-snr``: ``core`` and, in baseline mode, the residual against the noise measured in
#: the records (learn.baseline.NOISE_FEATURES, tables with ``ord_tsa_noise``).
#: ``resid-snr`` (baseline mode only): the residual of the record's TSA against the baseline's
#: and over the noise (the ``b_*`` features of learn.baseline) without the referenced record
#: statistics (``bz_*``, ``br_*``) of ``core`` (gearcm run's pipeline until 2026-12-18).
#: ``resid-snr-stiffness``: ``resid-snr`` and the residual over the baseline's
#: load-proportional part (learn.baseline.STIFFNESS_FEATURES; measured, not the default).
#: ``resid-snr-twin``: ``resid-snr`` and the same residual against a simulated twin's
#: dynamic profile per harmonic (learn.baseline.TWIN_FEATURES, learn.twin; the model stores
#: the twin and computes the ``twin_profile`` column of a table without it: gearcm run
#: --feature-set resid-snr-twin, gearcm train --twin-spec; not the default).
#: ``resid-path``: ``resid-snr`` with each band's residual over the machine's own baseline in
#: that band, read without the path's weights (learn.baseline.PATH_FEATURES), in place of the
#: residual features that sum the bands with the path's weights (learn.baseline.PATH_WEIGHTED).
#: ``resid-path-twin``: ``resid-path`` and the least squares of the bands' excess on the twin's
#: crack spread times the machine's band energy (learn.baseline.PATH_TWIN_FEATURES; the model
#: stores the twin as ``resid-snr-twin`` does; measured, not the default).
FEATURE_SETS = ("all", "order", "core", "core-snr", "resid-snr", "resid-snr-stiffness",
                "resid-snr-twin", "resid-path", "resid-path-twin", "raw")
#: gearcm run's pipeline (learn.commands.run, README Learning): its model kind and feature
#: set, here so that `gearcm train --help` names the pipeline it is (it named resid-snr,
#: the pipeline before).
RUN_MODEL_KIND = "rf-balanced"
RUN_FEATURE_SET = "resid-path"
#: Feature sets that read each record's simulated-twin profile (learn.twin; the model stores
#: the twin's description: gearcm run builds it from the spec, gearcm train --twin-spec).
TWIN_SETS = ("resid-snr-twin", "resid-path-twin")
#: What the twin's crack change is divided by (learn.twin.profile_with_errors): ``slope``,
#: the load-proportional part T·S^tw of its healthy mesh harmonic, S^tw fitted over the
#: loads of the machine's baseline; ``healthy``, its healthy mesh harmonic |F^0_hz(T)|² at
#: the record's own speed and load, which needs no second load.
TWIN_REFERENCES = ("slope", "healthy")
#: Nominal crack level of each default severity class [%] (:class:`learn.data.SeverityBins`).
DEFAULT_LEVELS_PCT: tuple[float, ...] = (0.0, 10.0, 20.0, 30.0, 40.0, 50.0)
#: CLI names of the splits by operating condition (:data:`learn.splits.SPLITS`).
SPLIT_NAMES = ("speed", "load", "snr", "angle", "group", "crack-model", "random")
#: Scenario presets of the maintenance environment (:data:`learn.env.presets.PRESETS`).
ENV_PRESETS = ("default", "cheap-inspection", "noisy-sensor", "varying-duty", "windows",
               "realistic")
#: Which healthy records of a table are the baseline (:func:`learn.baseline.split_baseline`).
BASELINE_SELECTIONS = ("auto", "repeat0", "one", "all")


def scored_snr(goal: dict) -> str:
    """The SNR a domain-shift report's goal scores were read at (its ``goal``: ``"20 dB"``,
    or every SNR of a table with no scored record at the goal's); reports written before
    the field existed were read at the goal's SNR."""
    return goal.get("scored_at") or f"{goal['snr_db']:g} dB"
