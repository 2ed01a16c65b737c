"""The Neural-BRDF network of a built-in MERL material (:mod:`brdfx.materials.merl_nbrdf`) in Dr.Jit: the reference panel of
``brdfx render --compare merl/<name>`` (Fig. 5).

Same network and inputs as :func:`brdfx.materials.merl_nbrdf.nbrdf_evaluate`: the Rusinkiewicz half vector rotated to
phi_h = 0 and difference vector, x = [h, d], y = exp(relu(relu(x W1 + b1) W2 + b2) W3 + b3) - 1, clamped
at 0, RGB in 1/sr. The rotations use cos/sin of theta_h and phi_h read off h itself (no trigonometry).
"""

from __future__ import annotations

import drjit as dr
import numpy as np

from brdfx.errors import InputError
from brdfx.materials.merl_nbrdf import _weights


def network(name: str) -> list[tuple[list[list[float]], list[float]]]:
    """The three (W, b) layers of MERL material ``name`` as Python floats (JIT literals)."""
    w = _weights()
    if f"{name}/W1" not in w:
        raise InputError(f"no MERL material named {name!r} (see 'brdfx materials')")
    return [(np.asarray(w[f"{name}/W{k}"], dtype=np.float64).tolist(),
             np.asarray(w[f"{name}/b{k}"], dtype=np.float64).tolist()) for k in (1, 2, 3)]


def half_diff(l, v):
    """(h rotated to phi_h = 0, d) as lists of three Dr.Jit arrays (see :func:`brdfx.model.geometry.half_diff_vectors`)."""
    h = dr.normalize(l + v)
    rxy = dr.sqrt(dr.fma(h.x, h.x, h.y * h.y))
    flat = rxy <= 0
    cp = dr.select(flat, 1.0, h.x / dr.select(flat, 1.0, rxy))
    sp = dr.select(flat, 0.0, -h.y / dr.select(flat, 1.0, rxy))
    x1 = cp * l.x - sp * l.y
    y1 = sp * l.x + cp * l.y
    ct, st = h.z, -rxy
    d = [ct * x1 + st * l.z, y1, -st * x1 + ct * l.z]
    return [rxy, 0.0 * rxy, h.z], d


def evaluate(layers, l, v) -> list:
    """RGB f (three Dr.Jit arrays, 1/sr) of the network at light l and view v; 0 below the horizon."""
    hr, d = half_diff(l, v)
    a = hr + d
    for k, (W, b) in enumerate(layers):
        out = [b[j] + sum(a[i] * W[i][j] for i in range(len(W))) for j in range(len(b))]
        a = [dr.maximum(o, 0.0) for o in out] if k < 2 else [dr.maximum(dr.exp(o) - 1.0, 0.0) for o in out]
    above = (l.z > 0) & (v.z > 0)
    return [dr.select(above, c, 0.0) for c in a]
