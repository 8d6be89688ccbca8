"""What a ``gearcm generate`` shard worker imports (:func:`synth.parallel.prestart`).

A module of its own, with no imports at module level, so that the command can start
the fork server with this list before it imports anything heavy
(:func:`synth.parallel.start_server`).
"""

#: The writers and the chain's modules for ideal records (the MLL's θ from the crack
#: tables is NumPy's, synth.crack_tables.thin_plate_spline).
CORE_MODULES = ("synth.dataset.execute", "synth.dataset.parquet_io", "synth.dataset.mcap_io",
                "synth.dataset.simulate", "synth.chain", "synth.tvms", "synth.harmonic_balance",
                "synth.sensor", "synth.crack_tables")
#: What the FE-mapped crack model (``limiting_line = "fe-map"``, the default) adds: its
#: interpolation of the tables' ΔC (synth.crack_map), scipy.interpolate, which brings
#: scipy.optimize, linalg, sparse and spatial (~28 % of the core's import time).
FE_MAP_MODULES = ("scipy.interpolate",)
#: What realistic records (a ``[realism]`` spec) add: their chain and solvers.
REALISTIC_MODULES = ("synth.realistic", "synth.contact_balance", "synth.static_te",
                     "synth.transfer")
#: Everything a worker may need.
WORKER_MODULES = CORE_MODULES + FE_MAP_MODULES + REALISTIC_MODULES


def worker_modules(realistic: bool, fe_map: bool = True) -> tuple[str, ...]:
    """The modules to preload for a spec with (``realistic``) or without a ``[realism]``
    table, and with (``fe_map``) or without the FE-mapped crack model: a module left out
    is imported by a worker when it needs it, so the choice only changes how soon the
    workers are ready (the realistic modules cost ~0.07 s).  A realistic spec preloads
    :data:`FE_MAP_MODULES` whatever its crack model: its transfer path's filters
    (scipy.signal) import scipy.interpolate anyway, once in the server rather than in
    every worker."""
    return CORE_MODULES + (FE_MAP_MODULES if fe_map or realistic else ()) + \
        (REALISTIC_MODULES if realistic else ())


def _spec_file(path) -> dict | None:
    import tomllib

    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except (OSError, ValueError, RecursionError):    # (deep nesting: RecursionError)
        return None


def spec_file_has_realism(path) -> bool:
    """Whether the TOML spec file at ``path`` has a ``[realism]`` table; True when it cannot
    be read or parsed (the spec's loader reports that, with a clear message; the full
    list is only slower)."""
    doc = _spec_file(path)
    return doc is None or "realism" in doc


def spec_file_uses_fe_map(path) -> bool:
    """Whether the TOML spec file at ``path`` may ask for the FE-mapped crack model: its
    ``parameters.limiting_line`` names ``fe-map`` or is absent (the default), or the file
    cannot be read (as :func:`spec_file_has_realism`)."""
    doc = _spec_file(path)
    if doc is None:
        return True
    lines = (doc.get("parameters") or {}).get("limiting_line") if isinstance(
        doc.get("parameters"), dict) else None
    if isinstance(lines, str):
        lines = [lines]
    return not isinstance(lines, list) or "fe-map" in lines


def spec_uses_fe_map(config: dict) -> bool:
    """:func:`spec_file_uses_fe_map` of a loaded spec (its normalised ``config``)."""
    lines = config.get("parameters", {}).get("limiting_line", {})
    return not isinstance(lines, dict) or "fe-map" in lines.get("values", ["fe-map"])
