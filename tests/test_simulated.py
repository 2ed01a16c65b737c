"""The simulated packaging prints: physics against independent formulas, the virtual instrument, provenance."""

import numpy as np
import pytest

import brdfx.materials.simulated as simulated
from brdfx.model.abc import fresnel
from brdfx.errors import BrdfxError
from brdfx.model.geometry import inplane_directions
from brdfx.measurement.core import DEFAULT_WAVELENGTHS_NM, Measurement
from brdfx.model.plans import glossy_mask
from brdfx.documents import schema_errors

W = DEFAULT_WAVELENGTHS_NM


def _at(m, ti, tr):
    return m.values[np.flatnonzero((m.theta_i == ti) & (m.theta_r == tr))[0]]


@pytest.mark.parametrize("name", simulated.MATERIALS)
def test_measurement_shape_units_and_labels(name):
    m = simulated.simulate(name)
    assert isinstance(m, Measurement) and m.values.shape == (909, 31)
    assert np.array_equal(m.wavelengths_nm, W) and m.units == "1/sr"
    assert np.all(np.isfinite(m.values)) and np.all(m.values >= 0)
    assert m.provenance["source"] == "simulated" and m.provenance["simulated"] is True
    assert "SIMULATED" in m.provenance["sample"]["description"]
    assert m.provenance["instrument"]["noise_model"] == simulated.NOISE_MODEL
    assert m.reference_white["reflectance"] == 0.79 and "Eq. 13" in m.reference_white["equation"]
    small = simulated.simulate(name, "DS4")  # same provenance and reference white; validating 909 x 31 is slow
    assert small.provenance["plan"] == "DS4" and schema_errors(small.to_document(), "measurement") == []
    assert simulated.simulate(name) is m  # cached
    with pytest.raises(ValueError):
        m.values[0, 0] = 1.0  # the cached measurement is read-only


def test_round_trips_through_a_file(tmp_path):
    m = simulated.simulate("gonio", "DS4")
    assert Measurement.load(m.save(tmp_path / "gonio.meas")) == m


def test_unknown_name_lists_the_four():
    with pytest.raises(BrdfxError, match="gold, gonio, cn, mag"):
        simulated.simulate("silver")
    with pytest.raises(BrdfxError, match="gold, gonio, cn, mag"):
        simulated.simulate_brdf("silver", [[0, 0, 1]], [[0, 0, 1]])
    with pytest.raises(BrdfxError, match="unknown plan"):
        simulated.simulate("gold", "DS9")
    with pytest.raises(BrdfxError, match="by name"):
        simulated.simulate("gold", ["DS1"])


def test_conductor_fresnel_against_independent_formulas():
    n, k = simulated.gold_refractive_index(W)
    normal = ((n - 1) ** 2 + k ** 2) / ((n + 1) ** 2 + k ** 2)
    np.testing.assert_allclose(simulated.conductor_fresnel(np.ones(1), n, k), normal, rtol=1e-12)
    c = np.linspace(0.01, 1.0, 50)
    np.testing.assert_allclose(simulated.conductor_fresnel(c, 1.5, 0.0), fresnel(c, 1.5), rtol=1e-10)
    # Johnson & Christy's table itself: 0.4509 um -> n 1.38, k 1.914
    assert simulated.gold_refractive_index([450.9]) == pytest.approx((1.38, 1.914))


def _airy_one_layer(c0, w, n0, n1, d, n2):
    """Textbook Airy summation for one film, per polarisation (independent of the matrix method)."""
    s0 = np.sqrt(1 - c0 ** 2)
    c1 = np.sqrt(1 - (n0 * s0 / n1) ** 2)
    c2 = np.sqrt(1 - (n0 * s0 / n2) ** 2)
    beta = 2 * np.pi * n1 * d * c1 / w
    out = 0
    for r01, r12 in (((n0 * c0 - n1 * c1) / (n0 * c0 + n1 * c1), (n1 * c1 - n2 * c2) / (n1 * c1 + n2 * c2)),
                     ((n1 * c0 - n0 * c1) / (n1 * c0 + n0 * c1), (n2 * c1 - n1 * c2) / (n2 * c1 + n1 * c2))):
        R = (r01 ** 2 + r12 ** 2 + 2 * r01 * r12 * np.cos(2 * beta)) / (
            1 + (r01 * r12) ** 2 + 2 * r01 * r12 * np.cos(2 * beta))
        out = out + R / 2
    return out


def test_multilayer_reflectance_against_independent_formulas():
    c = np.array([[1.0], [0.9], [0.6]])
    bare = simulated.multilayer_reflectance(c, W, 1.5, [], 2.4)
    np.testing.assert_allclose(bare, np.broadcast_to(fresnel(c, 1.6), bare.shape), rtol=1e-10)
    one = simulated.multilayer_reflectance(c, W, 1.5, [(2.4, 310.0)], 1.58)
    np.testing.assert_allclose(one, _airy_one_layer(c, W, 1.5, 2.4, 310.0, 1.58), rtol=1e-10)
    # quarter-wave layer at normal incidence: R = ((n0 n2 - n1^2) / (n0 n2 + n1^2))^2
    quarter = simulated.multilayer_reflectance(np.ones(1), [550.0], 1.0, [(2.0, 550.0 / 8.0)], 1.5)
    assert quarter[0] == pytest.approx(((1.5 - 4.0) / (1.5 + 4.0)) ** 2, rel=1e-12)


def test_gold_peak_at_mirror_and_golden_spectrum():
    m = simulated.simulate("gold", noise=False)
    for ti in m.incident_angles:
        sel = m.theta_i == ti
        y = m.values[sel][:, 16]
        peak = m.theta_r[sel][np.argmax(y)]
        assert abs(peak - ti) <= 1.0  # the mirror direction (off-specular shift of at most one 1° step)
        assert _at(m, ti, ti)[16] >= 0.95 * y.max()
        if abs(ti) <= 45:
            half = m.theta_r[sel][y >= y.max() / 2]
            assert 10.0 <= half.max() - half.min() <= 22.0  # wide packaging-print peak (in-plane FWHM)
    spec = _at(m, -45.0, -45.0)
    assert 1.0 < spec.max() < 15.0  # Fig. 2b: O(1-10) 1/sr
    assert np.all(np.diff(spec[W >= 470]) > 0)  # rises from blue to red
    ratio = spec[W == 450][0] / spec[W == 700][0]
    assert 0.38 < ratio < 0.5  # like real gold, R(450) ~ 0.4, R(700) ~ 0.95


def test_gonio_changes_hue_with_angle():
    m = simulated.simulate("gonio")
    rgb = m.to_rgb().values
    chroma = rgb / rgb.sum(axis=1, keepdims=True)

    def c(ti, tr):
        return chroma[np.flatnonzero((m.theta_i == ti) & (m.theta_r == tr))[0]]

    assert np.linalg.norm(c(-45, -60) - c(-45, 0)) > 0.15  # Fig. 1's geometries
    assert c(0, 20)[1] > 0.4  # greenish near normal
    assert c(-45, -60)[1] < 0.3  # red-purple at wide angles
    w1 = W[np.argmax(_at(m, -45, 0))]
    w2 = W[np.argmax(_at(m, -45, -60))]
    assert abs(w1 - w2) >= 100


@pytest.mark.parametrize("name, h15, h60", [("thinfilm", 337, 89), ("colourtravel", 135, 305), ("pearl", 178, 243)])
def test_effect_finishes_are_goniochromatic(name, h15, h60):
    """CIELAB hue of the mirror reflection at 15° and 60°: each finish changes colour with angle."""
    from brdfx.model.colour import cielab_hue_deg

    m = simulated.simulate(name, noise=False)
    hue = cielab_hue_deg(np.stack([_at(m, 15.0, 15.0), _at(m, 60.0, 60.0)]), W)
    np.testing.assert_allclose(hue, [h15, h60], atol=1.0)
    assert min(abs(hue[1] - hue[0]), 360 - abs(hue[1] - hue[0])) > 50  # a hue shift, not a brightness change


def test_thin_film_is_the_airy_formula():
    """thinfilm's film reflectance against Airy's formula typed in independently (s and p, Born & Wolf 7.6.1)."""
    c0 = np.linspace(0.2, 1.0, 9)[:, None]
    n0, n1, n2, t = 1.0, simulated.THINFILM_INDEX, simulated.THINFILM_SUBSTRATE_INDEX, simulated.THINFILM_NM
    c1 = np.sqrt(1 - (n0 / n1) ** 2 * (1 - c0 ** 2))
    c2 = np.sqrt(1 - (n0 / n2) ** 2 * (1 - c0 ** 2))
    delta = 4 * np.pi * n1 * t * c1 / W
    R = 0
    for ra, rb in (((n0 * c0 - n1 * c1) / (n0 * c0 + n1 * c1), (n1 * c1 - n2 * c2) / (n1 * c1 + n2 * c2)),
                   ((n1 * c0 - n0 * c1) / (n1 * c0 + n0 * c1), (n2 * c1 - n1 * c2) / (n2 * c1 + n1 * c2))):
        e = np.exp(1j * delta)
        R = R + 0.5 * np.abs((ra + rb * e) / (1 + ra * rb * e)) ** 2
    got = simulated.multilayer_reflectance(c0, W, n0, [(n1, t)], n2)
    np.testing.assert_allclose(got, R, rtol=1e-10)


def test_prints_colours_and_body_reflectance():
    for name, check in (("cn", lambda c: c[2] > c[1] > 2 * c[0]), ("mag", lambda c: c[0] > c[2] > 2 * c[1])):
        m = simulated.simulate(name)
        diffuse = m.subset(~glossy_mask(m.theta_i, m.theta_r)).to_rgb().values.mean(axis=0)
        assert check(diffuse), (name, diffuse)
    # the varnished print at 45°/0° reproduces the ColorChecker patch (its 45/0 radiance factor)
    import colour

    patch = colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"]["cyan"]
    f = simulated.simulate("cn", noise=False)
    np.testing.assert_allclose(np.pi * _at(f, 45.0, 0.0), patch[W], rtol=1e-10)


def test_noise_is_deterministic_and_grows_toward_grazing():
    simulated.simulate.cache_clear()
    a = simulated.simulate("gold")
    simulated.simulate.cache_clear()
    b = simulated.simulate("gold")
    assert a == b and a is not b
    clean = simulated.simulate("gold", noise=False)
    rel = np.abs(a.values / clean.values - 1).mean(axis=1)
    g = 1 / np.cos(np.radians(a.theta_i)) + 1 / np.cos(np.radians(a.theta_r)) - 2
    assert rel[g > 1.5].mean() > 2 * rel[g < 0.1].mean()
    assert 0 < rel[g < 0.1].mean() < 0.02
    cn_noise = simulated.simulate("cn").values[:, 0] / simulated.simulate("cn", noise=False).values[:, 0]
    assert not np.allclose(cn_noise, a.values[:, 0] / clean.values[:, 0])  # another material, another draw


def test_noiseless_chain_is_the_physical_model_and_reciprocal():
    rng = np.random.default_rng(7)
    m = simulated.simulate("gonio", "DS2", noise=False)
    l, v = inplane_directions(m.theta_i, m.theta_r)
    np.testing.assert_allclose(m.values, simulated.simulate_brdf("gonio", l, v, W), rtol=1e-12)
    dirs = rng.normal(size=(2, 200, 3))
    dirs[..., 2] = np.abs(dirs[..., 2])
    dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
    for name in simulated.MATERIALS:
        f = simulated.simulate_brdf(name, dirs[0], dirs[1], W)
        assert np.all(np.isfinite(f)) and np.all(f >= 0)
        np.testing.assert_allclose(f, simulated.simulate_brdf(name, dirs[1], dirs[0], W), rtol=1e-10)
    below = simulated.simulate_brdf("gold", [[0.0, 0.0, -1.0]], [[0.0, 0.0, 1.0]], W)
    assert np.all(below == 0)
    with pytest.raises(BrdfxError, match="380-780"):
        simulated.simulate_brdf("gold", dirs[0], dirs[1], [300.0])


def test_catalogue_says_simulated():
    entries = simulated.catalogue()
    assert [e.name for e in entries] == ["gold", "gonio", "cn", "mag", "thinfilm", "colourtravel", "pearl"]
    assert all(e.kind == "measurement" and "SIMULATED" in e.description and "simulation" in e.source
               for e in entries)
    assert "Johnson" in entries[0].source


def test_simulate_is_fast():
    import time

    simulated.simulate("gold", "DS2")  # numpy's first-use imports happen outside the timing
    simulated.simulate.cache_clear()
    t = time.perf_counter()
    simulated.simulate("gold")
    assert time.perf_counter() - t < 0.2
