"""The ABC model's directional albedo and its mean over a sphere's visible disk, by quadrature in numpy.

a(v) = int f(l, v) (n.l) d omega_l with f = brdfx.model.abc.evaluate (either convention), integrated over half
vectors h (l = 2 (v.h) h - v, d omega_l = 4 (v.h) d omega_h) in s = ln(1 - n.h) by Gauss-Legendre and in the
azimuth by the midpoint rule, so that lobes with B up to 1e7 are resolved. The diffuse term integrates to kd
exactly. ``brdf`` integrates another BRDF over the same half vectors (an RGB hybrid's, whose exp(g) multiplies
the diffuse term too: all of it then goes through the quadrature). A sphere seen orthographically shows a(mu) at mu = cos(theta_v) = sqrt(1 - r^2), so its mean over
the disk r < R is int a(mu) 2 mu d mu over mu in [sqrt(1 - R^2), 1], divided by R^2.
"""

from __future__ import annotations

import numpy as np

from collections.abc import Callable

from brdfx.model.abc import ABCParameters, evaluate


def directional_albedo(params: ABCParameters, mu: np.ndarray, n_s: int = 160, n_phi: int = 64,
                       brdf: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None) -> np.ndarray:
    """a(mu) [M, C] for views at cos(theta_v) = mu [M]: of the ABC ``params``, or of ``brdf(l, v)`` integrated over
    the half vectors of ``params``' lobe."""
    x, ws = np.polynomial.legendre.leggauss(n_s)
    lo = np.log(1e-4 / params.B)  # the lobe is flat below u = 1e-4 / B: that part is < 1e-4 / B of it
    s, ws = lo * (1.0 - x) / 2.0, ws * (-lo) / 2.0
    u = np.exp(s)
    phi = (np.arange(n_phi) + 0.5) * np.pi / n_phi  # half the azimuths: the integrand is even in phi
    uu, pp = (g.reshape(-1) for g in np.meshgrid(u, phi, indexing="ij"))
    weight = np.repeat(ws * u, n_phi) * (2.0 * np.pi / n_phi)  # du = u ds, and both halves in phi
    sin_h = np.sqrt(uu * (2.0 - uu))
    h = np.stack([sin_h * np.cos(pp), sin_h * np.sin(pp), 1.0 - uu], axis=-1)
    out = []
    for m in np.atleast_1d(np.asarray(mu, dtype=np.float64)):
        v = np.array([np.sqrt(1.0 - m * m), 0.0, m])
        vh = h @ v
        l = 2.0 * vh[:, None] * h - v
        l /= np.linalg.norm(l, axis=1, keepdims=True)
        views = np.broadcast_to(v, l.shape)
        exact = params.kd if brdf is None else np.zeros_like(params.kd)
        lobe = (evaluate(params, l, views) if brdf is None else brdf(l, views)) - exact / np.pi
        lobe = np.where((l[:, 2] > 0)[:, None], lobe, 0.0)
        out.append(exact + np.sum(lobe * (np.maximum(l[:, 2], 0.0) * 4.0 * vh * weight)[:, None], axis=0))
    return np.array(out)


def disk_mean_albedo(params: ABCParameters, radius: float,
                     brdf: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None) -> np.ndarray:
    """Mean of a(mu) over the disk r < radius of a unit sphere seen orthographically [C] (``brdf`` as
    :func:`directional_albedo`)."""
    mu_c = np.sqrt(1.0 - radius ** 2)
    x, w = np.polynomial.legendre.leggauss(32)
    mu = mu_c + (1.0 - mu_c) * (x + 1.0) / 2.0
    w = w * (1.0 - mu_c) / 2.0
    return np.sum((w * 2.0 * mu)[:, None] * directional_albedo(params, mu, brdf=brdf), axis=0) / radius ** 2
