"""Benchmark: how long short ``brdfx`` commands take, start to finish, in fresh processes.

Each figure is the median wall time of 5 runs of the command as a subprocess, beside the median of 5 runs
of bare ``python -c "import numpy"`` measured in the same run (the floor any command pays: interpreter
start and numpy), so contention on a shared machine shows in both. Targets (issue 11): ``fit gold``
<= 0.4 s, ``train gold`` <= 4 s, cold ``export gold --format all`` <= 2 s (a fresh process, fits cached,
an empty output folder), ``validate`` of one artifact <= 0.6 s. A private ``$BRDFX_CACHE`` is filled
once before timing (the fits and Eq. 2 matrices every later run reads).
Run: ``.venv/bin/python benchmarks/bench_cli.py``.
"""

from __future__ import annotations

import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BRDFX = str(Path(sys.executable).with_name("brdfx"))
RUNS = 5
TARGETS = {"fit gold": 0.4, "train gold": 4.0, "export gold --format all (cold)": 2.0, "validate gold.brdfx": 0.6}


def _cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _time(cmd: list[str], cwd: Path, env: dict, before=None) -> tuple[float, float]:
    """Median wall time and median CPU time (user + system) of RUNS runs of ``cmd`` (``before()`` untimed)."""
    wall, cpu = [], []
    for _ in range(RUNS):
        if before is not None:
            before()
        t0, c0 = time.perf_counter(), _cpu()
        subprocess.run(cmd, cwd=cwd, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wall.append(time.perf_counter() - t0)
        cpu.append(_cpu() - c0)
    return statistics.median(wall), statistics.median(cpu)


def main() -> None:
    work = Path(tempfile.mkdtemp(prefix="bench-cli-"))
    env = {**os.environ, "BRDFX_CACHE": str(work / "cache")}
    try:
        subprocess.run([BRDFX, "export", "gold", "--format", "all", "-o", "warm"], cwd=work, env=env, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fills the cache
        rows = [("python -c 'import numpy' (baseline)", _time([sys.executable, "-c", "import numpy"], work, env))]
        rows.append(("fit gold", _time([BRDFX, "fit", "gold"], work, env)))
        rows.append(("train gold", _time([BRDFX, "train", "gold", "-o", "mlp", "--force"], work, env)))
        rows.append(("export gold --format all (cold)",
                     _time([BRDFX, "export", "gold", "--format", "all", "-o", "exp"], work, env,
                           before=lambda: shutil.rmtree(work / "exp", ignore_errors=True))))
        rows.append(("validate gold.brdfx", _time([BRDFX, "validate", "warm/gold.brdfx"], work, env)))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    base = rows[0][1][0]
    print(f"| command | wall, median of {RUNS} | CPU (user + sys) | target (wall) | wall / baseline |")
    print("|---|---|---|---|---|")
    for name, (t, cpu) in rows:
        target = TARGETS.get(name)
        mark = "" if target is None else f"≤ {target:g} s ({'met' if t <= target else 'NOT met'})"
        print(f"| `{name}` | {t:.2f} s | {cpu:.2f} s | {mark} | {t / base:.1f} |")
    print(f"load average: {os.getloadavg()[0]:.1f} (2 cores; the machine may be shared)")


if __name__ == "__main__":
    sys.exit(main())
