"""One module per DVC stage: read inputs, call compute, write outputs. The only glue.

A per-drive stage module has ``run_drive(config, paths, drive_id)`` (and optionally
``finish(config, paths)``, run once after all drives); ``calibrate`` works per gauge and
``fleet`` across drives, each with its own ``run``. Which stages there are, in which order, and
what each reads and writes is declared in :mod:`pipeline.registry`; they are run by
:func:`pipeline.fleet.executor.run_stage`. No stage module imports another.

This file imports nothing: it is part of every stage's code (:func:`pipeline.registry.code_files`).
"""
