"""Benchmark of the adaptive rule's next-reading choice (:class:`brdfx.design.AdaptiveRule`).

Run on demand: ``.venv/bin/python benchmarks/bench_design.py [--repeats 20]``.

* **Next reading**, 1° candidate grid: the time of one :meth:`AdaptiveRule.next` after 12 readings of
  ``merl/nylon`` (refit with warm start + posterior + gains over every candidate at the three B
  hypotheses), median of ``--repeats``; and the choice alone (gains, without the refit). Target <= 50 ms.
  Measured for the rule's glossy candidate set and for every pair of the ±60° 1° grid within the limits.
* **Baseline in the same run**: the same gains by explicit inversion, (Sigma^-1 + J_c^T J_c)^-1 per
  candidate in a Python loop (over a 500-candidate sample, scaled to the grid) -- the ratio shows what
  the Woodbury rank-3 update and the batched numpy buy.

The machine is shared with other jobs: the CPU time of this process is printed beside the wall clock.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from brdfx.acquisition import design
from brdfx.model.colour import spectral_to_linear_srgb
from brdfx.measurement.core import DEFAULT_WAVELENGTHS_NM
from brdfx.acquisition.virtual.sample import open_sample


def _timed(fn, repeats: int) -> tuple[float, float]:
    wall, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return statistics.median(wall), statistics.median(cpu)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()
    sample = open_sample("merl/nylon")

    def read(p):
        spec = np.array([sample.brdf(a, b, DEFAULT_WAVELENGTHS_NM) for a, b in p])
        return np.maximum(spectral_to_linear_srgb(spec, DEFAULT_WAVELENGTHS_NM), 0.0)

    prior = design.load_prior()
    print("| candidates | K | next() incl. refit (wall / CPU) | choice alone | explicit-inverse baseline | ratio |")
    print("|---|---|---|---|---|---|")
    for label, glossy_only in (("glossy 1° (the rule's)", True), ("all ±60° 1° pairs", False)):
        rule = design.AdaptiveRule(prior, 40, glossy_only=glossy_only)
        pairs, values = np.zeros((0, 2)), np.zeros((0, 3))
        for _ in range(12):
            d = rule.next(pairs, values)
            p = np.array([[d.theta_i, d.theta_r]])
            pairs, values = np.vstack([pairs, p]), np.vstack([values, read(p)])
        fit = rule.fit

        def step():
            rule.fit = fit
            rule.next(pairs, values)
        wall, cpu = _timed(step, args.repeats)
        sigma = rule.posterior(pairs, values)
        M = rule._tgt.target_matrix(rule._x)
        rows = rule._lin.information_rows(rule._x) / rule._sigma_g

        def choice():
            for shift in design.HYPOTHESES_LOG_B:
                x = rule._x.copy()
                x[-3] += shift
                design.gains(rule._lin.information_rows(x) / rule._sigma_g, sigma, M)
        cw, _ = _timed(choice, args.repeats)
        sample_k = min(500, len(rows))
        inv = np.linalg.inv(sigma)

        def explicit():
            for k in range(sample_k):
                np.trace(np.linalg.inv(inv + rows[k].T @ rows[k]) @ M)
        bw, _ = _timed(explicit, max(3, args.repeats // 5))
        base = bw * len(rows) / sample_k * len(design.HYPOTHESES_LOG_B)
        print(f"| {label} | {len(rows)} | {wall * 1e3:.1f} ms / {cpu * 1e3:.1f} ms | {cw * 1e3:.1f} ms | "
              f"{base * 1e3:.0f} ms | {base / cw:.0f}x |")


if __name__ == "__main__":
    main()
