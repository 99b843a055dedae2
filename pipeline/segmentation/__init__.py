"""Distance along the drive, speed sections, and alignment of a road profile with the drive.

Pure compute (arrays in SI units in; arrays, DataFrames or result dataclasses out):

- :mod:`.distance`: ``resample_speed``, ``distance_from_speed``;
- :mod:`.sections`: ``SectionSettings``, ``split_sections``;
- :mod:`.alignment`: ``estimate_offset``, ``apply_offset``, ``estimate_distance_map``.

Import from the modules: this file imports nothing, so that a stage's code (what
:mod:`pipeline.registry` hashes) is only the modules it uses.
"""
