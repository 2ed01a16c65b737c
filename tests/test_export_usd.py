"""USD export: a stage that USD's own validators accept (bar the unknown MaterialX ids, usdMtlx being
absent from usd-core on PyPI), both networks on one material, sidecars by relative paths, provenance."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdLux, UsdShade, UsdValidation

from brdfx.model.abc import ABCParameters, evaluate
from brdfx.artifact.document import write_abc_artifact
from brdfx.model.colour import spectral_to_linear_srgb
from brdfx.converters import export
from brdfx.converters.source import spectral_to_rgb_parameters
from brdfx.measurement.core import DEFAULT_WAVELENGTHS_NM

WL = DEFAULT_WAVELENGTHS_NM
SPECTRAL = ABCParameters(kd=0.04 + 0.12 * ((WL - 400) / 300) ** 2, A=1.5 + 0.5 * np.cos(WL / 50.0), B=150.0, C=1.6,
                         eta=2.5, channels=tuple(f"{w:g}nm" for w in WL), wavelengths_nm=WL)
ACQUIRED = {"source": "acquired", "operator": "test", "processing": ["Eq. 13"],
            "instrument": {"name": "virtual goniospectrophotometer", "serial_number": "VGS-2024-0042",
                           "vendor_id": 9303, "product_id": 4098}}
EXPECTED_UNKNOWN = {"ND_abc_bsdf", "ND_abc_hybrid_bsdf", "ND_surface", "ND_open_pbr_surface_surfaceshader"}


@pytest.fixture(scope="module")
def published(tmp_path_factory):
    out = tmp_path_factory.mktemp("usd") / "out"
    files = export("loew2012/gold-metallic-paint", ["usd"], out, preview_scene=True, usdz=True)
    return out, files


@pytest.fixture(scope="module")
def acquired(tmp_path_factory):
    root = tmp_path_factory.mktemp("acq")
    art = write_abc_artifact(SPECTRAL, root / "sample.brdfx", name="sample", provenance=ACQUIRED)
    return export(art, ["usd"], root / "out")


def _validate(stage) -> list:
    ctx = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators())
    return ctx.Validate(stage)


def test_writes_the_stage_and_every_sidecar(published):
    out, files = published
    names = sorted(str(p.relative_to(out)) for p in files)
    assert names == sorted(["gold-metallic-paint.brdfx/artifact.json", "gold-metallic-paint.brdfx/model.onnx",
                            "gold-metallic-paint.mtlx", "mx_abc_bsdf.glsl", "gold-metallic-paint.usda",
                            "gold-metallic-paint.usdz"])
    assert sorted(p.name for p in out.parent.iterdir()) == ["out"]  # no temp folder left behind


@pytest.mark.parametrize("which", ["published", "acquired"])
def test_only_the_unknown_materialx_ids_are_reported(request, which):
    files = request.getfixturevalue(which)
    files = files[1] if which == "published" else files
    usda = next(p for p in files if p.suffix == ".usda")
    errors = _validate(Usd.Stage.Open(str(usda)))
    assert errors, "expected the validators to run and flag the ND_* ids"
    for e in errors:
        assert e.GetName() == "MissingShaderIdInRegistry", e.GetMessage()
    flagged = {e.GetMessage().split("'")[1] for e in errors}
    assert flagged <= EXPECTED_UNKNOWN and flagged & {"ND_abc_bsdf", "ND_abc_hybrid_bsdf"}


def test_the_validators_can_fail():
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.Mesh.Define(stage, "/bad").CreatePointsAttr([(0, 0, 0)])  # no extent, no default prim
    names = {e.GetName() for e in _validate(stage)}
    assert names - {"MissingShaderIdInRegistry"}


def test_material_carries_preview_and_materialx_networks(published):
    out, _ = published
    stage = Usd.Stage.Open(str(out / "gold-metallic-paint.usda"))
    root = stage.GetDefaultPrim()
    assert root.GetName() == "gold_metallic_paint" and Usd.ModelAPI(root).GetKind() == "component"
    mat = UsdShade.Material(stage.GetPrimAtPath("/gold_metallic_paint/Looks/gold_metallic_paint"))
    preview = mat.ComputeSurfaceSource()[0]
    assert preview.GetIdAttr().Get() == "UsdPreviewSurface"
    assert preview.GetInput("useSpecularWorkflow").Get() == 0  # metallic workflow: what DCCs read as meant
    assert 0.0 <= preview.GetInput("metallic").Get() <= 1.0 and 1.0 <= preview.GetInput("ior").Get() <= 3.0
    surface = mat.ComputeSurfaceSource("mtlx")[0]
    assert surface.GetIdAttr().Get() == "ND_surface"
    bsdf = UsdShade.Shader(surface.GetInput("bsdf").GetConnectedSources()[0][0].source.GetPrim())
    assert bsdf.GetIdAttr().Get() == "ND_abc_bsdf"
    from brdfx.materials.loew2012 import loew2012_parameters

    p = loew2012_parameters("gold-metallic-paint")
    assert bsdf.GetInput("B").Get() == pytest.approx(p.B, rel=1e-6)
    np.testing.assert_allclose(bsdf.GetInput("A").Get(), p.A, rtol=1e-6)
    assert bsdf.GetInput("k").Get() == pytest.approx(1 / np.pi)
    fallback = UsdShade.Material(stage.GetPrimAtPath("/gold_metallic_paint/Looks/gold_metallic_paint_openpbr"))
    assert fallback.ComputeSurfaceSource("mtlx")[0].GetIdAttr().Get() == "ND_open_pbr_surface_surfaceshader"


def test_sidecars_are_relative_and_resolve(published):
    out, _ = published
    stage = Usd.Stage.Open(str(out / "gold-metallic-paint.usda"))
    prim = stage.GetPrimAtPath("/gold_metallic_paint/Looks/gold_metallic_paint")
    for attr in ("brdfx:artifact", "brdfx:mtlx"):
        asset = prim.GetAttribute(attr).Get()
        assert asset.path.startswith("./") and not Path(asset.path).is_absolute()
        assert Path(asset.resolvedPath).is_file() and Path(asset.resolvedPath).is_relative_to(out.resolve())
    assert not prim.GetAttribute("brdfx:exrInplane")  # a published RGB fit has no spectral table


def test_preview_fit_error_and_provenance_are_recorded(published):
    out, _ = published
    stage = Usd.Stage.Open(str(out / "gold-metallic-paint.usda"))
    data = stage.GetPrimAtPath("/gold_metallic_paint/Looks/gold_metallic_paint").GetCustomData()["brdfx"]
    fit = data["surface_fit"]
    assert 0 < fit["rrmse_glossy"] < 0.5
    np.testing.assert_allclose(fit["albedo_fit"], fit["albedo_abc"], rtol=0.03)
    art = json.loads((out / "gold-metallic-paint.brdfx/artifact.json").read_text())
    assert data["artifact_id"] == art["id"]
    assert json.loads(data["provenance_json"]) == art["provenance"]
    assert stage.GetDefaultPrim().GetAssetInfo()["brdfx"]["artifact_id"] == art["id"]


def test_preview_scene_binds_the_material(published):
    """The preview object is a closed, outward-facing Mesh with vertex normals (DCCs bind on Mesh prims only)."""
    out, _ = published
    stage = Usd.Stage.Open(str(out / "gold-metallic-paint.usda"))
    sphere = stage.GetPrimAtPath("/gold_metallic_paint/Preview/Sphere")
    mesh = UsdGeom.Mesh(sphere)
    assert sphere.GetTypeName() == "Mesh" and mesh.GetNormalsInterpolation() == UsdGeom.Tokens.vertex
    points = np.asarray(mesh.GetPointsAttr().Get())
    np.testing.assert_allclose(np.linalg.norm(points, axis=1), 1.0, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(mesh.GetNormalsAttr().Get()), points, atol=1e-6)
    counts, indices = np.asarray(mesh.GetFaceVertexCountsAttr().Get()), np.asarray(mesh.GetFaceVertexIndicesAttr().Get())
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    a, b, c = (points[indices[starts + k]] for k in range(3))
    assert np.all(np.sum(np.cross(b - a, c - a) * (a + b + c), axis=1) > 0)  # counter-clockwise from outside
    bound = UsdShade.MaterialBindingAPI(sphere).ComputeBoundMaterial()[0]
    assert bound.GetPath() == Sdf.Path("/gold_metallic_paint/Looks/gold_metallic_paint")
    sun = UsdLux.DistantLight(stage.GetPrimAtPath("/gold_metallic_paint/Preview/Sun"))
    assert sun and sun.GetNormalizeAttr().Get() and 0 < sun.GetIntensityAttr().Get() < 10  # not a disk radiance
    assert stage.GetPrimAtPath("/gold_metallic_paint/Preview/Camera").GetTypeName() == "Camera"


def test_usdz_package_opens(published):
    out, _ = published
    stage = Usd.Stage.Open(str(out / "gold-metallic-paint.usdz"))
    assert stage.GetPrimAtPath("/gold_metallic_paint/Looks/gold_metallic_paint")


def test_usdz_package_is_self_contained(published, tmp_path):
    """The package holds the stage first and every file beside it: whole artifacts (artifact.json with the
    hash and reference pairs, not only model.onnx) and the .mtlx's GLSL implementation; unpacked, the
    artifact validates and every asset path of the packaged stage resolves inside the package."""
    import zipfile

    from brdfx.artifact.validate import validate_path

    out, _ = published
    package = out / "gold-metallic-paint.usdz"
    names = Sdf.ZipFile.Open(str(package)).GetFileNames()
    assert names[0] == "gold-metallic-paint.usda"
    assert sorted(names[1:]) == ["gold-metallic-paint.brdfx/artifact.json", "gold-metallic-paint.brdfx/model.onnx",
                                 "gold-metallic-paint.mtlx", "mx_abc_bsdf.glsl"]
    for name in names[1:]:
        assert zipfile.ZipFile(package).read(name) == (out / name).read_bytes()
    stage = Usd.Stage.Open(str(package))
    attrs = [a for prim in stage.Traverse() for a in prim.GetAttributes() if a.GetTypeName() == Sdf.ValueTypeNames.Asset
             and a.Get() is not None]
    assert attrs
    for a in attrs:
        resolved = a.Get().resolvedPath
        assert resolved.startswith(str(package) + "[") and resolved[len(str(package)) + 1:-1] in names, resolved
    zipfile.ZipFile(package).extractall(tmp_path / "unpacked")
    assert validate_path(tmp_path / "unpacked" / "gold-metallic-paint.brdfx").ok
    errors = {(e.GetName(), e.GetMessage().split("'")[1]) for e in _validate(stage)}
    assert {n for n, _ in errors} == {"MissingShaderIdInRegistry", "UnsupportedFileExtensionInPackage"}
    assert {f for n, f in errors if n == "UnsupportedFileExtensionInPackage"} == set(names[1:])


def test_acquired_provenance_and_serial_number_travel_unchanged(acquired):
    usda = next(p for p in acquired if p.suffix == ".usda")
    stage = Usd.Stage.Open(str(usda))
    data = stage.GetPrimAtPath("/sample/Looks/sample").GetCustomData()["brdfx"]
    assert data["provenance"]["instrument"]["serial_number"] == "VGS-2024-0042"
    assert json.loads(data["provenance_json"]) == ACQUIRED
    assert "VGS-2024-0042" in usda.read_text()
    prim = stage.GetPrimAtPath("/sample/Looks/sample")
    assert Path(prim.GetAttribute("brdfx:exrInplane").Get().resolvedPath).is_file()
    assert Path(prim.GetAttribute("brdfx:spectralArtifact").Get().resolvedPath).is_file()


def test_spectral_abc_converts_to_rgb_exactly():
    rgb = spectral_to_rgb_parameters(SPECTRAL)
    rng = np.random.default_rng(0)
    l = rng.normal(size=(200, 3)); l[:, 2] = np.abs(l[:, 2]); l /= np.linalg.norm(l, axis=1, keepdims=True)
    v = rng.normal(size=(200, 3)); v[:, 2] = np.abs(v[:, 2]); v /= np.linalg.norm(v, axis=1, keepdims=True)
    np.testing.assert_allclose(evaluate(rgb, l, v), spectral_to_linear_srgb(evaluate(SPECTRAL, l, v), WL),
                               rtol=1e-10, atol=1e-14)


def test_surface_fit_is_bounded_and_matches_the_albedo():
    """The written values respect the renderers' ranges; the fitted surface's disk-mean albedo matches the
    ABC model's; nudging the roughness raises the lobe-shape (Eq. 4) cost."""
    from brdfx.converters import lobe_fit
    from brdfx.model.geometry import inplane_directions
    from brdfx.model.metrics import eq4_cost

    p = spectral_to_rgb_parameters(SPECTRAL)
    fit = lobe_fit.fit_surface(p)
    assert np.all((0 <= fit.base_color) & (fit.base_color <= 1)) and 0 <= fit.metallic <= 1
    assert lobe_fit.IOR_MIN <= fit.ior <= lobe_fit.IOR_MAX and 0.01 <= fit.roughness <= 1
    np.testing.assert_allclose(fit.albedo_fit, fit.albedo_abc, rtol=0.03)
    mu, w = lobe_fit.view_cosines()
    np.testing.assert_allclose(lobe_fit.surface_albedo(fit, mu).T @ w, fit.albedo_fit, rtol=1e-9)
    shape = lobe_fit.fit_lobe_shape(p)
    assert shape.roughness == pytest.approx(fit.roughness)
    a = np.arange(-60.0, 61.0, 2.0)
    ti, tr = (x.reshape(-1) for x in np.meshgrid(a, a, indexing="ij"))
    l, v = inplane_directions(ti, tr)
    ref = evaluate(p, l, v)
    best = eq4_cost(ti, tr, lobe_fit.evaluate_preview(shape, l, v), ref)
    for scale in (1.03, 0.97):
        other = lobe_fit.LobeFit("lobe", shape.diffuse, shape.specular, shape.roughness * scale, shape.ior, 0, 0)
        assert eq4_cost(ti, tr, lobe_fit.evaluate_preview(other, l, v), ref) > best


def test_an_rgb_hybrid_carries_its_correction_on_the_materialx_context(tmp_path):
    """The default fit of a metallic paint is a hybrid: the mtlx context gets ND_abc_hybrid_bsdf with its ABC and
    every coefficient of exp(g), as the .mtlx document does."""
    import brdfx
    from brdfx.model.hybrid import HybridParameters

    fit = brdfx.fit(brdfx.materials.load("merl/gold-metallic-paint"), "DS1", model="hybrid")
    art = fit.to_artifact(tmp_path / "gmp.brdfx")
    files = brdfx.export(art, ["usd"], tmp_path / "out")
    stage = Usd.Stage.Open(str(next(p for p in files if p.suffix == ".usda")))
    surface = next(UsdShade.Material(p).ComputeSurfaceSource("mtlx")[0] for p in stage.Traverse()
                   if p.IsA(UsdShade.Material) and not p.GetName().endswith("_openpbr"))
    bsdf = UsdShade.Shader(surface.GetInput("bsdf").GetConnectedSources()[0][0].source.GetPrim())
    assert bsdf.GetIdAttr().Get() == "ND_abc_hybrid_bsdf"
    p = HybridParameters.from_dict(art.document["model"]["parameters"])
    assert bsdf.GetInput("B").Get() == pytest.approx(p.abc.B, rel=1e-6)
    assert bsdf.GetInput("angle_limit").Get() == pytest.approx(60.0)
    np.testing.assert_allclose(bsdf.GetInput("range_h").Get(), p.ranges[0], rtol=1e-6)
    got = np.array([[bsdf.GetInput(f"c{a}{b}").Get() for b in range(7)] for a in range(7)])
    np.testing.assert_allclose(got, p.coefficients, rtol=1e-6, atol=1e-9)
    errors = _validate(stage)
    assert {e.GetName() for e in errors} == {"MissingShaderIdInRegistry"}
