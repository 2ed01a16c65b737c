"""Mitsuba 3 with the brdfx plugin: the preview scene of ``brdfx render`` at 512² and 64 spp, native Dr.Jit
backend against the onnxruntime backend, in the same run (so machine load cancels in the ratio).

    .venv/bin/python benchmarks/bench_mitsuba.py [--material loew2012/gold-metallic-paint] [--size 512] [--spp 64]

Each backend renders once to compile its kernels (8 spp at 64²), then the timed render. The native backend
runs as Mitsuba runs by default (symbolic loops, one megakernel); the onnx backend needs wavefront mode
(symbolic loops and calls off) and renders in passes of at most 2M paths (:func:`brdfx.mitsuba.scene.render_scene`).
samples/s counts camera paths (pixels x spp). The machine may be shared; times vary between runs.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import brdfx.mitsuba as bm
from brdfx.mitsuba.scene import bsdf_dict, preview_scene, render_scene
from brdfx.pipeline import material_artifact


def timed(artifact_path, backend: str, size: int, spp: int) -> tuple[float, np.ndarray]:
    render_scene(preview_scene(bsdf_dict(artifact_path, backend), 64), 8)  # compile
    start = time.perf_counter()
    image = render_scene(preview_scene(bsdf_dict(artifact_path, backend), size), spp)
    return time.perf_counter() - start, image


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--material", default="loew2012/gold-metallic-paint")
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    args = ap.parse_args()
    artifact = material_artifact(args.material)
    bm.set_variant(args.variant)
    rows, images = [], {}
    for backend in ("native", "onnx"):  # native first: the onnx backend turns symbolic loops off for the process
        seconds, images[backend] = timed(artifact.path, backend, args.size, args.spp)
        rows.append((backend, seconds, args.size * args.size * args.spp / seconds))
    base = rows[0][1]
    print(f"{args.material}, preview scene {args.size}x{args.size}, {args.spp} spp, {args.variant}")
    print("| backend | time (s) | samples/s | time / native |")
    print("|---|---|---|---|")
    for backend, seconds, rate in rows:
        print(f"| {backend} | {seconds:.2f} | {rate / 1e6:.2f} M | {seconds / base:.2f} |")
    diff = np.abs(images["onnx"] - images["native"]).mean() / max(images["native"].mean(), 1e-12)
    print(f"mean |onnx - native| / mean native = {diff:.4f} (Monte Carlo noise of two independent renders)")


if __name__ == "__main__":
    main()
