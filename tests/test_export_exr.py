"""Spectral EXR export: written with OpenImageIO, read back with the OpenEXR package (channels by name),
values checked against onnxruntime evaluation of the artifact and against the numpy ABC model."""

from __future__ import annotations

import json

import numpy as np
import pytest

import OpenEXR

from brdfx.model.abc import ABCParameters, evaluate, evaluate_inplane
from brdfx.artifact.document import write_abc_artifact
from brdfx.converters import export
from brdfx.converters.exr import PHI_D_DEG, channel_name, isotropic_axes
from brdfx.measurement.core import DEFAULT_WAVELENGTHS_NM
from brdfx.model.geometry import directions_from_half_diff, half_diff_vectors
from brdfx.artifact.runtime import load

WL = DEFAULT_WAVELENGTHS_NM
SPECTRAL = ABCParameters(kd=0.05 + 0.1 * (WL - 400) / 300, A=2.0 + np.sin(WL / 40.0), B=300.0, C=1.3, eta=1.7,
                         channels=tuple(f"{w:g}nm" for w in WL), wavelengths_nm=WL)
PROVENANCE = {"source": "acquired", "instrument": {"name": "virtual GCMS", "serial_number": "VG-000123"}}


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    root = tmp_path_factory.mktemp("exr")
    art = write_abc_artifact(SPECTRAL, root / "spec.brdfx", name="spec", provenance=PROVENANCE)
    files = export(art, ["exr"], root / "out")
    return art, {p.name: p for p in files}


def _read(path):
    with OpenEXR.File(str(path), separate_channels=True) as f:
        header = dict(f.header())
        channels = {name: np.array(ch.pixels) for name, ch in f.channels().items()}
    return header, channels


def test_channel_names_follow_the_spectral_layout():
    assert channel_name(550.0) == "T.550,000000nm"
    assert channel_name(412.5) == "T.412,500000nm"


def test_files_written_next_to_the_artifact_copy(exported):
    _, files = exported
    assert set(files) == {"spec_inplane.exr", "spec_isotropic.exr", "artifact.json", "model.onnx"}


def test_inplane_table_reads_back_by_name_and_matches_onnxruntime(exported):
    art, files = exported
    header, ch = _read(files["spec_inplane.exr"])
    assert header["spectralLayoutVersion"] == "1.0"
    assert header["brdfx.units"] == "1/sr"
    assert header["brdfx.artifactId"] == load(art).artifact.id
    assert json.loads(header["brdfx.provenance"])["instrument"]["serial_number"] == "VG-000123"
    assert (header["brdfx.yAxis"], header["brdfx.yAxisStart"], header["brdfx.yAxisStep"],
            header["brdfx.yAxisCount"]) == ("theta_i", -60.0, 1.0, 121)
    assert header["brdfx.xAxis"] == "theta_r"
    assert set(ch) == {"R", "G", "B", *(channel_name(w) for w in WL)}
    assert all(v.dtype == np.float32 and v.shape == (121, 121) for v in ch.values())
    model = load(art)
    rng = np.random.default_rng(1)
    ti = rng.integers(-60, 61, 12).astype(float)
    tr = np.concatenate([ti[:6], rng.integers(-60, 61, 6)]).astype(float)  # some at the mirror peak
    lam = rng.choice(WL, 12)
    got = np.array([ch[channel_name(w)][int(a) + 60, int(b) + 60] for a, b, w in zip(ti, tr, lam)])
    want = model.evaluate_inplane(ti, tr, lam)[:, 0]
    np.testing.assert_allclose(got, want, rtol=1e-6)
    band = {w: i for i, w in enumerate(WL)}
    ref = np.array([evaluate_inplane(SPECTRAL, [a], [b])[0, band[w]] for a, b, w in zip(ti, tr, lam)])
    np.testing.assert_allclose(got, ref, rtol=2e-4)


def test_rgb_preview_is_eq2_of_the_spectrum(exported):
    from brdfx.model.colour import spectral_to_linear_srgb

    _, files = exported
    _, ch = _read(files["spec_inplane.exr"])
    spectrum = np.stack([ch[channel_name(w)][70, 75] for w in WL])
    rgb = spectral_to_linear_srgb(spectrum[None].astype(np.float64), WL)[0]
    np.testing.assert_allclose([ch["R"][70, 75], ch["G"][70, 75], ch["B"][70, 75]], rgb, rtol=1e-5)


def test_half_diff_directions_invert_merls_half_diff():
    th = np.array([0.0, 5.0, 30.0, 60.0])
    td = np.array([10.0, 45.0, 20.0, 5.0])
    wi, wo = directions_from_half_diff(np.radians(th), np.radians(td), np.radians(PHI_D_DEG))
    h, d = half_diff_vectors(wi, wo)
    np.testing.assert_allclose(np.degrees(np.arccos(h[:, 2])), th, atol=1e-9)
    np.testing.assert_allclose(np.degrees(np.arccos(d[:, 2])), td, atol=1e-9)
    np.testing.assert_allclose(np.degrees(np.arctan2(d[:, 1], d[:, 0])), 90.0, atol=1e-9)
    np.testing.assert_allclose(wi[:, 2], wo[:, 2], atol=1e-12)  # phi_d = 90 deg: n.l = n.v


def test_isotropic_table_matches_the_model_at_its_axes(exported):
    art, files = exported
    header, ch = _read(files["spec_isotropic.exr"])
    assert header["brdfx.yAxis"] == "theta_h" and header["brdfx.xAxis"] == "theta_d"
    assert header["brdfx.phiD"] == 90.0
    assert "merl" in header["brdfx.yAxisMapping"]
    th, td = isotropic_axes()
    assert th[1] == pytest.approx(90.0 / 8100.0)
    model = load(art)
    for j, i, w in [(0, 0, 550.0), (3, 20, 400.0), (30, 40, 700.0), (89, 5, 620.0)]:
        wi, wo = directions_from_half_diff(np.radians(th[j:j + 1]), np.radians(td[i:i + 1]), np.radians(PHI_D_DEG))
        want = model.evaluate_directions(wi, wo, [w])[0, 0]
        assert ch[channel_name(w)][j, i] == pytest.approx(want, rel=1e-6)
        band = list(WL).index(w)
        assert ch[channel_name(w)][j, i] == pytest.approx(evaluate(SPECTRAL, wi, wo)[0, band], rel=2e-4, abs=1e-7)


def test_an_mlp_artifact_gives_the_inplane_table_only(tmp_path, caplog):
    """An in-plane-signature model (the spectral MLP) bakes the in-plane table; `all` skips what needs ABC."""
    import brdfx.fitting.mlp as mlp
    from brdfx.artifact.document import write_artifact
    from brdfx.measurement.core import Measurement
    from brdfx.measurement.plan_file import get_plan

    p = get_plan("DS1")
    bands = slice(None, None, 5)  # 400, 450, ..., 700 nm: a quick training is all this test needs
    m = Measurement(p.theta_i, p.theta_r, evaluate_inplane(SPECTRAL, p.theta_i, p.theta_r)[:, bands],
                    wavelengths_nm=WL[bands], name="synthetic")
    trained = mlp.train_mlp(m, mlp.TrainingConfig(epochs=1, batch_size=2048))
    art = write_artifact(tmp_path / "s-mlp.brdfx", name="s-mlp", kind="mlp", onnx_bytes=trained.onnx_bytes(),
                         signature="in-plane", model=trained.model_dict(), metrics={}, provenance=PROVENANCE)
    files = export(art, ["all"], tmp_path / "out")
    assert sorted(f.name for f in files) == ["artifact.json", "model.onnx", "s-mlp_inplane.exr"]
    assert "supports no mtlx, usd export" in caplog.text
    _, ch = _read(tmp_path / "out" / "s-mlp_inplane.exr")
    model = load(art)
    ti, tr, lam = np.array([-40.0, 0.0, 25.0]), np.array([-40.0, 10.0, -5.0]), np.array([430.0, 550.0, 690.0])
    got = [ch[channel_name(w)][int(a) + 60, int(b) + 60] for a, b, w in zip(ti, tr, lam)]
    np.testing.assert_allclose(got, model.evaluate_inplane(ti, tr, lam)[:, 0], rtol=1e-6)
    with pytest.raises(Exception, match="needs an ABC artifact"):
        export(art, ["usd"], tmp_path / "out2")
    assert not (tmp_path / "out2").exists()


def test_rendering_a_spectral_artifact_matches_its_exact_rgb_conversion(exported, tmp_path):
    """brdfx.render.quick evaluates a spectral model per wavelength and applies Eq. 2; the RGB ABC of the
    same parameters (exact, the lobe shape being shared) must give the same picture."""
    from brdfx.converters.source import spectral_to_rgb_parameters
    from brdfx.render.quick import sphere_radiance

    art, _ = exported
    rgb = write_abc_artifact(spectral_to_rgb_parameters(SPECTRAL), tmp_path / "rgb.brdfx", name="rgb")
    spectral_img = sphere_radiance(load(art), size=24)
    rgb_img = sphere_radiance(load(rgb), size=24)
    np.testing.assert_allclose(spectral_img, rgb_img, rtol=2e-4, atol=1e-6)
    assert spectral_img.max() > 10 * spectral_img.min()
