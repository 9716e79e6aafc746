"""What our own Dask workers do when they start: ignore SIGINT.

A terminal's Ctrl-C goes to every process of the foreground process group, Dask's worker
processes included. Left alone, each would stop its run with a KeyboardInterrupt traceback.
The process that runs the sweep handles the Ctrl-C instead: it keeps the finished rows and
kills the workers (:mod:`stlcontrol.sweeps.engine`).
"""

from __future__ import annotations

import signal
import threading

from distributed import WorkerPlugin


class IgnoreSigint(WorkerPlugin):
    """Set SIGINT to ignored in every worker process of the cluster, now and in any worker
    started later (a restarted one): the scheduler attaches a registered plugin to each."""

    name = "stlcontrol-ignore-sigint"

    def setup(self, worker) -> None:
        # The worker's event loop, where plugins are set up, runs in its process's main
        # thread, the only one that may change a signal's handler.
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)
