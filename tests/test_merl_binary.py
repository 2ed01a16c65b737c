"""MERL .binary tables: layout and index mapping of BRDFRead.cpp, writer, in-plane query (Section 3.2), bad files."""

import shutil
import time

import numpy as np
import pytest

import brdfx.materials as catalogue

import brdfx.materials.merl_nbrdf as merl
import brdfx.measurement.merl_binary as mb
from brdfx.model.geometry import directions_from_half_diff, half_diff_angles
from brdfx.errors import BrdfxError
from brdfx.model.geometry import inplane_directions
from brdfx.measurement.readers import read_measurement
from brdfx.model.plans import glossy_mask
from brdfx.measurement.plan_file import get_plan

MATERIAL = "gold-metallic-paint"
N = 90 * 90 * 180


def nbrdf(l, v):
    return merl.nbrdf_evaluate(MATERIAL, l, v)


@pytest.fixture(scope="module")
def gold_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("merl") / f"{MATERIAL}.binary"
    t = time.perf_counter()
    mb.write_merl_binary(path, nbrdf)
    assert time.perf_counter() - t < 60  # 3.5-12 s measured on the shared 2-core machine, mostly the network
    return path


@pytest.fixture(scope="module")
def gold_table(gold_file):
    return mb.read_merl_binary(gold_file)


def raw_table(values):
    """A MERL file built by hand (independent of the writer): header, then R, G, B blocks."""
    return np.array([90, 90, 180], "<i4").tobytes() + np.asarray(values, "<f8").tobytes()


def test_file_layout_and_index_mapping_follow_brdfread_cpp(tmp_path):
    i, j, k = np.meshgrid(np.arange(90), np.arange(90), np.arange(180), indexing="ij")
    code = (1 + k + 1000 * j + 1000_000 * i).reshape(-1).astype(np.float64)  # value names its bin
    path = tmp_path / "coded.binary"
    path.write_bytes(raw_table(np.concatenate([code, 2 * code, 3 * code])))
    assert path.stat().st_size == mb.EXPECTED_BYTES == 34_992_012
    table = mb.read_merl_binary(path)
    def polar(deg, azimuth_deg=0.0):
        t, p = np.radians(deg), np.radians(azimuth_deg)
        return [np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)]

    l = np.array([polar(0), polar(30.5), polar(30.5, 90), polar(50.5)])
    v = np.array([polar(0), polar(-30.5), polar(-30.5, 90), polar(-10.5)])
    # by hand: (theta_h, theta_d, phi_d) = (0,0,0), (0,30.5°,0), (0,30.5°,90°), (20°,30.5°,0)
    # -> indices (0,0,0), (0,30,0), (0,30,90), (int(sqrt(20/90)*90) = 42, 30, 0)
    bins = [(0, 0, 0), (0, 30, 0), (0, 30, 90), (42, 30, 0)]
    expected = np.array([1 + k + 1000 * j + 1000_000 * i for i, j, k in bins], dtype=float)
    got = table.evaluate(l, v)
    np.testing.assert_allclose(got, expected[:, None] * np.array([1, 2, 3]) * mb.CHANNEL_SCALE, rtol=1e-15)
    assert table.evaluate([[0.6, 0, -0.8]], [[0, 0, 1.0]]).tolist() == [[0.0, 0.0, 0.0]]  # below the horizon


def test_index_mapping_edges():
    th, td, pd = mb.bin_indices(np.array([0.0, -1e-9, np.pi / 2, (np.pi / 2) * (10 / 90) ** 2 * (1 + 1e-12)]),
                                np.array([0.0, np.pi / 4, np.pi / 2, 2.0]),
                                np.array([0.0, -np.pi / 2, np.pi, -1e-12]))
    assert th.tolist() == [0, 0, 89, 10]
    assert td.tolist() == [0, 45, 89, 89]
    assert pd.tolist() == [0, 90, 179, 179]  # phi_d -> phi_d + pi for negative phi_d (reciprocity)


def test_bin_centres_round_trip_exactly():
    th, td, pd = mb.bin_centres()
    TH, TD, PD = np.meshgrid(th, td, pd, indexing="ij")
    l, v = directions_from_half_diff(TH.reshape(-1), TD.reshape(-1), PD.reshape(-1))
    np.testing.assert_allclose(np.linalg.norm(l, axis=1), 1.0, atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-14)
    back = half_diff_angles(l, v)
    got = mb.bin_indices(*back)
    want = np.meshgrid(np.arange(90), np.arange(90), np.arange(180), indexing="ij")
    for g, w in zip(got, want):
        assert np.array_equal(g, w.reshape(-1))
    np.testing.assert_allclose(back[0], TH.reshape(-1), atol=1e-12)
    np.testing.assert_allclose(back[1], TD.reshape(-1), atol=1e-12)


def test_written_table_holds_the_function_at_bin_centres(gold_file, gold_table):
    assert gold_file.stat().st_size == mb.EXPECTED_BYTES
    raw = np.fromfile(gold_file, "<f8", offset=12).reshape(3, 90, 90, 180)
    assert np.all(raw[:, :, 0, :] >= 0)  # theta_d ~ 0: always above the horizon
    assert np.all(raw[:, -1, -1, :] == -1.0) and np.isnan(gold_table.rgb[:, -1, -1, :]).all()  # below: no data
    rng = np.random.default_rng(3)
    l = rng.normal(size=(2000, 3))
    v = rng.normal(size=(2000, 3))
    l[:, 2], v[:, 2] = np.abs(l[:, 2]), np.abs(v[:, 2])
    l /= np.linalg.norm(l, axis=1, keepdims=True)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    i, j, k = mb.bin_indices(*half_diff_angles(l, v))
    th, td, pd = mb.bin_centres()
    lc, vc = directions_from_half_diff(th[i], td[j], pd[k])
    got = gold_table.evaluate(l, v)
    ok = np.isfinite(got).all(axis=1)
    assert ok.mean() > 0.7
    np.testing.assert_allclose(got[ok], nbrdf(lc[ok], vc[ok]), rtol=1e-10)


def test_inplane_query_matches_the_network_within_quantisation(gold_file, gold_table):
    m = gold_table.inplane_measurement("DS1")
    p = get_plan("DS1")
    assert len(m) == len(p) == 909 and m.channels == ("R", "G", "B")
    assert np.array_equal(m.theta_i, p.theta_i) and np.array_equal(m.theta_r, p.theta_r)
    ref = nbrdf(*inplane_directions(p.theta_i, p.theta_r))
    rel = np.abs(m.values - ref) / ref
    glossy = glossy_mask(p.theta_i, p.theta_r)
    # measured: glossy region median 0.6 %, max 5.1 %; elsewhere median 2.3 %, 99th pct 9.9 %, max 21 %
    # (blue channel at theta_d on a bin edge, half a bin from the stored centre)
    assert np.median(rel[glossy]) < 0.015 and rel[glossy].max() < 0.08
    assert np.median(rel[~glossy]) < 0.04 and np.percentile(rel[~glossy], 99) < 0.15 and rel.max() < 0.3
    prov = m.provenance
    assert prov["source"] == "imported" and prov["format"] == "merl-binary"
    assert prov["file"] == f"{MATERIAL}.binary" and prov["plan"] == "DS1" and m.name == MATERIAL
    assert "Section 3.2" in prov["processing"][0] and "1.15/1500" in prov["processing"][1]
    assert read_measurement(gold_file) == m == catalogue.load(str(gold_file))
    assert len(gold_table.inplane_measurement("DS3")) == 53


def test_merl_file_recognised_by_content_and_no_data_pairs_left_out(tmp_path, gold_file):
    path = tmp_path / "copy.dat"
    shutil.copyfile(gold_file, path)
    data = np.memmap(path, "<f8", mode="r+", offset=12, shape=(3, 90, 90, 180))
    data[:, 0] = -1.0  # no data in the first theta_h bin: the mirror pairs theta_r = theta_i
    data.flush()
    del data
    m = read_measurement(path)
    assert len(m) == 909 - 25 and not np.any(m.theta_i == m.theta_r)
    assert "left out 25 pairs whose bins have no data" in m.provenance["processing"]


@pytest.mark.parametrize("content,message", [
    (b"", "this file has 0 bytes"),
    (b"\x5a\x00\x00\x00", "this file has 4 bytes"),
    (np.array([90, 90, 180], "<i4").tobytes() + b"\0" * 800, "is 34992012 bytes"),
    (np.array([90, 90, 360], "<i4").tobytes() + b"\0" * 80, "dimensions 90x90x360, expected 90x90x180"),
    (np.array([180, 90, 90], "<i4").tobytes() + b"\0" * (mb.EXPECTED_BYTES - 12), "dimensions 180x90x90"),
    (np.array([90, 90, 180], "<i4").tobytes() + b"\0" * (mb.EXPECTED_BYTES - 12) + b"x", "this file has 34992013"),
])
def test_bad_merl_files(tmp_path, content, message):
    path = tmp_path / "bad.binary"
    path.write_bytes(content)
    with pytest.raises(BrdfxError) as err:
        mb.read_merl_binary(path)
    assert str(path) in str(err.value) and message in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(BrdfxError, match="bad.binary"):
        catalogue.load(str(path))


def test_nan_in_table_is_refused(tmp_path):
    values = np.zeros(3 * N)
    values[N + 5] = np.nan
    path = tmp_path / "nan.binary"
    path.write_bytes(raw_table(values))
    with pytest.raises(BrdfxError, match=r"nan.binary: NaN or infinite value in channel G at bin \(theta_h 0, "
                                         r"theta_d 0, phi_d 5\)"):
        mb.read_merl_binary(path)


def test_writer_refuses_non_finite_values_and_writes_nothing(tmp_path):
    path = tmp_path / "w.binary"
    with pytest.raises(BrdfxError, match="NaN or infinite"):
        mb.write_merl_binary(path, lambda l, v: np.full((len(l), 3), np.nan))
    assert list(tmp_path.iterdir()) == []
