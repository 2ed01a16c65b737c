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
