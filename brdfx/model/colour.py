"""Spectral BRDF -> CIE XYZ -> linear sRGB (the paper's Eq. 2).

    X = k sum_lambda f_lambda E_lambda xbar_lambda,   k = 100 / sum_lambda E_lambda ybar_lambda

(likewise Y, Z) with the CIE 1931 2° observer and the instrument's illuminant E (default CIE A, the
GCMS's tungsten halogen), summed over the measurement's own wavelengths (colour-science supplies the
tabulated CMFs and illuminants, interpolated to that grid). With this k a spectrally flat BRDF f gives
Y = 100 f; dividing by 100 keeps the result in 1/sr. XYZ is then converted to linear sRGB (IEC
61966-2-1 primaries) with a Bradford adaptation from the illuminant's white to D65, so a spectrally
flat BRDF f maps to R = G = B = f (to 2e-4, the rounding of sRGB's published matrix).

Both steps are matrices that depend only on the wavelength grid and the illuminant (:func:`eq2_matrices`);
:func:`brdfx.cache.eq2_matrices` keeps them on disk (exact float64), so a command that converts spectra
does not pay for importing colour-science (about 1 s) every time.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from brdfx.errors import InputError


@lru_cache(maxsize=32)
def _weights(wavelengths: tuple[float, ...], illuminant: str) -> np.ndarray:
    """[C, 3] matrix W with XYZ/100 = f @ W (Eq. 2 divided by 100)."""
    import colour

    try:
        sd = colour.SDS_ILLUMINANTS[illuminant]
    except KeyError:
        raise InputError(f"unknown illuminant {illuminant!r} (colour-science names, e.g. A, D65, D50)") from None
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    w = np.asarray(wavelengths)
    if w.min() < cmfs.wavelengths.min() or w.max() > cmfs.wavelengths.max():
        raise InputError(f"wavelengths {w.min():g}-{w.max():g} nm are outside the CIE 1931 observer's range")
    xyz_bar = cmfs[w]  # interpolated, [C, 3]
    E = np.asarray(sd[w], dtype=np.float64)
    k = 1.0 / np.sum(E * xyz_bar[:, 1])
    return k * E[:, None] * xyz_bar


@lru_cache(maxsize=32)
def _xyz_to_srgb(wavelengths: tuple[float, ...], illuminant: str) -> np.ndarray:
    """[3, 3] matrix M with rgb = M @ xyz, Bradford-adapted to D65 from the illuminant's white as summed by
    Eq. 2 on the same wavelength grid (so a flat spectrum is exactly grey)."""
    import colour

    white = _weights(wavelengths, illuminant).sum(axis=0)
    xy = white[:2] / white.sum()
    return np.stack([colour.XYZ_to_RGB(e, "sRGB", illuminant=xy, chromatic_adaptation_transform="Bradford",
                                       apply_cctf_encoding=False) for e in np.eye(3)], axis=1)


Matrices = tuple[np.ndarray, np.ndarray]
"""(W [C, 3], M [3, 3]): XYZ/100 = f @ W (Eq. 2) and linear sRGB = M @ XYZ."""


def eq2_matrices(wavelengths_nm, illuminant: str = "A") -> Matrices:
    """The two matrices of Eq. 2 and XYZ -> sRGB on a wavelength grid (colour-science's tables; see
    :func:`brdfx.cache.eq2_matrices` for the copy kept on disk)."""
    key = tuple(float(x) for x in np.asarray(wavelengths_nm, dtype=np.float64).reshape(-1))
    return _weights(key, illuminant), _xyz_to_srgb(key, illuminant)


def spectral_to_xyz(values: np.ndarray, wavelengths_nm: np.ndarray, illuminant: str = "A", *,
                    matrices: Matrices | None = None) -> np.ndarray:
    """XYZ [..., 3] (Eq. 2, divided by 100 so a flat BRDF f has Y = f) of spectral BRDFs [..., C]."""
    W, _ = matrices if matrices is not None else eq2_matrices(wavelengths_nm, illuminant)
    return np.asarray(values, dtype=np.float64) @ W


def spectral_to_linear_srgb(values: np.ndarray, wavelengths_nm: np.ndarray, illuminant: str = "A", *,
                            matrices: Matrices | None = None) -> np.ndarray:
    """Linear sRGB [..., 3] of spectral BRDFs [..., C] (Eq. 2, then XYZ -> sRGB); ``matrices`` as
    :func:`eq2_matrices` gives them (computed when not given)."""
    matrices = matrices if matrices is not None else eq2_matrices(wavelengths_nm, illuminant)
    return spectral_to_xyz(values, wavelengths_nm, illuminant, matrices=matrices) @ matrices[1].T


def srgb_matrix(wavelengths_nm, illuminant: str = "A", *, matrices: Matrices | None = None) -> np.ndarray:
    """[C, 3] S with linear sRGB = f @ S for spectra f on ``wavelengths_nm``: Eq. 2 followed by XYZ -> sRGB
    is linear in f, so S is :func:`spectral_to_linear_srgb` of the unit spectra (one product per pixel
    for the renderer and the EXR preview)."""
    wl = np.asarray(wavelengths_nm, dtype=np.float64)
    return spectral_to_linear_srgb(np.eye(len(wl)), wl, illuminant, matrices=matrices)


def cielab_hue_deg(values: np.ndarray, wavelengths_nm: np.ndarray, illuminant: str = "A") -> np.ndarray:
    """CIELAB hue angle h_ab in degrees [0, 360) of spectral BRDFs [..., C] (CIE 15:2004, Eq. 8.9), the
    reference white being a perfect reflecting diffuser (f = 1/pi) under ``illuminant`` (Eq. 2's XYZ)."""
    import colour

    xyz = spectral_to_xyz(values, wavelengths_nm, illuminant)
    white = spectral_to_xyz(np.full(len(wavelengths_nm), 1.0 / np.pi), wavelengths_nm, illuminant)
    lab = colour.XYZ_to_Lab(xyz / white[1], illuminant=colour.XYZ_to_xy(white))
    return np.mod(np.degrees(np.arctan2(lab[..., 2], lab[..., 1])), 360.0)
