"""What a ``gearcm generate`` shard worker imports (:func:`synth.parallel.prestart`).

A module of its own, with no imports at module level, so that the command can start
the fork server with this list before it imports anything heavy
(:func:`synth.parallel.start_server`).
"""

#: The writers, the chain's modules for ideal records and the scipy parts they load lazily
#: (the crack tables' interpolation).
CORE_MODULES = ("synth.dataset.execute", "synth.dataset.parquet_io", "synth.dataset.mcap_io",
                "synth.dataset.simulate", "synth.chain", "synth.tvms", "synth.harmonic_balance",
                "synth.sensor", "synth.crack_tables", "scipy.interpolate")
#: What realistic records (a ``[realism]`` spec) add: their chain and solvers.
REALISTIC_MODULES = ("synth.realistic", "synth.contact_balance", "synth.static_te",
                     "synth.transfer")
#: Everything a worker may need.
WORKER_MODULES = CORE_MODULES + REALISTIC_MODULES


def worker_modules(realistic: bool) -> tuple[str, ...]:
    """The modules to preload for a spec with (``realistic``) or without a ``[realism]``
    table: a module left out is imported by a worker when it needs it, so the choice only
    changes how soon the workers are ready (the realistic modules cost ~0.07 s)."""
    return WORKER_MODULES if realistic else CORE_MODULES


def spec_file_has_realism(path) -> bool:
    """Whether the TOML spec file at ``path`` has a ``[realism]`` table; True when it cannot
    be read or parsed (the spec's loader reports that, with a clear message; the full
    list is only slower)."""
    import tomllib

    try:
        with open(path, "rb") as f:
            return "realism" in tomllib.load(f)
    except (OSError, ValueError, RecursionError):    # (deep nesting: RecursionError)
        return True
