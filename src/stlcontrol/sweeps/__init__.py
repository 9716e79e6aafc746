"""Monte Carlo studies and parameter sweeps of closed-loop runs, on Dask or in this process.

:func:`sweep` is the entry point; :mod:`.spec` reads the ``[sweep]`` table, :mod:`.run` is one
run (what a worker executes), :mod:`.store` keeps the rows (resumable Parquet),
:mod:`.engine` runs the jobs.
"""

from .api import load_sweep, plan_jobs, summarise, sweep, wilson_interval
from .spec import Parameter, SweepSpec, parse_sweep

__all__ = ["Parameter", "SweepSpec", "load_sweep", "parse_sweep", "plan_jobs", "summarise",
           "sweep", "wilson_interval"]
