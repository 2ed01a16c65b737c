"""The graph policy: what an artifact's ONNX graph may contain, checked before any onnxruntime session exists.

A graph that passes the hash checks can still be hostile: a ``Loop`` with a trip count of 10^15 runs
forever, a ``ConstantOfShape`` of 10^9 floats makes onnxruntime allocate gigabytes while it builds the
session. The policy is part of the exchange format (README, "Graph policy"); a graph outside it is an
invalid artifact, refused with one line that names the rule:

* ``ops``: every node is an operator of the default ONNX domain in the kind's allowlist
  (:data:`ALLOWED_OPS`: the operators brdfx's own builders emit; no control flow, no random
  operators, no shape-from-data operators); no functions, no subgraphs, no sparse initialisers, no
  opset other than the default domain's;
* ``nodes``: at most :data:`MAX_NODES` nodes;
* ``constants``: each initialiser or ``Constant`` holds at most :data:`MAX_CONSTANT_ELEMENTS` elements
  and all together at most :data:`MAX_TOTAL_CONSTANT_ELEMENTS`;
* ``shapes``: strict ONNX shape inference with the batch ``N`` = 1 and ``N`` = the reference count
  infers every tensor's full shape; no tensor holds more than :data:`MAX_ELEMENTS_PER_ROW` elements per
  row at N = 1, and none grows faster than the batch (elements at N = n <= n x elements at N = 1);
* ``work``: at most :data:`MAX_WORK_PER_ROW` multiply-adds per row (MatMul/Gemm: output x inner
  dimension; other nodes: the elements they read and write), estimated from the shapes at N = 1;
* ``outputs``: every graph input and output is a float32 tensor.

So the memory a session needs is bounded by the graph's constants plus a fixed amount per row, and so
is the work per row: ``brdfx validate`` finishes in seconds whatever the graph.
"""

from __future__ import annotations

import math

from brdfx.errors import InvalidArtifactError

_ABC_OPS = frozenset({
    # build_abc_rgb / build_abc_spectral (brdfx/artifact/onnx_abc.py)
    "Add", "Cast", "Concat", "Div", "Exp", "Gemm", "Greater", "Log", "MatMul", "Max", "Min", "Mul",
    "ReduceSum", "Split", "Sqrt", "Sub", "Transpose", "Unsqueeze", "Where",
    # what an ABC graph that picks vector components without Gemm uses
    "Gather", "Slice", "Squeeze",
})

ALLOWED_OPS: dict[str, frozenset[str]] = {
    "abc": _ABC_OPS,
    "spectral-abc": _ABC_OPS,
    # build_hybrid_graph (brdfx/artifact/onnx_hybrid.py): the spectral ABC's operators, the Chebyshev basis
    "hybrid": _ABC_OPS | {"Clip", "Reshape"},
    "rgb-hybrid": _ABC_OPS | {"Clip", "Reshape"},
    # torch.onnx.export of brdfx.fitting.mlp's network: normalisation, Linear layers, tanh, exp
    "mlp": frozenset({"Concat", "Div", "Exp", "Gemm", "Mul", "Sub", "Tanh", "Unsqueeze"}),
}
"""Operator allowlist per artifact kind (default ONNX domain, opset 18). A new kind adds a row."""

MAX_NODES = 1024
MAX_CONSTANT_ELEMENTS = 1 << 20
MAX_TOTAL_CONSTANT_ELEMENTS = 1 << 22
MAX_ELEMENTS_PER_ROW = 1 << 13
"""Elements one tensor may hold per batch row (a spectral ABC's [L-1, N] knot table: L <= 4096)."""
MAX_WORK_PER_ROW = 1 << 22
"""Estimated multiply-adds per batch row (brdfx's graphs need a few thousand)."""


def _refuse(source: str, rule: str, detail: str) -> None:
    raise InvalidArtifactError(f"{source}: the graph breaks the graph policy ({rule}): {detail}")


def _elements(dims) -> int:
    return math.prod(int(d) for d in dims)


def check_graph_policy(model, kind: str, reference_rows: int, source: str) -> None:
    """Refuse (:class:`InvalidArtifactError`, one line naming the rule) an ``onnx.ModelProto`` outside the
    policy of the module docstring for artifact ``kind``; ``reference_rows`` is the second batch size
    shape inference runs with."""
    import onnx

    allowed = ALLOWED_OPS.get(kind)
    if allowed is None:
        _refuse(source, "ops", f"no graph policy for artifact kind {kind!r}")
    graph = model.graph
    if model.functions:
        _refuse(source, "ops", f"the model defines functions ({model.functions[0].name[:60]!r})")
    if graph.sparse_initializer:
        _refuse(source, "ops", "sparse initialisers are not allowed")
    for opset in model.opset_import:
        if opset.domain not in ("", "ai.onnx"):
            _refuse(source, "ops", f"opset domain {opset.domain[:60]!r} is not allowed")
    if len(graph.node) > MAX_NODES:
        _refuse(source, "nodes", f"{len(graph.node)} nodes, at most {MAX_NODES} allowed")
    total = 0
    for tensor in graph.initializer:
        total += _check_constant(tensor.name, _elements(tensor.dims), source)
    for node in graph.node:
        if node.domain not in ("", "ai.onnx") or node.op_type not in allowed:
            op = f"{node.domain}.{node.op_type}" if node.domain else node.op_type
            _refuse(source, "ops", f"operator {op[:60]!r} (node {node.name[:40]!r}) is not allowed in a {kind} "
                                   f"artifact (allowed: {', '.join(sorted(allowed))})")
        for attr in node.attribute:
            if attr.type in (onnx.AttributeProto.GRAPH, onnx.AttributeProto.GRAPHS):
                _refuse(source, "ops", f"node {node.name[:40]!r} holds a subgraph")
            if attr.type == onnx.AttributeProto.TENSOR:
                total += _check_constant(node.name, _elements(attr.t.dims), source)
            elif attr.type in (onnx.AttributeProto.TENSORS, onnx.AttributeProto.SPARSE_TENSOR,
                               onnx.AttributeProto.SPARSE_TENSORS):
                _refuse(source, "constants", f"node {node.name[:40]!r} holds a tensor list or sparse tensor")
            elif attr.type in (onnx.AttributeProto.FLOATS, onnx.AttributeProto.INTS, onnx.AttributeProto.STRINGS):
                total += _check_constant(node.name, len(attr.floats) + len(attr.ints) + len(attr.strings), source)
    if total > MAX_TOTAL_CONSTANT_ELEMENTS:
        _refuse(source, "constants", f"{total} constant elements in all, at most {MAX_TOTAL_CONSTANT_ELEMENTS}")
    for value in list(graph.input) + list(graph.output):
        if value.type.WhichOneof("value") != "tensor_type" or value.type.tensor_type.elem_type != onnx.TensorProto.FLOAT:
            _refuse(source, "outputs", f"graph input/output {value.name[:40]!r} is not a float32 tensor")
    rows = max(2, int(reference_rows))
    shapes = _inferred_shapes(model, 1, source)
    at_one = {name: _elements(dims) for name, dims in shapes.items()}
    at_rows = {name: _elements(dims) for name, dims in _inferred_shapes(model, rows, source).items()}
    constants = {t.name for t in graph.initializer}
    for name, size in at_one.items():
        if name in constants:  # bounded by the constants rule
            continue
        if size > MAX_ELEMENTS_PER_ROW:
            _refuse(source, "shapes", f"tensor {name[:40]!r} holds {size} elements for one row, at most "
                                      f"{MAX_ELEMENTS_PER_ROW}")
        if at_rows[name] > rows * max(size, 1):
            _refuse(source, "shapes", f"tensor {name[:40]!r} grows faster than the batch ({size} elements at "
                                      f"N = 1, {at_rows[name]} at N = {rows})")
    work = sum(_node_work(node, shapes) for node in graph.node)
    if work > MAX_WORK_PER_ROW:
        _refuse(source, "work", f"about {work} multiply-adds per row, at most {MAX_WORK_PER_ROW}")


def _node_work(node, shapes: dict[str, tuple[int, ...]]) -> int:
    """Multiply-adds of one node at N = 1: output x inner dimension for MatMul/Gemm, else the elements it
    reads and writes."""
    out = sum(_elements(shapes.get(name, ())) for name in node.output if name)
    if node.op_type in ("MatMul", "Gemm") and shapes.get(node.input[0]):
        first = shapes[node.input[0]]
        trans_a = any(a.name == "transA" and a.i for a in node.attribute)
        return out * (first[0] if trans_a and len(first) == 2 else first[-1])
    return out + sum(_elements(shapes.get(name, ())) for name in node.input if name)


def _check_constant(name: str, elements: int, source: str) -> int:
    if elements > MAX_CONSTANT_ELEMENTS:
        _refuse(source, "constants", f"constant {name[:40]!r} holds {elements} elements, at most "
                                     f"{MAX_CONSTANT_ELEMENTS}")
    return elements


def _inferred_shapes(model, rows: int, source: str) -> dict[str, tuple[int, ...]]:
    """The shape of every initialiser, graph input and node output under strict shape inference with the
    batch dimension = ``rows``."""
    import onnx

    fixed = onnx.ModelProto()
    fixed.CopyFrom(model)
    del fixed.graph.value_info[:]  # inferred here, never taken from the file
    for value in list(fixed.graph.input) + list(fixed.graph.output):
        for dim in value.type.tensor_type.shape.dim:
            if dim.HasField("dim_param"):
                dim.dim_value = rows
    try:
        inferred = onnx.shape_inference.infer_shapes(fixed, check_type=True, strict_mode=True, data_prop=True)
    except Exception as exc:  # onnx raises InferenceError / ValidationError / RuntimeError
        _refuse(source, "shapes", f"strict shape inference at N = {rows} fails "
                                  f"({' '.join(str(exc).split())[:160]})")
    known = {t.name: tuple(t.dims) for t in inferred.graph.initializer}
    for value in list(inferred.graph.input) + list(inferred.graph.value_info) + list(inferred.graph.output):
        tensor = value.type.tensor_type
        if value.type.WhichOneof("value") == "tensor_type" and tensor.HasField("shape") and all(
                d.HasField("dim_value") and d.dim_value >= 0 for d in tensor.shape.dim):
            known[value.name] = tuple(d.dim_value for d in tensor.shape.dim)
    for node in inferred.graph.node:
        for name in node.output:
            if name and name not in known:
                _refuse(source, "shapes", f"the shape of tensor {name[:40]!r} ({node.op_type}) cannot be "
                                          f"inferred at N = {rows}")
    return known
