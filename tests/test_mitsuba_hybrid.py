"""The Mitsuba plugin on rgb-hybrid artifacts (ABC x exp(g_k)): native Dr.Jit evaluation against the float64
model (in and out of the trained feature range), Mitsuba's chi^2 test, exact sphere photographs under a
directional light, the albedo sphere against an independent numpy integral of the hybrid, both backends,
and the per-sample sRGB upsampling of spectral variants."""

import numpy as np
import pytest

import brdfx
import brdfx.mitsuba as bm
from brdfx.artifact.document import write_rgb_hybrid_artifact
from brdfx.fitting.hybrid import RGBHybridFit
from brdfx.model.abc import ABCParameters
from brdfx.model.hybrid import HybridParameters, angular_features, evaluate, within_domain
from test_mitsuba import DISK, SIZE, SPP, disk_mean, disk_pixels


@pytest.fixture(scope="module")
def hybrid(tmp_path_factory):
    """(artifact path, HybridParameters) of the hybrid fit (model="hybrid") of MERL gold metallic paint on DS1."""
    fit = brdfx.fit(brdfx.materials.load("merl/gold-metallic-paint"), plan="DS1", model="hybrid")
    art = fit.to_artifact(tmp_path_factory.mktemp("hybrid") / "gold.brdfx")
    assert art.kind == "rgb-hybrid"
    params = HybridParameters.from_dict(art.document["model"]["parameters"])
    assert np.abs(params.coefficients).max() > 0.01  # g is not negligible
    return art.path, params


def random_directions(rng, n: int) -> tuple[np.ndarray, np.ndarray]:
    """n pairs of unit light and view directions in the upper hemisphere, in and out of the plane."""
    l, v = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    l[:, 2], v[:, 2] = np.abs(l[:, 2]), np.abs(v[:, 2])
    return l / np.linalg.norm(l, axis=1, keepdims=True), v / np.linalg.norm(v, axis=1, keepdims=True)


def evaluate_bsdf(mi, bsdf, l: np.ndarray, v: np.ndarray, wavelengths: np.ndarray | None = None) -> np.ndarray:
    """bsdf.eval = f cos [N, channels] at light l and view v [N, 3] (one call in JIT variants, a loop in scalar)."""
    import drjit as dr

    def call(n: int, light, view, lam):
        si = dr.zeros(mi.SurfaceInteraction3f, n)
        si.wi = view
        if wavelengths is not None:
            si.wavelengths = lam
        return np.array(bsdf.eval(mi.BSDFContext(), si, light))

    if dr.is_jit_v(mi.Float):
        lam = None if wavelengths is None else mi.Spectrum(wavelengths.T.astype(np.float32))
        return call(len(l), mi.Vector3f(l.T.astype(np.float32)), mi.Vector3f(v.T.astype(np.float32)), lam).T
    return np.array([call(1, mi.Vector3f(*map(float, l[k])), mi.Vector3f(*map(float, v[k])),
                          None if wavelengths is None else mi.Spectrum(*map(float, wavelengths[k]))).ravel()
                     for k in range(len(l))])


@pytest.mark.parametrize("variant,n", [("scalar_rgb", 60), ("llvm_ad_rgb", 20000)])
def test_native_eval_matches_the_float64_hybrid_in_and_out_of_the_trained_range(hybrid, variant, n):
    path, params = hybrid
    mi = bm.set_variant(variant)
    bsdf = mi.load_dict({"type": "brdfx", "filename": str(path)})
    assert bsdf.backend == "native"  # the default for rgb-hybrid
    l, v = random_directions(np.random.default_rng(7), n)
    sin_h, cos_d = angular_features(l, v)
    (h_lo, h_hi), (d_lo, d_hi) = params.ranges
    limited = within_domain(sin_h, cos_d, params.angle_limit_deg)[1] > cos_d
    clamped = (sin_h > h_hi) | (cos_d < d_lo) | limited
    inside = ~clamped & (sin_h >= h_lo) & (cos_d <= d_hi)
    assert np.count_nonzero(clamped) > n // 10 and np.count_nonzero(inside) > n // 10
    assert np.count_nonzero(np.abs(l[:, 1]) > 0.3) > n // 4  # out of the plane of incidence
    got = evaluate_bsdf(mi, bsdf, l, v)
    want = evaluate(params, l, v) * l[:, 2:]
    err = np.abs(got - want) / np.maximum(np.abs(want), 1e-6)
    assert err.max() < 1e-4, (err.max(), l[err.argmax() // 3], v[err.argmax() // 3])


@pytest.mark.parametrize("theta", [25, 65])
def test_hybrid_sampling_passes_mitsubas_chi2_test(hybrid, theta):
    mi = bm.set_variant("llvm_ad_rgb")
    import drjit as dr
    from mitsuba.chi2 import BSDFAdapter, ChiSquareTest, SphericalDomain

    path, _ = hybrid
    wi = [float(np.sin(np.radians(theta))), 0.0, float(np.cos(np.radians(theta)))]
    sample, pdf = BSDFAdapter("brdfx", {"type": "brdfx", "filename": str(path)}, wi=wi)
    test = ChiSquareTest(domain=SphericalDomain(), sample_func=sample, pdf_func=pdf, sample_dim=3)
    assert test.run(), test.messages
    # and each sample's weight is the hybrid's eval / pdf (f cos / pdf with the corrected f)
    bsdf = mi.load_dict({"type": "brdfx", "filename": str(path)})
    n = 4096
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.wi = mi.Vector3f(*wi)
    rng = np.random.default_rng(theta)
    u = rng.uniform(size=(3, n)).astype(np.float32)
    bs, weight = bsdf.sample(mi.BSDFContext(), si, mi.Float(u[0]), mi.Point2f(u[1], u[2]))
    value, density = bsdf.eval_pdf(mi.BSDFContext(), si, bs.wo)
    ok = np.asarray(density) > 0
    w, expected = np.array(weight).T[ok], (np.array(value) / np.where(ok, np.asarray(density), 1.0)).T[ok]
    assert ok.sum() > n // 2 and np.allclose(w, expected, rtol=1e-5, atol=1e-7)


def sphere_pixels(size: int) -> tuple[np.ndarray, np.ndarray]:
    """(mask [size, size] of the pixels whose centre sees the unit sphere, their normals [P, 3]) for the
    orthographic camera of :func:`brdfx.mitsuba.scene.sphere_scene` (image x = world x, row 0 at y = +1)."""
    c = (np.arange(size) + 0.5) / size * 2 - 1
    x, y = np.meshgrid(c, -c)
    inside = x ** 2 + y ** 2 < 0.97 ** 2
    return inside, np.stack([x, y, np.sqrt(np.maximum(1 - x ** 2 - y ** 2, 0.0))], axis=-1)[inside]


@pytest.mark.parametrize("backend", ["native", "onnx"])
def test_a_sphere_under_a_directional_light_is_the_exact_photograph(hybrid, backend):
    """radiance = f(wi, wo) (n.wi) E per pixel in that pixel's shading frame (E = 1), each pixel sampled once
    at its centre (stratified sampler without jitter), so the image has no Monte Carlo noise."""
    from brdfx.mitsuba.scene import bsdf_dict, render_scene, sphere_scene

    path, params = hybrid
    bm.set_variant("llvm_ad_rgb")
    travel = np.array([0.5, -0.3, -0.8]) / np.linalg.norm([0.5, -0.3, -0.8])
    scene = sphere_scene(bsdf_dict(path, backend), SIZE)
    scene["emitter"] = {"type": "directional", "direction": travel.tolist(), "irradiance": 1.0}
    scene["integrator"] = {"type": "direct"}
    scene["sensor"]["sampler"] = {"type": "stratified", "sample_count": 1, "jitter": False}
    image = render_scene(scene, 1)
    inside, n = sphere_pixels(SIZE)
    t = np.cross(n, [0.0, 1.0, 0.0])
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    frame = np.stack([t, np.cross(n, t), n], axis=1)  # rows: the pixel's tangent, bitangent, normal
    light, view = frame @ -travel, frame @ np.array([0.0, 0.0, 1.0])
    want = evaluate(params, light, view) * np.maximum(light[:, 2:], 0.0)
    got = image[inside]
    assert np.count_nonzero(want[:, 0] > 0.05) > 100 and want.max() > 10 * np.median(want)  # a highlight
    assert np.allclose(got, want, rtol=1e-4, atol=1e-5), np.abs(got - want).max()


def hybrid_albedo(params: HybridParameters, mu: np.ndarray, n_mu: int = 96, n_phi: int = 96) -> np.ndarray:
    """a(mu) = int f(l, v) (n.l) d omega_l [M, C] of the float64 hybrid for views at cos(theta_v) = mu: numpy
    quadrature over the light's hemisphere, Gauss-Legendre in n.l and the midpoint rule in azimuth (half of
    it: f is even in the azimuth for a view in the xz plane). Independent of the plugin; f's lobe for the
    fits used here (B ~ 40) is many nodes wide, and 96 x 96 agrees with 512 x 512 to 2e-5."""
    x, w = np.polynomial.legendre.leggauss(n_mu)
    cos_l, w = 0.5 * (x + 1.0), 0.5 * w
    phi = (np.arange(n_phi) + 0.5) * np.pi / n_phi
    cc, pp = (g.reshape(-1) for g in np.meshgrid(cos_l, phi, indexing="ij"))
    sin_l = np.sqrt(1.0 - cc * cc)
    l = np.stack([sin_l * np.cos(pp), sin_l * np.sin(pp), cc], axis=-1)
    weight = cc * np.repeat(w, n_phi) * (2.0 * np.pi / n_phi)
    return np.array([weight @ evaluate(params, l, np.broadcast_to([np.sqrt(1.0 - m * m), 0.0, m], l.shape))
                     for m in np.atleast_1d(mu)])


def test_the_hybrid_albedo_quadrature_reduces_to_the_abc_one_when_g_is_zero(hybrid):
    import abc_albedo

    _, params = hybrid
    flat = HybridParameters(params.abc, np.zeros_like(params.coefficients), params.ranges, params.angle_limit_deg)
    mu = np.array([0.45, 0.8, 1.0])
    assert np.allclose(hybrid_albedo(flat, mu), abc_albedo.directional_albedo(params.abc, mu), rtol=5e-4)
    assert not np.allclose(hybrid_albedo(params, mu), hybrid_albedo(flat, mu), rtol=0.05)  # g matters here


@pytest.mark.parametrize("backend", ["native", "onnx"])
def test_hybrid_sphere_matches_the_numpy_albedo_integral(hybrid, backend):
    """The uniform-environment sphere: disk mean and ring means against the hybrid's own albedo integral."""
    from brdfx.mitsuba.scene import bsdf_dict, render_scene, sphere_scene

    path, params = hybrid
    bm.set_variant("llvm_ad_rgb")
    image = render_scene(sphere_scene(bsdf_dict(path, backend), SIZE), SPP)
    want = disk_pixels(lambda mus: hybrid_albedo(params, mus), n_mu=24)
    assert np.allclose(disk_mean(image), want.mean(axis=0), rtol=0.02), (disk_mean(image), want.mean(axis=0))
    c = (np.arange(SIZE) + 0.5) / SIZE * 2 - 1
    r = np.sqrt(c[:, None] ** 2 + c[None, :] ** 2)[np.sqrt(c[:, None] ** 2 + c[None, :] ** 2) < DISK]
    got = image[np.sqrt(c[:, None] ** 2 + c[None, :] ** 2) < DISK]
    for ring in np.split(np.argsort(r), 4):  # centre to rim: the albedo's view dependence, g included
        assert np.allclose(got[ring].mean(axis=0), want[ring].mean(axis=0), rtol=0.02)


def mitsuba_upsampling(mi, rgb: np.ndarray, wavelengths: np.ndarray) -> np.ndarray:
    """Mitsuba's own upsampling of one unbounded colour at wavelengths [K] (float64 on the host):
    2 max(rgb) S(lambda), S the sRGB model's sigmoid 1/2 + x / (2 sqrt(1 + x^2)), x = (c0 lambda + c1) lambda
    + c2, of the coefficients ``srgb_model_fetch`` gives for rgb / (2 max(rgb)) (Jakob & Hanika 2019)."""
    scale = 2.0 * float(np.max(rgb))
    c = np.array(mi.srgb_model_fetch(mi.ScalarColor3f(*map(float, np.asarray(rgb) / scale))), dtype=np.float64)
    x = (c[0] * wavelengths + c[1]) * wavelengths + c[2]
    return scale * (0.5 + 0.5 * x / np.sqrt(1.0 + x * x))


@pytest.mark.parametrize("variant", ["scalar_spectral", "llvm_ad_spectral"])
def test_spectral_variants_upsample_the_corrected_f_per_sample(hybrid, variant):
    """Each sample's spectrum is Mitsuba's own upsampling of that sample's RGB f = f_ABC,k exp(g_k), fetched
    here on the host sample by sample."""
    path, params = hybrid
    mi = bm.set_variant(variant)
    bsdf = mi.load_dict({"type": "brdfx", "filename": str(path)})
    rng = np.random.default_rng(3)
    n = 40 if variant.startswith("scalar") else 400
    l, v = random_directions(rng, n)
    lam = rng.uniform(360.0, 830.0, size=(n, 4))
    got = evaluate_bsdf(mi, bsdf, l, v, lam)
    f = evaluate(params, l, v) * l[:, 2:]
    want = np.array([mitsuba_upsampling(mi, colour, wavelengths) for colour, wavelengths in zip(f, lam)])
    assert np.allclose(got, want, rtol=0, atol=1e-4 * 2 * f.max(axis=1, keepdims=True))


@pytest.mark.parametrize("variant", ["scalar_spectral", "llvm_ad_spectral"])
def test_per_lane_upsampling_is_mitsubas_srgb_model(variant):
    """:func:`brdfx.mitsuba.bsdf.upsampled` at random, near-tie and grey colours (bright, dim, unbounded)
    against ``srgb_model_fetch`` colour by colour."""
    mi = bm.set_variant(variant)
    import drjit as dr
    from brdfx.mitsuba.bsdf import srgb_model_table, upsampled

    res, table = srgb_model_table()
    table = mi.Float(table.ravel().astype(np.float32)) if dr.is_jit_v(mi.Float) else table.ravel().tolist()
    rng = np.random.default_rng(5)
    n = 60 if variant.startswith("scalar") else 2000
    rgb = rng.uniform(size=(n, 3)) ** 2 * rng.uniform(0.01, 50.0, size=(n, 1))
    rgb[: n // 10, 1] = rgb[: n // 10, 0] * rng.uniform(0.98, 1.0, n // 10)   # near ties of the largest channel
    rgb[n // 10: n // 5, 2] = rgb[n // 10: n // 5, 1]                          # exact ties
    rgb[n // 5: n // 4] = rgb[n // 5: n // 4, :1]                              # greys: flat spectra
    lam = rng.uniform(360.0, 830.0, size=(n, 4))
    if dr.is_jit_v(mi.Float):
        got = np.array(upsampled(mi.Color3f(rgb.T.astype(np.float32)), mi.Spectrum(lam.T.astype(np.float32)),
                                 table, res)).T
    else:
        got = np.array([np.array(upsampled(mi.Color3f(*map(float, c)), mi.Spectrum(*map(float, w)), table,
                                           res)).ravel() for c, w in zip(rgb, lam)])
    want = np.array([mitsuba_upsampling(mi, colour, wavelengths) for colour, wavelengths in zip(rgb, lam)])
    assert np.allclose(got, want, rtol=0, atol=1e-4 * 2 * rgb.max(axis=1, keepdims=True))
    assert np.allclose(got[n // 5: n // 4], rgb[n // 5: n // 4, :1], rtol=1e-6)


def test_a_grey_hybrid_is_a_flat_spectrum_of_its_value(tmp_path):
    """With equal channels exp(g) changes only the brightness: a spectral variant renders it as a flat
    spectrum equal to the float64 f, as for a grey ABC, even where f is far above 1."""
    abc = ABCParameters(kd=[0.5] * 3, A=[6.0] * 3, B=50.0, C=1.2, eta=2.0)
    coefficients = np.zeros((4, 3, 3))
    coefficients[1, 0], coefficients[0, 1], coefficients[2, 2] = 0.3, -0.2, 0.1
    params = HybridParameters(abc, coefficients, ((0.0, 0.8), (0.5, 1.0)), 60.0)
    path = write_rgb_hybrid_artifact(RGBHybridFit(params, 0.0, 0.0, (3, 2), 0.0), tmp_path / "grey.brdfx", name="grey")
    mi = bm.set_variant("llvm_ad_spectral")
    l, v = random_directions(np.random.default_rng(11), 64)
    lam = np.random.default_rng(12).uniform(380.0, 780.0, size=(64, 4))
    got = evaluate_bsdf(mi, mi.load_dict({"type": "brdfx", "filename": str(path)}), l, v, lam)
    want = evaluate(params, l, v)[:, :1] * l[:, 2:]
    assert np.allclose(got, want, rtol=1e-5, atol=1e-7)


def test_a_spectral_variant_renders_the_hybrid_sphere_in_its_rgb_colour(hybrid):
    """llvm_ad_spectral, an RGB white environment (Mitsuba's D65 for RGB emitters, which the sRGB model's
    spectra reproduce their colours under): the sphere's disk mean is the RGB hybrid's albedo within the
    model's round trip and the wavelength sampling's noise."""
    from brdfx.mitsuba.scene import bsdf_dict, render_scene, sphere_scene

    path, params = hybrid
    bm.set_variant("llvm_ad_spectral")
    scene = sphere_scene(bsdf_dict(path), SIZE)
    scene["emitter"] = {"type": "constant", "radiance": {"type": "rgb", "value": [1.0, 1.0, 1.0]}}
    image = render_scene(scene, SPP)
    want = disk_pixels(lambda mus: hybrid_albedo(params, mus), n_mu=24).mean(axis=0)
    assert np.allclose(disk_mean(image), want, rtol=0.03), (disk_mean(image), want)
