"""Benchmark: ``brdfx export gold --format all`` with a warm cache, and the two spectral EXR bakes.

Three timings, each with a baseline measured in the same run:

* export -- ``brdfx export gold --format all`` as a subprocess (interpreter start, imports, artifact
  copies, MaterialX, both EXRs, USD), warm cache; target <= 3 s. Baseline: the same command with an
  empty cache (both ABC fits included), run once.
* in-plane bake -- 121 x 121 (theta_i, theta_r) x 31 wavelengths of the spectral ABC artifact through
  onnxruntime in one batch (``brdfx.converters.exr.bake_inplane``); target <= 0.5 s.
* isotropic bake -- 90 x 90 (theta_h, theta_d) x 31 wavelengths (``bake_isotropic``); target <= 1 s.

The bake baseline is the straightforward loop: one onnxruntime call per sample (one direction pair,
one wavelength). It is timed on a random subset of samples and extrapolated to the full table (the loop
over all 450 000 samples would take minutes); the table says so. Best of 3 for the fast paths.
Run: ``.venv/bin/python benchmarks/bench_export.py`` (the machine may be shared: figures vary).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from brdfx.converters.exr import PHI_D_DEG, bake_inplane, bake_isotropic, inplane_axes, isotropic_axes
from brdfx.model.geometry import directions_from_half_diff
from brdfx.pipeline import material_artifact
from brdfx.artifact.runtime import Model

BRDFX = str(Path(sys.executable).with_name("brdfx"))
LOOP_SUBSET = 1500
REPEATS = 3


def _export_once(out: Path, env: dict | None = None) -> float:
    shutil.rmtree(out, ignore_errors=True)
    start = time.perf_counter()
    subprocess.run([BRDFX, "export", "gold", "--format", "all", "-o", str(out)], check=True, env=env,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def _best(fn, repeats: int = REPEATS) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def _loop_per_sample(call, samples: list) -> float:
    start = time.perf_counter()
    for s in samples:
        call(*s)
    return (time.perf_counter() - start) / len(samples)


def main() -> int:
    work = Path(tempfile.mkdtemp(prefix="bench_export."))
    try:
        material_artifact("gold"), material_artifact("gold", spectral=True)  # warm the cache
        _export_once(work / "warmup")
        warm = min(_export_once(work / "out") for _ in range(REPEATS))
        cold = _export_once(work / "cold", env=dict(os.environ, BRDFX_CACHE=str(work / "cache")))

        art = material_artifact("gold", spectral=True)
        model = Model(art)
        wl = art.band_wavelengths_nm
        rng = np.random.default_rng(0)

        a = inplane_axes()
        n_inplane = len(a) ** 2 * len(wl)
        t_inplane = _best(lambda: bake_inplane(model, wl))
        picks = [(rng.choice(a), rng.choice(a), rng.choice(wl)) for _ in range(LOOP_SUBSET)]
        loop_inplane = _loop_per_sample(lambda ti, tr, w: model.evaluate_inplane([ti], [tr], [w]), picks) * n_inplane

        th, td = isotropic_axes()
        n_iso = len(th) * len(td) * len(wl)
        t_iso = _best(lambda: bake_isotropic(model, wl))
        picks = []
        for _ in range(LOOP_SUBSET):
            wi, wo = directions_from_half_diff(np.radians(rng.choice(th, 1)), np.radians(rng.choice(td, 1)),
                                               np.radians(PHI_D_DEG))
            picks.append((wi, wo, rng.choice(wl, 1)))
        loop_iso = _loop_per_sample(lambda wi, wo, w: model.evaluate_directions(wi, wo, w), picks) * n_iso
    finally:
        shutil.rmtree(work, ignore_errors=True)

    rows = [
        ("export gold --format all (warm cache)", warm, 3.0, cold, "same command, empty cache (fits)"),
        (f"in-plane EXR bake {len(a)}x{len(a)}x{len(wl)}", t_inplane, 0.5, loop_inplane,
         f"per-sample onnxruntime loop, {LOOP_SUBSET} samples extrapolated"),
        (f"isotropic EXR bake {len(th)}x{len(td)}x{len(wl)}", t_iso, 1.0, loop_iso,
         f"per-sample onnxruntime loop, {LOOP_SUBSET} samples extrapolated"),
    ]
    print(f"{'benchmark':44s} {'time':>8s} {'target':>7s} {'ok':>3s} {'baseline':>9s} {'speed-up':>8s}  baseline is")
    for name, t, target, base, what in rows:
        print(f"{name:44s} {t:7.3f}s {target:6.1f}s {'yes' if t <= target else 'NO':>3s} {base:8.2f}s "
              f"{base / t:7.0f}x  {what}")
    print(f"(cpu count {os.cpu_count()}; the machine may be shared with other jobs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
