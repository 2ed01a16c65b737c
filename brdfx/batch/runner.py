"""``brdfx.batch.run``: one task over many materials on a Dask cluster, resumable, one row per material.

The cluster, in order of precedence: the ``client`` given (a ``dask.distributed.Client`` the caller
owns and keeps); a ``scheduler`` address, or Dask's ``scheduler-address`` setting
(``DASK_SCHEDULER_ADDRESS``), which runs the same batch on a real cluster; else an embedded
``LocalCluster`` sized to the machine: one single-threaded worker process per core (the nannies set
``OMP_NUM_THREADS``/``OPENBLAS_NUM_THREADS`` to 1, and each task pins BLAS with threadpoolctl), so the
fits do not fight over cores.

Each material's outputs go to ``<output>/<stem>-<digest>/``, ``digest`` a hash of the task, its options and the
material's content key (:mod:`brdfx.batch.sources`); the folder appears, with ``record.json``, only
when the material is complete. So a rerun skips every material already done (status ``skipped``), and a
batch killed at any point loses nothing finished. Materials with the same digest (a renamed copy) run once;
the others get status ``duplicate`` and the same outputs. Tasks lost with a dying worker are rerun
elsewhere by Dask (the materials of a task that finished before are not redone); a task whose
workers keep dying becomes failed rows. Large batches put several materials in one Dask task
(:func:`default_group`), so the scheduler's overhead per task is shared.

The results table is a list of records (dicts, one per material in SOURCE order), the shape of
``summary.json``: it needs no pandas, and ``pandas.DataFrame(rows)`` makes a frame of it.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import uuid
from collections.abc import Callable
from pathlib import Path

from brdfx.batch.sources import Material, expand_sources
from brdfx.batch.tasks import TASKS, read_record, run_group
from brdfx.batch.report import write_summary
from brdfx.errors import InputError

MAX_GROUP = 100
"""Most materials in one Dask task (see :func:`default_group`)."""


def task_digest(task: str, material: Material, options: dict) -> str:
    """16 hex digits of the task, its options and the material's content key: what makes two runs the same."""
    text = json.dumps({"task": task, "options": options, "content": material.content}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _folder_name(out: Path, material: Material, digest: str) -> str:
    """``<stem>-<digest>``, or the existing folder of the same digest (a renamed copy done earlier)."""
    existing = sorted(p.name for p in out.glob(f"*-{digest}") if p.is_dir())
    return existing[0] if existing else f"{material.stem}-{digest}"


def local_cluster(n_workers: int | None = None, **kwargs):
    """The embedded default: ``LocalCluster`` with one single-threaded worker process per core (its HTTP
    server, which shows the dashboard when bokeh is installed, on a free port).

    Its nannies do not set Dask's default ``MALLOC_TRIM_THRESHOLD_=65536`` (hand freed memory back to the
    OS at once): that also pins glibc's mmap threshold at 128 KiB, so every numpy temporary of a fit or a
    surface fit (0.2-2 MB) became an mmap, page faults and an munmap; measured, a worker's
    ``export --format all`` of a MERL material took 0.45 s instead of 0.30 s, a third of it system time.
    """
    import dask
    from distributed import LocalCluster

    with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}):
        return LocalCluster(n_workers=n_workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                            dashboard_address=":0", **kwargs)


def dask_installed() -> bool:
    """True when ``dask.distributed`` can be imported (the ``batch`` extra)."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


def open_client(scheduler: str | None = None, n_workers: int | None = None):
    """(client, owned resources to close) for a scheduler address, ``DASK_SCHEDULER_ADDRESS``, Dask's
    configured one, or else :func:`local_cluster`."""
    if not dask_installed():
        raise InputError("this needs Dask, which is not installed: pip install 'brdfx[batch]'")
    import dask
    from distributed import Client

    address = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or dask.config.get("scheduler-address", None)
    try:
        if address:
            client = Client(address, timeout="10s")
            return client, [client]
        cluster = local_cluster(n_workers)
        client = Client(cluster)
        return client, [client, cluster]
    except OSError as exc:
        raise InputError(f"cannot reach the Dask scheduler {address or ''}: {exc}".replace("  ", " ")) from None


def _lost(row: dict, exc: BaseException) -> dict:
    """The failed row of a task that Dask could not finish (its workers kept dying, or it was cancelled)."""
    first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return {**row, "status": "failed", "error": f"{exc.__class__.__name__}: {first}" if first else exc.__class__.__name__}


def run(sources: str | list[str], task: str, client=None, *, output: str | os.PathLike = "batch",
        options: dict | None = None, scheduler: str | None = None, n_workers: int | None = None,
        group: int | None = None, thumbnails: bool = True, summary: bool = True, on_start: Callable | None = None,
        on_row: Callable[[dict], None] | None = None) -> list[dict]:
    """Run ``task`` (fit, train, export or validate) on every material of ``sources``; the results table.

    ``options`` go to the task (fit: ``plan``, ``convention``, ``spectral``; export: ``formats``; train:
    ``epochs``, ``gamma``, ``gamma_unit``, ``seed``, ``batch_size``). ``group``: materials per Dask task
    (default :func:`default_group`). ``on_start(client, total, pending)``
    is called once the cluster is up, ``on_row(row)`` for every material as it finishes (done ones at
    once). With ``summary``, ``summary.csv``, ``summary.json`` and ``report.html`` are written to
    ``output`` (:mod:`brdfx.batch.report`).
    """
    if task not in TASKS:
        raise InputError(f"unknown batch task {task!r} (choose from {', '.join(TASKS)})")
    options = dict(options or {})
    materials = expand_sources(sources)
    out = Path(output)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{out}: cannot create the output folder ({exc.strerror or exc})") from None
    for stale in out.glob(".*.tmp"):  # staging folders of a killed batch
        shutil.rmtree(stale, ignore_errors=True)
    digests = [task_digest(task, m, options) for m in materials]
    rows: list[dict | None] = [None] * len(materials)
    first: dict[str, int] = {}
    keys: list[str] = []
    pending: list[int] = []
    for i, digest in enumerate(digests):
        if digest in first:
            keys.append(keys[first[digest]])
            continue
        first[digest] = i
        keys.append(_folder_name(out, materials[i], digest))
        key = keys[i]
        done = read_record(out / key)
        if done is not None:
            rows[i] = {**done, "material": materials[i].source, "status": "skipped"}
        else:
            pending.append(i)
    owned = []
    try:
        if pending:
            if client is None:
                client, owned = open_client(scheduler, n_workers)
            if on_start is not None:
                on_start(client, len(first), len(pending))
        for i in first.values():
            if rows[i] is not None and on_row is not None:
                on_row(rows[i])
        if pending:
            _compute(client, task, materials, keys, pending, rows, out, options, thumbnails, on_row, group)
    finally:
        for resource in owned:
            resource.close()
    for i, digest in enumerate(digests):
        if rows[i] is None:
            rows[i] = {**rows[first[digest]], "material": materials[i].source, "status": "duplicate",
                       "duplicate_of": materials[first[digest]].source}
    if summary:
        write_summary(out, rows)
    return rows


def default_group(pending: int, workers: int) -> int:
    """Materials per Dask task: one below ~16 per worker (a fine progress bar and balance), more for large
    batches so the scheduler's per-task overhead is shared, at most :data:`MAX_GROUP`."""
    return max(1, min(MAX_GROUP, pending // (16 * max(1, workers))))


def _compute(client, task, materials, keys, pending, rows, out, options, thumbnails, on_row, group) -> None:
    from distributed import as_completed

    if group is None:
        group = default_group(len(pending), len(client.scheduler_info().get("workers", {})))
    groups = [pending[k:k + group] for k in range(0, len(pending), group)]
    run_id = uuid.uuid4().hex[:8]  # a rerun's keys must not meet the cancelled tasks of an interrupted run
    submitted = client.map(run_group, [task] * len(groups), [[materials[i] for i in g] for g in groups],
                           [[str((out / keys[i]).resolve()) for i in g] for g in groups], [options] * len(groups),
                           [thumbnails] * len(groups),
                           key=[f"brdfx-{task}-{keys[g[0]]}-{len(g)}-{run_id}" for g in groups], pure=False)
    futures = dict(zip(submitted, groups))
    try:
        for future in as_completed(futures):
            members = futures[future]
            try:
                done = future.result()
            except Exception as exc:  # KilledWorker, CancelledError, ...: these materials fail, the batch goes on
                done = [_lost({"material": materials[i].source, "name": materials[i].stem, "task": task,
                               "key": keys[i], "eq5": None, "de00": None, "seconds": None, "output": str(out / keys[i]),
                               "files": [], "thumbnail": None, "worker": None}, exc) for i in members]
            for i, row in zip(members, done):
                rows[i] = row
                if on_row is not None:
                    on_row(row)
    except BaseException:  # interrupted: what finished is on disk; nothing more is started on the cluster
        client.cancel(list(futures))
        raise
