"""Helpers of the hostile-input tests: re-sealed graph surgeries on artifacts, and one CLI run's outcome."""

import hashlib
import json
import warnings
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
from onnx import TensorProto, helper, numpy_helper

from brdfx.cli.main import main


def reseal(path: Path, model: onnx.ModelProto, *, recompute_references: bool = False) -> None:
    """Write ``model`` as the artifact's graph and make the document's hash (and, if asked, its reference
    outputs, computed by onnxruntime from the new graph) match: the hash checks then pass."""
    data = model.SerializeToString()
    (path / "model.onnx").write_bytes(data)
    doc = json.loads((path / "artifact.json").read_text())
    doc["onnx"].update(sha256=hashlib.sha256(data).hexdigest(), size_bytes=len(data))
    if recompute_references:
        session = ort.InferenceSession(data, providers=["CPUExecutionProvider"])
        feed = {k: np.asarray(v, np.float32) for k, v in doc["reference"]["inputs"].items()}
        doc["reference"]["outputs"]["f"] = session.run(["f"], feed)[0].astype(np.float64).tolist()
    (path / "artifact.json").write_text(json.dumps(doc))


def renamed_output(path: Path) -> onnx.ModelProto:
    """The artifact's graph with its output ``f`` renamed ``f0`` (and no longer a graph output)."""
    model = onnx.load(path / "model.onnx")
    for node in model.graph.node:
        node.output[:] = ["f0" if o == "f" else o for o in node.output]
    return model


def then_f(model: onnx.ModelProto, nodes: list, inits: tuple = ()) -> onnx.ModelProto:
    """Append ``nodes`` (the last writes ``f``) and initialisers to a :func:`renamed_output` graph."""
    model.graph.node.extend(nodes)
    model.graph.initializer.extend(inits)
    return model


def const(name: str, value, dtype=np.float32) -> onnx.TensorProto:
    return numpy_helper.from_array(np.asarray(value, dtype=dtype), name)


def loop_bomb(path: Path, *, scan: bool) -> onnx.ModelProto:
    """f = f0 after a Loop of 10^15 iterations (each adding 0), or one that also emits a growing scan output."""
    body_out = [helper.make_tensor_value_info("cond_out", TensorProto.BOOL, []),
                helper.make_tensor_value_info("v_out", TensorProto.FLOAT, None)]
    body_nodes = [helper.make_node("Identity", ["cond_in"], ["cond_out"]),
                  helper.make_node("Add", ["v_in", "zero_b"], ["v_out"])]
    if scan:
        body_out.append(helper.make_tensor_value_info("s_out", TensorProto.FLOAT, None))
        body_nodes.append(helper.make_node("ConstantOfShape", ["big_shape"], ["s_out"],
                                           value=numpy_helper.from_array(np.ones(1, np.float32))))
    body = helper.make_graph(
        body_nodes, "body",
        [helper.make_tensor_value_info("i", TensorProto.INT64, []), helper.make_tensor_value_info("cond_in", TensorProto.BOOL, []),
         helper.make_tensor_value_info("v_in", TensorProto.FLOAT, None)], body_out,
        initializer=[const("zero_b", 0.0), const("big_shape", [1 << 20], np.int64)])
    outputs = ["f", "scan"] if scan else ["f"]
    return then_f(renamed_output(path), [helper.make_node("Loop", ["trips", "cond", "f0"], outputs, body=body)],
                  (const("trips", 10 ** 15, np.int64), const("cond", True, np.bool_)))


def constant_of_shape_bomb(path: Path) -> onnx.ModelProto:
    """f = f0 + 0 * sum(ConstantOfShape([2^30])): about 4 GB allocated when the session folds constants."""
    return then_f(renamed_output(path), [
        helper.make_node("ConstantOfShape", ["shape"], ["big"], value=numpy_helper.from_array(np.ones(1, np.float32))),
        helper.make_node("ReduceSum", ["big"], ["total"], keepdims=0),
        helper.make_node("Mul", ["total", "zero"], ["nothing"]),
        helper.make_node("Add", ["f0", "nothing"], ["f"])],
        (const("shape", [1 << 30], np.int64), const("zero", 0.0)))


def run_cli(args: list, capsys) -> tuple[int, str, str, list]:
    """(exit code, stdout, stderr, warnings raised) of ``brdfx ARGS`` run in this process."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err, [str(w.message) for w in caught]
