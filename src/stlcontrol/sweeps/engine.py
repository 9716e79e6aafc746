"""Where the runs execute: in this process (``workers=0``), on a Dask ``LocalCluster`` of
``workers`` processes, on an existing scheduler by address, or on a user's ``Client``.

Rows come back to the calling process, which writes each one as it arrives (so the store
has a single writer). Dask reschedules the tasks of a worker that dies; a task that keeps
killing workers (``KilledWorker`` after Dask's allowed failures) becomes a row with its
error. The first Ctrl-C (see :mod:`stlcontrol.interrupt`) keeps the rows already finished
and cancels what has not finished.

The worker processes of our own ``LocalCluster`` ignore SIGINT once they have started
(:class:`~stlcontrol.sweeps.worker_plugin.IgnoreSigint`; a restarted worker too), so a
terminal's Ctrl-C, which goes to the whole process group, is handled by this process
alone: it stops the sweep, then kills the workers (their unfinished runs would be thrown
away anyway) instead of waiting for each to finish the run in hand. A Ctrl-C while the
workers are still starting may reach them before they ignore it.
"""

from __future__ import annotations

import logging
import os
import signal
import time
from collections.abc import Callable, Iterable
from contextlib import suppress

from .. import interrupt
from ..errors import STLError
from .run import Job, blank_row, error_cells, run_job
from .team_run import run_team_job

#: Dask settings of the workers of our own LocalCluster (read when the workers start).
LOCAL_WORKER_CONFIG = {
    # The nanny starts every worker with MALLOC_TRIM_THRESHOLD_=65536, so that glibc hands
    # freed memory back to the OS at once. Our runs allocate and free many small CasADi and
    # numpy objects; with that setting a run of `paper` was 2-28% slower in five
    # measurements (``python benchmarks/sweep.py --skip throughput,overhead,noise``, table in
    # docs/sweeps.md). None unsets it: glibc's own adaptive threshold applies, as in a serial
    # run.
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    # A worker's statistical profiler samples every thread's stack every 10 ms and takes the
    # GIL to do it: measured 12% slower runs on one worker. The profile is not needed.
    "distributed.worker.profile.enabled": False,
}

_TRIM = "MALLOC_TRIM_THRESHOLD_"


def _undo_nanny_environment(dask) -> None:
    """Take back what an earlier Dask nanny of this process wrote into ``os.environ``.

    A nanny copies its ``pre-spawn-environ`` into the environment of the process that runs
    it, and every process spawned later inherits it. So one LocalCluster started without our
    settings (someone's own, or a test's) would give our workers the slow trim threshold
    after all: measured in benchmarks/sweep.py, whose overhead part started such a cluster
    before the noise study. The variable is removed when it holds exactly Dask's configured
    value (a value of your own, any other number, is kept). Whether it was there when this
    process started cannot be told reliably, since a nanny may have run before stlcontrol
    was imported.
    """
    nanny_value = (dask.config.get("distributed.nanny.pre-spawn-environ", {}) or {}).get(_TRIM)
    if nanny_value is not None and os.environ.get(_TRIM) == str(nanny_value):
        del os.environ[_TRIM]


class SweepError(STLError):
    """A sweep cannot run (no scheduler at the address, a missing extra)."""


def _error_row(job: Job, exc: BaseException) -> dict:
    """The row of a run that returned no row (its worker died: ``KilledWorker``), with the
    cells and formats of :func:`run_job`'s rows and no worker process id (the run never
    finished anywhere)."""
    return {**blank_row(job, None), **error_cells(exc)}


def execute_job(job: Job) -> dict:
    """One job's row: a team run (:func:`~.team_run.run_team_job`) or a single-agent run
    (:func:`~.run.run_job`)."""
    return run_team_job(job) if job.team else run_job(job)


def execute_serial(jobs: Iterable[Job], on_row: Callable[[dict], None],
                   fn: Callable[[Job], dict] = execute_job) -> None:
    """Run ``jobs`` one after the other in this process (``fn`` runs one job)."""
    for job in jobs:
        interrupt.check()
        on_row(fn(job))


def execute_dask(jobs: list[Job], on_row: Callable[[dict], None], *, workers: int | None = None,
                 scheduler: str | None = None, client=None,
                 fn: Callable[[Job], dict] = execute_job) -> None:
    """Run ``jobs`` on Dask; ``on_row`` is called in this process for every finished run
    (``fn`` runs one job on a worker: the engine's overhead is measured with a no-op)."""
    try:
        import dask
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError as exc:
        raise SweepError(f"running a sweep on Dask needs the 'sweep' extra ({exc}): pip install"
                         " 'stlcontrol[sweep]', or use workers=0 (--workers 0)") from None

    own_cluster = own_client = None
    if client is None:
        if scheduler is not None:
            try:
                client = own_client = Client(scheduler, timeout="10s")
            except (OSError, ValueError, TimeoutError) as exc:
                raise SweepError(f"--scheduler {scheduler!r}: cannot connect to a Dask"
                                 f" scheduler there ({type(exc).__name__}: {exc})") from None
        else:
            # Quiet: a cancelled task or a restarted worker is reported by the rows, not by
            # Dask's log warnings.
            logging.getLogger("distributed").setLevel(logging.ERROR)
            _undo_nanny_environment(dask)

            from .worker_plugin import IgnoreSigint

            with dask.config.set(LOCAL_WORKER_CONFIG):
                own_cluster = LocalCluster(n_workers=workers or 1, threads_per_worker=1,
                                           processes=True, dashboard_address=None)
            client = own_client = Client(own_cluster)
            client.register_plugin(IgnoreSigint())
    stopping = False
    try:
        by_key = {}
        for job in jobs:
            fut = client.submit(fn, job, key=f"stlcontrol-run-{job.key}", pure=False,
                                retries=1)
            by_key[fut.key] = (fut, job)
        pending = as_completed([fut for fut, _ in by_key.values()])

        def take(done) -> None:
            for fut in done:
                job = by_key[fut.key][1]
                try:
                    row = fut.result()
                except Exception as exc:  # KilledWorker, a worker-side crash
                    row = _error_row(job, exc)
                on_row(row)

        while not pending.is_empty():
            done = pending.next_batch(block=False)
            if not done:
                time.sleep(0.05)
            take(done)
            if interrupt.requested():
                # rows that finished since the last batch are kept, not dropped
                take(pending.next_batch(block=False))
                raise KeyboardInterrupt
    except KeyboardInterrupt:
        stopping = True
        if own_cluster is None:  # someone else's workers: cancel what is queued there
            client.cancel([f for f, _ in by_key.values() if not f.done()])
        raise
    finally:
        _close(own_client, own_cluster, kill=stopping)


#: Seconds to wait for the client and the cluster to close. A shorter timeout makes
#: distributed raise and hang instead.
CLOSE_TIMEOUT_S = 2


def _close(client, cluster, kill: bool) -> None:
    """Close our own client and cluster (either may be None). With ``kill`` (a Ctrl-C), the
    worker processes are killed first: a worker in the middle of a run would otherwise keep
    the close waiting past its timeout. A close that times out is not an error of the
    sweep: every finished row is already stored."""
    if kill and cluster is not None:
        logging.getLogger("distributed").setLevel(logging.CRITICAL)
        hard = getattr(signal, "SIGKILL", signal.SIGTERM)
        for nanny in list(getattr(cluster, "workers", {}).values()):
            with suppress(Exception):  # a nanny of any state: best effort
                nanny.close_gracefully()  # do not restart the worker killed next
                if nanny.pid:
                    os.kill(nanny.pid, hard)
    for part in (client, cluster):
        if part is not None:
            with suppress(OSError):  # TimeoutError included
                part.close(timeout=CLOSE_TIMEOUT_S)
