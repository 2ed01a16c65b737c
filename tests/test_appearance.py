"""Appearance metrics (brdfx.model.appearance) against published data and colour-science, and the fit's report."""

from pathlib import Path

import numpy as np
import pytest

from brdfx.model.appearance import (ASPECULAR_DEG, SRGB_TO_XYZ, ciede2000, display_srgb, find_geometries, lab_to_xyz,
                                    multi_angle_comparison, multi_angle_geometries, rgb_lab, spectral_lab,
                                    spectral_lab_weights, xyz_to_lab)

SHARMA = np.loadtxt(Path(__file__).parent / "data" / "sharma2005_ciede2000.csv", delimiter=",", comments="#",
                    skiprows=4)


def test_ciede2000_reproduces_the_34_pairs_of_sharma_2005():
    assert SHARMA.shape == (34, 7)
    got = ciede2000(SHARMA[:, :3], SHARMA[:, 3:6])
    np.testing.assert_allclose(got, SHARMA[:, 6], atol=5e-5)  # the table's 4 decimals
    np.testing.assert_allclose(ciede2000(SHARMA[:, 3:6], SHARMA[:, :3]), got, rtol=1e-12)  # symmetric
    assert np.all(ciede2000(SHARMA[:, :3], SHARMA[:, :3]) == 0.0)


def test_ciede2000_and_cielab_agree_with_colour_science():
    import colour

    rng = np.random.default_rng(7)
    lab1 = np.column_stack([rng.uniform(0, 100, 2000), rng.uniform(-80, 80, 2000), rng.uniform(-80, 80, 2000)])
    lab2 = lab1 + rng.normal(0, 4, lab1.shape)
    np.testing.assert_allclose(ciede2000(lab1, lab2), colour.delta_E(lab1, lab2, method="CIE 2000"), atol=1e-9)
    f = rng.uniform(0.0, 0.4, (500, 3))
    d65 = colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"]
    theirs = colour.XYZ_to_Lab(colour.RGB_to_XYZ(np.pi * f, "sRGB"), d65)
    # the standard's printed 4-digit matrix against colour-science's derived one: 0.01 in L*a*b*
    np.testing.assert_allclose(rgb_lab(f), theirs, atol=0.02)


def test_a_perfect_diffuser_is_white_and_lab_inverts():
    np.testing.assert_allclose(rgb_lab(np.full(3, 1.0 / np.pi)), [100.0, 0.0, 0.0], atol=1e-9)
    lab = rgb_lab(np.array([[0.01, 0.02, 0.3], [2.0, 1.0, 0.5], [1e-5, 0.0, 0.0]]))
    white = SRGB_TO_XYZ.sum(axis=1)
    np.testing.assert_allclose(xyz_to_lab(lab_to_xyz(lab, white), white), lab, atol=1e-9)
    shown = display_srgb(lab)
    assert shown.shape == (3, 3) and shown.min() >= 0.0 and shown.max() <= 1.0 + 1e-12


@pytest.mark.filterwarnings("ignore::colour.utilities.ColourRuntimeWarning")
def test_spectral_colour_uses_d65_and_the_10_degree_observer():
    import colour

    wl = np.arange(400.0, 701.0, 10.0)
    weights = spectral_lab_weights(wl)
    np.testing.assert_allclose(spectral_lab(np.full(len(wl), 1.0 / np.pi), weights), [100.0, 0.0, 0.0], atol=1e-9)
    # a reflectance spectrum through colour-science's own integration, same observer and illuminant
    refl = 0.2 + 0.6 / (1.0 + np.exp(-(wl - 580.0) / 20.0))
    sd = colour.SpectralDistribution(dict(zip(wl, refl)))
    cmfs = colour.MSDS_CMFS["CIE 1964 10 Degree Standard Observer"]
    xyz = colour.sd_to_XYZ(sd, cmfs, colour.SDS_ILLUMINANTS["D65"], method="Integration", shape=colour.SpectralShape(400, 700, 10)) / 100
    white = colour.sd_to_XYZ(colour.SpectralDistribution(dict(zip(wl, np.ones(len(wl))))), cmfs,
                             colour.SDS_ILLUMINANTS["D65"], method="Integration",
                             shape=colour.SpectralShape(400, 700, 10)) / 100
    np.testing.assert_allclose(spectral_lab(refl / np.pi, weights), xyz_to_lab(xyz, white), atol=1e-6)


def test_the_trade_geometries_in_the_papers_convention():
    ti, tr = multi_angle_geometries()
    assert ASPECULAR_DEG == (-15.0, 15.0, 25.0, 45.0, 75.0)  # 110° lies outside ±60°
    np.testing.assert_array_equal(ti, 45.0)
    np.testing.assert_array_equal(tr, [60.0, 30.0, 20.0, 0.0, -30.0])
    rows = find_geometries(np.array([45.0, 45.0, 10.0, 45.0, 45.0, 45.0]), np.array([0.0, 60.0, 0.0, 20.0, 30.0, -30.0]))
    np.testing.assert_array_equal(rows, [1, 4, 3, 0, 5])
    assert find_geometries(np.array([30.0]), np.array([30.0])) is None


def test_multi_angle_comparison_reports_each_geometry():
    ref = np.tile([0.05, 0.02, 0.01], (5, 1))
    out = multi_angle_comparison(ref, ref * 1.1, rgb_lab)
    assert [g["aspecular_deg"] for g in out["geometries"]] == list(ASPECULAR_DEG)
    assert out["delta_e00_max"] == pytest.approx(out["delta_e00_mean"]) and out["delta_e00_mean"] > 0.5
    assert multi_angle_comparison(ref, ref, rgb_lab)["delta_e00_max"] == 0.0


@pytest.mark.filterwarnings("ignore::colour.utilities.ColourRuntimeWarning")
def test_cached_lab_weights_are_the_bits_colour_science_gives(tmp_path, monkeypatch):
    """A spectral fit's colour needs colour-science's D65 and 10° tables once per grid; after that the cache (JSON,
    every float64 bit) serves them: the same bits as a fresh computation on this machine."""
    from brdfx import cache
    from brdfx.measurement.core import DEFAULT_WAVELENGTHS_NM

    monkeypatch.setenv("BRDFX_CACHE", str(tmp_path))
    first = cache.spectral_lab_weights(DEFAULT_WAVELENGTHS_NM)
    assert list((tmp_path / "derived").glob("lab-weights-d65-10-*.json"))
    again = cache.spectral_lab_weights(DEFAULT_WAVELENGTHS_NM)
    exact = spectral_lab_weights(DEFAULT_WAVELENGTHS_NM)
    assert np.array_equal(first, exact) and np.array_equal(again, exact)
