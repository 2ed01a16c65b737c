"""Simulated stand-ins for the paper's four packaging prints (gold, gonio, cn, mag) and three
goniochromatic effect finishes beyond the paper (thinfilm, colourtravel, pearl).

The paper's GCMS measurements of its packaging prints (Section 2.2) were not published, so brdfx
simulates physically plausible substitutes and labels them as simulated everywhere (provenance
``source: "simulated"``, ``simulated: true``, the sample description says so). Every material is a
noiseless, reciprocal, spectral BRDF in 1/sr (:func:`simulate_brdf`, any directions, 0 below the horizon)
sampled by a virtual GCMS-like instrument (:func:`simulate`).

Physics, per material (microfacet lobes are GGX / Trowbridge-Reitz with the height-correlated Smith
masking-shadowing term, Walter et al. 2007, "Microfacet models for refraction through rough surfaces"):

* ``gold`` -- a thin metallic cardboard: the unpolarised Fresnel reflectance of a conductor with the
  complex index n + ik of gold tabulated by P. B. Johnson and R. W. Christy, "Optical constants of the
  noble metals", Phys. Rev. B 6, 4370-4379 (1972) (the rows between 0.368 and 0.821 um are typed in
  below; n and k are interpolated linearly in wavelength), on a rough lobe (alpha 0.13, in-plane peak
  FWHM about 17°: packaging prints have lower, wider peaks than MERL metals) plus a wide haze lobe
  (alpha 0.4, 15 % of the metal's reflection) and a small gold-tinted diffuse term (3 % of the normal
  reflectance).
* ``gonio`` -- an effect colour: a colourless clear coat (eta 1.5, alpha 0.05) over a binder (1.5)
  holding interference flakes above a dark absorbing base (albedo 0.03; it swallows the light the flakes
  transmit, which keeps the interference colour saturated). Each flake is a 200 nm SiO2 platelet (1.46)
  coated on both faces with 80 nm of TiO2 (Cauchy dispersion n = 2.30 + 0.045/lambda^2, lambda in um,
  about 2.45 at 550 nm), a Colorstream-like pigment. Light refracts into the binder (Snell), reflects off
  flakes oriented around the surface normal (GGX spread alpha 0.3 of the flake normals; a flake reflects
  l' into v' when its normal is their half vector h') with the stack's thin-film reflectance
  (:func:`multilayer_reflectance`) at the internal angle between l' and h', and leaves through the coat:
  f = F_coat D G / (4 n.l n.v) + T(theta_l) T(theta_v) / eta^2 * (0.7 R_stack D' G' / (4 n.l' n.v') + 0.03/pi)
  (a smooth coat maps the internal BRDF to the outside one with the two Fresnel transmittances and
  1/eta^2). The interference shifts with that internal angle: green near the mirror at small angles,
  red-purple at wide ones (the paper's goniochromatism, Fig. 1).
* ``cn``, ``mag`` -- diffuse prints under a glossy varnish: the varnish's dielectric Fresnel (eta 1.5)
  on a smooth-ish lobe (alpha 0.12), plus a Lambertian ink body seen through the varnish twice,
  f_body = T(theta_l) T(theta_v) rho / (pi eta^2 (1 - rho r_i)), T = 1 - F, r_i the varnish's internal
  diffuse reflectance (inter-reflections between body and varnish). The body albedo rho(lambda) is chosen
  so that the varnished print's 45°/0° radiance factor (gloss included) equals the ColorChecker patch
  "cyan" / "magenta" of colour-science's ``SDS_COLOURCHECKERS["ColorChecker N Ohta"]``.

* ``thinfilm`` -- thin-film interference over a base: a dielectric film (index 2.0, 400 nm; both are
  parameters of :func:`_thinfilm`) on a glossy dark substrate (1.5, GGX alpha 0.08). The microfacets
  reflect with the film's Airy reflectance (Fresnel r at both interfaces, phase 4 pi n t cos theta_t /
  lambda; Born & Wolf, "Principles of Optics", 7th ed., sec. 7.6.1) at v.h, and a dark diffuse base
  (albedo 0.02) is seen through the film twice: f = R(v.h) D G / (4 n.l n.v) + (1 - R(n.l))(1 - R(n.v))
  0.02/pi. The mirror colour runs magenta (15°) -> red -> yellow (60°).
* ``colourtravel`` -- a multilayer interference-pigment ink (colour travel): flakes of TiO2 (60 nm) /
  SiO2 (475 nm) / TiO2 (60 nm), well aligned (GGX alpha 0.12 of the flake normals, 80 % coverage) over a
  black base (albedo 0.01) under the clear coat, as for ``gonio``. The thick spacer's higher-order
  fringes travel green (15°) -> cyan -> blue -> purple (60°). Pigment design after G. Pfaff, "Special
  Effect Pigments", 2nd ed. (Vincentz, 2008) and F. J. Maile, G. Pfaff, P. Reynders, "Effect pigments
  -- past, present and future", Prog. Org. Coat. 54, 150-163 (2005).
* ``pearl`` -- a pearlescent ink: mica platelets (1.58, thick and incoherent) coated with 260 nm of TiO2,
  broadly oriented (GGX alpha 0.35, 50 % coverage), on a white paper (albedo 0.8) seen through the
  flake layer twice, so the diffuse body shows the complementary (transmitted) colour of the lustre,
  f_body = (1 - c R(n.l'))(1 - c R(n.v')) 0.8/pi inside the coat (Pfaff 2008, ch. 2; Maile et al.
  2005). The lustre goes cyan (15°) -> blue (60°) over a warm off-white body.

The virtual instrument (Appendix B): the GCMS reports radiance factors beta (relative to a perfect
reflecting diffuser, so beta = pi f). It measures the sample (beta_material = pi f plus noise) and a
Munsell N9 sheet, a Lambertian of reflectance 0.79 read at 45°/0° (beta_N9 = 0.79 plus noise), and
Eq. 13, f = 0.79/pi * beta_material / beta_N9, turns the readings into the BRDF in 1/sr. Without noise
the chain returns the physical BRDF exactly. The noise model (:data:`NOISE_MODEL`) is Gaussian in beta,
sigma = sqrt((s_rel beta)^2 + s_floor^2), with s_rel = (0.002 + 0.006 g) s(lambda),
g = 1/cos theta_i + 1/cos theta_r - 2 (0 at normal, 2 at 60°/60°: grows toward grazing),
s_floor = 0.0005 s(lambda), and s(lambda) = sqrt(P(560 nm)/P(lambda)) for the tungsten-halogen lamp
(Planck, 2856 K: less light in the blue, more noise); negative results are clipped to 0. It is seeded
deterministically from SHA-256 of the material and plan names, so every call returns the same data;
another plan is another (equally deterministic) measurement run.
"""

from __future__ import annotations

import hashlib
from functools import lru_cache

import numpy as np

from brdfx.model.abc import fresnel
from brdfx.errors import InputError
from brdfx.materials.info import MaterialInfo
from brdfx.model.geometry import half_vector_terms, inplane_directions
from brdfx.measurement.core import DEFAULT_WAVELENGTHS_NM, Measurement
from brdfx import __version__
from brdfx.measurement.plan_file import get_plan

MATERIALS = ("gold", "gonio", "cn", "mag", "thinfilm", "colourtravel", "pearl")
GONIOCHROMATIC = ("gonio", "thinfilm", "colourtravel", "pearl")
"""The simulated materials whose spectrum changes with angle (interference colours)."""
WAVELENGTH_RANGE_NM = (380.0, 780.0)
N9_REFLECTANCE = 0.79
N9_GEOMETRY_DEG = (45.0, 0.0)  # (theta_i, theta_r) at which the virtual instrument reads the white
INSTRUMENT_NAME = "simulated GCMS-3B-like goniospectrophotometer"
JOHNSON_CHRISTY_1972 = ("P. B. Johnson and R. W. Christy, Optical constants of the noble metals, "
                        "Phys. Rev. B 6, 4370-4379 (1972)")

# Johnson & Christy (1972), gold, room temperature: wavelength (um), n, k.
_AU_NK = np.array([
    [0.3679, 1.48, 1.895], [0.3815, 1.46, 1.933], [0.3974, 1.47, 1.952], [0.4133, 1.46, 1.958],
    [0.4305, 1.45, 1.948], [0.4509, 1.38, 1.914], [0.4714, 1.31, 1.849], [0.4959, 1.04, 1.833],
    [0.5209, 0.62, 2.081], [0.5486, 0.43, 2.455], [0.5821, 0.29, 2.863], [0.6168, 0.21, 3.272],
    [0.6595, 0.14, 3.697], [0.7045, 0.13, 4.103], [0.7560, 0.14, 4.542], [0.8211, 0.16, 5.083],
])

# Material parameters (see the module docstring).
GOLD_ALPHA, GOLD_HAZE_ALPHA, GOLD_HAZE_WEIGHT, GOLD_DIFFUSE = 0.13, 0.4, 0.15, 0.03
COAT_ETA = 1.5
GONIO_COAT_ALPHA, GONIO_FLAKE_ALPHA, GONIO_FLAKE_COVERAGE, GONIO_BASE_ALBEDO = 0.05, 0.3, 0.7, 0.03
GONIO_TIO2_NM, GONIO_SIO2_NM, GONIO_SIO2_INDEX = 80.0, 200.0, 1.46
PRINT_VARNISH_ALPHA = 0.12
THINFILM_INDEX, THINFILM_NM, THINFILM_SUBSTRATE_INDEX, THINFILM_ALPHA, THINFILM_BASE_ALBEDO = 2.0, 400.0, 1.5, 0.08, 0.02
TRAVEL_STACK = ((None, 60.0), (1.46, 475.0), (None, 60.0))  # (index or None for TiO2, thickness nm), top first
TRAVEL_FLAKE_ALPHA, TRAVEL_COVERAGE, TRAVEL_BASE_ALBEDO = 0.12, 0.8, 0.01
PEARL_TIO2_NM, PEARL_MICA_INDEX, PEARL_FLAKE_ALPHA, PEARL_COVERAGE, PEARL_PAPER_ALBEDO = 260.0, 1.58, 0.35, 0.5, 0.8
PRINT_PATCHES = {"cn": "cyan", "mag": "magenta"}

NOISE_MODEL = (
    "Gaussian in the radiance factor beta = pi f: sigma = sqrt((s_rel beta)^2 + s_floor^2), "
    "s_rel = (0.002 + 0.006 (1/cos theta_i + 1/cos theta_r - 2)) s(lambda), s_floor = 0.0005 s(lambda), "
    "s(lambda) = sqrt(P(560 nm)/P(lambda)) for a 2856 K Planck lamp; the Munsell N9 reading gets the same "
    "model at 45/0; Eq. 13 applied; clipped at 0; numpy default_rng seeded with SHA-256(material/plan)")
_NOISE_REL0, _NOISE_REL1, _NOISE_FLOOR = 0.002, 0.006, 0.0005

_DESCRIPTIONS = {
    "gold": "SIMULATED gold metallic cardboard: Au conductor Fresnel (Johnson & Christy 1972), rough GGX lobe + haze",
    "gonio": "SIMULATED goniochromatic effect print: TiO2/SiO2/TiO2 interference flakes under a clear coat, dark base",
    "cn": "SIMULATED cyan print: ColorChecker 'cyan' (Ohta) Lambertian body under a glossy varnish (eta 1.5)",
    "mag": "SIMULATED magenta print: ColorChecker 'magenta' (Ohta) Lambertian body under a glossy varnish (eta 1.5)",
    "thinfilm": "SIMULATED thin-film interference: a 400 nm film (n 2.0) on a glossy dark base (n 1.5), Airy reflectance",
    "colourtravel": "SIMULATED colour-travel ink: TiO2/SiO2/TiO2 multilayer flakes, aligned, on black; green to purple",
    "pearl": "SIMULATED pearlescent ink: TiO2-coated mica flakes on white paper; soft interference lustre",
}
_SOURCES = {
    "gold": f"brdfx physical simulation (not the paper's data); gold n, k from {JOHNSON_CHRISTY_1972}; "
            "GGX + Smith (Walter et al. 2007)",
    "gonio": "brdfx physical simulation (not the paper's data); thin-film stack reflectance (Macleod) on "
             "GGX-oriented flakes, Snell refraction through a clear coat",
    "cn": "brdfx physical simulation (not the paper's data); body spectrum colour-science "
          "SDS_COLOURCHECKERS['ColorChecker N Ohta']['cyan']",
    "mag": "brdfx physical simulation (not the paper's data); body spectrum colour-science "
           "SDS_COLOURCHECKERS['ColorChecker N Ohta']['magenta']",
    "thinfilm": "brdfx physical simulation; Airy thin-film reflectance (Born & Wolf, Principles of Optics, 7th ed., "
                "sec. 7.6.1; Macleod, Thin-Film Optical Filters, ch. 2) on GGX microfacets (Walter et al. 2007)",
    "colourtravel": "brdfx physical simulation; multilayer interference pigment (Pfaff, Special Effect Pigments, "
                    "2nd ed. 2008; Maile, Pfaff, Reynders, Prog. Org. Coat. 54, 150-163 (2005)), characteristic "
                    "matrices (Macleod), GGX-oriented flakes",
    "pearl": "brdfx physical simulation; TiO2-on-mica pearlescent pigment (Pfaff 2008; Maile et al. 2005), "
             "single-layer Airy reflectance on broadly oriented flakes over a white substrate",
}


# -- optics ----------------------------------------------------------------------------------------
def gold_refractive_index(wavelengths_nm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n, k) of gold at the wavelengths (nm), linear interpolation of Johnson & Christy (1972)."""
    w_um = np.asarray(wavelengths_nm, dtype=np.float64) / 1000.0
    return np.interp(w_um, _AU_NK[:, 0], _AU_NK[:, 1]), np.interp(w_um, _AU_NK[:, 0], _AU_NK[:, 2])


def conductor_fresnel(cos_theta: np.ndarray, n: np.ndarray, k: np.ndarray) -> np.ndarray:
    """Unpolarised Fresnel reflectance from air onto a medium of complex index n + ik (broadcasting).

    With cos_t = sqrt(1 - sin^2(theta) / (n + ik)^2), r_s = (cos - N cos_t)/(cos + N cos_t),
    r_p = (N cos - cos_t)/(N cos + cos_t), R = (|r_s|^2 + |r_p|^2) / 2. At normal incidence this is
    ((n - 1)^2 + k^2) / ((n + 1)^2 + k^2); with k = 0 it is the dielectric Fresnel of Eq. 8.
    """
    c = np.clip(np.asarray(cos_theta, dtype=np.float64), 0.0, 1.0).astype(np.complex128)
    N = np.asarray(n, dtype=np.float64) + 1j * np.asarray(k, dtype=np.float64)
    cos_t = np.sqrt(1.0 - (1.0 - c * c) / (N * N))
    rs = (c - N * cos_t) / (c + N * cos_t)
    rp = (N * c - cos_t) / (N * c + cos_t)
    return 0.5 * (np.abs(rs) ** 2 + np.abs(rp) ** 2)


def multilayer_reflectance(cos_theta0: np.ndarray, wavelengths_nm: np.ndarray, n0: float,
                           layers: list[tuple[np.ndarray | float, float]], n_substrate: float) -> np.ndarray:
    """Unpolarised reflectance of a stack of non-absorbing thin films (characteristic-matrix method).

    Light arrives from a medium of index ``n0`` at cos(theta0) = ``cos_theta0`` [..., 1] (broadcasting
    against ``wavelengths_nm`` [C]); ``layers`` lists (index, thickness in nm) from the top (an index may
    vary with wavelength); then the substrate ``n_substrate``. Each layer j contributes the matrix
    [[cos d_j, i sin d_j / y_j], [i y_j sin d_j, cos d_j]], d_j = 2 pi n_j t_j cos(theta_j) / lambda, with
    the tilted admittances y = n cos(theta) (s) and n / cos(theta) (p) and Snell angles
    n_j sin(theta_j) = n0 sin(theta0); [B, C] = prod(M_j) [1, y_sub], r = (y0 B - C)/(y0 B + C),
    R = (|r_s|^2 + |r_p|^2) / 2 (Macleod, "Thin-Film Optical Filters", ch. 2). One layer gives the Airy
    formula; no layers gives the Fresnel reflectance of the n0 | n_substrate interface.
    """
    c0 = np.clip(np.asarray(cos_theta0, dtype=np.float64), 0.0, 1.0).astype(np.complex128)
    w = np.asarray(wavelengths_nm, dtype=np.float64)
    n0_sin0_sq = (1.0 - c0 * c0) * n0 * n0
    R = 0.0
    for pol in ("s", "p"):
        def admittance(n):
            cos_t = np.sqrt(1.0 - n0_sin0_sq / (np.asarray(n, dtype=np.float64) ** 2))
            return (n * cos_t if pol == "s" else n / cos_t), cos_t

        y0, _ = admittance(n0)
        y_sub, _ = admittance(n_substrate)
        m11, m12, m21, m22 = 1.0 + 0j, 0j, 0j, 1.0 + 0j
        for n, thickness in layers:
            y, cos_t = admittance(n)
            d = 2.0 * np.pi * np.asarray(n, dtype=np.float64) * thickness * cos_t / w
            a11, a12, a21 = np.cos(d), 1j * np.sin(d) / y, 1j * y * np.sin(d)
            m11, m12 = m11 * a11 + m12 * a21, m11 * a12 + m12 * a11  # a22 = a11
            m21, m22 = m21 * a11 + m22 * a21, m21 * a12 + m22 * a11
        B, C = m11 + m12 * y_sub, m21 + m22 * y_sub
        R = R + 0.5 * np.abs((y0 * B - C) / (y0 * B + C)) ** 2
    return R


def tio2_index(wavelengths_nm: np.ndarray) -> np.ndarray:
    """Cauchy dispersion used for the flakes' TiO2 layer: n = 2.30 + 0.045 / lambda^2 (lambda in um)."""
    w_um = np.asarray(wavelengths_nm, dtype=np.float64) / 1000.0
    return 2.30 + 0.045 / w_um ** 2


def ggx_lobe(l: np.ndarray, v: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """(D G2 / (4 n.l n.v), v.h) for the GGX distribution and height-correlated Smith G2 (Walter 2007).

    D = alpha^2 / (pi (alpha^2 (n.h)^2 + 1 - (n.h)^2)^2), Lambda(c) = (sqrt(1 + alpha^2 tan^2) - 1)/2,
    G2 = 1 / (1 + Lambda(n.l) + Lambda(n.v)). Symmetric in l and v. Directions must be above the horizon
    (the caller masks the rest).
    """
    nl = np.maximum(l[..., 2], 1e-12)
    nv = np.maximum(v[..., 2], 1e-12)
    nh, one_minus_nh, vh = half_vector_terms(l, v)
    a2 = alpha * alpha
    D = a2 / (np.pi * (a2 * nh * nh + one_minus_nh * (1.0 + nh)) ** 2)

    def lam(c):
        return 0.5 * (np.sqrt(1.0 + a2 * (1.0 - c * c) / (c * c)) - 1.0)

    G2 = 1.0 / (1.0 + lam(nl) + lam(nv))
    return D * G2 / (4.0 * nl * nv), vh


def _refract_in(w: np.ndarray, eta: float) -> np.ndarray:
    """Direction inside a flat layer of index eta (pointing away from the surface) for an outside direction w."""
    t = w[..., :2] / eta
    return np.concatenate([t, np.sqrt(np.maximum(1.0 - np.sum(t * t, axis=-1, keepdims=True), 0.0))], axis=-1)


@lru_cache(maxsize=1)
def _internal_diffuse_reflectance(eta: float) -> float:
    """r_i: hemispherical (cosine-weighted) reflectance of the coat seen from inside, 1 - (1 - r_e)/eta^2."""
    mu = (np.arange(4000) + 0.5) / 4000  # midpoint rule in mu = cos theta
    r_e = 2.0 * np.mean(fresnel(mu, eta) * mu)
    return 1.0 - (1.0 - r_e) / eta ** 2


def _coat_transmission(cos_theta: np.ndarray) -> np.ndarray:
    return 1.0 - fresnel(cos_theta, COAT_ETA)


# -- materials -------------------------------------------------------------------------------------
def _gold(l: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
    n, k = gold_refractive_index(w)
    sharp, vh = ggx_lobe(l, v, GOLD_ALPHA)
    haze, _ = ggx_lobe(l, v, GOLD_HAZE_ALPHA)
    lobe = (1.0 - GOLD_HAZE_WEIGHT) * sharp + GOLD_HAZE_WEIGHT * haze
    F = conductor_fresnel(vh[:, None], n, k)
    diffuse = GOLD_DIFFUSE * conductor_fresnel(np.ones(1), n, k) / np.pi
    return F * lobe[:, None] + diffuse


def _flake_ink(l: np.ndarray, v: np.ndarray, w: np.ndarray, stack: list, substrate_index: float,
               flake_alpha: float, coverage: float, base) -> np.ndarray:
    """Interference flakes in a binder under a clear coat (``gonio``, ``colourtravel``, ``pearl``).

    f = F_coat D G / (4 n.l n.v) + T(theta_l) T(theta_v) / eta^2 * (coverage R_stack D' G' / (4 n.l' n.v')
    + base(l', v')): l', v' refracted into the binder, the flake normals GGX-distributed (``flake_alpha``),
    R_stack the stack's reflectance (:func:`multilayer_reflectance`, from the binder into ``stack`` over
    ``substrate_index``) at the internal angle between l' and the flake normal h', ``base`` [N, C] the
    diffuse light from under the flakes.
    """
    coat, vh = ggx_lobe(l, v, GONIO_COAT_ALPHA)
    specular = (fresnel(vh, COAT_ETA) * coat)[:, None]
    li, vi = _refract_in(l, COAT_ETA), _refract_in(v, COAT_ETA)
    flakes, cos_flake = ggx_lobe(li, vi, flake_alpha)
    film = multilayer_reflectance(cos_flake[:, None], w, COAT_ETA, stack, substrate_index)
    inside = coverage * film * flakes[:, None] + base(li, vi, w)
    through = _coat_transmission(l[:, 2]) * _coat_transmission(v[:, 2]) / COAT_ETA ** 2
    return specular + through[:, None] * inside


def _gonio(l: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
    tio2 = tio2_index(w)
    stack = [(tio2, GONIO_TIO2_NM), (GONIO_SIO2_INDEX, GONIO_SIO2_NM), (tio2, GONIO_TIO2_NM)]
    return _flake_ink(l, v, w, stack, COAT_ETA, GONIO_FLAKE_ALPHA, GONIO_FLAKE_COVERAGE,
                      lambda li, vi, w: GONIO_BASE_ALBEDO / np.pi)


def _thinfilm(l: np.ndarray, v: np.ndarray, w: np.ndarray, film_index: float = THINFILM_INDEX,
              thickness_nm: float = THINFILM_NM, substrate_index: float = THINFILM_SUBSTRATE_INDEX,
              alpha: float = THINFILM_ALPHA, base_albedo: float = THINFILM_BASE_ALBEDO) -> np.ndarray:
    """A dielectric film (index ``film_index``, ``thickness_nm``) on a glossy dark base (``substrate_index``).

    f = R_film(v.h) D G / (4 n.l n.v) + (1 - R_film(n.l)) (1 - R_film(n.v)) base_albedo / pi, R_film the
    Airy reflectance of the film (Fresnel at both interfaces, one layer of :func:`multilayer_reflectance`)
    on GGX microfacets of roughness ``alpha``; the base's diffuse light crosses the film twice.
    """
    layer = [(film_index, thickness_nm)]
    lobe, vh = ggx_lobe(l, v, alpha)
    film = multilayer_reflectance(vh[:, None], w, 1.0, layer, substrate_index)
    t_l = 1.0 - multilayer_reflectance(l[:, 2:3], w, 1.0, layer, substrate_index)
    t_v = 1.0 - multilayer_reflectance(v[:, 2:3], w, 1.0, layer, substrate_index)
    return film * lobe[:, None] + t_l * t_v * base_albedo / np.pi


def _colourtravel(l: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
    tio2 = tio2_index(w)
    stack = [(tio2 if n is None else n, t) for n, t in TRAVEL_STACK]
    return _flake_ink(l, v, w, stack, COAT_ETA, TRAVEL_FLAKE_ALPHA, TRAVEL_COVERAGE,
                      lambda li, vi, w: TRAVEL_BASE_ALBEDO / np.pi)


def _pearl(l: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
    stack = [(tio2_index(w), PEARL_TIO2_NM)]

    def paper(li, vi, w):
        # white paper seen through the flake layer twice: it shows the complementary (transmitted) colour
        r_l = multilayer_reflectance(li[:, 2:3], w, COAT_ETA, stack, PEARL_MICA_INDEX)
        r_v = multilayer_reflectance(vi[:, 2:3], w, COAT_ETA, stack, PEARL_MICA_INDEX)
        return (1.0 - PEARL_COVERAGE * r_l) * (1.0 - PEARL_COVERAGE * r_v) * PEARL_PAPER_ALBEDO / np.pi

    return _flake_ink(l, v, w, stack, PEARL_MICA_INDEX, PEARL_FLAKE_ALPHA, PEARL_COVERAGE, paper)


@lru_cache(maxsize=16)
def _print_body_albedo(name: str, wavelengths: tuple[float, ...]) -> np.ndarray:
    """Ink albedo rho(lambda) such that the varnished print's 45°/0° radiance factor (varnish gloss included)
    equals the ColorChecker patch."""
    import colour

    patch = colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"][PRINT_PATCHES[name]]
    l, v = inplane_directions(*N9_GEOMETRY_DEG)
    varnish, vh = ggx_lobe(l[None], v[None], PRINT_VARNISH_ALPHA)
    R = np.asarray(patch[np.asarray(wavelengths)], dtype=np.float64) - np.pi * fresnel(vh, COAT_ETA) * varnish
    t = _coat_transmission(l[2]) * _coat_transmission(v[2])
    e2, r_i = COAT_ETA ** 2, _internal_diffuse_reflectance(COAT_ETA)
    rho = R * e2 / (t + R * e2 * r_i)  # inverts R = t rho / (eta^2 (1 - rho r_i))
    return np.clip(rho, 0.0, 0.999)


def _print(name: str, l: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
    varnish, vh = ggx_lobe(l, v, PRINT_VARNISH_ALPHA)
    rho = _print_body_albedo(name, tuple(float(x) for x in w))
    body = rho / (np.pi * COAT_ETA ** 2 * (1.0 - rho * _internal_diffuse_reflectance(COAT_ETA)))
    through = _coat_transmission(l[:, 2]) * _coat_transmission(v[:, 2])
    return (fresnel(vh, COAT_ETA) * varnish)[:, None] + through[:, None] * body


_MODELS = {
    "gold": _gold,
    "gonio": _gonio,
    "cn": lambda l, v, w: _print("cn", l, v, w),
    "mag": lambda l, v, w: _print("mag", l, v, w),
    "thinfilm": _thinfilm,
    "colourtravel": _colourtravel,
    "pearl": _pearl,
}


def _check_name(name: str) -> None:
    if name not in _MODELS:
        raise InputError(f"unknown simulated material {name!r} (known: {', '.join(MATERIALS)})")


def simulate_brdf(name: str, l: np.ndarray, v: np.ndarray,
                  wavelengths_nm: np.ndarray = DEFAULT_WAVELENGTHS_NM) -> np.ndarray:
    """The noiseless physical BRDF f [N, C] in 1/sr of a simulated material.

    ``l`` (toward the light) and ``v`` (toward the detector) are unit directions [N, 3] in the shading
    frame (n = +z); ``wavelengths_nm`` [C] lie within 380-780 nm. f = 0 where l or v is at or below the
    horizon. Reciprocal: f(l, v) = f(v, l).
    """
    _check_name(name)
    l = np.atleast_2d(np.asarray(l, dtype=np.float64))
    v = np.atleast_2d(np.asarray(v, dtype=np.float64))
    w = np.atleast_1d(np.asarray(wavelengths_nm, dtype=np.float64))
    if l.shape != v.shape or l.shape[-1] != 3:
        raise InputError(f"simulated {name}: l and v must both be [N, 3] arrays")
    if w.min() < WAVELENGTH_RANGE_NM[0] or w.max() > WAVELENGTH_RANGE_NM[1]:
        raise InputError(f"simulated {name}: wavelengths must lie within 380-780 nm")
    above = (l[:, 2] > 0) & (v[:, 2] > 0)
    f = np.zeros((len(l), len(w)))
    if above.any():
        f[above] = _MODELS[name](l[above], v[above], w)
    return f


# -- the virtual instrument ------------------------------------------------------------------------
def _lamp_noise_scale(wavelengths_nm: np.ndarray) -> np.ndarray:
    """s(lambda) = sqrt(P(560)/P(lambda)) for a 2856 K Planck radiator (the tungsten-halogen lamp)."""
    c2 = 1.4388e7  # second radiation constant, nm K

    def planck(w):
        return w ** -5.0 / np.expm1(c2 / (w * 2856.0))

    return np.sqrt(planck(560.0) / planck(np.asarray(wavelengths_nm, dtype=np.float64)))


def _noise_sigma(theta_i: np.ndarray, theta_r: np.ndarray, beta: np.ndarray, scale: np.ndarray) -> np.ndarray:
    g = 1.0 / np.cos(np.radians(theta_i)) + 1.0 / np.cos(np.radians(theta_r)) - 2.0
    rel = (_NOISE_REL0 + _NOISE_REL1 * g)[:, None] * scale
    return np.sqrt((rel * beta) ** 2 + (_NOISE_FLOOR * scale) ** 2)


def _seed(name: str, plan_name: str, repeat: int = 0) -> int:
    key = f"brdfx.simulated/{name}/{plan_name}" + (f"/repeat{repeat}" if repeat else "")
    return int.from_bytes(hashlib.sha256(key.encode()).digest()[:8], "little")


def _readonly(m: Measurement) -> Measurement:
    for arr in (m.theta_i, m.theta_r, m.values, m.wavelengths_nm):
        arr.flags.writeable = False
    return m


def simulate(name: str, plan: str = "DS1", *, noise: bool = True, repeat: int = 0) -> Measurement:
    """A simulated GCMS measurement of ``name`` on ``plan``'s pairs: spectral (31 λ, 400-700 nm), 1/sr.

    The instrument reads radiance factors of the sample (beta = pi f + noise) and of a Munsell N9 white
    at 45°/0° (0.79 + noise) and applies Eq. 13, f = 0.79/pi * beta_material / beta_N9. ``noise=False``
    returns the physical BRDF (:func:`simulate_brdf`) exactly. ``repeat`` k > 0 is the k-th repeated
    measurement run of the same sample (another noise draw, for statistics over runs). Cached
    (``simulate.cache_clear()``): the same (name, plan, noise, repeat) gives the same read-only Measurement.
    """
    if not isinstance(name, str) or not isinstance(plan, str):
        raise InputError("simulate: the material and the plan are given by name (a plan name or a plan file path)")
    _check_name(name)
    if not isinstance(repeat, int) or repeat < 0:
        raise InputError(f"simulate: repeat must be a non-negative integer, not {repeat!r}")
    return _simulate(name, plan, bool(noise), repeat)


@lru_cache(maxsize=64)
def _simulate(name: str, plan: str, noise: bool, repeat: int = 0) -> Measurement:

    p = get_plan(plan)
    w = DEFAULT_WAVELENGTHS_NM
    l, v = inplane_directions(p.theta_i, p.theta_r)
    beta = np.pi * simulate_brdf(name, l, v, w)
    beta_white = np.full(len(w), N9_REFLECTANCE)
    if noise:
        rng = np.random.default_rng(_seed(name, p.name, repeat))
        scale = _lamp_noise_scale(w)
        ti_w, tr_w = (np.array([a]) for a in N9_GEOMETRY_DEG)
        beta_white = beta_white + _noise_sigma(ti_w, tr_w, beta_white[None, :], scale)[0] * rng.standard_normal(len(w))
        beta = beta + _noise_sigma(p.theta_i, p.theta_r, beta, scale) * rng.standard_normal(beta.shape)
    f = np.maximum(N9_REFLECTANCE / np.pi * beta / beta_white, 0.0)  # Eq. 13
    provenance = {
        "source": "simulated",
        "simulated": True,
        "sample": {"id": name, "description": f"{_DESCRIPTIONS[name]} (a stand-in for the paper's unpublished "
                                              f"'{name}' packaging print, not a real measurement)"},
        "instrument": {
            "name": INSTRUMENT_NAME,
            "model": "brdfx.simulated virtual instrument",
            "noise_model": NOISE_MODEL if noise else "none (noise=False)",
            "light_source": "tungsten halogen (2856 K Planck radiator, CIE A)",
            "reference_white": f"Munsell N9 (simulated), reflectance {N9_REFLECTANCE}, read at 45/0",
        },
        "plan": p.name,
        "processing": ["physical BRDF evaluated on the plan's in-plane pairs, 400-700 nm at 10 nm",
                       "radiance factors beta = pi f read " + ("with" if noise else "without") + " instrument noise",
                       "Eq. 13: f = 0.79/pi * beta_material/beta_N9"],
        "citation": _SOURCES[name],
        "notes": "Simulated data: the paper's packaging-print measurements were not published."
                 + (f" Repeated measurement run {repeat} (another noise draw)." if repeat else ""),
        "software": {"name": "brdfx", "version": __version__},
    }
    reference_white = {
        "name": "Munsell N9 (simulated)",
        "reflectance": N9_REFLECTANCE,
        "equation": "Eq. 13: f = 0.79/pi * beta_material/beta_N9",
        "theta_i_deg": [N9_GEOMETRY_DEG[0]],
        "theta_r_deg": [N9_GEOMETRY_DEG[1]],
        "values": [beta_white.tolist()],
    }
    return _readonly(Measurement(theta_i=p.theta_i.copy(), theta_r=p.theta_r.copy(), values=f, wavelengths_nm=w.copy(),
                                 name=name, provenance=provenance, reference_white=reference_white))


simulate.cache_clear = _simulate.cache_clear


def catalogue() -> list:
    """The simulated materials as :class:`brdfx.materials.MaterialInfo` entries."""
    return [MaterialInfo(n, "measurement", _DESCRIPTIONS[n], _SOURCES[n]) for n in MATERIALS]
