import json

import numpy as np
import pytest

from brdfx.errors import BrdfxError
from brdfx.measurement.core import DEFAULT_WAVELENGTHS_NM, Measurement


def spectral(n=5):
    rng = np.random.default_rng(0)
    return Measurement(theta_i=np.full(n, 10.0), theta_r=np.linspace(-50, 50, n),
                       values=rng.uniform(0.01, 2.0, (n, 31)) / 3.0, wavelengths_nm=DEFAULT_WAVELENGTHS_NM,
                       name="t", provenance={"source": "simulated", "operator": "me"},
                       reference_white={"name": "Munsell N9", "reflectance": 0.79})


def test_round_trip_is_exact(tmp_path):
    m = spectral()
    path = m.save(tmp_path / "a.meas")
    back = Measurement.load(path)
    assert back == m
    assert np.array_equal(back.values, m.values)  # bit-exact
    assert back.channels[0] == "400nm" and back.is_spectral


@pytest.mark.parametrize("change,msg", [
    (dict(values=np.full((5, 31), np.nan)), "NaN"),
    (dict(values=-np.ones((5, 31))), "negative"),
    (dict(theta_r=np.array([0, 0, 1, 2, 3.0])), "duplicate"),
    (dict(theta_i=np.full(5, 95.0)), "±90"),
    (dict(wavelengths_nm=np.arange(400.0, 700.0, 10.0)), "channels"),
])
def test_bad_measurements_are_refused(change, msg):
    base = dict(theta_i=np.full(5, 10.0), theta_r=np.linspace(-50, 50, 5), values=np.ones((5, 31)),
                wavelengths_nm=DEFAULT_WAVELENGTHS_NM)
    base.update(change)
    with pytest.raises(BrdfxError, match=msg):
        Measurement(**base)


def test_load_refuses_bad_documents(tmp_path):
    p = tmp_path / "x.meas"
    p.write_text("{not json")
    with pytest.raises(BrdfxError, match="not valid JSON"):
        Measurement.load(p)
    doc = spectral().to_document()
    doc["values"][0][0] = "big"
    p.write_text(json.dumps(doc))
    with pytest.raises(BrdfxError, match="measurement schema"):
        Measurement.load(p)
    doc = spectral().to_document()
    doc["values"][3][7] = "big"  # beyond the rows the schema sees: numpy checks every value
    p.write_text(json.dumps(doc))
    with pytest.raises(BrdfxError, match="rectangular array of numbers"):
        Measurement.load(p)
    doc = spectral().to_document()
    doc["values"][4] = doc["values"][4][:-1]
    p.write_text(json.dumps(doc))
    with pytest.raises(BrdfxError, match="rectangular"):
        Measurement.load(p)
    with pytest.raises(BrdfxError, match="no such file"):
        Measurement.load(tmp_path / "missing.meas")


def test_unwritable_path_leaves_nothing(tmp_path):
    with pytest.raises(BrdfxError, match="does not exist"):
        spectral().save(tmp_path / "nope" / "a.meas")
    assert list(tmp_path.iterdir()) == []


def test_flat_spectrum_maps_to_grey_rgb():
    m = Measurement(theta_i=[0.0], theta_r=[10.0], values=np.full((1, 31), 0.25), wavelengths_nm=DEFAULT_WAVELENGTHS_NM)
    np.testing.assert_allclose(m.to_rgb().values, [[0.25, 0.25, 0.25]], rtol=5e-4)  # sRGB matrix vs its rounded D65 white


def test_saved_files_get_the_usual_permissions(tmp_path):
    import os
    import stat

    path = spectral().save(tmp_path / "a.meas")
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask


def test_a_newer_schema_version_asks_for_an_upgrade(tmp_path):
    doc = spectral().to_document()
    doc["schema_version"] = "1.1.0"
    p = tmp_path / "new.meas"
    p.write_text(json.dumps(doc))
    with pytest.raises(BrdfxError, match="newer than this brdfx reads .*upgrade brdfx"):
        Measurement.load(p)
    doc["schema_version"] = "0.9.0"  # older, and not this schema's const: the schema says so
    p.write_text(json.dumps(doc))
    with pytest.raises(BrdfxError, match="measurement schema"):
        Measurement.load(p)
