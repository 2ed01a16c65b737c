"""Catalogues at scale: one brdfx step (fit, train, export, validate) over many materials, on Dask.

    rows = brdfx.batch.run(["scans/", "merl/*"], "export", options={"formats": ["artifact"]}, output="out")

Runs on an embedded ``LocalCluster`` (one worker process per core) by default, on the cluster of a
scheduler address (or ``DASK_SCHEDULER_ADDRESS``), or with a ``dask.distributed.Client`` the caller
already has. Per-material isolation, resumable outputs keyed by content and options, and a summary
with an HTML report: :mod:`brdfx.batch.runner`, :mod:`brdfx.batch.sources`, :mod:`brdfx.batch.tasks`,
:mod:`brdfx.batch.report`.
"""

from __future__ import annotations

from brdfx.batch.runner import run
from brdfx.batch.sources import expand_sources
from brdfx.batch.tasks import TASKS

__all__ = ["run", "expand_sources", "TASKS"]
