"""The car identified from its own drive: parameters with uncertainty, validated on held-out
sections.

Compute only (arrays and dataclasses in SI units in and out): :mod:`.static` (standstills),
:mod:`.model` (parameters and the 7-DOF frequency response), :mod:`.frequency` (the Whittle fit,
the estimator kept), :mod:`.timedomain` (the output-error fit, the second method),
:mod:`.core` (the whole identification), :mod:`.output` (JSON and vehicle-file mappings).
"""
