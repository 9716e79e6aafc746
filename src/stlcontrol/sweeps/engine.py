"""Where the runs execute: in this process (``workers=0``), on a Dask ``LocalCluster`` of
``workers`` processes, on an existing scheduler by address, or on a user's ``Client``.

Rows come back to the calling process, which writes each one as it arrives (so the store
has a single writer). Dask reschedules the tasks of a worker that dies; a task that keeps
killing workers (``KilledWorker`` after Dask's allowed failures) becomes a row with its
error. The first Ctrl-C (see :mod:`stlcontrol.interrupt`) cancels what has not finished.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

from .. import interrupt
from .run import Job, run_job


def _error_row(job: Job, exc: BaseException) -> dict:
    return {"key": job.key, "index": job.index, "seed": job.seed, "method": job.method,
            **{f"param:{k}": v for k, v in job.params.items()}, "satisfied": False,
            "error": f"{type(exc).__name__}: {exc}"}


def execute_serial(jobs: Iterable[Job], on_row: Callable[[dict], None],
                   fn: Callable[[Job], dict] = run_job) -> None:
    """Run ``jobs`` one after the other in this process (``fn`` runs one job)."""
    for job in jobs:
        interrupt.check()
        on_row(fn(job))


def execute_dask(jobs: list[Job], on_row: Callable[[dict], None], *, workers: int | None = None,
                 scheduler: str | None = None, client=None,
                 fn: Callable[[Job], dict] = run_job) -> None:
    """Run ``jobs`` on Dask; ``on_row`` is called in this process for every finished run
    (``fn`` runs one job on a worker: the engine's overhead is measured with a no-op)."""
    from dask.distributed import Client, LocalCluster, as_completed

    own_cluster = own_client = None
    if client is None:
        if scheduler is not None:
            client = own_client = Client(scheduler)
        else:
            own_cluster = LocalCluster(n_workers=workers or 1, threads_per_worker=1,
                                       processes=True, dashboard_address=None)
            client = own_client = Client(own_cluster)
    try:
        by_key = {}
        for job in jobs:
            fut = client.submit(fn, job, key=f"stlcontrol-run-{job.key}", pure=False,
                                retries=1)
            by_key[fut.key] = (fut, job)
        pending = as_completed([fut for fut, _ in by_key.values()])
        while not pending.is_empty():
            done = pending.next_batch(block=False)
            if not done:
                time.sleep(0.05)
            for fut in done:
                job = by_key[fut.key][1]
                try:
                    row = fut.result()
                except Exception as exc:  # KilledWorker, a worker-side crash
                    row = _error_row(job, exc)
                on_row(row)
            if interrupt.requested():
                client.cancel([f for f, _ in by_key.values() if not f.done()])
                raise KeyboardInterrupt
    finally:
        if own_client is not None:
            own_client.close()
        if own_cluster is not None:
            own_cluster.close()
