"""``brdfx batch`` on the default local cluster against one process, and a projection to a large cluster.

    .venv/bin/python benchmarks/bench_batch.py [--small 20] [--large 100] [--repeats 3]

Targets (issue 15), measured in one run on this machine (2 cores, shared with other work, so absolute
times vary between runs; each variant starts from an empty fit cache, so every fit is done):

* ``batch export --format artifact`` over ``merl/*``: marginal throughput, (time for 100 - time for 20) / 80
  per material, >= 1.7x that of the serial in-process loop over the same per-material step
  (:func:`brdfx.batch.tasks.run_material`, thumbnail included in both); the cluster's start-up (workers
  up and registered) <= 3 s, reported separately.
* ``brdfx batch export --format all`` over 20 materials (a fresh process, start-up included) <= 1.5x the
  in-process time for the same work (one fresh process exporting the 20 with
  :func:`brdfx.converters.export`) and >= 6x faster than one ``brdfx export`` process per material; each
  variant the best of ``--repeats`` rounds that run the three in turn (every ratio printed too).
* The per-material overhead of the batch (scheduler round trip plus transfer of the task and its row,
  measured with the real payloads and a step that does nothing) and the projected throughput of a
  100-worker cluster for 1e4 and 1e6 materials.

On a loaded machine the wall-clock ratios measure the load more than the batch; the CPU seconds per
material (the serial loop's, and the workers' summed over both) are printed beside them, with the ratio
they imply on free cores.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BRDFX = [sys.executable, "-m", "brdfx"]


def fresh_cache(root: Path, tag: str) -> dict:
    """Point ``BRDFX_CACHE`` (this process, and the workers and subprocesses it starts) at an empty folder."""
    os.environ["BRDFX_CACHE"] = str(root / f"cache-{tag}")
    return dict(os.environ)


def serial(materials, out: Path, mark: int) -> tuple[float, float]:
    """Wall time of the in-process loop, and its CPU seconds per material after the first ``mark``."""
    from brdfx.batch.tasks import run_material

    start = time.perf_counter()
    cpu = []
    for k, m in enumerate(materials):
        if k == mark:
            cpu.append(time.process_time())
        row = run_material("export", m, str(out / m.stem), {"formats": ["artifact"]})
        assert row["status"] == "done", row["error"]
    cpu.append(time.process_time())
    return time.perf_counter() - start, (cpu[-1] - cpu[0]) / max(1, len(materials) - mark)


def batched(names, out: Path, mark: int) -> tuple[float, list[float], float]:
    """Wall time of ``brdfx.batch.run`` on a new default cluster (start-up included), the times at which
    rows arrived, and the workers' CPU seconds per material after the first ``mark`` rows."""
    from distributed import Client

    from brdfx.batch import run
    from brdfx.batch.runner import local_cluster

    start = time.perf_counter()
    arrivals: list[float] = []
    cpu: list[float] = []
    with local_cluster() as cluster, Client(cluster) as client:
        def on_row(row: dict) -> None:
            arrivals.append(time.perf_counter() - start)
            if len(arrivals) == mark:
                cpu.append(sum(client.run(time.process_time).values()))

        rows = run(names, "export", client, output=out, options={"formats": ["artifact"]}, on_row=on_row)
        cpu.append(sum(client.run(time.process_time).values()))
    assert all(r["status"] == "done" for r in rows), [r["error"] for r in rows if r["error"]]
    return time.perf_counter() - start, arrivals, (cpu[-1] - cpu[0]) / max(1, len(names) - mark)


def startup() -> float:
    from distributed import Client

    from brdfx.batch.runner import local_cluster

    start = time.perf_counter()
    with local_cluster() as cluster, Client(cluster) as client:
        client.wait_for_workers(len(cluster.workers))
        return time.perf_counter() - start


def nothing(task, materials, folders, options, thumbnails=True) -> list[dict]:
    """A group step that does nothing and returns rows of the real size: what the batch adds per material."""
    return [{"material": m.source, "name": m.stem, "task": task, "key": Path(f).name, "status": "done", "error": None,
             "eq5": 0.1, "seconds": 0.0, "output": f, "files": [f"{m.stem}.brdfx"], "thumbnail": "thumbnail.png",
             "worker": "host:1"} for m, f in zip(materials, folders)]


def overhead(materials, n: int, group: int) -> float:
    """Seconds per material of scheduling, transfer and collection on the local cluster (no work), with
    ``group`` materials per Dask task."""
    from distributed import Client, as_completed

    from brdfx.batch.runner import local_cluster

    items = (materials * (n // len(materials) + 1))[:n]
    groups = [items[k:k + group] for k in range(0, n, group)]
    options = {"formats": ["artifact"]}
    with local_cluster() as cluster, Client(cluster) as client:
        client.wait_for_workers(len(cluster.workers))
        client.submit(nothing, "export", items[:1], ["/tmp/x"], options, pure=False).result()
        start = time.perf_counter()
        futures = client.map(nothing, ["export"] * len(groups), groups,
                             [[f"/tmp/out/{m.stem}-{k}" for m in g] for k, g in enumerate(groups)],
                             [options] * len(groups), [True] * len(groups), pure=False)
        for future in as_completed(futures):
            future.result()
        return (time.perf_counter() - start) / n


def wall(cmd: list[str], env: dict) -> float:
    start = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    from brdfx.batch import expand_sources

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--small", type=int, default=20)
    parser.add_argument("--large", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=3, help="rounds of the --format all comparison (best of)")
    args = parser.parse_args()
    materials = expand_sources(["merl/*"])[:args.large]
    names = [m.source for m in materials]
    small, large = args.small, len(materials)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        fresh_cache(root, "warm")
        serial(materials[:1], root / "warm", 0)  # imports, so the serial loop is timed warm
        batched(names[:2], root / "warm-batch", 1)  # the same for the workers' first start (file cache, .pyc)
        t, arrivals = {}, None
        for k in (small, large):
            fresh_cache(root, f"serial{k}")
            t["serial", k], cpu_serial = serial(materials[:k], root / f"serial{k}", small)
            fresh_cache(root, f"batch{k}")
            t["batch", k], arrivals, cpu_batch = batched(names[:k], root / f"batch{k}", small)
        up = startup()
        workers = os.cpu_count() or 1
        per_serial = (t["serial", large] - t["serial", small]) / (large - small)
        per_batch = (t["batch", large] - t["batch", small]) / (large - small)
        in_run = (arrivals[-1] - arrivals[small - 1]) / (large - small)
        print(f"batch export --format artifact over merl/*, {workers} cores, default local cluster "
              f"(load average at the start {os.getloadavg()[0]:.1f})")
        print(f"{'':28s} {small:>8d} {large:>8d}   marginal s/material")
        for name, label in (("serial", "serial in-process loop"), ("batch", "brdfx.batch.run (cold)")):
            marginal = (t[name, large] - t[name, small]) / (large - small)
            print(f"{label:28s} {t[name, small]:7.2f}s {t[name, large]:7.2f}s   {marginal:.4f}")
        print(f"marginal throughput: batch {1 / per_batch:.2f}/s, serial {1 / per_serial:.2f}/s, "
              f"ratio {per_serial / per_batch:.2f}x (target >= 1.7x)")
        print(f"  within the {large}-material batch, rows {small}..{large}: {in_run:.4f} s/material, "
              f"ratio {per_serial / in_run:.2f}x")
        print(f"  CPU per material after the first {small}: serial {cpu_serial:.4f} s, batch workers {cpu_batch:.4f} s: "
              f"on {workers} free cores the ratio would be {workers * cpu_serial / cpu_batch:.2f}x")
        print(f"cluster start-up (workers registered): {up:.2f} s (target <= 3 s); first row after "
              f"{arrivals[0]:.2f} s (start-up plus the workers' first imports)")

        twenty = names[:20]
        code = ("import sys; from brdfx.converters import export\n"
                "for i, m in enumerate(sys.argv[2:]): export(m, ['all'], f'{sys.argv[1]}/{i}', force=True)")

        def in_process(k: int) -> float:
            return wall([sys.executable, "-c", code, str(root / f"inproc{k}"), *twenty], fresh_cache(root, f"inproc{k}"))

        def batch_cli(k: int) -> float:
            return wall(BRDFX + ["batch", "export", *twenty, "--format", "all", "--no-thumbnails", "-o",
                                 str(root / f"cli{k}")], fresh_cache(root, f"cli{k}"))

        def processes(k: int) -> float:
            env = fresh_cache(root, f"procs{k}")
            start = time.perf_counter()
            for i, m in enumerate(twenty):
                subprocess.run(BRDFX + ["export", m, "--format", "all", "-o", str(root / f"procs{k}" / str(i))],
                               env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            return time.perf_counter() - start

        runs = {"in": [], "cli": [], "procs": []}
        for k in range(args.repeats):  # the three variants in turn, so a busy spell slows all of them
            for name, fn in (("in", in_process), ("cli", batch_cli), ("procs", processes)):
                runs[name].append(fn(k))
        t_in, t_cli, t_procs = (min(runs[n]) for n in ("in", "cli", "procs"))
        ratios = [p / c for p, c in zip(runs["procs"], runs["cli"])]
        print(f"\nexport --format all over 20 materials (fresh processes, cold fit cache; best of {args.repeats})")
        print(f"  one process, in-process loop      {t_in:6.2f} s")
        print(f"  brdfx batch export (CLI)          {t_cli:6.2f} s   {t_cli / t_in:.2f}x in-process (target <= 1.5x)")
        print(f"  one brdfx export per material     {t_procs:6.2f} s   batch {t_procs / t_cli:.1f}x faster (target >= 6x)")
        for name, label in (("in", "in-process"), ("cli", "batch CLI"), ("procs", "processes")):
            print(f"  {label} round by round: {', '.join(f'{t:.2f}' for t in runs[name])} s")
        print(f"  the ratio round by round: {', '.join(f'{r:.2f}' for r in ratios)}x")

        from brdfx.batch.runner import MAX_GROUP, default_group

        print("\nper-material overhead on the local cluster (scheduler + transfer + collection, empty step):")
        cost = {}
        for group in (1, MAX_GROUP):
            cost[group] = overhead(materials, 4000, group)
            print(f"  {group:3d} material(s) per Dask task: {cost[group] * 1e3:7.3f} ms")
        # cost(G) = per_task / G + per_material, from the two measurements
        per_task = max(0.0, (cost[1] - cost[MAX_GROUP]) * MAX_GROUP / (MAX_GROUP - 1))
        per_material = max(0.0, cost[1] - per_task)
        print(f"  = {per_task * 1e3:.3f} ms per Dask task + {per_material * 1e3:.3f} ms per material")
        print("projection, 100 dedicated single-threaded workers, export --format artifact: work per material = the "
              f"serial loop's CPU time ({cpu_serial:.3f} s; wall {per_serial:.3f} s here) plus the overhead per "
              "material, the scheduler handing out at most one material per that overhead:")
        for n in (10_000, 1_000_000):
            group = default_group(n, 100)
            per = per_task / group + per_material
            workers_rate, scheduler_rate = 100 / (cpu_serial + per), 1 / per
            rate = min(workers_rate, scheduler_rate)
            print(f"  {n:>9d} materials ({group} per task): {rate:7.0f} materials/s, {n / rate / 60:8.1f} min "
                  f"({'scheduler-bound' if scheduler_rate < workers_rate else 'worker-bound'}; "
                  f"ungrouped: {min(100 / (cpu_serial + cost[1]), 1 / cost[1]):.0f}/s)")


if __name__ == "__main__":
    main()
