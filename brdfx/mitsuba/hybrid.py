"""The RGB hybrid's correction exp(g_k) (:mod:`brdfx.model.hybrid`) in Dr.Jit, beside the ABC lobe of
:mod:`brdfx.mitsuba.abc`.

    g_k = sum_{a,b} c_abk T_a(x_h) T_b(x_d),   x = 2 (clip(u, lo, hi) - lo) / (hi - lo) - 1

for the features u = sin theta_h = sqrt((1 - n.h)(1 + n.h)) (1 - n.h without cancellation, from
:func:`brdfx.mitsuba.abc.half_vector_terms`, as the float64 model forms it) and u = cos theta_d = v.h. With
the model's ``angle_limit_deg`` T_max, the features are first limited to the measured domain
theta_h + theta_d <= T_max: s' = min(s, sin T_max), then cos theta_d' = max(cos theta_d, cos T_max cos theta_h'
+ sin T_max s') (:func:`brdfx.model.hybrid.within_domain`). Each feature is then clamped to its trained range and mapped; T_a, T_b follow the
recurrence T_0 = 1, T_1 = x, T_k+1 = 2 x T_k - T_k-1. The coefficients are Python floats baked into the
kernel: one fused multiply-add each (147 for degrees 6, 6 and three channels). The kernel runs in the
variant's precision (float32 in the shipped variants): on the DS1 hybrid of MERL gold metallic paint f stays
within 5e-6 relative of the float64 model at 20 000 random directions, inside the artifacts' 1e-4 precision
contract (the ONNX graph computes g in float64 for its replay tolerance at large dg/dx).
"""

from __future__ import annotations

import math

import drjit as dr

from brdfx.mitsuba.abc import half_vector_terms
from brdfx.model.hybrid import HybridParameters


def chebyshev(x, degree: int) -> list:
    """[T_0(x), ..., T_degree(x)] by the three-term recurrence (T_0 is the Python float 1.0)."""
    rows = [1.0, x][:degree + 1]
    two_x = 2.0 * x
    while len(rows) <= degree:
        rows.append(dr.fma(two_x, rows[-1], -rows[-2]))
    return rows


def mapped(u, bounds: tuple[float, float]):
    """x = 2 (clip(u, lo, hi) - lo) / (hi - lo) - 1."""
    lo, hi = bounds
    return dr.fma(dr.clip(u, lo, hi), 2.0 / (hi - lo), -2.0 * lo / (hi - lo) - 1.0)


class Correction:
    """exp(g_k) of an RGB hybrid (coefficients c [Dh+1, Dd+1, C], feature ranges, domain limit) for Dr.Jit
    directions."""

    def __init__(self, params: HybridParameters):
        self.ranges = tuple((float(lo), float(hi)) for lo, hi in params.ranges)
        self.degrees = params.degrees
        self.coefficients = params.coefficients.tolist()  # [a][b][k], Python floats
        limit = params.angle_limit_deg
        self.limit = None if limit is None else (math.sin(math.radians(limit)), math.cos(math.radians(limit)))

    def features(self, wi, wo):
        """(sin theta_h, cos theta_d) within the measured domain at light wi and view wo (local frame)."""
        nh, one_minus_nh, vh = half_vector_terms(wi, wo)
        sin_h = dr.sqrt(dr.maximum(one_minus_nh * (1.0 + nh), 0.0))
        if self.limit is not None:
            sin_t, cos_t = self.limit
            sin_h = dr.minimum(sin_h, sin_t)
            vh = dr.maximum(vh, cos_t * dr.sqrt(dr.maximum(1.0 - sin_h * sin_h, 0.0)) + sin_t * sin_h)
        return sin_h, vh

    def g(self, wi, wo) -> list:
        """[g_k] (one Float per channel) at light wi and view wo in the local frame."""
        sin_h, cos_d = self.features(wi, wo)
        th = chebyshev(mapped(sin_h, self.ranges[0]), self.degrees[0])
        td = chebyshev(mapped(cos_d, self.ranges[1]), self.degrees[1])
        out = []
        for k in range(len(self.coefficients[0][0])):
            total = 0.0
            for b, tb in enumerate(td):
                inner = self.coefficients[0][b][k]
                for a in range(1, len(th)):
                    inner = dr.fma(th[a], self.coefficients[a][b][k], inner)
                total = inner if b == 0 else dr.fma(tb, inner, total)
            out.append(total)
        return out

    def gain(self, wi, wo) -> list:
        """[exp(g_k)] (one Float per channel)."""
        return [dr.exp(g) for g in self.g(wi, wo)]
