"""brdfx study appearance: exact sphere images and multi-angle colour of fits against the Neural-BRDF reference."""

import json
import subprocess
import sys

import numpy as np
import pytest

import brdfx.studies.appearance as appearance
from brdfx.cli.main import main
from brdfx.materials.loew2012 import loew2012_parameters
from brdfx.materials.merl_nbrdf import nbrdf_evaluate
from brdfx.model.abc import evaluate
from brdfx.model.appearance import ciede2000, multi_angle_geometries, rgb_lab
from brdfx.model.geometry import inplane_directions

PHENOLIC = "merl/specular-violet-phenolic"
SIZE = 32


@pytest.fixture(scope="module")
def phenolic():
    (study,) = appearance.appearance_study([PHENOLIC], size=SIZE)
    return study


def test_a_fit_equal_to_the_reference_scores_zero():
    ref = appearance.reference_evaluator("merl/gold-metallic-paint")
    st = appearance.compare("merl/gold-metallic-paint", ref, {"same": ref}, size=SIZE)
    s = st.scores["same"]
    assert set(s.flip) == set(s.log_rmse) == set(appearance.LIGHTS)
    assert s.log_rmse_mean == pytest.approx(0.0, abs=1e-12)
    assert s.flip_mean == pytest.approx(0.0, abs=1e-6)
    assert s.delta_e00_mean == pytest.approx(0.0, abs=1e-9)
    assert st.images["same"].shape == (len(appearance.LIGHTS), SIZE, SIZE, 3)


def test_one_pixel_by_hand():
    """Pixel (row 12, column 20): its normal, a tangent frame of our own (not _frames: the reference is
    isotropic), f from the network, the cosine; the background is black."""
    ref = appearance.reference_evaluator(PHENOLIC)
    images = appearance.render(ref, appearance.scene(SIZE))
    row, col = 12, 20
    x, y = (col + 0.5) / SIZE * 2 - 1, -((row + 0.5) / SIZE * 2 - 1)
    n = np.array([x, y, np.sqrt(1 - x * x - y * y)])
    t = np.cross([0.0, 1.0, 0.0], n)
    t /= np.linalg.norm(t)
    s = np.cross(n, t)
    camera = np.array([0.0, 0.0, 1.0])
    wo = np.array([camera @ t, camera @ s, camera @ n])
    for k, d in enumerate(appearance.LIGHTS.values()):
        d = np.asarray(d) / np.linalg.norm(d)
        wi = np.array([d @ t, d @ s, d @ n])
        assert d @ n > 0
        want = nbrdf_evaluate(PHENOLIC.split("/")[1], wi[None], wo[None])[0] * (d @ n)
        np.testing.assert_allclose(images[k, row, col], want, rtol=1e-8)
        assert np.all(images[k, 0, 0] == 0.0)


def test_phenolic_fits_have_finite_scores_and_a_row_each(phenolic):
    rows = appearance.table_rows([phenolic])
    assert [r["fit"] for r in rows] == ["DS1", "DS2", "DS3", "DS4", "DS1-paper", "loew2012"]
    for label in ("loew2012", "DS1"):
        s = phenolic.scores[label]
        assert np.isfinite(s.delta_e00_mean) and s.delta_e00_mean >= 0
        assert np.isfinite(s.flip_mean) and 0 <= s.flip_mean <= 1 and np.isfinite(s.log_rmse_mean)
    # the published fit's ΔE00 computed here from the definitions
    l, v = inplane_directions(*multi_angle_geometries())
    want = ciede2000(rgb_lab(nbrdf_evaluate("specular-violet-phenolic", l, v)),
                     rgb_lab(evaluate(loew2012_parameters("specular-violet-phenolic"), l, v))).mean()
    assert phenolic.scores["loew2012"].delta_e00_mean == pytest.approx(want, rel=1e-9)
    summary = appearance.summary_rows([phenolic])
    assert [r["fit"] for r in summary] == [r["fit"] for r in rows]
    assert summary[0]["flip_closer_than_loew2012"] in ("0/1", "1/1") and summary[-1]["flip_closer_than_loew2012"] is None


def test_extra_fits_are_compared_beside_the_default_ones():
    (st,) = appearance.appearance_study(
        ["merl/nylon"], size=16, extra_fits=lambda m: {"dimmer": lambda l, v: 0.5 * nbrdf_evaluate("nylon", l, v)})
    assert list(st.scores) == ["DS1", "DS2", "DS3", "DS4", "DS1-paper", "loew2012", "dimmer"]
    # half the radiance: ln 2 on every lit pixel, 0 on the unlit ones (eps shifts it slightly)
    for k, light in enumerate(st.scene.lights):
        lit = np.mean(st.scene.wi[k, :, 2] > 0)
        assert st.scores["dimmer"].log_rmse[light] == pytest.approx(np.log(2) * np.sqrt(lit), rel=0.01)


def test_cli_writes_everything_and_refuses_to_overwrite(tmp_path, capsys):
    import matplotlib.image

    out = tmp_path / "app"
    argv = ["study", "appearance", PHENOLIC, "-o", str(out), "--size", str(SIZE)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "| merl/specular-violet-phenolic | DS1 |" in printed and "closer_than_loew2012" in printed
    names = sorted(p.name for p in out.iterdir())
    assert names == ["appearance-specular-violet-phenolic.png", "appearance.csv", "appearance.json", "appearance.md"]
    doc = json.loads((out / "appearance.json").read_text())
    fits = doc["materials"][0]["fits"]
    assert set(fits) == {"DS1", "DS2", "DS3", "DS4", "DS1-paper", "loew2012"}
    assert set(fits["DS1"]["flip"]) == set(appearance.LIGHTS)
    assert (out / "appearance.csv").read_text().count("\n") == 7   # header + 6 fits
    assert matplotlib.image.imread(out / "appearance-specular-violet-phenolic.png").shape[0] > 300
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert main(argv) != 0
    err = capsys.readouterr().err.strip()
    assert "--force" in err and len(err.splitlines()) == 1
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


@pytest.mark.parametrize("material, message", [("merl/no-such-material", "no MERL material"),
                                               ("gold", "not a MERL material")])
def test_unknown_material_exits_2_in_one_line(material, message, tmp_path, capsys):
    assert main(["study", "appearance", material, "-o", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_help_and_import_stay_light():
    code = ("import sys\nfrom brdfx.cli.main import main\n"
            "try:\n    main(['study', '--help'])\nexcept SystemExit:\n    pass\n"
            "import brdfx.studies.appearance\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('flip_evaluator', 'torch', 'pxr', 'OpenImageIO', 'matplotlib', 'colour')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"
