"""Throughput of the ABC ONNX graph in onnxruntime: this graph against the previous one and a fused loop.

    .venv/bin/python benchmarks/bench_onnx.py [--batches 10000 1000000] [--repeats 5]

Targets. Issue 15: ``brdfx.load(path, threads=2).evaluate_directions`` >= 2x the previous graph and
runtime ("today", measured in the same run) at batch 1e4 and 1e6, reported as a fraction of a fused
float32 loop (the same formula in C++, compiled here with ``g++ -O3 -march=native -ffast-math
-fopenmp``, best of 1 and 2 OpenMP threads), the bound any graph of element-wise operators can
approach. Issue 3: >= 25 M evaluations/s at batch 1M and >= 10x the numpy model
(:func:`brdfx.model.abc.evaluate`); session load and ``brdfx validate`` <= 0.5 s per artifact.

"Today" is the frozen artifact ``tests/fixtures/artifacts/v1.0.0/alum-bronze.brdfx`` (the previous
builder's graph: two 8x3 selection Gemms; one Max fewer than its last version, which clamped v.H) run
the way the previous :mod:`brdfx.artifact.runtime` did: a session with every onnxruntime graph rewrite
and no memory pattern, one single-threaded ``session.run`` up to 65,536 rows, above that 64K-row chunks
on 2 threads. ``naive_graph`` is a straightforward graph built the obvious
way with ``onnx.helper`` ([N, 1] columns, 1 - n.h formed as 1 - Hz/|H|, Pow, textbook Fresnel), which
the precision test of ``tests/test_onnx_abc.py`` also uses to prove it can fail. Times are the best of
``--repeats`` runs; the machine may be shared, so figures vary between runs, ratios less.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from brdfx.model.abc import CONVENTIONS, ABCParameters

FLOAT = TensorProto.FLOAT


def naive_graph(params: ABCParameters) -> onnx.ModelProto:
    """The ABC model (Eq. 3) as a direct transcription: per-component Slice, [N, 1] columns, 1 - Hz/|H|."""
    nodes, inits = [], []

    def const(name, value):
        inits.append(numpy_helper.from_array(np.asarray(value, dtype=np.float32), name))
        return name

    def op(kind, *inputs, **attrs):
        out = f"t{len(nodes)}"
        nodes.append(helper.make_node(kind, list(inputs), [out], **attrs))
        return out

    axis1 = inits.append(numpy_helper.from_array(np.array([1], np.int64), "axis1")) or "axis1"

    def comp(x, k):
        s = inits.append(numpy_helper.from_array(np.array([k], np.int64), f"s{len(inits)}")) or inits[-1].name
        e = inits.append(numpy_helper.from_array(np.array([k + 1], np.int64), f"e{len(inits)}")) or inits[-1].name
        return op("Slice", x, s, e, axis1)

    one, zero, eta2 = const("one", 1.0), const("zero", 0.0), const("eta2", params.eta ** 2)
    H = op("Add", "wi", "wo")
    norm = op("Sqrt", op("ReduceSum", op("Mul", H, H), axis1, keepdims=1))
    h = op("Div", H, norm)
    nl, nv, nh = comp("wi", 2), comp("wo", 2), comp(h, 2)
    vh = op("ReduceSum", op("Mul", "wo", h), axis1, keepdims=1)
    # Fresnel (Eq. 8)
    g = op("Sqrt", op("Max", op("Sub", op("Add", eta2, op("Mul", vh, vh)), one), zero))
    gmc, gpc = op("Sub", g, vh), op("Add", g, vh)
    a, b = op("Sub", op("Mul", vh, gpc), one), op("Add", op("Mul", vh, gmc), one)
    F = op("Mul", op("Mul", const("half", 0.5), op("Pow", op("Div", gmc, gpc), const("two", 2.0))),
           op("Add", one, op("Pow", op("Div", a, b), const("two_", 2.0))))
    # G (Eq. 9)
    k2 = op("Div", op("Mul", const("two2", 2.0), nh), vh)
    G = op("Min", one, op("Min", op("Mul", k2, nv), op("Mul", k2, nl)))
    # S (Eq. 10) with the naive 1 - n.h
    S = op("Pow", op("Add", one, op("Mul", const("B", params.B), op("Sub", one, nh))), const("mC", -params.C))
    lobe = op("Div", op("Mul", op("Mul", F, G), S), op("Mul", nl, nv))
    lobe = op("Mul", lobe, const("k", CONVENTIONS[params.convention]))
    f = op("Add", const("kd", params.kd[None, :] / np.pi), op("Mul", lobe, const("A", params.A[None, :])))
    above = op("And", op("Greater", nl, zero), op("Greater", nv, zero))
    nodes.append(helper.make_node("Where", [above, f, zero], ["f"]))
    graph = helper.make_graph(nodes, "abc_naive",
                              [helper.make_tensor_value_info("wi", FLOAT, ["N", 3]),
                               helper.make_tensor_value_info("wo", FLOAT, ["N", 3])],
                              [helper.make_tensor_value_info("f", FLOAT, ["N", params.n_channels])], initializer=inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)], ir_version=8)
    onnx.checker.check_model(model, full_check=True)
    return model


def hemisphere(rng: np.random.Generator, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v[:, 2] = np.abs(v[:, 2])
    return v.astype(np.float32)


def best_of(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


FUSED_LOOP = r"""
#include <cmath>
// f [N, 3] of the ABC model (Eq. 3), the graph's formula in one float32 loop
extern "C" void abc_rgb(const float* wi, const float* wo, float* f, long n, const float* kd_pi, const float* a,
                        float B, float C, float e, int threads) {
  #pragma omp parallel for num_threads(threads) schedule(static)
  for (long i = 0; i < n; ++i) {
    const float* l = wi + 3 * i; const float* v = wo + 3 * i;
    float hx = l[0] + v[0], hy = l[1] + v[1], hz = l[2] + v[2];
    float hxy2 = hx * hx + hy * hy, s = hxy2 + hz * hz, r = std::sqrt(s);
    float vH = std::fmax(v[0] * hx + v[1] * hy + v[2] * hz, 0.0f);
    float spec = std::exp(-C * std::log(1.0f + B * hxy2 / (r * (r + hz))));
    float d = 2.0f * vH / r, d2 = d * d, q = std::sqrt(d2 + 4.0f * e), p = q + d, w = d * q + 4.0f - d2;
    float poly = (d2 + 2.0f * (e - 2.0f)) * d2 + 8.0f, den = p * p * w;
    float m = std::fmin(l[2], v[2]), M = std::fmax(l[2], v[2]);
    float lobe = m > 0.0f ? poly * std::fmin(0.5f / m, hz / vH) * spec / (den * den * M) : 0.0f;
    float mask = m > 0.0f ? 1.0f : 0.0f;
    for (int c = 0; c < 3; ++c) f[3 * i + c] = mask * kd_pi[c] + lobe * a[c];
  }
}
"""

PREVIOUS_GRAPH = Path(__file__).resolve().parents[1] / "tests/fixtures/artifacts/v1.0.0/alum-bronze.brdfx/model.onnx"
PREVIOUS_CHUNK_ROWS = 65536


def fused_loop(params: ABCParameters, tmp: Path):
    """f(wi, wo, threads) by the C++ loop (compiled into ``tmp``), or None without g++."""
    import ctypes
    import shutil
    import subprocess

    from brdfx.artifact.onnx_abc import _lobe_scale

    if shutil.which("g++") is None:
        return None
    (tmp / "abc.cpp").write_text(FUSED_LOOP)
    subprocess.run(["g++", "-O3", "-march=native", "-ffast-math", "-fopenmp", "-shared", "-fPIC", str(tmp / "abc.cpp"),
                    "-o", str(tmp / "abc.so")], check=True)
    lib = ctypes.CDLL(str(tmp / "abc.so"))
    ptr = ctypes.POINTER(ctypes.c_float)
    lib.abc_rgb.argtypes = [ptr, ptr, ptr, ctypes.c_long, ptr, ptr, ctypes.c_float, ctypes.c_float, ctypes.c_float,
                            ctypes.c_int]
    kd = (params.kd / np.pi).astype(np.float32)
    a = (_lobe_scale(params) * params.A).astype(np.float32)

    def run(wi, wo, threads):
        f = np.empty((len(wi), 3), np.float32)
        lib.abc_rgb(*(x.ctypes.data_as(ptr) for x in (wi, wo, f)), len(wi), kd.ctypes.data_as(ptr),
                    a.ctypes.data_as(ptr), params.B, params.C, params.eta ** 2 - 1.0, threads)
        return f

    return run


def previous_runtime(threads: int = 2):
    """The previous graph evaluated the way the previous ``brdfx.load(...).evaluate`` did."""
    from concurrent.futures import ThreadPoolExecutor

    import onnxruntime as ort

    from brdfx.artifact.document import _session

    _session(PREVIOUS_GRAPH.read_bytes(), 1)  # registers the process-wide capped arena, as before
    options = ort.SessionOptions()  # the previous session options: every graph rewrite, no memory pattern
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    options.enable_mem_pattern = False
    options.add_session_config_entry("session.use_env_allocators", "1")
    options.intra_op_num_threads = 1
    session = ort.InferenceSession(PREVIOUS_GRAPH.read_bytes(), options, providers=["CPUExecutionProvider"])
    pool = ThreadPoolExecutor(threads)

    def run(wi, wo):
        if len(wi) <= PREVIOUS_CHUNK_ROWS:
            return session.run(["f"], {"wi": wi, "wo": wo})[0]
        out = np.empty((len(wi), 3), np.float32)

        def chunk(k):
            out[k:k + PREVIOUS_CHUNK_ROWS] = session.run(["f"], {"wi": wi[k:k + PREVIOUS_CHUNK_ROWS],
                                                                 "wo": wo[k:k + PREVIOUS_CHUNK_ROWS]})[0]

        list(pool.map(chunk, range(0, len(wi), PREVIOUS_CHUNK_ROWS)))
        return out

    return run


def race(variants: dict, repeats: int) -> dict[str, float]:
    """Best time of each variant over ``repeats`` rounds that run every variant in turn, in a new random
    order each round (so a busy spell of the shared machine, or what one variant leaves in the caches,
    slows all of them, not one)."""
    best = {k: float("inf") for k in variants}
    for fn in variants.values():
        fn()
    order = np.random.default_rng(1)
    for _ in range(repeats):
        for k in order.permutation(list(variants)):
            fn = variants[k]
            start = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - start)
    return best


def main() -> None:
    import onnxruntime as ort

    import brdfx.artifact.document as artifact
    import brdfx.artifact.runtime as runtime
    import brdfx.materials.loew2012 as published
    from brdfx.artifact.validate import validate_path
    from brdfx.model.abc import evaluate

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batches", type=int, nargs="+", default=[10_000, 1_000_000])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    params = published.loew2012_parameters("alum-bronze")
    rng = np.random.default_rng(0)
    previous = previous_runtime(2)
    options = ort.SessionOptions()
    options.intra_op_num_threads = 1  # a spinning thread pool of its own would slow whichever variant runs next
    naive = ort.InferenceSession(naive_graph(params).SerializeToString(), options, providers=["CPUExecutionProvider"])
    with tempfile.TemporaryDirectory() as tmp:
        fused = fused_loop(params, Path(tmp))
        path = artifact.write_abc_artifact(params, Path(tmp) / "a.brdfx", name="a")
        model, single = runtime.load(path, threads=2), runtime.load(path, threads=1)
        print("ABC BRDF evaluation (alum-bronze), M evaluations/s, best of", args.repeats,
              "(targets: >= 2x today at 1e4 and 1e6; >= 25 M/s and >= 10x numpy at 1e6)")
        print(f"{'batch':>9s} {'numpy':>7s} {'naive':>7s} {'today':>7s} {'brdfx':>7s} {'x today':>8s} {'brdfx 1t':>9s} "
              f"{'x numpy':>8s} {'fused 1t':>9s} {'fused 2t':>9s} {'of bound':>9s}")
        for n in args.batches:
            wi, wo = hemisphere(rng, n), hemisphere(rng, n)
            variants = {"numpy": lambda: evaluate(params, wi, wo),
                        "naive": lambda: naive.run(None, {"wi": wi, "wo": wo}),
                        "today": lambda: previous(wi, wo), "brdfx": lambda: model.evaluate_directions(wi, wo),
                        "brdfx 1t": lambda: single.evaluate_directions(wi, wo)}
            assert np.allclose(previous(wi, wo), model.evaluate_directions(wi, wo), rtol=1e-4, atol=0)
            if fused is not None:
                assert np.allclose(fused(wi, wo, 1), model.evaluate_directions(wi, wo), rtol=1e-3, atol=1e-6)
                for threads in (1, 2):
                    variants[f"fused {threads}t"] = lambda threads=threads: fused(wi, wo, threads)
            times = race(variants, args.repeats if n >= 100_000 else 20 * args.repeats)
            rate = {k: n / s / 1e6 for k, s in times.items()}
            bound = max(rate.get("fused 1t", np.nan), rate.get("fused 2t", np.nan))
            print(f"{n:9d} {rate['numpy']:7.1f} {rate['naive']:7.1f} {rate['today']:7.1f} {rate['brdfx']:7.1f} "
                  f"{rate['brdfx'] / rate['today']:8.2f} {rate['brdfx 1t']:9.1f} {rate['brdfx'] / rate['numpy']:8.1f} "
                  f"{rate.get('fused 1t', np.nan):9.1f} {rate.get('fused 2t', np.nan):9.1f} "
                  f"{rate['brdfx'] / bound:9.1%}")

    with tempfile.TemporaryDirectory() as tmp:
        names = ["alum-bronze", "gold-metallic-paint", "white-acrylic", "black-obsidian", "chrome"]
        paths = [artifact.write_abc_artifact(published.loew2012_parameters(m), Path(tmp) / f"{m}.brdfx", name=m)
                 for m in names if m in published.material_names()]
        load_s = [best_of(lambda p=p: runtime.load(p), 3) for p in paths]
        first = validate_path(paths[0]).seconds
        validate_s = [best_of(lambda p=p: validate_path(p), 3) for p in paths]
    print(f"\nper artifact ({len(paths)} published fits; target <= 0.5 s)")
    print(f"{'runtime.load (check + session)':40s} {np.median(load_s) * 1e3:9.1f} ms median, max {max(load_s) * 1e3:.1f} ms")
    print(f"{'brdfx validate (all checks)':40s} {np.median(validate_s) * 1e3:9.1f} ms median, max {max(validate_s) * 1e3:.1f} ms")
    print(f"{'first validate in the process':40s} {first * 1e3:9.1f} ms (module imports included)")


if __name__ == "__main__":
    main()
