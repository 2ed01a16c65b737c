"""The in-plane angle convention and the vector geometry shared by every model.

In-plane angles follow the paper's instrument convention: signed polar angles in degrees, with the
mirror (specular) direction at theta_r = theta_i (Eq. 6 and Table 4 rely on this). In the local shading
frame (n = +z, the plane of incidence is x-z):

    l = (-sin theta_i, 0, cos theta_i)   toward the light
    v = ( sin theta_r, 0, cos theta_r)   toward the detector

so theta_r = -theta_i is retro-reflection (v = l). Every conversion between angles and vectors goes
through this module.
"""

from __future__ import annotations

import numpy as np


def inplane_directions(theta_i_deg: np.ndarray, theta_r_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit light and view vectors [N, 3] for signed in-plane angles in degrees."""
    ti = np.radians(np.asarray(theta_i_deg, dtype=np.float64))
    tr = np.radians(np.asarray(theta_r_deg, dtype=np.float64))
    ti, tr = np.broadcast_arrays(ti, tr)
    zeros = np.zeros_like(ti)
    l = np.stack([-np.sin(ti), zeros, np.cos(ti)], axis=-1)
    v = np.stack([np.sin(tr), zeros, np.cos(tr)], axis=-1)
    return l, v


def half_vector_terms(l: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(n.h, 1 - n.h, v.h) for the half vector h = normalize(l + v), with n = +z.

    1 - n.h is formed without cancellation: with H = l + v, 1 - n.h = (Hx^2 + Hy^2) / (|H| (|H| + Hz)),
    which stays accurate at the specular peak where published fits reach B ~ 3e6.
    """
    H = np.asarray(l, dtype=np.float64) + np.asarray(v, dtype=np.float64)
    hxy2 = H[..., 0] ** 2 + H[..., 1] ** 2
    norm = np.sqrt(hxy2 + H[..., 2] ** 2)
    safe = np.where(norm > 0, norm, 1.0)
    nh = H[..., 2] / safe
    one_minus_nh = hxy2 / (safe * np.maximum(safe + H[..., 2], 1e-300))
    vh = np.einsum("...k,...k->...", np.asarray(v, dtype=np.float64), H) / safe
    return nh, one_minus_nh, vh


# -- Rusinkiewicz half/difference parametrisation (MERL tables, Neural-BRDF inputs, isotropic EXRs) --

def half_diff_vectors(l: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rusinkiewicz half vector h (rotated so phi_h = 0) and difference vector d = R_y(-th_h) R_z(-phi_h) l."""
    l = np.asarray(l, dtype=np.float64)
    h = l + np.asarray(v, dtype=np.float64)
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    th = np.arccos(np.clip(h[..., 2], -1.0, 1.0))
    ph = np.arctan2(h[..., 1], h[..., 0])
    cp, sp = np.cos(-ph), np.sin(-ph)
    x1 = cp * l[..., 0] - sp * l[..., 1]
    y1 = sp * l[..., 0] + cp * l[..., 1]
    z1 = l[..., 2]
    ct, st = np.cos(-th), np.sin(-th)
    d = np.stack([ct * x1 + st * z1, y1, -st * x1 + ct * z1], axis=-1)
    hr = np.stack([np.sin(th), np.zeros_like(th), np.cos(th)], axis=-1)
    return hr, d


def half_diff_angles(l: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rusinkiewicz (theta_h, theta_d, phi_d) in radians of light/view directions [N, 3], phi_d in (-pi, pi]."""
    h, d = half_diff_vectors(l, v)
    theta_h = np.arctan2(h[..., 0], h[..., 2])  # h = (sin theta_h, 0, cos theta_h)
    theta_d = np.arctan2(np.hypot(d[..., 0], d[..., 1]), d[..., 2])
    phi_d = np.arctan2(d[..., 1], d[..., 0])
    return theta_h, theta_d, phi_d


def directions_from_half_diff(theta_h: np.ndarray, theta_d: np.ndarray, phi_d: np.ndarray
                              ) -> tuple[np.ndarray, np.ndarray]:
    """Light and view directions [N, 3] for half/difference angles (radians), with phi_h = 0.

    d = (sin theta_d cos phi_d, sin theta_d sin phi_d, cos theta_d), l = R_y(theta_h) d, and v is l
    mirrored about h = (sin theta_h, 0, cos theta_h): the inverse of :func:`half_diff_angles`. The
    MERL tables, the Neural-BRDF networks and the isotropic EXR tables all use this parametrisation.
    """
    th, td, pd = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (theta_h, theta_d, phi_d)))
    dx, dy, dz = np.sin(td) * np.cos(pd), np.sin(td) * np.sin(pd), np.cos(td)
    ct, st = np.cos(th), np.sin(th)
    l = np.stack([ct * dx + st * dz, dy, -st * dx + ct * dz], axis=-1)
    h = np.stack([st, np.zeros_like(st), ct], axis=-1)
    v = 2.0 * np.sum(l * h, axis=-1, keepdims=True) * h - l
    return l, v
