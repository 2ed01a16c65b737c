"""The hybrid models (:mod:`brdfx.model.hybrid`) as ONNX graphs, built with ``onnx.helper``.

Direction signature, float32, dynamic N, opset :data:`brdfx.artifact.format.OPSET`. A spectral hybrid takes
``wi``, ``wo`` [N, 3] and ``wavelength_nm`` [N] and gives ``f`` [N, 1] in 1/sr: the spectral ABC graph of
:func:`brdfx.artifact.onnx_abc.spectral_abc_row` (the batch along the last axis, [1, N] rows) times exp(g).
An RGB hybrid takes ``wi``, ``wo`` and gives ``f`` [N, C]: the RGB ABC as channel rows [C, N]
(:func:`brdfx.artifact.onnx_abc.abc_rows`) times exp(g_k), g_k from one MatMul of the coefficients
[(Dd+1) C, Dh+1] with the x_h rows, a broadcast product with the x_d rows and a sum. Both:

* g runs in float64 (the inputs cast; exp(g) cast back to float32): with float32 features the rounding
  of v.H alone, times dg/dx (tens on interference fringes), moved f by 1.5e-5 relative;
* features: sin theta_h = sqrt(Hx^2 + Hy^2) / |H|, cos theta_d = wo.H / |H| (H = wi + wo) and the
  wavelength; limited to the measured domain theta_h + theta_d <= T_max when the model has one (theta_h to
  T_max, then theta_d to T_max - theta_h: ``Min``/``Max``, :func:`brdfx.model.hybrid.within_domain`); each clamped (``Clip``) to its trained range
  and mapped affinely to [-1, 1];
* Chebyshev rows T_0 = 1, T_1 = x, T_k+1 = 2 x T_k - T_k-1, stacked to [D+1, N] per feature;
* g = sum_c T_c(x_l) sum_b T_b(x_d) sum_a c_abc T_a(x_h): one MatMul of the coefficients [(Dd+1)(Dl+1),
  Dh+1] with the x_h rows, then two broadcast products and sums;
* f = Where(n.l > 0 and n.v > 0, f_ABC exp(g), 0), so f = 0 below the horizon and at l = -v.
"""

from __future__ import annotations

import numpy as np
import onnx
from onnx import helper

from brdfx.artifact.onnx_abc import FLOAT, _direction_inputs, _Graph, _model, abc_rows, spectral_abc_row, spectral_inputs
from brdfx.model.hybrid import HybridParameters


def _chebyshev_rows(g: _Graph, u: str, bounds: tuple[float, float], degree: int) -> str:
    """[degree + 1, N] float64: T_0..T_degree of x = 2 (clip(u, lo, hi) - lo)/(hi - lo) - 1 for a float64 row
    u [1, N]."""
    lo, hi = bounds
    d = np.float64
    clipped = g.op("Clip", u, g.const(lo, "lo", dtype=d), g.const(hi, "hi", dtype=d))
    x = g.op("Add", g.op("Mul", clipped, g.const(2.0 / (hi - lo), "scale", dtype=d)),
             g.const(-2.0 * lo / (hi - lo) - 1.0, "shift", dtype=d))
    one = g.op("Add", g.op("Mul", x, g.const(0.0, "zero", dtype=d)), g.const(1.0, "one", dtype=d))
    rows = [one, x][:degree + 1]
    two_x = g.op("Mul", x, g.const(2.0, "two", dtype=d))
    while len(rows) <= degree:
        rows.append(g.op("Sub", g.op("Mul", two_x, rows[-1]), rows[-2]))
    return rows[0] if len(rows) == 1 else g.op("Concat", *rows, axis=0)


def _angular_features(g: _Graph) -> tuple[str, str]:
    """float64 rows [1, N]: sin theta_h = |H_xy| / |H| and cos theta_d = wo.H / |H|, H = wi + wo (float64, so
    that the features carry no float32 rounding into g: dg/dx reaches tens on the interference fringes)."""
    wi, wo = (g.op("Transpose", g.op("Cast", name, to=onnx.TensorProto.DOUBLE), perm=[1, 0]) for name in ("wi", "wo"))
    H = g.op("Add", wi, wo)  # [3, N]
    hx, hy, hz = g.op("Split", H, outputs=3, axis=0, num_outputs=3)
    hxy2 = g.op("Add", g.op("Mul", hx, hx), g.op("Mul", hy, hy))
    norm = g.op("Sqrt", g.op("Add", hxy2, g.op("Mul", hz, hz)))
    v_dot_H = g.op("ReduceSum", g.op("Mul", wo, H), g.const([0], "axis0", dtype=np.int64), keepdims=1)
    return g.op("Div", g.op("Sqrt", hxy2), norm), g.op("Div", v_dot_H, norm)


def _within_domain(g: _Graph, sin_h: str, cos_d: str, angle_limit_deg: float | None) -> tuple[str, str]:
    """(sin theta_h, cos theta_d) limited to theta_h + theta_d <= T_max (:func:`brdfx.model.hybrid.within_domain`),
    float64 rows."""
    if angle_limit_deg is None:
        return sin_h, cos_d
    t = np.radians(angle_limit_deg)
    d = np.float64
    s = g.op("Min", sin_h, g.const(np.sin(t), "sin_t", dtype=d))
    cos_h = g.op("Sqrt", g.op("Max", g.op("Sub", g.const(1.0, "one", dtype=d), g.op("Mul", s, s)),
                              g.const(0.0, "zero", dtype=d)))
    edge = g.op("Add", g.op("Mul", cos_h, g.const(np.cos(t), "cos_t", dtype=d)),
                g.op("Mul", s, g.const(np.sin(t), "sin_t", dtype=d)))
    return s, g.op("Max", cos_d, edge)


def build_hybrid_graph(params: HybridParameters) -> onnx.ModelProto:
    """The direction-signature graph of a hybrid model: wi, wo [N, 3], wavelength_nm [N] -> f [N, 1]."""
    g = _Graph()
    f_abc, above = spectral_abc_row(g, params.abc)
    sin_h, cos_d = _angular_features(g)
    sin_h, cos_d = _within_domain(g, sin_h, cos_d, params.angle_limit_deg)
    dh, dd, dl = params.degrees
    axis0 = g.const([0], "axis0", dtype=np.int64)
    th = _chebyshev_rows(g, sin_h, params.ranges[0], dh)          # [Dh+1, N]
    td = _chebyshev_rows(g, cos_d, params.ranges[1], dd)          # [Dd+1, N]
    tl = _chebyshev_rows(g, g.op("Unsqueeze", g.op("Cast", "wavelength_nm", to=onnx.TensorProto.DOUBLE), axis0), params.ranges[2], dl)  # [Dl+1, N]
    coef = params.coefficients.transpose(1, 2, 0).reshape((dd + 1) * (dl + 1), dh + 1)
    p = g.op("MatMul", g.const(coef, "coefficients", dtype=np.float64), th)           # [(Dd+1)(Dl+1), N]
    p = g.op("Reshape", p, g.const([dd + 1, dl + 1, -1], "shape", dtype=np.int64))
    q = g.op("ReduceSum", g.op("Mul", p, g.op("Unsqueeze", td, g.const([1], "axis1", dtype=np.int64))), axis0,
             keepdims=0)                                             # [Dl+1, N]
    gx = g.op("ReduceSum", g.op("Mul", q, tl), axis0, keepdims=1)   # [1, N]
    gain = g.op("Cast", g.op("Exp", gx), to=FLOAT)
    f = g.op("Where", above, g.op("Mul", f_abc, gain), g.const(0.0, "zero"))
    g.op("Transpose", f, perm=[1, 0], out="f")
    wl = params.abc.wavelengths_nm
    out = helper.make_tensor_value_info("f", FLOAT, ["N", 1])
    return _model(g, spectral_inputs(), out,
                  f"hybrid spectral BRDF: spectral ABC (Eq. 3, {len(wl)} wavelengths {wl[0]:g}-{wl[-1]:g} nm) "
                  f"x exp(g), g Chebyshev degrees {dh},{dd},{dl} in sin theta_h, cos theta_d, lambda; f in 1/sr",
                  graph_name="hybrid_brdf")


def build_rgb_hybrid_graph(params: HybridParameters) -> onnx.ModelProto:
    """The direction-signature graph of an RGB hybrid: wi, wo [N, 3] -> f [N, C]."""
    g = _Graph()
    f_abc, above = abc_rows(g, params.abc)                      # [C, N], [1, N]
    sin_h, cos_d = _angular_features(g)
    sin_h, cos_d = _within_domain(g, sin_h, cos_d, params.angle_limit_deg)
    dh, dd = params.degrees
    nc = params.abc.n_channels
    th = _chebyshev_rows(g, sin_h, params.ranges[0], dh)          # [Dh+1, N]
    td = _chebyshev_rows(g, cos_d, params.ranges[1], dd)          # [Dd+1, N]
    coef = params.coefficients.transpose(1, 2, 0).reshape((dd + 1) * nc, dh + 1)
    p = g.op("MatMul", g.const(coef, "coefficients", dtype=np.float64), th)           # [(Dd+1) C, N]
    p = g.op("Reshape", p, g.const([dd + 1, nc, -1], "shape", dtype=np.int64))
    gx = g.op("ReduceSum", g.op("Mul", p, g.op("Unsqueeze", td, g.const([1], "axis1", dtype=np.int64))),
              g.const([0], "axis0", dtype=np.int64), keepdims=0)                     # [C, N]
    gain = g.op("Cast", g.op("Exp", gx), to=FLOAT)
    f = g.op("Where", above, g.op("Mul", f_abc, gain), g.const(0.0, "zero"))
    g.op("Transpose", f, perm=[1, 0], out="f")
    out = helper.make_tensor_value_info("f", FLOAT, ["N", nc])
    return _model(g, _direction_inputs(), out,
                  f"RGB hybrid BRDF: ABC (Eq. 3, convention {params.abc.convention}, channels "
                  f"{','.join(params.abc.channels)}) x exp(g_k), g_k Chebyshev degrees {dh},{dd} in sin theta_h, "
                  f"cos theta_d; f in 1/sr", graph_name="rgb_hybrid_brdf")
