"""What a virtual instrument measures: a simulated print, or any dense measurement as a sample.

:func:`open_sample` resolves a name to a :class:`VirtualSample`, whose ``brdf(theta_i, theta_r,
wavelengths)`` is the spectral BRDF (1/sr) the bench (:class:`brdfx.acquisition.virtual.optics.VirtualBench`) shows
its detector:

* ``gold``, ``gonio``, ``cn``, ``mag``: :func:`brdfx.materials.simulated.simulate_brdf`, the noiseless physics.
* ``merl/<name>``: the material's Neural-BRDF network (:func:`brdfx.materials.merl_nbrdf.nbrdf_evaluate`) at the exact
  angles; ``loew2012/<name>``: the published ABC fit, exactly.
* any measurement file brdfx reads (``.meas``, instrument CSV, plain CSV, MERL ``.binary``):
  interpolated -- per measured incident angle, linear in theta_r - theta_i (so the specular peaks of
  neighbouring incident angles line up), then linear between the two nearest measured incident angles;
  the nearest measured value beyond the measured range. A spectral file is interpolated linearly in
  wavelength (end values beyond its range).

RGB sources become spectra by a three-spectrum basis (smooth Gaussians at 450, 540 and 610 nm) mixed
so that Eq. 2 (:func:`brdfx.model.colour.spectral_to_linear_srgb`, CIE A, on the 10 nm measurement grid)
gives the source's RGB back exactly; a saturated colour whose mix goes negative is clipped at 0.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Callable

import numpy as np

import brdfx.materials
from brdfx.errors import InputError
from brdfx.materials.merl_nbrdf import material_names, nbrdf_evaluate
from brdfx.materials.simulated import MATERIALS, WAVELENGTH_RANGE_NM, simulate_brdf
from brdfx.measurement.core import DEFAULT_WAVELENGTHS_NM, Measurement
from brdfx.model.abc import evaluate_inplane
from brdfx.model.colour import spectral_to_linear_srgb
from brdfx.model.geometry import inplane_directions

BASIS_CENTRES_NM = (450.0, 540.0, 610.0)
BASIS_WIDTH_NM = 40.0


def _basis(wavelengths_nm: np.ndarray) -> np.ndarray:
    w = np.asarray(wavelengths_nm, dtype=np.float64)
    return np.exp(-0.5 * ((w[:, None] - np.array(BASIS_CENTRES_NM)) / BASIS_WIDTH_NM) ** 2)


@lru_cache(maxsize=1)
def _rgb_to_mix() -> np.ndarray:
    T = spectral_to_linear_srgb(_basis(DEFAULT_WAVELENGTHS_NM).T, DEFAULT_WAVELENGTHS_NM)  # [basis, rgb]
    return np.linalg.inv(T)


def rgb_to_spectrum(rgb: np.ndarray, wavelengths_nm: np.ndarray) -> np.ndarray:
    """Spectra [N, len(wavelengths)] whose Eq. 2 RGB is ``rgb`` [N, 3] (clipped at 0, see the module docstring)."""
    mix = np.asarray(rgb, dtype=np.float64).reshape(-1, 3) @ _rgb_to_mix()
    return np.maximum(mix @ _basis(wavelengths_nm).T, 0.0)


class VirtualSample:
    """A sample's spectral BRDF at in-plane angles: ``brdf(theta_i, theta_r, wavelengths)`` -> [len(w)]."""

    def __init__(self, name: str, brdf: Callable[[float, float, np.ndarray], np.ndarray], description: str):
        self.name = name
        self.brdf = brdf
        self.description = description


def _interpolator(m: Measurement) -> Callable[[float, float], np.ndarray]:
    """Channel values at (theta_i, theta_r) by the interpolation of the module docstring."""
    angles = m.incident_angles
    rows = []
    for a in angles:
        sel = m.theta_i == a
        order = np.argsort(m.theta_r[sel] - a)
        rows.append(((m.theta_r[sel] - a)[order], m.values[sel][order]))

    def at_row(k: int, delta: float) -> np.ndarray:
        d, v = rows[k]
        return np.array([np.interp(delta, d, v[:, c]) for c in range(v.shape[1])])

    def value(ti: float, tr: float) -> np.ndarray:
        j = int(np.searchsorted(angles, ti))
        if j == 0 or j == len(angles):
            k = 0 if j == 0 else len(angles) - 1
            return at_row(k, tr - ti)
        a0, a1 = angles[j - 1], angles[j]
        t = (ti - a0) / (a1 - a0)
        return (1 - t) * at_row(j - 1, tr - ti) + t * at_row(j, tr - ti)
    return value


def _from_rgb(rgb_at: Callable[[float, float], np.ndarray]) -> Callable[[float, float, np.ndarray], np.ndarray]:
    return lambda ti, tr, w: rgb_to_spectrum(rgb_at(ti, tr), w)[0]


def open_sample(name: str) -> VirtualSample:
    """The sample ``name`` names (see the module docstring); a one-line InputError if there is none."""
    if name in MATERIALS:
        def simulated(ti, tr, w):
            l, v = inplane_directions(np.array([ti]), np.array([tr]))
            return simulate_brdf(name, l, v, np.clip(w, *WAVELENGTH_RANGE_NM))[0]
        return VirtualSample(name, simulated, f"simulated {name}")
    if name.startswith("merl/"):
        key = name.split("/", 1)[1]
        if key not in material_names():
            raise InputError(f"no MERL material named {key!r} (see 'brdfx materials')")

        def merl(ti, tr):
            l, v = inplane_directions(np.array([ti]), np.array([tr]))
            return nbrdf_evaluate(key, l, v)
        return VirtualSample(name, _from_rgb(merl), f"MERL {key} (its Neural-BRDF network)")
    if name.startswith("loew2012/"):
        params = brdfx.materials.load_parameters(name)
        return VirtualSample(name, _from_rgb(lambda ti, tr: evaluate_inplane(params, [ti], [tr])),
                             f"the published ABC fit {name}")
    if not Path(name).exists():
        raise InputError(f"no simulated material, built-in or measurement file named {name!r} "
                         f"(gold, gonio, cn, mag, merl/<name>, loew2012/<name>, or a file)")
    m = brdfx.materials.load(name)
    value = _interpolator(m)
    if m.is_spectral:
        grid = m.wavelengths_nm

        def spectral(ti, tr, w):
            return np.interp(np.asarray(w, dtype=np.float64), grid, value(ti, tr))
        return VirtualSample(name, spectral, f"the measurement {Path(name).name}, interpolated")
    return VirtualSample(name, _from_rgb(value), f"the RGB measurement {Path(name).name}, interpolated")
