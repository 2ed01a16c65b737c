"""Throughput of the ABC ONNX graph in onnxruntime against the numpy model, plus load/validate times.

    .venv/bin/python benchmarks/bench_onnx.py [--batch 1000000] [--repeats 5]

Targets (issue 3): >= 25 M evaluations/s at batch 1M on this machine's 2 cores and >= 10x the numpy
model (:func:`brdfx.model.abc.evaluate`) measured in the same run; session load and ``brdfx validate``
<= 0.5 s per artifact. Variants: ``brdfx.load(...).evaluate_directions`` (the brdfx graph run in
chunks of 64K rows on 2 worker threads, :mod:`brdfx.artifact.runtime`), one ``session.run`` of the brdfx graph
(:mod:`brdfx.artifact.onnx_abc`) over the whole batch with 1 and 2 intra-op threads, and a straightforward graph built the obvious way with ``onnx.helper`` (``naive_graph``:
[N, 1] columns, 1 - n.h formed as 1 - Hz/|H|, Pow, textbook Fresnel), which the precision test of
``tests/test_onnx_abc.py`` also uses to prove it can fail. Times are the best of ``--repeats`` runs;
the machine may be shared, so figures vary between runs.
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


def main() -> None:
    import onnxruntime as ort

    import brdfx.artifact.document as artifact

    import brdfx.materials.loew2012 as published

    import brdfx.artifact.runtime as runtime
    from brdfx.model.abc import evaluate
    from brdfx.artifact.onnx_abc import build_abc_graph
    from brdfx.artifact.validate import validate_path

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    params = published.loew2012_parameters("alum-bronze")
    rng = np.random.default_rng(0)
    wi, wo = hemisphere(rng, args.batch), hemisphere(rng, args.batch)
    n = args.batch

    numpy_s = best_of(lambda: evaluate(params, wi, wo), max(1, args.repeats // 2))
    rows = [("numpy float64 (abc_model.evaluate)", numpy_s)]
    for label, model, threads in (("1 session.run, naive graph, 2 threads", naive_graph(params), 2),
                                  ("1 session.run, brdfx graph, 1 thread", build_abc_graph(params), 1),
                                  ("1 session.run, brdfx graph, 2 threads", build_abc_graph(params), 2)):
        options = ort.SessionOptions()
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        options.intra_op_num_threads = threads
        session = ort.InferenceSession(model.SerializeToString(), options, providers=["CPUExecutionProvider"])
        feed = {"wi": wi, "wo": wo}
        session.run(None, feed)
        rows.append((label, best_of(lambda: session.run(None, feed), args.repeats)))

    with tempfile.TemporaryDirectory() as tmp:
        model = runtime.load(artifact.write_abc_artifact(params, Path(tmp) / "a.brdfx", name="a"), threads=2)
        model.evaluate_directions(wi, wo)
        rows.insert(1, ("brdfx.load(...).evaluate_directions, 2 workers",
                        best_of(lambda: model.evaluate_directions(wi, wo), args.repeats)))

    print(f"ABC BRDF evaluation, batch {n}, best of {args.repeats} (target >= 25 M/s and >= 10x numpy)")
    print(f"{'variant':46s} {'time ms':>9s} {'M eval/s':>9s} {'x numpy':>8s}")
    for label, seconds in rows:
        print(f"{label:46s} {seconds * 1e3:9.1f} {n / seconds / 1e6:9.2f} {numpy_s / seconds:8.1f}")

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
