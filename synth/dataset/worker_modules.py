"""What a ``gearcm generate`` shard worker imports (:func:`synth.parallel.prestart`).

A module of its own, with no imports, so that the command can start the fork server
with this list before it imports anything heavy (:func:`synth.parallel.start_server`).
"""

#: The writers, the chain's modules, steady and realistic, and the scipy parts they load
#: lazily (the crack tables' interpolation).
WORKER_MODULES = ("synth.dataset.execute", "synth.dataset.parquet_io", "synth.dataset.mcap_io",
                  "synth.dataset.simulate", "synth.chain",
                  "synth.tvms", "synth.harmonic_balance", "synth.sensor", "synth.realistic",
                  "synth.contact_balance", "synth.static_te", "synth.transfer",
                  "synth.crack_tables", "scipy.interpolate")
