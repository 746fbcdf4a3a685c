"""The dask worker plugin of the sweep's dask executor (a module of its own: importing
``distributed`` takes half a second, paid only when the dask executor is used)."""

from __future__ import annotations

from distributed.diagnostics.plugin import WorkerPlugin


class FollowDriver(WorkerPlugin):
    """Each worker process ends within :data:`vnsim.procs.WATCH_S` of the sweep driver's end
    (kill -9 included): a LocalCluster's workers never outlive the command that started them."""

    def __init__(self, driver: int):
        self.driver = driver

    def setup(self, worker):
        from vnsim.procs import watch_parent

        watch_parent(self.driver)
