"""Appearance metrics beside Eq. 4/5: multi-angle colour (CIELAB of the reflectance factor) and CIEDE2000.

Effect-colour practice judges a metallic, pearlescent or goniochromatic coating by its colour at a few
fixed geometries (ASTM E2194 for metallic, ASTM E2539 for interference pigments, DIN 6175-2): illumination
at 45° and detection at aspecular angles gamma, measured from the specular direction toward the light:
-15°, 15°, 25°, 45°, 75° and 110°. In the paper's in-plane convention (:mod:`brdfx.model.geometry`)
that is theta_i = 45°, theta_r = 45° - gamma; gamma = 110° (theta_r = -65°) lies outside the ±60° the
paper's instrument reaches, so :data:`ASPECULAR_DEG` keeps the five inside. The trade's instruments
report colour at each; CIEDE2000 between a reference and a sample is a match at ΔE00 <= 1 and another
colour above 5.

* Colour of a BRDF value: the reflectance factor R = pi f relative to a perfect diffuser, in CIELAB
  (CIE 15:2004). RGB data are linear sRGB (IEC 61966-2-1, D65, CIE 1931 2°); spectral data go through
  their spectra under D65 with the CIE 1964 10° observer, the trade's choice for effect coatings
  (:func:`spectral_lab_weights`, the Eq. 2 sum with that observer and illuminant).
* CIEDE2000 (CIE 142-2001; Sharma, Wu, Dalal, Color Res. Appl. 30 (2005) 21-30) is written out here in
  numpy so a fit can report it (and a cost can use it) without importing colour-science (about 1 s); the
  tests check it against Sharma's 34 published pairs and against ``colour.delta_E(..., method="CIE 2000")``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

ILLUMINATION_DEG = 45.0
"""The multi-angle illumination angle (ASTM E2194 / E2539, DIN 6175-2)."""
TRADE_ASPECULAR_DEG = (-15.0, 15.0, 25.0, 45.0, 75.0, 110.0)
"""The aspecular angles of effect-colour practice, from the specular direction toward the light."""
ASPECULAR_DEG = tuple(g for g in TRADE_ASPECULAR_DEG if abs(ILLUMINATION_DEG - g) <= 60.0)
"""Those within the paper's ±60° in-plane range: -15°, 15°, 25°, 45°, 75°."""
MATCH_DE00 = 1.0
"""ΔE00 at or below which the print and coatings trade calls two colours a match."""

SRGB_TO_XYZ = np.array([[0.4124, 0.3576, 0.1805],
                        [0.2126, 0.7152, 0.0722],
                        [0.0193, 0.1192, 0.9505]])
"""Linear sRGB -> CIE XYZ (IEC 61966-2-1:1999, D65 white), as the standard prints it."""

RGB_COLOUR_SPACE = "CIELAB of R = pi f from linear sRGB (IEC 61966-2-1; D65, CIE 1931 2°)"
SPECTRAL_COLOUR_SPACE = "CIELAB of R = pi f from the spectra (D65, CIE 1964 10° observer)"
GEOMETRY_STANDARD = ("multi-angle colour as in ASTM E2194 / E2539 and DIN 6175-2: illumination 45°, aspecular "
                     "-15°, 15°, 25°, 45°, 75° (110° lies outside the ±60° in-plane range)")


def multi_angle_geometries(illumination_deg: float = ILLUMINATION_DEG,
                           aspecular_deg: tuple[float, ...] = ASPECULAR_DEG) -> tuple[np.ndarray, np.ndarray]:
    """(theta_i, theta_r) in degrees of the multi-angle geometries: theta_r = theta_i - gamma."""
    gamma = np.asarray(aspecular_deg, dtype=np.float64)
    return np.full(len(gamma), float(illumination_deg)), float(illumination_deg) - gamma


def find_geometries(theta_i_deg: np.ndarray, theta_r_deg: np.ndarray,
                    aspecular_deg: tuple[float, ...] = ASPECULAR_DEG) -> np.ndarray | None:
    """The row of each multi-angle geometry among in-plane samples (to 1e-6°), or None if one is missing."""
    want_i, want_r = multi_angle_geometries(aspecular_deg=aspecular_deg)
    have = {(round(float(a), 6), round(float(b), 6)): k for k, (a, b) in enumerate(zip(theta_i_deg, theta_r_deg))}
    rows = [have.get((round(float(a), 6), round(float(b), 6))) for a, b in zip(want_i, want_r)]
    return None if any(r is None for r in rows) else np.array(rows)


def xyz_to_lab(xyz: np.ndarray, white: np.ndarray) -> np.ndarray:
    """CIELAB [..., 3] of XYZ [..., 3] relative to the reference white XYZ (CIE 15:2004, Eqs. 8.1-8.6)."""
    t = np.asarray(xyz, dtype=np.float64) / np.asarray(white, dtype=np.float64)
    eps = (6.0 / 29.0) ** 3
    f = np.where(t > eps, np.cbrt(np.maximum(t, eps)), t / (3.0 * (6.0 / 29.0) ** 2) + 4.0 / 29.0)
    return np.stack([116.0 * f[..., 1] - 16.0, 500.0 * (f[..., 0] - f[..., 1]), 200.0 * (f[..., 1] - f[..., 2])],
                    axis=-1)


def rgb_lab(f_rgb: np.ndarray) -> np.ndarray:
    """CIELAB [..., 3] of linear-sRGB BRDF values [..., 3] (1/sr): R = pi f, white = sRGB (1, 1, 1) in D65."""
    xyz = (np.pi * np.asarray(f_rgb, dtype=np.float64)) @ SRGB_TO_XYZ.T
    return xyz_to_lab(xyz, SRGB_TO_XYZ.sum(axis=1))


def lab_to_xyz(lab: np.ndarray, white: np.ndarray) -> np.ndarray:
    """The inverse of :func:`xyz_to_lab`."""
    lab = np.asarray(lab, dtype=np.float64)
    fy = (lab[..., 0] + 16.0) / 116.0
    f = np.stack([fy + lab[..., 1] / 500.0, fy, fy - lab[..., 2] / 200.0], axis=-1)
    t = np.where(f > 6.0 / 29.0, f ** 3, 3.0 * (6.0 / 29.0) ** 2 * (f - 4.0 / 29.0))
    return t * np.asarray(white, dtype=np.float64)


def display_srgb(lab: np.ndarray, separate_axis: int | None = None) -> np.ndarray:
    """sRGB-encoded display colours [..., 3] in [0, 1] of CIELAB swatches [..., 3] (D65): linear sRGB divided
    by the largest component when it exceeds 1 (a reflectance factor near the specular direction is far above
    a white diffuser's), one scale for the whole set, or one per index of ``separate_axis`` (e.g. one per
    geometry, so that each column's swatches stay comparable), then encoded."""
    rgb = np.clip(lab_to_xyz(lab, SRGB_TO_XYZ.sum(axis=1)) @ np.linalg.inv(SRGB_TO_XYZ).T, 0.0, None)
    axes = tuple(a for a in range(rgb.ndim) if separate_axis is None or a != separate_axis % rgb.ndim)
    rgb = rgb / np.maximum(rgb.max(axis=axes, keepdims=True), 1.0)
    return np.where(rgb <= 0.0031308, 12.92 * rgb, 1.055 * np.power(rgb, 1.0 / 2.4) - 0.055)


def spectral_lab_weights(wavelengths_nm) -> np.ndarray:
    """[C, 3] W with XYZ = R @ W for reflectance-factor spectra R on ``wavelengths_nm`` under D65 with the
    CIE 1964 10° observer, normalised so a perfect diffuser (R = 1) has Y = 1 (the Eq. 2 sum with that
    observer; colour-science's tables, imported here)."""
    import colour

    wl = np.asarray(wavelengths_nm, dtype=np.float64)
    cmfs = colour.MSDS_CMFS["CIE 1964 10 Degree Standard Observer"]
    E = np.asarray(colour.SDS_ILLUMINANTS["D65"][wl], dtype=np.float64)
    w = E[:, None] * np.asarray(cmfs[wl], dtype=np.float64)
    return w / w[:, 1].sum()


def spectral_lab(f_spectral: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """CIELAB [..., 3] of spectral BRDF values [..., C] (1/sr) with :func:`spectral_lab_weights` ``weights``."""
    return xyz_to_lab((np.pi * np.asarray(f_spectral, dtype=np.float64)) @ weights, weights.sum(axis=0))


def ciede2000(lab1: np.ndarray, lab2: np.ndarray) -> np.ndarray:
    """CIEDE2000 colour difference [...] between CIELAB arrays [..., 3] (k_L = k_C = k_H = 1), following
    Sharma, Wu, Dalal (2005) Eqs. 1-14, including the hue-angle conventions at zero chroma."""
    L1, a1, b1 = np.moveaxis(np.asarray(lab1, dtype=np.float64), -1, 0)
    L2, a2, b2 = np.moveaxis(np.asarray(lab2, dtype=np.float64), -1, 0)
    c_bar7 = ((np.hypot(a1, b1) + np.hypot(a2, b2)) / 2.0) ** 7
    G = 0.5 * (1.0 - np.sqrt(c_bar7 / (c_bar7 + 25.0 ** 7)))
    a1p, a2p = (1.0 + G) * a1, (1.0 + G) * a2
    C1p, C2p = np.hypot(a1p, b1), np.hypot(a2p, b2)
    h1p = np.where((a1p == 0) & (b1 == 0), 0.0, np.degrees(np.arctan2(b1, a1p)) % 360.0)
    h2p = np.where((a2p == 0) & (b2 == 0), 0.0, np.degrees(np.arctan2(b2, a2p)) % 360.0)
    chroma_zero = C1p * C2p == 0
    dh = h2p - h1p
    dh = np.where(dh > 180.0, dh - 360.0, np.where(dh < -180.0, dh + 360.0, dh))
    dh = np.where(chroma_zero, 0.0, dh)
    dL, dC = L2 - L1, C2p - C1p
    dH = 2.0 * np.sqrt(C1p * C2p) * np.sin(np.radians(dh / 2.0))
    L_bar, C_bar = (L1 + L2) / 2.0, (C1p + C2p) / 2.0
    h_sum = h1p + h2p
    h_bar = np.where(np.abs(h1p - h2p) <= 180.0, h_sum / 2.0,
                     np.where(h_sum < 360.0, (h_sum + 360.0) / 2.0, (h_sum - 360.0) / 2.0))
    h_bar = np.where(chroma_zero, h_sum, h_bar)
    T = (1.0 - 0.17 * np.cos(np.radians(h_bar - 30.0)) + 0.24 * np.cos(np.radians(2.0 * h_bar))
         + 0.32 * np.cos(np.radians(3.0 * h_bar + 6.0)) - 0.20 * np.cos(np.radians(4.0 * h_bar - 63.0)))
    d_theta = 30.0 * np.exp(-(((h_bar - 275.0) / 25.0) ** 2))
    C_bar7 = C_bar ** 7
    R_C = 2.0 * np.sqrt(C_bar7 / (C_bar7 + 25.0 ** 7))
    S_L = 1.0 + 0.015 * (L_bar - 50.0) ** 2 / np.sqrt(20.0 + (L_bar - 50.0) ** 2)
    S_C = 1.0 + 0.045 * C_bar
    S_H = 1.0 + 0.015 * C_bar * T
    R_T = -np.sin(np.radians(2.0 * d_theta)) * R_C
    tl, tc, th = dL / S_L, dC / S_C, dH / S_H
    return np.sqrt(np.maximum(tl * tl + tc * tc + th * th + R_T * tc * th, 0.0))


def lab_function(channels: tuple[str, ...], wavelengths_nm=None) -> Callable[[np.ndarray], np.ndarray]:
    """f [..., C] -> CIELAB [..., 3] for data of these channels: :func:`rgb_lab` for RGB, :func:`spectral_lab`
    (D65, 10°) when ``wavelengths_nm`` is given."""
    if wavelengths_nm is None:
        if len(channels) != 3:
            raise ValueError(f"colour of {len(channels)} channels without wavelengths: only RGB is known")
        return rgb_lab
    weights = spectral_lab_weights(wavelengths_nm)
    return lambda f: spectral_lab(f, weights)


def colour_space(wavelengths_nm=None) -> str:
    """The words for the colour space :func:`lab_function` uses."""
    return RGB_COLOUR_SPACE if wavelengths_nm is None else SPECTRAL_COLOUR_SPACE


def multi_angle_comparison(reference: np.ndarray, test: np.ndarray, to_lab: Callable[[np.ndarray], np.ndarray],
                           aspecular_deg: tuple[float, ...] = ASPECULAR_DEG) -> dict:
    """The multi-angle colour of two BRDF value sets [G, C] at the geometries of ``aspecular_deg``:
    per geometry the CIELAB of each and their ΔE00, and the mean and maximum ΔE00 (JSON-ready)."""
    lab_ref, lab_test = to_lab(reference), to_lab(test)
    de = ciede2000(lab_ref, lab_test)
    theta_i, theta_r = multi_angle_geometries(aspecular_deg=aspecular_deg)
    return {
        "geometries": [{"aspecular_deg": float(g), "theta_i_deg": float(a), "theta_r_deg": float(b),
                        "lab_reference": [round(float(x), 4) for x in lr],
                        "lab_fit": [round(float(x), 4) for x in lt], "delta_e00": float(d)}
                       for g, a, b, lr, lt, d in zip(aspecular_deg, theta_i, theta_r, lab_ref, lab_test, de)],
        "delta_e00_mean": float(de.mean()), "delta_e00_max": float(de.max()),
    }
