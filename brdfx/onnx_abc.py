"""The ABC model (Eq. 3 with Eqs. 8-10) as an ONNX graph, built with ``onnx.helper``.

One float32 graph per parameter set, dynamic batch ``N``, opset :data:`brdfx.artifact.OPSET`:

* RGB (kind ``abc``): inputs ``wi``, ``wo`` [N, 3] (unit vectors, shading frame, z = normal, ``wi``
  toward the light), output ``f`` [N, 3] in 1/sr.
* spectral (kind ``spectral-abc``): the same plus ``wavelength_nm`` [N]; output ``f`` [N, 1]. kd and A
  are tabulated per wavelength and linearly interpolated; outside the table the graph clamps to the
  nearest tabulated wavelength (:mod:`brdfx.runtime` refuses such wavelengths before they get here).

The graph evaluates exactly the formula of :func:`brdfx.abc_model.evaluate`, rearranged so float32
keeps 1e-4 relative accuracy up to B ~ 1e7 and so that few operators touch the batch:

* with H = l + v (unit l, v), |H|^2 = s, 1 - n.h = (Hx^2 + Hy^2) / (s + |H| Hz), free of the
  cancellation of 1 - Hz/|H| at the specular peak (see :func:`brdfx.geometry.half_vector_terms`);
* v.h = |H|/2, so c^2 = s/4;
* Fresnel (Eq. 8) with e = eta^2 - 1, g = sqrt(e + c^2), p = g + c, g - c = e/p:
  F = e^2 (2c^4 + (e - 2)c^2 + 1) / (p^2 (c g - c^2 + 1))^2 (the 1/2 and 1 + (a/b)^2 of Eq. 8 folded in);
* G/((n.l)(n.v)) (Eq. 9) = 4 min(1/(4m), Hz/s) / M with m, M = min, max(n.l, n.v);
* f = mask * kd/pi + lobe * k A, one MatMul of [mask, lobe] [N, 2] with a constant [2, C]
  (k the convention constant of :data:`brdfx.abc_model.CONVENTIONS`), so f = 0 below the horizon.
"""

from __future__ import annotations

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from .abc_model import CONVENTIONS, ABCParameters

FLOAT = TensorProto.FLOAT


class _Graph:
    """A small accumulator of nodes and constant initializers with generated names."""

    def __init__(self) -> None:
        self.nodes: list[onnx.NodeProto] = []
        self.initializers: list[onnx.TensorProto] = []
        self._count = 0

    def _name(self, stem: str) -> str:
        self._count += 1
        return f"{stem}_{self._count}"

    def const(self, value, stem: str = "c", dtype=np.float32) -> str:
        name = self._name(stem)
        self.initializers.append(numpy_helper.from_array(np.asarray(value, dtype=dtype), name))
        return name

    def op(self, op_type: str, *inputs: str, outputs: int = 1, out: str | list[str] | None = None,
           **attrs) -> str | list[str]:
        names = [out] if isinstance(out, str) else (out or [self._name(op_type.lower()) for _ in range(outputs)])
        self.nodes.append(helper.make_node(op_type, list(inputs), names, **attrs))
        return names[0] if len(names) == 1 else names


def _lobe(g: _Graph, wi: str, wo: str, params: ABCParameters) -> tuple[str, str]:
    """(mask, lobe) [N, 1]: mask = 1 where n.l > 0 and n.v > 0, lobe = F G S / (A (n.l)(n.v)) there, else 0."""
    e = float(params.eta) ** 2 - 1.0
    H = g.op("Add", wi, wo)
    H2 = g.op("Mul", H, H)
    # [wi | wo | H^2] [N, 9] @ W [9, 4] -> n.l, n.v, Hx^2 + Hy^2, |H|^2 (selections and sums exact in float32)
    W = np.zeros((9, 4))
    W[2, 0] = W[5, 1] = 1.0
    W[6, 2] = W[7, 2] = 1.0
    W[6, 3] = W[7, 3] = W[8, 3] = 1.0
    cols = g.op("MatMul", g.op("Concat", wi, wo, H2, axis=1), g.const(W, "select"))
    nl, nv, hxy2, s = g.op("Split", cols, outputs=4, axis=1, num_outputs=4)
    hz = g.op("Add", nl, nv)
    r = g.op("Sqrt", s)
    one_minus_nh = g.op("Div", hxy2, g.op("Add", s, g.op("Mul", r, hz)))
    # S / A (Eq. 10): (1 + B (1 - n.h))^-C
    spec = g.op("Pow", g.op("Add", g.op("Mul", one_minus_nh, g.const(params.B, "B")), g.const(1.0, "one")),
                g.const(-params.C, "minus_C"))
    # Fresnel (Eq. 8) without the cancellation in g - c
    c2 = g.op("Mul", s, g.const(0.25, "quarter"))
    c = g.op("Mul", r, g.const(0.5, "half"))
    gg = g.op("Sqrt", g.op("Add", c2, g.const(e, "e")))
    p = g.op("Add", gg, c)
    w = g.op("Add", g.op("Mul", c, gg), g.op("Sub", g.const(1.0, "one"), c2))
    poly = g.op("Add", g.op("Mul", g.op("Add", g.op("Mul", c2, g.const(2.0, "two")), g.const(e - 2.0, "e_minus_2")),
                            c2), g.const(1.0, "one"))
    den = g.op("Mul", g.op("Mul", p, p), w)
    fresnel_over_e2 = g.op("Div", poly, g.op("Mul", den, den))
    # G / ((n.l)(n.v)) (Eq. 9) = 4 min(1/(4m), Hz/|H|^2) / M; the 4 is in _lobe_scale
    m = g.op("Min", nl, nv)
    M = g.op("Max", nl, nv)
    geo = g.op("Div", g.op("Min", g.op("Div", g.const(0.25, "quarter"), m), g.op("Div", hz, s)), M)
    lobe = g.op("Mul", g.op("Mul", fresnel_over_e2, geo), spec)
    above = g.op("Greater", m, g.const(0.0, "zero"))
    lobe = g.op("Where", above, lobe, g.const(0.0, "zero"))
    mask = g.op("Cast", above, to=FLOAT)
    return mask, lobe


def _lobe_scale(params: ABCParameters) -> float:
    """The constant multiplying ``lobe`` * A: k (convention) * e^2 (Fresnel numerator) * 4 (from G)."""
    e = float(params.eta) ** 2 - 1.0
    return CONVENTIONS[params.convention] * e * e * 4.0


def _model(g: _Graph, inputs: list, output: onnx.ValueInfoProto, doc: str) -> onnx.ModelProto:
    from .artifact import IR_VERSION, OPSET

    graph = helper.make_graph(g.nodes, "abc_brdf", inputs, [output], initializer=g.initializers, doc_string=doc)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="brdfx",
                              ir_version=IR_VERSION)
    onnx.checker.check_model(model, full_check=True)
    return model


def _direction_inputs() -> list:
    return [helper.make_tensor_value_info("wi", FLOAT, ["N", 3]), helper.make_tensor_value_info("wo", FLOAT, ["N", 3])]


def build_abc_rgb(params: ABCParameters) -> onnx.ModelProto:
    """The direction-signature graph of an RGB (any C, no wavelengths) ABC parameter set: f [N, C]."""
    g = _Graph()
    mask, lobe = _lobe(g, "wi", "wo", params)
    scale = _lobe_scale(params)
    # [mask, lobe] @ [[kd/pi], [scale * A]]
    table = np.stack([params.kd / np.pi, scale * params.A])
    g.op("MatMul", g.op("Concat", mask, lobe, axis=1), g.const(table, "kd_A"), out="f")
    out = helper.make_tensor_value_info("f", FLOAT, ["N", params.n_channels])
    return _model(g, _direction_inputs(), out,
                  f"ABC BRDF (Eq. 3), convention {params.convention}, f in 1/sr, channels {','.join(params.channels)}")


def build_abc_spectral(params: ABCParameters) -> onnx.ModelProto:
    """The direction-signature graph of a spectral ABC: inputs wi, wo, wavelength_nm [N]; f [N, 1].

    kd(lambda), A(lambda) are piecewise linear in the tabulated wavelengths: with knots l_0 < ... < l_K,
    value(lambda) = value_0 + sum_j slope_j * clamp(lambda - l_j, 0, l_{j+1} - l_j), which also clamps
    lambda to [l_0, l_K].
    """
    wl = np.asarray(params.wavelengths_nm, dtype=np.float64)
    g = _Graph()
    mask, lobe = _lobe(g, "wi", "wo", params)
    scale = _lobe_scale(params)
    values = np.stack([params.kd / np.pi, scale * params.A], axis=1)  # [L, 2]
    lam = g.op("Unsqueeze", "wavelength_nm", g.const([1], "axis", dtype=np.int64))
    base = g.const(values[:1], "table_0")
    if len(wl) > 1:
        widths = np.diff(wl)
        slopes = np.diff(values, axis=0) / widths[:, None]  # [L-1, 2]
        d = g.op("Sub", lam, g.const(wl[None, :-1], "knots"))
        d = g.op("Min", g.op("Max", d, g.const(0.0, "zero")), g.const(widths[None, :], "widths"))
        table = g.op("Add", g.op("MatMul", d, g.const(slopes, "slopes")), base)
    else:
        table = base
    weights = g.op("Concat", mask, lobe, axis=1)
    g.op("ReduceSum", g.op("Mul", weights, table), g.const([1], "axis", dtype=np.int64), keepdims=1, out="f")
    inputs = _direction_inputs() + [helper.make_tensor_value_info("wavelength_nm", FLOAT, ["N"])]
    out = helper.make_tensor_value_info("f", FLOAT, ["N", 1])
    return _model(g, inputs, out,
                  f"spectral ABC BRDF (Eq. 3), convention {params.convention}, f in 1/sr, "
                  f"{len(wl)} wavelengths {wl[0]:g}-{wl[-1]:g} nm, linear interpolation, clamped outside")


def build_abc_graph(params: ABCParameters) -> onnx.ModelProto:
    """The ONNX graph of ``params``: spectral when ``params.wavelengths_nm`` is set, else RGB."""
    return build_abc_spectral(params) if params.wavelengths_nm is not None else build_abc_rgb(params)
