"""Where a fleet runs: an embedded ``dask.distributed`` LocalCluster (the default: one worker process per
core, one thread each, nothing to install or start), an existing cluster by its scheduler address, or a
client the caller already holds.  ``distributed`` is imported here only, when a fleet runs."""

import logging
import os
import time
from contextlib import contextmanager

__all__ = ["fleet_client", "NoWorkersError", "LOCAL_OPTIONS", "LOCAL_WORKER_CONFIG"]

#: seconds to wait for workers of an existing cluster
WORKER_WAIT_S = 120.0


class NoWorkersError(RuntimeError):
    """An existing cluster without workers (start some with ``dask worker ADDRESS``)."""


@contextmanager
def fleet_client(scheduler=None, workers=None, client=None):
    """Yield ``(client, info)``: ``info`` has ``kind`` ('local', 'remote' or 'given'), ``address``,
    ``n_workers`` and ``start_s`` (seconds to have the workers ready).

    - ``scheduler`` None and no ``client``: a LocalCluster of ``workers`` processes (default: the machine's
      cores), closed on exit;
    - ``scheduler`` an address (``tcp://host:8786``): that cluster; ``workers`` then means "wait until that
      many workers have joined" (default: at least one);
    - ``client``: used as it is, left open.
    """
    from distributed import Client

    t0 = time.perf_counter()
    if client is not None:
        yield client, {"kind": "given", "address": client.scheduler.address, "n_workers": _n_workers(client),
                       "start_s": 0.0}
        return
    if workers is not None and int(workers) < 1:
        raise ValueError(f"workers must be at least 1, got {workers!r}")
    cluster = None
    if scheduler is None:
        from distributed import LocalCluster

        n = int(workers) if workers else (os.cpu_count() or 1)
        quiet = _quiet_logs()
        quiet.__enter__()
        # a worker inherits this process's environment too (where an earlier cluster or the shell set the
        # variable): it is left out while the cluster lives, and put back after
        trim = os.environ.pop(TRIM_VARIABLE, None)
        try:
            import dask

            with dask.config.set(LOCAL_WORKER_CONFIG):  # read when each nanny is made, kept for its restarts
                cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, **LOCAL_OPTIONS)
        except BaseException:
            _restore(trim)
            quiet.__exit__(None, None, None)
            raise
        kind = "local"
        try:
            client = Client(cluster)
        except BaseException:
            cluster.close()
            _restore(trim)
            quiet.__exit__(None, None, None)
            raise
    else:
        kind = "remote"
        try:
            client = Client(scheduler, timeout=30)
        except OSError as err:
            raise OSError(f"cannot reach the dask scheduler at {scheduler} ({err}); start one with "
                          "`dask scheduler`") from None
        try:
            client.wait_for_workers(int(workers) if workers else 1, timeout=WORKER_WAIT_S)
        except TimeoutError:
            have = _n_workers(client)
            client.close()
            raise NoWorkersError(f"the dask scheduler at {scheduler} has {have} worker(s) after "
                                 f"{WORKER_WAIT_S:g} s; start some with `dask worker {scheduler}`") from None
    try:
        yield client, {"kind": kind, "address": client.scheduler.address, "n_workers": _n_workers(client),
                       "start_s": time.perf_counter() - t0}
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
            _restore(trim)
            quiet.__exit__(None, None, None)


#: a LocalCluster of the fleet: everything on the loopback interface (the scheduler's and the workers' HTTP
#: servers on free ports: two fleets at once do not collide), worker logs below errors silenced
LOCAL_OPTIONS = {"host": "127.0.0.1", "dashboard_address": "127.0.0.1:0", "worker_dashboard_address": "127.0.0.1:0",
                 "silence_logs": logging.ERROR}


#: the LocalCluster's workers start without the ``MALLOC_TRIM_THRESHOLD_`` dask sets for them (64 KiB): with any
#: such setting glibc stops adapting its mmap threshold, every array of a 65k-row batch is then a fresh
#: mapping whose pages fault in on first use, and a unit's update measured 10-28 % slower (a unit-year of
#: 1-minute data, best of 6 runs in one process: 0.46 s against 0.36-0.42 s); a worker's memory is its
#: largest unit's batches either way.  (A worker started by ``dask worker`` takes the cluster's own config:
#: ``docs/fleet.md`` says how to do the same there.)
TRIM_VARIABLE = "MALLOC_TRIM_THRESHOLD_"
LOCAL_WORKER_CONFIG = {f"distributed.nanny.pre-spawn-environ.{TRIM_VARIABLE}": None}


def _restore(trim):
    """Put this process's ``MALLOC_TRIM_THRESHOLD_`` back as it was before the cluster."""
    if trim is None:
        os.environ.pop(TRIM_VARIABLE, None)
    else:
        os.environ[TRIM_VARIABLE] = trim


@contextmanager
def _quiet_logs():
    """The in-process scheduler's logs below errors silenced while the cluster runs (a killed worker is
    reported in the units' outcomes instead)."""
    log = logging.getLogger("distributed")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        log.setLevel(level)


def _n_workers(client):
    try:
        return len(client.scheduler_info()["workers"])
    except Exception:
        return 0
