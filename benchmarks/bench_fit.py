"""Benchmark of the ABC fit (Eq. 4): DS1 RGB fit time, all 100 MERL fits, ``brdfx --help`` cold start.

Run on demand: ``.venv/bin/python benchmarks/bench_fit.py [--repeats 5] [--nm-maxfev 20000]``.

* DS1 RGB fit time per built-in material (gold, gonio, cn, mag; spectral measurements converted to RGB
  once, outside the timing), median of ``--repeats`` wall-clock runs of :func:`brdfx.fitting.abc.fit_abc`
  including its multi-start and metrics. Baseline measured in the same run: scipy's Nelder-Mead on the
  same Eq. 4 cost, same parameterisation and bounds, from the same best grid start; its time and final
  cost are reported beside ours. Target: median <= 20 ms.
* All 100 ``merl/*`` DS1 fits (measurements queried beforehand): total wall-clock time. Target <= 5 s.
* ``brdfx --help`` in a fresh interpreter (subprocess), median of several. Target <= 0.3 s.

The machine is shared with other jobs: figures are what this run measured; the CPU time of this
process is printed beside the wall-clock time because it is less sensitive to the other jobs' load.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path


import brdfx.fitting.abc as fitting
from brdfx.materials.merl_nbrdf import inplane_measurement, material_names
from brdfx.materials.simulated import simulate

SIMULATED = ("gold", "gonio", "cn", "mag")


def time_fit(measurement, repeats: int) -> tuple[float, float, fitting.FitResult]:
    """Median wall-clock and CPU (process) time of a fit, and its result."""
    wall, cpu, result = [], [], None
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        result = fitting.fit_abc(measurement)
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return statistics.median(wall), statistics.median(cpu), result


def nelder_mead(measurement, maxfev: int) -> tuple[float, float, int]:
    """Nelder-Mead on the fitter's own Eq. 4 cost from its best grid start: (time s, final cost, evaluations)."""
    from scipy.optimize import minimize

    t = time.perf_counter()
    prob = fitting._InplaneProblem(measurement.theta_i, measurement.theta_r, measurement.values, "chitnis2024")
    x0 = prob.grid_starts(1)[0]
    nc = prob.nc
    bounds = [(0.0, None)] * (2 * nc) + [fitting.LOG_BOUNDS[k] for k in ("B", "C", "eta")]
    res = minimize(prob.data_cost, x0, method="Nelder-Mead", bounds=bounds,
                   options={"maxfev": maxfev, "xatol": 1e-10, "fatol": 1e-16, "adaptive": True})
    return time.perf_counter() - t, float(res.fun), int(res.nfev)


def help_cold_start(runs: int) -> float:
    exe = Path(sys.executable).with_name("brdfx")
    cmd = [str(exe), "--help"] if exe.exists() else [sys.executable, "-m", "brdfx", "--help"]
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"})
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--nm-maxfev", type=int, default=20000)
    args = ap.parse_args()

    rows = []
    fit_times, cpu_times = [], []
    for name in SIMULATED:
        m = fitting.get_plan("DS1").select(simulate(name).to_rgb())
        fitting.fit_abc(m)                                    # warm caches
        t_ours, cpu_ours, r = time_fit(m, args.repeats)
        t_nm, cost_nm, nfev_nm = nelder_mead(m, args.nm_maxfev)
        fit_times.append(t_ours)
        cpu_times.append(cpu_ours)
        rows.append((name, t_ours, r.cost, r.iterations, t_nm, cost_nm, nfev_nm, cpu_ours))
        print(f"  {name}: ours {t_ours * 1e3:.1f} ms, Nelder-Mead {t_nm * 1e3:.0f} ms", file=sys.stderr, flush=True)

    print("\nDS1 RGB fit (909 samples x 3 channels, 9 parameters), median of", args.repeats, "runs")
    print(f"{'material':<10} {'ours ms':>8} {'(CPU ms)':>8} {'ours cost':>11} {'iters':>5}   {'NM ms':>8} "
          f"{'NM cost':>11} {'NM evals':>8}   {'speed-up':>8} {'cost ours/NM':>12}")
    for name, t, c, it, tn, cn, nf, cpu in rows:
        print(f"{name:<10} {t * 1e3:8.1f} {cpu * 1e3:8.1f} {c:11.4g} {it:5d}   {tn * 1e3:8.0f} {cn:11.4g} {nf:8d}   "
              f"{tn / t:7.0f}x {c / cn:12.4f}")

    names = material_names()
    merl = [inplane_measurement(n) for n in names]
    fitting.fit_abc(merl[0])
    per = []
    t0, c0 = time.perf_counter(), time.process_time()
    for m in merl:
        t = time.perf_counter()
        fitting.fit_abc(m)
        per.append(time.perf_counter() - t)
    total, total_cpu = time.perf_counter() - t0, time.process_time() - c0
    t_help = help_cold_start(7)

    med = statistics.median(fit_times)
    print("\nfigure                                   measured     target   status")
    med_cpu = statistics.median(cpu_times)
    print(f"{'DS1 RGB fit, median of built-ins':<40} {med * 1e3:8.1f} ms   <= 20 ms   {'ok' if med <= 0.020 else 'MISSED'}")
    print(f"{'  the same, CPU time of the process':<40} {med_cpu * 1e3:8.1f} ms   <= 20 ms   "
          f"{'ok' if med_cpu <= 0.020 else 'MISSED'}")
    print(f"{'DS1 RGB fit, median of 100 merl/*':<40} {statistics.median(per) * 1e3:8.1f} ms   (info)")
    print(f"{'all 100 merl/* DS1 fits, total':<40} {total:8.2f} s    <= 5 s     {'ok' if total <= 5 else 'MISSED'}")
    print(f"{'  the same, CPU time of the process':<40} {total_cpu:8.2f} s    <= 5 s     "
          f"{'ok' if total_cpu <= 5 else 'MISSED'}")
    print(f"{'brdfx --help cold start, median of 7':<40} {t_help:8.3f} s    <= 0.3 s   {'ok' if t_help <= 0.3 else 'MISSED'}")
    nm_med = statistics.median(r[4] for r in rows)
    print(f"\nbaseline: Nelder-Mead median {nm_med * 1e3:.0f} ms, {nm_med / med:.0f}x slower than ours; "
          f"its final Eq. 4 cost / ours: " + ", ".join(f"{r[0]} {r[5] / r[2]:.3f}" for r in rows))
    print(f"load average during the run: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")


if __name__ == "__main__":
    main()
