"""``brdfx export`` / ``brdfx render`` from the command line: what they print, the cache, and bad input
(one-line errors, exit code 2, nothing half-written, nothing overwritten without --force)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from brdfx.cli.main import main


@pytest.fixture(autouse=True)
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("BRDFX_CACHE", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)


def _err_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_export_prints_one_line_per_file_and_defaults_to_out_name(tmp_path, capsys):
    assert main(["export", "loew2012/nylon", "--format", "mtlx"]) == 0
    printed = capsys.readouterr().out.split()
    out = tmp_path / "out" / "loew2012_nylon"  # the source prefix keeps it apart from merl/nylon's export
    assert sorted(printed) == sorted(str(Path("out/loew2012_nylon") / n) for n in
                                     ["nylon.brdfx/artifact.json", "nylon.brdfx/model.onnx", "nylon.mtlx",
                                      "mx_abc_bsdf.glsl"])
    assert all((tmp_path / p).is_file() for p in printed)
    assert "brdfx_artifact=\"nylon.brdfx/model.onnx\"" in (out / "nylon.mtlx").read_text()


def test_second_export_uses_the_cache(tmp_path, capsys):
    assert main(["export", "loew2012/nylon", "--format", "artifact", "-o", "a"]) == 0
    cached = list((tmp_path / "cache" / "artifacts").iterdir())
    assert len(cached) == 1
    stamp = (cached[0] / "artifact.json").stat().st_mtime_ns
    assert main(["export", "loew2012/nylon", "--format", "artifact", "-o", "b"]) == 0
    assert (cached[0] / "artifact.json").stat().st_mtime_ns == stamp
    assert _tree(tmp_path / "a") == _tree(tmp_path / "b")


def test_all_without_spectral_data_skips_exr_with_a_note(tmp_path, capsys):
    assert main(["export", "loew2012/nylon", "--format", "all", "-o", "o"]) == 0
    cap = capsys.readouterr()
    assert "supports no exr export; skipping" in cap.err
    assert {Path(p).suffix for p in cap.out.split()} == {".json", ".onnx", ".mtlx", ".glsl", ".usda"}


def test_unknown_format(tmp_path, capsys):
    assert main(["export", "loew2012/nylon", "--format", "fbx", "-o", "o"]) == 2
    line = _err_line(capsys)
    assert "unknown format 'fbx'" in line and "usd" in line
    assert not (tmp_path / "o").exists()


def test_unknown_material(tmp_path, capsys):
    assert main(["export", "no-such-material", "--format", "usd", "-o", "o"]) == 2
    assert "unknown material" in _err_line(capsys)
    assert not (tmp_path / "o").exists()


def test_exr_without_spectral_data_is_refused_before_any_fit(tmp_path, capsys):
    assert main(["export", "merl/blue-acrylic", "--format", "exr", "-o", "o"]) == 2
    line = _err_line(capsys)
    assert "merl/blue-acrylic: has no spectral data" in line
    assert not (tmp_path / "o").exists()
    assert not (tmp_path / "cache").exists()  # refused before fitting anything
    assert main(["export", "loew2012/nylon", "--format", "exr,usd", "-o", "o"]) == 2
    assert "no spectral data" in _err_line(capsys)


def test_an_artifact_that_fails_validation(tmp_path, capsys):
    assert main(["export", "loew2012/nylon", "--format", "artifact", "-o", "src"]) == 0
    capsys.readouterr()
    art = tmp_path / "src" / "nylon.brdfx"
    onnx = art / "model.onnx"
    data = bytearray(onnx.read_bytes())
    data[-5] ^= 0xFF
    onnx.write_bytes(bytes(data))
    assert main(["export", str(art), "--format", "usd", "-o", "o"]) == 2
    assert "SHA-256" in _err_line(capsys)
    assert not (tmp_path / "o").exists()
    doc = json.loads((art / "artifact.json").read_text())
    doc["kind"] = "nonsense"
    (art / "artifact.json").write_text(json.dumps(doc))
    assert main(["export", str(art), "--format", "mtlx", "-o", "o"]) == 2
    assert "unknown artifact kind" in _err_line(capsys)


def test_an_artifact_whose_hash_matches_but_replay_fails_is_refused(tmp_path, capsys):
    """Every check of brdfx validate applies, not only the hash: a re-hashed altered graph, and parameters
    edited in the document, are refused by export and render (exit 2, nothing written)."""
    import hashlib

    import onnx
    from onnx import numpy_helper

    assert main(["export", "loew2012/nylon", "--format", "artifact", "-o", "src"]) == 0
    capsys.readouterr()
    art = tmp_path / "src" / "nylon.brdfx"
    model = onnx.load(art / "model.onnx")
    tensor = next(t for t in model.graph.initializer if numpy_helper.to_array(t).dtype == np.float32
                  and numpy_helper.to_array(t).size >= 3)
    tensor.CopyFrom(numpy_helper.from_array(numpy_helper.to_array(tensor) * np.float32(1.5), tensor.name))
    data = model.SerializeToString()
    (art / "model.onnx").write_bytes(data)
    doc = json.loads((art / "artifact.json").read_text())
    doc["onnx"]["sha256"], doc["onnx"]["size_bytes"] = hashlib.sha256(data).hexdigest(), len(data)
    (art / "artifact.json").write_text(json.dumps(doc))
    assert main(["export", str(art), "--format", "usd", "-o", "o"]) == 2
    assert "reference pair" in _err_line(capsys)
    assert main(["render", str(art), "-o", "x.png", "--size", "32"]) == 2
    assert "reference pair" in _err_line(capsys)
    assert not (tmp_path / "o").exists() and not (tmp_path / "x.png").exists()

    assert main(["export", "loew2012/nylon", "--format", "artifact", "-o", "src2"]) == 0
    capsys.readouterr()
    art = tmp_path / "src2" / "nylon.brdfx"
    doc = json.loads((art / "artifact.json").read_text())
    doc["model"]["parameters"]["B"] *= 3
    (art / "artifact.json").write_text(json.dumps(doc))
    assert main(["export", str(art), "--format", "mtlx", "-o", "o"]) == 2
    assert "float64 ABC model" in _err_line(capsys)
    assert not (tmp_path / "o").exists()


def test_existing_files_are_never_overwritten_without_force(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "nylon.mtlx").write_text("the user's own file")
    (out / "notes.txt").write_text("unrelated")
    before = _tree(out)
    assert main(["export", "loew2012/nylon", "--format", "usd", "-o", str(out)]) == 2
    line = _err_line(capsys)
    assert "nylon.mtlx: already exists" in line and "--force" in line
    assert _tree(out) == before  # nothing half-written, nothing replaced
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache", "o"]  # no temp folders left
    assert main(["export", "loew2012/nylon", "--format", "usd", "-o", str(out), "--force"]) == 0
    assert (out / "nylon.mtlx").read_text() != "the user's own file"
    assert (out / "notes.txt").read_text() == "unrelated"
    assert (out / "nylon.usda").is_file()
    # an existing artifact folder is replaced as a whole with --force
    assert main(["export", "loew2012/nylon", "--format", "artifact", "-o", str(out), "--force"]) == 0
    assert sorted(p.name for p in (out / "nylon.brdfx").iterdir()) == ["artifact.json", "model.onnx"]


def test_force_replaces_any_kind_of_entry_and_a_failed_install_changes_nothing(tmp_path, capsys, monkeypatch):
    """--force puts a folder where a file was (was: 'Not a directory' after the first entries had already
    been replaced); when moving in fails part-way, every replaced entry is put back."""
    import os

    assert main(["export", "loew2012/nylon", "--format", "usd", "-o", "o"]) == 0
    capsys.readouterr()
    out = tmp_path / "o"
    shutil.rmtree(out / "nylon.brdfx")
    (out / "nylon.brdfx").write_text("a file where the artifact folder goes")
    (out / "nylon.usda").write_text("old stage")
    before = _tree(out)
    real_replace = os.replace

    def failing_replace(src, dst):  # a disk that fails when the stage is moved in (the last entry)
        if Path(dst).absolute() == out / "nylon.usda" and Path(src).parent.name.endswith(".tmp"):
            raise OSError(28, "No space left on device")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", failing_replace)
    assert main(["export", "loew2012/nylon", "--format", "usd", "-o", "o", "--force"]) == 2
    assert "nylon.usda: cannot write (No space left on device; nothing was changed)" in _err_line(capsys)
    assert _tree(out) == before
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []
    monkeypatch.setattr(os, "replace", real_replace)
    assert main(["export", "loew2012/nylon", "--format", "usd", "-o", "o", "--force"]) == 0
    assert (out / "nylon.brdfx" / "model.onnx").is_file() and (out / "nylon.usda").read_text().startswith("#usda")


def test_output_path_that_is_a_file(tmp_path, capsys):
    (tmp_path / "o").write_text("x")
    assert main(["export", "loew2012/nylon", "--format", "mtlx", "-o", "o"]) == 2
    assert "exists and is not a folder" in _err_line(capsys)


def test_render_writes_a_png_of_the_lit_sphere(tmp_path, capsys):
    import OpenImageIO as oiio

    from brdfx.render.quick import BACKGROUND, tone_map

    assert main(["render", "loew2012/gold-metallic-paint", "-o", "s.png", "--size", "64", "--renderer", "quick"]) == 0
    assert capsys.readouterr().out.strip() == "s.png"
    img = oiio.ImageBuf(str(tmp_path / "s.png"))
    px = img.get_pixels(oiio.UINT8)
    assert px.shape == (64, 64, 3)
    corner, centre = px[0, 0].astype(int), px[32, 32].astype(int)
    assert np.array_equal(corner, tone_map(BACKGROUND)) and centre.sum() > corner.sum()  # background, lit sphere
    assert centre[0] > centre[2]  # gold is warm


def test_render_bad_input(tmp_path, capsys):
    assert main(["render", "loew2012/nylon", "-o", "missing/x.png", "--size", "32"]) == 2
    assert "does not exist" in _err_line(capsys)
    assert main(["render", "loew2012/nylon", "-o", "x.png", "--size", "3"]) == 2
    assert "--size" in _err_line(capsys)


def test_a_measurement_file_is_fitted_cached_and_its_provenance_travels(tmp_path, capsys):
    from pxr import Usd

    from brdfx.model.abc import ABCParameters, evaluate_inplane
    from brdfx.measurement.core import Measurement
    from brdfx.measurement.plan_file import get_plan

    p = get_plan("DS3")
    truth = ABCParameters(kd=[0.1, 0.05, 0.02], A=[2.0, 1.5, 1.0], B=200.0, C=1.5, eta=1.8)
    prov = {"source": "acquired", "instrument": {"name": "GSP/1 virtual", "serial_number": "SN-77"}, "plan": "DS3"}
    Measurement(p.theta_i, p.theta_r, evaluate_inplane(truth, p.theta_i, p.theta_r), name="sample",
                provenance=prov).save(tmp_path / "sample.meas")
    assert main(["export", "sample.meas", "--format", "usd", "-o", "o"]) == 0
    cap = capsys.readouterr()
    assert "fitting the default (ABC or hybrid" in cap.err and "all 53 samples" in cap.err
    stage = Usd.Stage.Open(str(tmp_path / "o" / "sample.usda"))
    assert stage.GetDefaultPrim().GetAssetInfo()["brdfx"]["provenance"]["instrument"]["serial_number"] == "SN-77"
    art = json.loads((tmp_path / "o" / "sample.brdfx" / "artifact.json").read_text())
    np.testing.assert_allclose(art["model"]["parameters"]["B"], truth.B, rtol=1e-3)  # noise-free data
    assert main(["export", "sample.meas", "--format", "usd", "-o", "o2"]) == 0
    assert "fitting" not in capsys.readouterr().err  # cached by the file's content


def test_gallery_script_renders_tiles_and_the_combined_image(tmp_path, monkeypatch):
    import importlib.util

    spec = importlib.util.spec_from_file_location("gallery", Path(__file__).parents[1] / "examples" / "gallery.py")
    gallery = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gallery)
    monkeypatch.setattr(gallery, "MATERIALS", ["loew2012/nylon", "loew2012/chrome"])
    monkeypatch.setattr(gallery, "SIZE", 32)
    monkeypatch.setattr(gallery, "SPP", 4)
    assert gallery.main(str(tmp_path / "g")) == 0
    assert sorted(p.name for p in (tmp_path / "g").iterdir()) == ["gallery.png", "loew2012_chrome.png",
                                                                  "loew2012_nylon.png"]


def test_environment_term_is_the_directional_albedo(tmp_path):
    """The uniform-environment term integrates f cos over the hemisphere: kd for a Lambertian surface,
    and for a sharp published lobe (B ~ 1e4) the MIS estimate agrees with a dense half-vector quadrature."""
    from brdfx.model.abc import ABCParameters, evaluate
    from brdfx.artifact.document import write_abc_artifact
    from brdfx.materials.loew2012 import loew2012_parameters
    from brdfx.render.quick import directional_albedo
    from brdfx.artifact.runtime import load

    lambert = ABCParameters(kd=[0.5, 0.3, 0.1], A=[0.0, 0.0, 0.0], B=1.0, C=1.0, eta=1.5)
    cos_o, a = directional_albedo(load(write_abc_artifact(lambert, tmp_path / "l.brdfx", name="l")))
    np.testing.assert_allclose(a, np.broadcast_to([0.5, 0.3, 0.1], a.shape), rtol=0.02)

    p = loew2012_parameters("chrome")
    cos_o, a = directional_albedo(load(write_abc_artifact(p, tmp_path / "c.brdfx", name="c")))
    k = len(cos_o) // 2
    wo = np.array([np.sqrt(1 - cos_o[k] ** 2), 0.0, cos_o[k]])
    # reference: integrate over half vectors h (dwi = 4 (wo.h) dh) on a fine (theta_h, phi_h) grid
    th = (np.pi / 2) * (np.linspace(0, 1, 4001)[1:] ** 3)  # dense near the peak
    ph = np.linspace(0, 2 * np.pi, 721)[:-1]
    TH, PH = np.meshgrid(th, ph, indexing="ij")
    h = np.stack([np.sin(TH) * np.cos(PH), np.sin(TH) * np.sin(PH), np.cos(TH)], axis=-1).reshape(-1, 3)
    wi = 2 * (h @ wo)[:, None] * h - wo
    dth = np.gradient(th)[:, None] * np.ones_like(PH)
    dA = (np.sin(TH) * dth * (2 * np.pi / len(ph))).reshape(-1)
    integrand = evaluate(p, wi, np.broadcast_to(wo, wi.shape)) * np.maximum(wi[:, 2:3], 0) * (4 * (h @ wo))[:, None]
    ref = (integrand * dA[:, None]).sum(axis=0)
    np.testing.assert_allclose(a[k], ref, rtol=0.05)


def test_a_folder_named_like_a_material_does_not_hide_it(tmp_path, capsys):
    (tmp_path / "loew2012" / "nylon").mkdir(parents=True)  # e.g. left by 'brdfx export ... -o loew2012/nylon'
    assert main(["export", "loew2012/nylon", "--format", "mtlx", "-o", "o"]) == 0
    capsys.readouterr()
    (tmp_path / "plain").mkdir()
    assert main(["export", "plain", "--format", "mtlx", "-o", "o2"]) == 2
    assert "not an artifact" in _err_line(capsys)
