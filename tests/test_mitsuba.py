"""The Mitsuba 3 plugin (brdfx.mitsuba) against Mitsuba's own chi^2 test and an independent numpy albedo
integral, and `brdfx render` on Mitsuba (figures, formats, refusals)."""

import numpy as np
import pytest

import brdfx.mitsuba as bm
from brdfx.artifact.document import write_abc_artifact, write_artifact
from brdfx.cli.main import main
from brdfx.fitting import mlp
from brdfx.measurement.core import Measurement, spectral_channel_names
from brdfx.model.abc import ABCParameters, evaluate, evaluate_inplane, evaluate_tabulated
from brdfx.model.colour import spectral_to_linear_srgb, spectral_to_xyz
from brdfx.measurement.plan_file import get_plan

LAM = np.arange(400.0, 701.0, 10.0)
SIZE, SPP, DISK = 48, 256, 0.9

# (B, C, eta, kd, A, convention, view angle in degrees): B from 1 to 1e6, C from 0.3 to 3
CHI2_SETS = [(1.0, 3.0, 1.5, 0.3, 2.0, "chitnis2024", 30), (1e6, 0.3, 1.5, 0.2, 0.5, "chitnis2024", 45),
             (1e3, 1.0, 3.0, 0.1, 1.0, "loew2012", 60), (10.0, 0.5, 1.3, 0.5, 0.1, "chitnis2024", 10),
             (100.0, 2.0, 177.0, 0.02, 5.0, "loew2012", 70), (1e4, 0.7, 2.0, 0.05, 3.0, "chitnis2024", 20)]
# Sharper lobes with large C (e.g. B = 3e5, C = 1.5) sample correctly too, but their lobe is narrower than
# the test's pdf quadrature can resolve in one histogram cell; the albedo tests below cover them.

RGB = ABCParameters(kd=[0.06, 0.04, 0.02], A=[8.0, 5.6, 2.4], B=2000.0, C=0.9, eta=20.0, convention="loew2012")
SPECTRAL = ABCParameters(kd=0.05 + 0.25 * np.exp(-((LAM - 620) / 70) ** 2), A=0.4 + 2.0 * (LAM - 400) / 300,
                         B=150.0, C=1.3, eta=30.0, channels=spectral_channel_names(LAM), wavelengths_nm=LAM)


@pytest.fixture(scope="module")
def artifacts(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mitsuba")
    return {"rgb": write_abc_artifact(RGB, tmp / "rgb.brdfx", name="rgb"),
            "spectral": write_abc_artifact(SPECTRAL, tmp / "spectral.brdfx", name="spectral")}


@pytest.mark.parametrize("B,C,eta,kd,A,convention,theta", CHI2_SETS)
def test_sampling_passes_mitsubas_chi2_test(B, C, eta, kd, A, convention, theta, tmp_path):
    bm.set_variant("llvm_ad_rgb")
    from mitsuba.chi2 import BSDFAdapter, ChiSquareTest, SphericalDomain

    path = write_abc_artifact(ABCParameters(kd=[kd] * 3, A=[A] * 3, B=B, C=C, eta=eta, convention=convention),
                              tmp_path / "a.brdfx", name="a")
    wi = [float(np.sin(np.radians(theta))), 0.0, float(np.cos(np.radians(theta)))]
    sample, pdf = BSDFAdapter("brdfx", {"type": "brdfx", "filename": str(path)}, wi=wi)
    test = ChiSquareTest(domain=SphericalDomain(), sample_func=sample, pdf_func=pdf, sample_dim=3)
    assert test.run(), test.messages


def lobe_albedo(params: ABCParameters, cos_o: np.ndarray, n_t: int = 192, n_phi: int = 192) -> np.ndarray:
    """I(mu) = int lobe(wi, wo) (n.wi) dwi for A = 1 (numpy quadrature in half-vector space, independent of
    the plugin): x = 1 - n.h = expm1(t log(1 + B)) / B, Gauss-Legendre in t, uniform in phi."""
    unit = ABCParameters(kd=[0.0], A=[1.0], B=params.B, C=params.C, eta=params.eta, convention=params.convention,
                         channels=("Y",))
    t, wt = np.polynomial.legendre.leggauss(n_t)
    t, wt = 0.5 * (t + 1.0), 0.5 * wt
    L = np.log1p(params.B)
    x = np.expm1(t * L) / params.B
    dx = L / params.B * np.exp(t * L) * wt
    phi = (np.arange(n_phi) + 0.5) * 2 * np.pi / n_phi
    st = np.sqrt(x * (2 - x))
    h = np.stack([st[:, None] * np.cos(phi), st[:, None] * np.sin(phi), np.broadcast_to((1 - x)[:, None],
                                                                                          (n_t, n_phi))], -1)
    out = []
    for mu in cos_o:
        wo = np.array([np.sqrt(1 - mu * mu), 0.0, mu])
        oh = h @ wo
        wi = 2 * oh[..., None] * h - wo
        f = evaluate(unit, wi.reshape(-1, 3), np.broadcast_to(wo, (wi.size // 3, 3)))[:, 0].reshape(oh.shape)
        integrand = f * np.maximum(wi[..., 2], 0) * 4 * np.abs(oh)
        out.append(np.sum(integrand.sum(axis=1) * (2 * np.pi / n_phi) * dx))
    return np.array(out)


def disk_pixels(albedo, n_mu: int = 40) -> np.ndarray:
    """albedo(mu) [M, C] at every pixel of the sphere image's disk r < DISK [P, C] (mu = sqrt(1 - r^2),
    interpolated linearly between n_mu views)."""
    c = (np.arange(SIZE) + 0.5) / SIZE * 2 - 1
    r2 = (c[:, None] ** 2 + c[None, :] ** 2)[(c[:, None] ** 2 + c[None, :] ** 2) < DISK ** 2]
    mus = np.linspace(np.sqrt(1 - DISK ** 2) - 0.01, 1.0, n_mu)
    a = np.asarray(albedo(mus)).reshape(n_mu, -1)
    return np.stack([np.interp(np.sqrt(1 - r2), mus, a[:, k]) for k in range(a.shape[1])], axis=-1)


def disk_reference(params: ABCParameters) -> np.ndarray:
    """Disk-mean albedo [C] of the sphere image: a(mu) = kd + A I(mu) (f = kd/pi + A lobe) at each pixel."""
    return params.kd + params.A * disk_pixels(lambda mus: lobe_albedo(params, mus)).mean()


def disk_mean(image: np.ndarray) -> np.ndarray:
    c = (np.arange(SIZE) + 0.5) / SIZE * 2 - 1
    inside = (c[:, None] ** 2 + c[None, :] ** 2) < DISK ** 2
    return image[inside].mean(axis=0)


def test_lobe_quadrature_is_exact_for_a_known_integral():
    """The reference quadrature itself: with F = 1 (eta huge), G = 1 at normal view, and k = 1, the
    lobe at wo = n integrates to 8 pi int (1 + B x)^-C (1 - x) dx minus G's (tiny) loss."""
    p = ABCParameters(kd=[0.0], A=[1.0], B=1e4, C=2.0, eta=1e4, channels=("Y",))
    from scipy.integrate import quad

    exact = 8 * np.pi * quad(lambda x: (1 + p.B * x) ** -p.C * (1 - x), 0, 1, points=[1 / p.B], limit=200)[0]
    assert lobe_albedo(p, np.array([1.0]))[0] == pytest.approx(exact, rel=2e-3)


@pytest.mark.parametrize("backend", ["native", "onnx"])
def test_rgb_sphere_matches_the_numpy_albedo_integral(artifacts, backend):
    from brdfx.mitsuba.scene import bsdf_dict, render_scene, sphere_scene

    bm.set_variant("llvm_ad_rgb")
    image = render_scene(sphere_scene(bsdf_dict(artifacts["rgb"], backend), SIZE), SPP)
    got, want = disk_mean(image), disk_reference(RGB)
    assert np.allclose(got, want, rtol=0.02), (got, want)


def xyz_film(wavelengths: np.ndarray) -> dict:
    """A specfilm whose three channels are Eq. 2's X, Y, Z weights as boxes one band wide around each band."""
    W = spectral_to_xyz(np.eye(len(wavelengths)), wavelengths)  # [L, 3], XYZ/100 = f @ W
    half = 0.5 * (wavelengths[1] - wavelengths[0])
    nodes = np.ravel([[w - half + 1e-3, w + half - 1e-3] for w in wavelengths])
    film = {"type": "specfilm", "width": SIZE, "height": SIZE, "rfilter": {"type": "box"}}
    for c, name in enumerate("XYZ"):
        film[name] = {"type": "irregular", "wavelengths": ",".join(f"{v:.4f}" for v in nodes),
                      "values": ",".join(f"{v:.8g}" for v in np.repeat(W[:, c], 2) / (2 * half))}
    return film


@pytest.mark.parametrize("backend", ["native", "onnx"])
def test_spectral_sphere_matches_the_numpy_albedo_integral(artifacts, backend):
    """llvm_ad_spectral, film channels = Eq. 2's observer x CIE A; the reference is Eq. 2 of the numpy
    per-band albedo, both converted XYZ -> linear sRGB by the same matrix."""
    from brdfx.mitsuba.scene import bsdf_dict, render_scene, sphere_scene

    bm.set_variant("llvm_ad_spectral")
    image = render_scene(sphere_scene(bsdf_dict(artifacts["spectral"], backend), SIZE, film=xyz_film(LAM)), SPP)
    eye = np.eye(len(LAM))
    M = np.linalg.lstsq(spectral_to_xyz(eye, LAM), spectral_to_linear_srgb(eye, LAM), rcond=None)[0]
    got = disk_mean(image) @ M
    want = spectral_to_linear_srgb(disk_reference(SPECTRAL), LAM)
    assert np.allclose(got, want, rtol=0.02), (got, want)


def test_traverse_exposes_the_parameters(artifacts):
    mi = bm.set_variant("llvm_ad_rgb")
    bsdf = mi.load_dict({"type": "brdfx", "filename": str(artifacts["rgb"])})
    params = mi.traverse(bsdf)
    assert {"kd", "A", "B", "C", "eta"} <= set(params.keys())
    assert params["B"][0] == pytest.approx(RGB.B)


def test_native_eval_matches_the_float64_model(artifacts):
    mi = bm.set_variant("scalar_rgb")
    import drjit as dr

    bsdf = mi.load_dict({"type": "brdfx", "filename": str(artifacts["rgb"])})
    rng = np.random.default_rng(1)
    for _ in range(20):
        l, v = rng.normal(size=3), rng.normal(size=3)
        l[2], v[2] = abs(l[2]), abs(v[2])
        l, v = l / np.linalg.norm(l), v / np.linalg.norm(v)
        si = dr.zeros(mi.SurfaceInteraction3f)
        si.wi = mi.Vector3f(*map(float, v))
        got = np.array(bsdf.eval(mi.BSDFContext(), si, mi.Vector3f(*map(float, l))))
        want = evaluate(RGB, l[None], v[None])[0] * l[2]
        assert np.allclose(got, want, rtol=2e-4, atol=1e-7)


@pytest.fixture(scope="module")
def mlp_artifact(tmp_path_factory):
    p = get_plan("DS1")
    m = Measurement(p.theta_i, p.theta_r, evaluate_inplane(SPECTRAL, p.theta_i, p.theta_r), wavelengths_nm=LAM,
                    name="synthetic", provenance={"source": "simulated", "simulated": True})
    trained = mlp.train_mlp(m, mlp.TrainingConfig(epochs=1, batch_size=4096))
    return write_artifact(tmp_path_factory.mktemp("mlp") / "m.brdfx", name="m", kind="mlp",
                          onnx_bytes=trained.onnx_bytes(), signature="in-plane", model=trained.model_dict(),
                          metrics=trained.loss_metrics(), provenance=m.provenance)


def test_an_inplane_model_is_refused_with_what_to_do(mlp_artifact, capsys, tmp_path):
    mi = bm.set_variant("llvm_ad_rgb")
    with pytest.raises(Exception, match="brdfx measure .* then 'brdfx fit .* --spectral"):
        mi.load_dict({"type": "brdfx", "filename": str(mlp_artifact)})
    assert main(["render", str(mlp_artifact), "-o", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "brdfx measure" in err and "--spectral" in err
    assert not list(tmp_path.iterdir())


def test_compare_merl_writes_the_labelled_figure(tmp_path, capsys):
    out = tmp_path / "nylon.png"
    assert main(["render", "--compare", "merl/nylon", "-o", str(out), "--size", "32", "--spp", "4"]) == 0
    from PIL import Image

    image = Image.open(out)
    assert image.format == "PNG" and image.size[0] > 3 * image.size[1] / 2.0   # three panels over swatches
    # the labels are drawn by matplotlib; the Eq. 5 errors and ΔE00 are those of the model on the DS1 samples
    from brdfx.mitsuba.compare import panels

    entries, spectral = panels("merl/nylon")
    assert [e[0] for e in entries] == ["reference (Neural-BRDF)", "DS1 fit", "Löw et al. 2012"] and not spectral
    assert entries[0][2] is None and 0 < entries[1][2]["glossy_rrmse"] < entries[2][2]["glossy_rrmse"]
    colour = [e[2]["appearance"]["delta_e00_mean"] for e in entries[1:]]
    assert 0 < colour[0] < colour[1]   # the default DS1 fit holds nylon's colour better than the published one


def test_render_writes_a_real_jpeg_and_a_linear_exr(artifacts, tmp_path, capsys):
    out = tmp_path / "x.jpg"
    assert main(["render", str(artifacts["rgb"]), "-o", str(out), "--size", "32", "--spp", "4",
                 "--scene", "sphere"]) == 0
    assert out.read_bytes()[:3] == b"\xff\xd8\xff"
    import mitsuba as mi

    exr = mi.Bitmap(str(out.with_suffix(".exr")))
    assert exr.component_format() == mi.Struct.Type.Float32 and exr.channel_count() == 3
    assert np.asarray(exr).max() > 0.05  # linear radiance, not the tone-mapped image
    assert main(["render", str(artifacts["rgb"]), "-o", str(tmp_path / "x.tiff")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert not (tmp_path / "x.tiff").exists()


def _eval(mi, bsdf, l, v, wavelengths=None):
    import drjit as dr

    si = dr.zeros(mi.SurfaceInteraction3f)
    si.wi = mi.Vector3f(*map(float, v))
    if wavelengths is not None:
        si.wavelengths = mi.Spectrum(*map(float, wavelengths))
    return np.array(bsdf.eval(mi.BSDFContext(), si, mi.Vector3f(*map(float, l)))).ravel()


L_DIR, V_DIR = np.array([-0.4, 0.1, np.sqrt(0.83)]), np.array([0.38, -0.05, np.sqrt(1 - 0.38 ** 2 - 0.05 ** 2)])


@pytest.mark.parametrize("backend", ["native", "onnx"])
def test_a_spectral_artifact_in_an_rgb_variant_is_its_eq2_rgb(artifacts, backend):
    mi = bm.set_variant("llvm_ad_rgb")
    got = _eval(mi, mi.load_dict({"type": "brdfx", "filename": str(artifacts["spectral"]), "backend": backend}),
                L_DIR, V_DIR)
    want = spectral_to_linear_srgb(evaluate(SPECTRAL, L_DIR[None], V_DIR[None])[0], LAM) * L_DIR[2]
    assert np.allclose(got, want, rtol=1e-3)


def test_a_spectral_artifact_interpolates_its_bands_in_scalar_spectral_too(artifacts):
    mi = bm.set_variant("scalar_spectral")
    lam = np.array([405.0, 512.5, 600.0, 695.0])
    got = _eval(mi, mi.load_dict({"type": "brdfx", "filename": str(artifacts["spectral"])}), L_DIR, V_DIR, lam)
    want = evaluate_tabulated(SPECTRAL, np.tile(L_DIR, (4, 1)), np.tile(V_DIR, (4, 1)), lam)[:, 0] * L_DIR[2]
    assert np.allclose(got, want, rtol=1e-5)


def test_an_unbounded_rgb_artifact_is_upsampled_without_clipping(tmp_path):
    """A grey kd/pi + lobe A with A = 6 (far above 1) becomes a flat spectrum of the same value; Mitsuba's
    sRGB model alone would clip A to 1."""
    grey = ABCParameters(kd=[0.5] * 3, A=[6.0] * 3, B=50.0, C=1.2, eta=2.0)
    path = write_abc_artifact(grey, tmp_path / "grey.brdfx", name="grey")
    mi = bm.set_variant("scalar_spectral")
    got = _eval(mi, mi.load_dict({"type": "brdfx", "filename": str(path)}), L_DIR, V_DIR, [420, 510, 600, 690])
    want = evaluate(grey, L_DIR[None], V_DIR[None])[0, 0] * L_DIR[2]
    assert np.allclose(got, want, rtol=0.01)


def test_eval_is_differentiable_in_the_traversed_parameters(artifacts):
    mi = bm.set_variant("llvm_ad_rgb")
    import drjit as dr

    bsdf = mi.load_dict({"type": "brdfx", "filename": str(artifacts["rgb"])})
    params = mi.traverse(bsdf)
    dr.enable_grad(params["A"])
    params.update()
    si = dr.zeros(mi.SurfaceInteraction3f)
    si.wi = mi.Vector3f(*map(float, V_DIR))
    value = bsdf.eval(mi.BSDFContext(), si, mi.Vector3f(*map(float, L_DIR)))
    dr.backward(value[0])
    lobe = ABCParameters(kd=[0.0], A=[1.0], B=RGB.B, C=RGB.C, eta=RGB.eta, convention=RGB.convention, channels=("Y",))
    want = evaluate(lobe, L_DIR[None], V_DIR[None])[0, 0] * L_DIR[2]  # d(f cos)/dA_R = lobe cos
    assert np.array(dr.grad(params["A"])).ravel()[0] == pytest.approx(want, rel=1e-4)


def test_a_backend_a_variant_cannot_run_is_refused_in_one_line(artifacts, tmp_path, capsys):
    for args in (["--backend", "onnx", "--variant", "scalar_rgb"], ["--backend", "onnx", "--variant", "llvm_ad_spectral"],
                 ["--variant", "no_such_variant"], ["--size", "8"], ["--spp", "0"]):
        code = main(["render", str(artifacts["rgb"]), "-o", str(tmp_path / "x.png"), *args])
        assert code == 2, args
        assert len(capsys.readouterr().err.strip().splitlines()) == 1, args
    assert not list(tmp_path.iterdir())
