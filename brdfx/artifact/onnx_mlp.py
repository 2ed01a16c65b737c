"""The spectral MLP of Section 4.2 as an ONNX graph, built with ``onnx.helper`` (as :mod:`brdfx.artifact.onnx_abc`).

In-plane signature: inputs ``theta_i_deg``, ``theta_r_deg``, ``wavelength_nm`` float32 [N] (dynamic N),
output ``f`` float32 [N, 1] in 1/sr. The graph is the network's forward pass, operation for operation:
x = [theta_i/60, theta_r/60, (lambda - 550)/150] (the normalisation of :mod:`brdfx.fitting.mlp`), three
Gemm + Tanh layers, a final Gemm to z and f = s · exp(z). Building it takes milliseconds, where
``torch.onnx.export`` takes seconds; the tests check the two graphs agree to 2e-6.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from brdfx.artifact.format import IR_VERSION, OPSET
from brdfx.artifact.onnx_abc import FLOAT, _Graph, _helper

if TYPE_CHECKING:
    import onnx


def build_mlp_graph(layers: list[tuple[np.ndarray, np.ndarray]], output_scale: float, *, inputs: tuple[str, ...],
                    output: str, offset: tuple[float, ...], scale: tuple[float, ...]) -> onnx.ModelProto:
    """The graph of an MLP with tanh hidden layers and an exp output: ``layers`` are (W [out, in], b [out])
    as torch's ``Linear`` stores them; input k enters as (input_k - offset_k) / scale_k."""
    g = _Graph()
    axis = g.const([1], "axis", dtype=np.int64)
    columns = []
    for name, off, sc in zip(inputs, offset, scale):
        value = g.op("Sub", name, g.const(off, "offset")) if off else name
        columns.append(g.op("Unsqueeze", g.op("Div", value, g.const(sc, "scale")), axis))
    h = g.op("Concat", *columns, axis=1)
    for k, (w, b) in enumerate(layers):  # torch's parameter names, which brdfx.artifact.independent reads
        h = g.op("Gemm", h, _named(g, w, f"layers.{2 * k}.weight"), _named(g, b, f"layers.{2 * k}.bias"), transB=1)
        if k < len(layers) - 1:
            h = g.op("Tanh", h)
    g.op("Mul", g.op("Exp", h), _named(g, output_scale, "output_scale"), out=output)
    helper = _helper()
    graph = helper.make_graph(g.nodes, "spectral_mlp", [helper.make_tensor_value_info(n, FLOAT, ["N"]) for n in inputs],
                              [helper.make_tensor_value_info(output, FLOAT, ["N", 1])], initializer=g.initializers)
    return helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="brdfx",
                             ir_version=IR_VERSION)  # checked once, by write_artifact


def _named(g: _Graph, value, name: str) -> str:
    """A float32 initializer called ``name`` (the graph's other constants get generated names)."""
    from onnx import numpy_helper

    g.initializers.append(numpy_helper.from_array(np.asarray(value, dtype=np.float32), name))
    return name
