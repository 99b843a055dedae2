"""A dask.distributed worker plugin of the fleet executor (imports distributed: optional)."""

from __future__ import annotations

import importlib
from collections.abc import Sequence

from distributed import WorkerPlugin


class ImportStages(WorkerPlugin):
    """Import the stage modules on every worker when it starts (or joins later).

    Otherwise the first drive on each worker pays for the imports inside its task (seconds),
    while the scheduler already counts the worker busy.
    """

    name = "pipeline-import-stages"

    def __init__(self, modules: Sequence[str]):
        self.modules = tuple(modules)

    def setup(self, worker) -> None:
        for module in self.modules:
            importlib.import_module(module)
