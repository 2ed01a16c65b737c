"""The ABC model (Eq. 3 with Eqs. 8-10) as an ONNX graph, built with ``onnx.helper``.

One float32 graph per parameter set, dynamic batch ``N``, opset :data:`brdfx.artifact.format.OPSET`:

* RGB (kind ``abc``): inputs ``wi``, ``wo`` [N, 3] (unit vectors, shading frame, z = normal, ``wi``
  toward the light), output ``f`` [N, 3] in 1/sr.
* spectral (kind ``spectral-abc``): the same plus ``wavelength_nm`` [N]; output ``f`` [N, 1]. kd and A
  are tabulated per wavelength and linearly interpolated; outside the table the graph clamps to the
  nearest tabulated wavelength (:mod:`brdfx.artifact.runtime` refuses such wavelengths before they get here).

The graph evaluates the formula of :func:`brdfx.model.abc.evaluate` (same half-vector terms, v.h =
v.H/|H|), rearranged so that float32 keeps 1e-4 relative accuracy up to B ~ 1e7 and each operator
makes one cheap pass over the batch (see ``benchmarks/bench_onnx.py``):

* the batch runs along the last axis: the inputs are transposed to [3, N] and split into the rows
  Hx, Hy, Hz (H = l + v), vx, vy, n.v, n.l [1, N] (no selection Gemm; onnxruntime broadcasts a
  [1, N] row against a constant ~50x faster than [N, 1]);
* 1 - n.h = (Hx^2 + Hy^2) / (|H| (|H| + Hz)), free of the cancellation of 1 - Hz/|H| at the
  specular peak (as :func:`brdfx.model.geometry.half_vector_terms`); S = exp(-C log(1 + B (1 - n.h)));
* Fresnel (Eq. 8) in d = 2 v.h and e = eta^2 - 1, with g - c = (eta^2 - 1)/(g + c) so nothing cancels:
  F = 32 e^2 (d^2 (d^2 + 2(e - 2)) + 8) / ((q + d)^2 (d q + 4 - d^2))^2, q = sqrt(4e + d^2);
* G/((n.l)(n.v)) (Eq. 9) = 2 min(1/(2m), Hz/(v.H)) / M with m, M = min, max(n.l, n.v); v.H is clamped
  at 0, so f >= 0 for any float32 input (see :func:`_lobe`);
* f = [mask, lobe]^T [[kd/pi], [k' A]] (one Gemm; k' holds the convention constant k of
  :data:`brdfx.model.abc.CONVENTIONS` and the folded constants), so f = 0 below the horizon.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from brdfx.model.abc import CONVENTIONS, ABCParameters
from brdfx.artifact.format import IR_VERSION, OPSET

if TYPE_CHECKING:
    import onnx

FLOAT = 1
"""``onnx.TensorProto.FLOAT``, a fixed value of the ONNX format (onnx itself is imported where a graph is
built: importing it costs half a second, which ``brdfx fit`` without ``-o`` need not pay)."""


def _helper():
    from onnx import helper

    return helper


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
        from onnx import numpy_helper

        self.initializers.append(numpy_helper.from_array(np.asarray(value, dtype=dtype), name))
        return name

    def op(self, op_type: str, *inputs: str, outputs: int = 1, out: str | list[str] | None = None,
           **attrs) -> str | list[str]:
        names = [out] if isinstance(out, str) else (out or [self._name(op_type.lower()) for _ in range(outputs)])
        self.nodes.append(_helper().make_node(op_type, list(inputs), names, **attrs))
        return names[0] if len(names) == 1 else names


def _lobe(g: _Graph, wi: str, wo: str, params: ABCParameters) -> tuple[str, str, str]:
    """(mask, lobe, above) rows [1, N]: mask = 1 where n.l > 0 and n.v > 0, else 0 (``above``: the same as
    bool); lobe = F G S / (A (n.l)(n.v)) / scale there, else 0 (``scale`` = :func:`_lobe_scale`).

    The batch runs along the last axis ([1, N] rows) so that every broadcast against a constant takes
    onnxruntime's contiguous fast path (a [N, 1] column layout is ~50x slower there).
    """
    e = float(params.eta) ** 2 - 1.0
    # the rows Hx, Hy, Hz (H = l + v), vx, vy, n.v and n.l [1, N], built directly: transposed inputs [3, N] split
    # into rows (exact in float32)
    lt, vt = g.op("Transpose", wi, perm=[1, 0]), g.op("Transpose", wo, perm=[1, 0])
    hx, hy, hz = g.op("Split", g.op("Add", lt, vt), outputs=3, axis=0, num_outputs=3)
    vx, vy, nv = g.op("Split", vt, outputs=3, axis=0, num_outputs=3)
    nl = g.op("Gather", lt, g.const([2], "z", dtype=np.int64), axis=0)
    hxy2 = g.op("Add", g.op("Mul", hx, hx), g.op("Mul", hy, hy))
    s = g.op("Add", hxy2, g.op("Mul", hz, hz))
    r = g.op("Sqrt", s)
    # v.H (= 1 + l.v >= 0 for unit vectors, but not replaced by |H|^2 / 2, which is off by (|v|^2 - |l|^2) / 2 ~ 1e-8
    # for float32 inputs: too much near l = -v); at grazing mirror pairs the sum can round below 0, which gave
    # f < 0: clamped at 0 (then F = 1, G = 1: the grazing-mirror limit of Eq. 3)
    v_dot_H = g.op("Max", g.op("Add", g.op("Add", g.op("Mul", vx, hx), g.op("Mul", vy, hy)), g.op("Mul", nv, hz)),
                   g.const(0.0, "zero"))
    # S / A (Eq. 10) = (1 + B (1 - n.h))^-C with 1 - n.h = (Hx^2 + Hy^2) / (|H| (|H| + Hz)); exp/log beats Pow
    t = g.op("Add", g.op("Div", g.op("Mul", hxy2, g.const(params.B, "B")), g.op("Mul", r, g.op("Add", r, hz))),
             g.const(1.0, "one"))
    spec = g.op("Exp", g.op("Mul", g.op("Log", t), g.const(-params.C, "minus_C")))
    # Fresnel (Eq. 8) in d = 2 v.h: with q = sqrt(4e + d^2) (= 2g), p = q + d (= 2p),
    # w = d q + 4 - d^2 (= 4 (c g - c^2 + 1)), poly = d^2 (d^2 + 2(e - 2)) + 8 (= 8 (2c^4 + (e-2)c^2 + 1)):
    # F = 32 e^2 poly / (p^2 w)^2
    d = g.op("Div", g.op("Add", v_dot_H, v_dot_H), r)
    d2 = g.op("Mul", d, d)
    q = g.op("Sqrt", g.op("Add", d2, g.const(4.0 * e, "four_e")))
    p = g.op("Add", q, d)
    w = g.op("Add", g.op("Mul", d, q), g.op("Sub", g.const(4.0, "four"), d2))
    poly = g.op("Add", g.op("Mul", g.op("Add", d2, g.const(2.0 * (e - 2.0), "two_e_minus_4")), d2), g.const(8.0, "eight"))
    den = g.op("Mul", g.op("Mul", p, p), w)
    # G / ((n.l)(n.v)) (Eq. 9) = min(1/m, 2 n.h / v.h) / M = 2 min(1/(2m), Hz / v.H) / M,  m, M = min, max(n.l, n.v)
    m = g.op("Min", nl, nv)
    M = g.op("Max", nl, nv)
    geo = g.op("Min", g.op("Div", g.const(0.5, "half"), m), g.op("Div", hz, v_dot_H))
    lobe = g.op("Div", g.op("Mul", g.op("Mul", poly, geo), spec), g.op("Mul", g.op("Mul", den, den), M))
    above = g.op("Greater", m, g.const(0.0, "zero"))
    lobe = g.op("Where", above, lobe, g.const(0.0, "zero"))
    mask = g.op("Cast", above, to=FLOAT)
    return mask, lobe, above


def _lobe_scale(params: ABCParameters) -> float:
    """The constant folded out of ``lobe``: k (convention) * 32 e^2 (Fresnel) * 2 (G)."""
    e = float(params.eta) ** 2 - 1.0
    return CONVENTIONS[params.convention] * 32.0 * e * e * 2.0


def _model(g: _Graph, inputs: list, output: onnx.ValueInfoProto, doc: str, graph_name: str = "abc_brdf") -> onnx.ModelProto:
    graph = _helper().make_graph(g.nodes, graph_name, inputs, [output], initializer=g.initializers, doc_string=doc)
    model = _helper().make_model(graph, opset_imports=[_helper().make_opsetid("", OPSET)], producer_name="brdfx",
                              ir_version=IR_VERSION)
    return model  # checked once, by write_artifact (onnx.checker, full_check)


def _direction_inputs() -> list:
    return [_helper().make_tensor_value_info("wi", FLOAT, ["N", 3]), _helper().make_tensor_value_info("wo", FLOAT, ["N", 3])]


def build_abc_rgb(params: ABCParameters) -> onnx.ModelProto:
    """The direction-signature graph of an RGB (any C, no wavelengths) ABC parameter set: f [N, C]."""
    g = _Graph()
    mask, lobe, _ = _lobe(g, "wi", "wo", params)
    # f = [mask, lobe]^T @ [[kd/pi], [scale * A]]  -> [N, C]
    table = np.stack([params.kd / np.pi, _lobe_scale(params) * params.A])
    g.op("Gemm", g.op("Concat", mask, lobe, axis=0), g.const(table, "kd_A"), transA=1, out="f")
    out = _helper().make_tensor_value_info("f", FLOAT, ["N", params.n_channels])
    return _model(g, _direction_inputs(), out,
                  f"ABC BRDF (Eq. 3), convention {params.convention}, f in 1/sr, channels {','.join(params.channels)}")


def abc_rows(g: _Graph, params: ABCParameters) -> tuple[str, str]:
    """(f, above): the RGB ABC's f as channel rows [C, N] (``above`` [1, N] as :func:`_lobe`)."""
    mask, lobe, above = _lobe(g, "wi", "wo", params)
    table = np.stack([params.kd / np.pi, _lobe_scale(params) * params.A], axis=1)  # [C, 2]
    return g.op("MatMul", g.const(table, "kd_A"), g.op("Concat", mask, lobe, axis=0)), above


def spectral_abc_row(g: _Graph, params: ABCParameters) -> tuple[str, str]:
    """(f, above) rows [1, N] of a spectral ABC on inputs wi, wo, wavelength_nm (``above`` as :func:`_lobe`).

    kd(lambda), A(lambda) are piecewise linear in the tabulated wavelengths: with knots l_0 < ... < l_K,
    value(lambda) = value_0 + sum_j slope_j * clamp(lambda - l_j, 0, l_{j+1} - l_j), which also clamps
    lambda to [l_0, l_K].
    """
    wl = np.asarray(params.wavelengths_nm, dtype=np.float64)
    mask, lobe, above = _lobe(g, "wi", "wo", params)
    values = np.stack([params.kd / np.pi, _lobe_scale(params) * params.A])  # [2, L]
    lam = g.op("Unsqueeze", "wavelength_nm", g.const([0], "axis0", dtype=np.int64))  # [1, N]
    base = g.const(values[:, :1], "table_0")
    if len(wl) > 1:
        widths = np.diff(wl)
        slopes = np.diff(values, axis=1) / widths  # [2, L-1]
        d = g.op("Sub", lam, g.const(wl[:-1, None], "knots"))  # [L-1, N]
        d = g.op("Min", g.op("Max", d, g.const(0.0, "zero")), g.const(widths[:, None], "widths"))
        table = g.op("Add", g.op("MatMul", g.const(slopes, "slopes"), d), base)  # [2, N]
    else:
        table = base
    weighted = g.op("Mul", g.op("Concat", mask, lobe, axis=0), table)
    return g.op("ReduceSum", weighted, g.const([0], "axis0", dtype=np.int64), keepdims=1), above


def spectral_inputs() -> list:
    """The direction signature's inputs of a spectral model: wi, wo [N, 3], wavelength_nm [N]."""
    return _direction_inputs() + [_helper().make_tensor_value_info("wavelength_nm", FLOAT, ["N"])]


def build_abc_spectral(params: ABCParameters) -> onnx.ModelProto:
    """The direction-signature graph of a spectral ABC: inputs wi, wo, wavelength_nm [N]; f [N, 1]
    (kd and A interpolated as :func:`spectral_abc_row` says)."""
    wl = np.asarray(params.wavelengths_nm, dtype=np.float64)
    g = _Graph()
    row, _ = spectral_abc_row(g, params)
    g.op("Transpose", row, perm=[1, 0], out="f")
    out = _helper().make_tensor_value_info("f", FLOAT, ["N", 1])
    return _model(g, spectral_inputs(), out,
                  f"spectral ABC BRDF (Eq. 3), convention {params.convention}, f in 1/sr, "
                  f"{len(wl)} wavelengths {wl[0]:g}-{wl[-1]:g} nm, linear interpolation, clamped outside")


def build_abc_graph(params: ABCParameters) -> onnx.ModelProto:
    """The ONNX graph of ``params``: spectral when ``params.wavelengths_nm`` is set, else RGB."""
    return build_abc_spectral(params) if params.wavelengths_nm is not None else build_abc_rgb(params)
