"""Importers: goniospectrophotometer CSV (cropping, Eq. 13), plain CSV, dispatch, and bad input."""

import time

import numpy as np
import pytest

import brdfx.materials as catalogue
from brdfx.errors import BrdfxError, InputError
from brdfx.measurement.readers import read_gcms_csv, read_measurement, read_plain_csv
from brdfx.measurement.core import DEFAULT_WAVELENGTHS_NM, Measurement
from brdfx.measurement.plan_file import get_plan

GCMS_WAVES = np.arange(390.0, 731.0, 10.0)  # the instrument's 35 bands
FULL_ANGLES = np.arange(-80.0, 81.0, 5.0)  # the instrument's 33 angles
META = ("# instrument: Murakami GCMS-3B\n# operator: A. Tester\n# date: 2024-03-01T10:00:00Z\n"
        "# light_source: tungsten halogen\n# description: gold metallic cardboard\n# lab: Gjovik\n")


def beta_material(ti, tr, w):
    """A glossy radiance factor: diffuse part rising with wavelength plus a lobe at the mirror direction."""
    return 0.05 + 0.3 * (w - 390.0) / 340.0 + 8.0 * np.exp(-((tr - ti) ** 2) / 30.0) * (1.0 + w / 1000.0)


def beta_white(ti, tr, w):
    """A near-Lambertian N9 radiance factor, linear in theta_r (so linear interpolation is exact)."""
    return 0.78 * (1.0 + 0.001 * tr + 0.0004 * ti) * (1.0 - 0.0001 * (w - 550.0))


def grid(angles_i, angles_r):
    ti, tr = np.meshgrid(angles_i, angles_r, indexing="ij")
    return ti.reshape(-1), tr.reshape(-1)


def gcms_text(material_pairs, white_pairs, waves=GCMS_WAVES, sample="gold", meta=META):
    lines = [meta + "sample,theta_i,theta_r," + ",".join(f"{w:g}" for w in waves)]
    for sid, (ti, tr), fn in ((sample, material_pairs, beta_material), ("N9", white_pairs, beta_white)):
        vals = fn(ti[:, None], tr[:, None], waves[None, :])
        lines += [f"{sid},{a:g},{b:g}," + ",".join(repr(float(x)) for x in row) for a, b, row in zip(ti, tr, vals)]
    return "\n".join(lines) + "\n"


def plain_text(plan="DS1", waves=DEFAULT_WAVELENGTHS_NM, rgb=False):
    p = get_plan(plan)
    cols = ["r", "g", "b"] if rgb else [f"{w:g}nm" for w in waves]
    rng = np.random.default_rng(1)
    vals = rng.uniform(0.01, 3.0, (len(p), len(cols)))
    rows = [f"{a:g},{b:g}," + ",".join(repr(float(x)) for x in row) for a, b, row in zip(p.theta_i, p.theta_r, vals)]
    return "theta_i,theta_r," + ",".join(cols) + "\n" + "\n".join(rows) + "\n", p, vals


def test_gcms_crops_to_60_degrees_and_400_700_nm_and_applies_eq13(tmp_path):
    pairs = grid(FULL_ANGLES, FULL_ANGLES)
    path = tmp_path / "gold.csv"
    path.write_text(gcms_text(pairs, pairs))
    m = read_gcms_csv(path)
    assert len(m) == 25 * 25 and m.is_spectral
    assert np.array_equal(m.wavelengths_nm, DEFAULT_WAVELENGTHS_NM)
    assert m.theta_i.min() == -60 and m.theta_r.max() == 60
    w = DEFAULT_WAVELENGTHS_NM[None, :]
    ti, tr = m.theta_i[:, None], m.theta_r[:, None]
    expected = 0.79 / np.pi * beta_material(ti, tr, w) / beta_white(ti, tr, w)  # Eq. 13, same geometry
    np.testing.assert_allclose(m.values, expected, rtol=1e-13)
    assert type(m.name) is str and repr(m.name) == "'gold'"  # not numpy's str_ (shown by brdfx info)
    assert type(m.provenance["sample"]["id"]) is str
    prov = m.provenance
    assert prov["source"] == "imported" and prov["file"] == "gold.csv" and prov["format"] == "gcms-csv"
    assert prov["instrument"]["name"] == "Murakami GCMS-3B" and prov["operator"] == "A. Tester"
    assert prov["started"] == "2024-03-01T10:00:00Z" and prov["sample"]["description"] == "gold metallic cardboard"
    assert prov["notes"] == "lab: Gjovik"
    steps = " | ".join(prov["processing"])
    assert "cropped to |theta_i|, |theta_r| <= 60° (625 of 1089" in steps
    assert "cropped to 400-700 nm (31 of 35 bands)" in steps
    assert "Eq. 13 with Munsell N9 0.79: beta_N9 at the same geometry for 625 pairs" in steps
    rw = m.reference_white
    assert rw["name"] == "Munsell N9" and rw["reflectance"] == 0.79 and "Eq. 13" in rw["equation"]
    assert np.asarray(rw["values"]).shape == (625, 31) and len(rw["theta_i_deg"]) == 625
    np.testing.assert_allclose(np.asarray(rw["values"])[:, 0], beta_white(np.asarray(rw["theta_i_deg"]),
                               np.asarray(rw["theta_r_deg"]), 400.0), rtol=1e-15)


def test_gcms_import_round_trips_through_meas_with_schema_valid_provenance(tmp_path):
    pairs = grid(np.arange(-70.0, 71.0, 10.0), np.arange(-70.0, 71.0, 10.0))
    path = tmp_path / "small.csv"
    path.write_text(gcms_text(pairs, pairs))
    m = read_measurement(path)
    assert len(m) == 13 * 13
    assert Measurement.load(m.save(tmp_path / "small.meas")) == m


def test_gcms_export_of_the_simulated_gold_reads_back_as_the_simulation(tmp_path):
    """The virtual instrument's readings (beta = pi f beta_N9 / 0.79, N9 read once at 45°/0°) written in the
    instrument's full shape (390-730 nm, grazing rows to crop) import to the simulated BRDF itself."""
    from brdfx.materials.simulated import simulate

    m = simulate("gold")
    rw = m.reference_white
    beta_n9 = np.asarray(rw["values"][0])
    pad = lambda x: np.concatenate([[x[0]], x, [x[-1]] * 3])  # 390 and 710-730 nm: bands to crop
    rows = [f"gold,{a:g},{b:g}," + ",".join(repr(float(x)) for x in pad(np.pi * f * beta_n9 / 0.79))
            for a, b, f in zip(m.theta_i, m.theta_r, m.values)]
    rows += [f"gold,{a:g},{b:g}," + ",".join(["1.5"] * 35) for a, b in ((70, 70), (-80, 80), (0, 75))]
    rows.append(f"N9,{rw['theta_i_deg'][0]:g},{rw['theta_r_deg'][0]:g}," + ",".join(repr(float(x)) for x in pad(beta_n9)))
    path = tmp_path / "gold-gcms.csv"
    path.write_text(META + "sample,theta_i,theta_r," + ",".join(f"{w:g}" for w in GCMS_WAVES) + "\n"
                    + "\n".join(rows) + "\n")
    back = read_measurement(path)
    assert np.array_equal(back.theta_i, m.theta_i) and np.array_equal(back.theta_r, m.theta_r)
    np.testing.assert_allclose(back.values, m.values, rtol=1e-12, atol=1e-300)
    assert "(909 of 912 material rows, 1 of 1 N9 rows)" in back.provenance["processing"][0]
    assert "same geometry for 1 pairs, interpolated at the same theta_i for 36, mean of all N9 rows for 872" \
        in back.provenance["processing"][2]


def test_gcms_reference_white_rules_same_geometry_interpolated_and_mean(tmp_path):
    material = grid(np.arange(-60.0, 61.0, 5.0), np.arange(-60.0, 61.0, 5.0))
    white = grid(np.arange(-60.0, 61.0, 10.0), np.arange(-60.0, 61.0, 10.0))  # N9 on a coarser grid
    path = tmp_path / "coarse-white.csv"
    path.write_text(gcms_text(material, white, waves=np.arange(400.0, 701.0, 10.0), meta=""))
    m = read_measurement(path)
    w = DEFAULT_WAVELENGTHS_NM[None, :]
    ti, tr = m.theta_i[:, None], m.theta_r[:, None]
    on_white_ti = (m.theta_i % 10 == 0)[:, None]
    wti, wtr = white
    mean_white = beta_white(wti[:, None], wtr[:, None], w).mean(axis=0)
    # rule 1 and 2: at an N9 incident angle beta_N9 is linear in theta_r, so interpolation is exact
    beta_n9 = np.where(on_white_ti, beta_white(ti, tr, w), mean_white)
    np.testing.assert_allclose(m.values, 0.79 / np.pi * beta_material(ti, tr, w) / beta_n9, rtol=1e-12)
    assert ("beta_N9 at the same geometry for 169 pairs, interpolated at the same theta_i for 156, "
            "mean of all N9 rows for 300") in m.provenance["processing"][2]
    assert "instrument" in m.provenance and m.provenance["instrument"]["reference_white"] == "Munsell N9 (0.79)"


def test_gcms_reference_reflectance_from_metadata(tmp_path):
    pairs = grid(np.arange(-10.0, 11.0, 5.0), np.arange(-10.0, 11.0, 5.0))
    path = tmp_path / "r.csv"
    path.write_text(gcms_text(pairs, pairs, meta="# reference_reflectance: 0.7866\n"))
    m = read_gcms_csv(path)
    w = DEFAULT_WAVELENGTHS_NM[None, :]
    ti, tr = m.theta_i[:, None], m.theta_r[:, None]
    np.testing.assert_allclose(m.values, 0.7866 / np.pi * beta_material(ti, tr, w) / beta_white(ti, tr, w),
                               rtol=1e-13)
    assert m.reference_white["reflectance"] == 0.7866 and "notes" not in m.provenance


def test_plain_csv_spectral_and_rgb(tmp_path):
    text, p, vals = plain_text()
    path = tmp_path / "sample-7.csv"
    path.write_text(text)
    m = read_plain_csv(path)
    assert m.name == "sample-7" and np.array_equal(m.values, vals)  # repr floats: bit-exact
    assert np.array_equal(m.theta_i, p.theta_i) and np.array_equal(m.wavelengths_nm, DEFAULT_WAVELENGTHS_NM)
    assert m.provenance["format"] == "plain-csv" and m.provenance["file"] == "sample-7.csv"
    assert get_plan("DS4").select(m).values.shape == (6, 31)
    text, p, vals = plain_text("DS3", rgb=True)
    path = tmp_path / "rgb.csv"
    path.write_text("# sample: my-paint\n# operator: me\n" + text.replace("r,g,b", "R,G,B"))
    m = read_measurement(path)
    assert m.channels == ("R", "G", "B") and m.name == "my-paint" and m.provenance["operator"] == "me"
    np.testing.assert_array_equal(m.values, vals)


def test_dispatch_reads_meas_documents_by_extension_and_content(tmp_path):
    text, _, _ = plain_text("DS2", rgb=True)
    (tmp_path / "a.csv").write_text(text)
    m = read_measurement(tmp_path / "a.csv")
    assert read_measurement(m.save(tmp_path / "a.meas")) == m
    (tmp_path / "a.json").write_text((tmp_path / "a.meas").read_text())
    assert read_measurement(tmp_path / "a.json") == m
    assert catalogue.load(str(tmp_path / "a.csv")) == m


def best_time(fn, repeat=3):
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def test_import_is_fast(tmp_path):
    """Within a few times numpy's own C parser on the same numbers (the machine is shared, so the
    absolute bound is loose; unloaded, a 909 x 31 file imports in about 0.01 s)."""
    text, _, _ = plain_text()
    path = tmp_path / "ds1.csv"
    path.write_text(text)
    ours = best_time(lambda: read_measurement(path))
    numpy_parser = best_time(lambda: np.loadtxt(path, delimiter=",", skiprows=1))
    assert ours < max(3.0 * numpy_parser, 0.03) and ours < 1.0
    pairs = grid(FULL_ANGLES, FULL_ANGLES)
    gpath = tmp_path / "g.csv"
    gpath.write_text(gcms_text(pairs, pairs))  # 2 x 1089 rows x 35 bands
    assert best_time(lambda: read_measurement(gpath)) < max(3.0 * 2.4 * numpy_parser, 0.1)


# -- bad input -------------------------------------------------------------------------------------

GOOD_PLAIN = "theta_i,theta_r,r,g,b\n0,0,1,1,1\n0,10,0.5,0.5,0.5\n10,10,2,2,2\n"
GOOD_GCMS_HEAD = "sample,theta_i,theta_r," + ",".join(f"{w:g}" for w in GCMS_WAVES) + "\n"


def gcms_row(sample, ti, tr, value="0.5", n=35):
    return f"{sample},{ti},{tr}," + ",".join([value] * n) + "\n"


BAD = {
    "empty": (b"", "empty"),
    "blank": (b"\n \n", "empty"),
    "comments-only": (b"# operator: x\n", "no header"),
    "header-only": (b"theta_i,theta_r,r,g,b\n", "no data rows"),
    "garbage": (bytes(range(256)) * 8, "binary data"),
    "latin1": ("# operator: Søle\ntheta_i,theta_r,r,g,b\n0,0,1,1,1\n".encode("latin-1"), "line 1: not UTF-8"),
    "utf16": (GOOD_PLAIN.encode("utf-16"), "UTF-16"),
    "unknown-header": (b"angle_in,angle_out,r,g,b\n0,0,1,1,1\n", "unrecognised file"),
    "missing-theta_r": (b"theta_i,r,g,b\n0,1,1,1\n", "missing column 'theta_r'"),
    "no-values": (b"theta_i,theta_r\n0,0\n", "no value columns"),
    "partial-rgb": (b"theta_i,theta_r,r,g\n0,0,1,1\n", "exactly r,g,b"),
    "bad-wavelength-name": (b"theta_i,theta_r,400,410\n0,0,1,1\n", "column '400' is not a wavelength"),
    "non-uniform-grid": (b"theta_i,theta_r,400nm,410nm,430nm\n0,0,1,1,1\n", "uniform steps"),
    "ragged": (b"theta_i,theta_r,r,g,b\n0,0,1,1,1\n0,5,1,1\n", "line 3: 4 fields"),
    "non-numeric": (b"theta_i,theta_r,r,g,b\n0,0,1,1,1\n0,5,1,abc,1\n", "line 3: column 'g': 'abc' is not a number"),
    "empty-cell": (b"theta_i,theta_r,r,g,b\n0,0,1,,1\n", "line 2: column 'g': empty"),
    "nan": (b"theta_i,theta_r,r,g,b\n0,0,1,1,1\n# c\n0,5,1,nan,1\n", "line 4: column 'g' is nan"),
    "inf-angle": (b"theta_i,theta_r,r,g,b\n0,inf,1,1,1\n", "line 2: column 'theta_r' is inf"),
    "negative": (b"theta_i,theta_r,r,g,b\n0,0,1,1,1\n0,5,1,1,-0.2\n", "line 3: column 'b' is negative"),
    "beyond-90": (b"theta_i,theta_r,r,g,b\n95,0,1,1,1\n", "line 2: theta_i = 95° is beyond ±90°"),
    "duplicate": (b"theta_i,theta_r,r,g,b\n0,0,1,1,1\n0,5,1,1,1\n0,0,2,2,2\n",
                  "line 4: duplicate pair theta_i=0, theta_r=0 (first on line 2)"),
    "gcms-5nm": (("sample,theta_i,theta_r," + ",".join(f"{w:g}" for w in np.arange(400, 701, 5)) + "\n"
                  + gcms_row("x", 0, 0, n=61)).encode(), "10 nm steps"),
    "gcms-short-range": (("sample,theta_i,theta_r," + ",".join(f"{w:g}" for w in np.arange(420, 701, 10)) + "\n"
                          + gcms_row("x", 0, 0, n=29)).encode(), "do not cover 400-700 nm"),
    "gcms-no-white": ((GOOD_GCMS_HEAD + gcms_row("gold", 0, 0)).encode(), "no Munsell N9 reference-white rows"),
    "gcms-only-white": ((GOOD_GCMS_HEAD + gcms_row("N9", 0, 0)).encode(), "no material rows"),
    "gcms-two-materials": ((GOOD_GCMS_HEAD + gcms_row("gold", 0, 0) + gcms_row("cn", 0, 5) + gcms_row("N9", 0, 0)
                            ).encode(), "more than one material (cn, gold)"),
    "gcms-empty-sample": ((GOOD_GCMS_HEAD + gcms_row("", 0, 0) + gcms_row("N9", 0, 0)).encode(),
                          "line 2: column 'sample' is empty"),
    "gcms-zero-white": ((GOOD_GCMS_HEAD + gcms_row("gold", 0, 0) + gcms_row("N9", 0, 0, value="0")).encode(),
                        "line 3: the N9 radiance factor is 0 at 400 nm"),
    "gcms-all-grazing": ((GOOD_GCMS_HEAD + gcms_row("gold", 70, 70) + gcms_row("N9", 0, 0)).encode(),
                         "no material rows with |theta_i|, |theta_r| <= 60°"),
    "gcms-duplicate-white": ((GOOD_GCMS_HEAD + gcms_row("gold", 0, 0) + gcms_row("N9", 0, 0) + gcms_row("N9", 0, 0)
                              ).encode(), "line 4: duplicate pair"),
    "gcms-bad-reflectance": (("# reference_reflectance: 79%\n" + GOOD_GCMS_HEAD + gcms_row("gold", 0, 0)
                              + gcms_row("N9", 0, 0)).encode(), "must be a number in (0, 1]"),
    "gcms-columns-order": (b"theta_r,sample,theta_i,400\nx,0,0,1\n", "unrecognised file"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_one_line_naming_file_and_problem(tmp_path, case):
    data, message = BAD[case]
    path = tmp_path / f"{case}.csv"
    path.write_bytes(data)
    with pytest.raises(BrdfxError) as err:
        read_measurement(path)
    text = str(err.value)
    assert str(path) in text and message in text and "\n" not in text and isinstance(err.value, InputError)
    with pytest.raises(BrdfxError, match=f"{case}.csv"):
        catalogue.load(str(path))


def test_format_readers_refuse_the_other_layout(tmp_path):
    path = tmp_path / "plain.csv"
    path.write_text(GOOD_PLAIN)
    with pytest.raises(BrdfxError, match="missing column 'sample'"):
        read_gcms_csv(path)
    path.write_text(GOOD_GCMS_HEAD + gcms_row("gold", 0, 0) + gcms_row("N9", 0, 0))
    with pytest.raises(BrdfxError, match="must start with theta_i,theta_r"):
        read_plain_csv(path)


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(BrdfxError, match="no such file"):
        read_measurement(tmp_path / "nothing.csv")
    with pytest.raises(BrdfxError, match="not a file"):
        read_measurement(tmp_path)
