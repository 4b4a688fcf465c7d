"""The models of a run, sent to every worker once: a dask worker plugin holding the model files' bytes.

The scheduler gives a registered plugin to every worker, those that join (or are restarted) later
included, so a task names its model by key and finds it on its worker (:func:`incipient.fleet.tasks.
install_models`).  Unlike scattered data, nothing here can be lost with a worker.  Importing this module
imports ``distributed``: :mod:`incipient.fleet.update` imports it only when a fleet runs.
"""

from distributed.diagnostics.plugin import WorkerPlugin

__all__ = ["ModelsPlugin"]


class ModelsPlugin(WorkerPlugin):
    """Install ``models`` (key -> model file bytes) on each worker at its start; remove them at teardown."""

    def __init__(self, models):
        self.models = dict(models)

    def setup(self, worker):
        from .tasks import install_models

        install_models(self.models)

    def teardown(self, worker):
        from .tasks import remove_models

        remove_models(self.models)
