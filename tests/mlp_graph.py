"""A small real MLP graph in the exporter's layout (brdfx.fitting.mlp.export_onnx), built with onnx.helper."""

import numpy as np
from onnx import TensorProto, helper, numpy_helper

LAYERS = (3, 10, 10, 10, 1)
OFFSET, SCALE = (0.0, 0.0, 550.0), (90.0, 90.0, 150.0)
OUTPUT_SCALE = 0.05
MODEL = {"architecture": {"layers": list(LAYERS), "activation": "tanh", "output_activation": "exp",
                          "input_normalisation": {"offset": list(OFFSET), "scale": list(SCALE)},
                          "output_transform": f"f = {OUTPUT_SCALE} * exp(z)"},
         "training": {"loss": "Eq. 6", "gamma": 0.5, "epochs": 3, "seed": 1, "split": "80/20"},
         "wavelength_range_nm": [400, 700]}


def weights(seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    return [(rng.normal(0, 0.5, (b, a)).astype(np.float32), rng.normal(0, 0.1, b).astype(np.float32))
            for a, b in zip(LAYERS[:-1], LAYERS[1:])]


def mlp_bytes(seed: int = 0) -> bytes:
    """theta_i_deg, theta_r_deg, wavelength_nm [N] -> f = OUTPUT_SCALE exp(MLP((x - OFFSET) / SCALE)) [N, 1]."""
    axis = numpy_helper.from_array(np.array([1], np.int64), "axis")
    inits = [axis, numpy_helper.from_array(np.array(OFFSET, np.float32), "offset"),
             numpy_helper.from_array(np.array(SCALE, np.float32), "scale"),
             numpy_helper.from_array(np.array(OUTPUT_SCALE, np.float32), "output_scale")]
    nodes = [helper.make_node("Unsqueeze", [n, "axis"], [f"{n}_col"]) for n in ("theta_i_deg", "theta_r_deg", "wavelength_nm")]
    nodes += [helper.make_node("Concat", ["theta_i_deg_col", "theta_r_deg_col", "wavelength_nm_col"], ["x"], axis=1),
              helper.make_node("Sub", ["x", "offset"], ["xc"]), helper.make_node("Div", ["xc", "scale"], ["h0"])]
    for k, (w, b) in enumerate(weights(seed)):
        inits += [numpy_helper.from_array(w, f"layers.{2 * k}.weight"), numpy_helper.from_array(b, f"layers.{2 * k}.bias")]
        nodes.append(helper.make_node("Gemm", [f"h{k}", f"layers.{2 * k}.weight", f"layers.{2 * k}.bias"], [f"z{k}"], transB=1))
        nodes.append(helper.make_node("Tanh" if k < len(LAYERS) - 2 else "Exp", [f"z{k}"], [f"h{k + 1}"]))
    nodes.append(helper.make_node("Mul", ["output_scale", f"h{len(LAYERS) - 1}"], ["f"]))
    vi = [helper.make_tensor_value_info(n, TensorProto.FLOAT, ["N"]) for n in ("theta_i_deg", "theta_r_deg", "wavelength_nm")]
    graph = helper.make_graph(nodes, "mlp", vi, [helper.make_tensor_value_info("f", TensorProto.FLOAT, ["N", 1])],
                              initializer=inits)
    return helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)], ir_version=8).SerializeToString()


def mlp_numpy(theta_i, theta_r, wavelength, seed: int = 0) -> np.ndarray:
    """f [N, 1] of :func:`mlp_bytes` in float64."""
    x = np.stack(np.broadcast_arrays(*(np.asarray(a, np.float64) for a in (theta_i, theta_r, wavelength))), axis=1)
    h = (x - OFFSET) / SCALE
    layers = weights(seed)
    for k, (w, b) in enumerate(layers):
        h = h @ w.T.astype(np.float64) + b
        h = np.tanh(h) if k < len(layers) - 1 else np.exp(h)
    return OUTPUT_SCALE * h
