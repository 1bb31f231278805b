"""Sweeps: many closed-loop runs over a grid of scenarios and settings, on Ray.

The layer above :mod:`wbmpc.loop`: :mod:`~wbmpc.sweep.spec` reads a sweep file and
expands it into runs (each validated, each keyed by a hash of its inputs),
:mod:`~wbmpc.sweep.engine` runs tasks on a local Ray instance or a cluster,
:mod:`~wbmpc.sweep.worker` runs one closed loop in a worker,
:mod:`~wbmpc.sweep.sweep` resumes and stores them, :mod:`~wbmpc.sweep.results` writes
``results.parquet``, ``summary.md`` and the plot. ``wbmpc sweep`` is the command line
(docs/sweeps.md). Ray is imported on first use only.
"""
