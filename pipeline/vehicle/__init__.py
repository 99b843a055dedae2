"""Vehicle models driven over a road: parameters, quarter car, 7-DOF full car, modal analysis.

Compute only: arrays and dataclasses in SI units in and out. The tyre contact models that turn
a profile into an effective per-wheel input live in :mod:`pipeline.vehicle.tyre`.

Import from the modules: this file imports nothing, so that a stage's code (what
:mod:`pipeline.registry` hashes) is only the modules it uses.
"""
