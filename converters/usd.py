"""USD (``.usda``, ``.usdz`` on request): a UsdShade material any USD viewer shows, plus the MaterialX network.

``/<stem>`` (the default prim, kind component) holds ``Looks/<stem>``, a ``UsdShade.Material`` with

* a ``UsdPreviewSurface`` on the default surface output, specular workflow, its diffuseColor,
  specularColor and roughness fitted to the ABC lobe in-plane (:mod:`brdfx.converters.lobe_fit`; the fit
  error is recorded in ``customData`` and reported by ``brdfx export``);
* on the ``mtlx`` render context the MaterialX network as UsdShade prims: ``ND_surface`` fed by the
  custom ``ND_abc_bsdf`` node with the artifact's ABC parameters (the nodedef is in the sidecar
  ``.mtlx``; usd-core from PyPI has no usdMtlx, so the ids stay unresolved there);
* custom asset attributes ``brdfx:artifact``, ``brdfx:spectralArtifact``, ``brdfx:mtlx``,
  ``brdfx:exrInplane``, ``brdfx:exrIsotropic`` pointing at the sidecars by relative paths;
* the provenance, unchanged, in ``customData["brdfx"]["provenance"]`` (and on the default prim's
  ``assetInfo``), with the artifact id.

``Looks/<stem>_openpbr`` carries the fitted ``ND_open_pbr_surface_surfaceshader`` for renderers
without the custom node. ``--preview-scene`` adds a sphere bound to the material, a distant and a dome
light and a camera.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from brdfx.model.abc import CONVENTIONS

from .lobe_fit import LobeFit

REQUIRES = ("artifact", "mtlx", "exr")
ASSET_ATTRIBUTES = {"onnx": "brdfx:artifact", "spectral_onnx": "brdfx:spectralArtifact", "mtlx": "brdfx:mtlx",
                    "exr_inplane": "brdfx:exrInplane", "exr_isotropic": "brdfx:exrIsotropic"}


def _vt(value):
    """A provenance value as something a USD dictionary holds (nested dicts, strings, numbers, arrays)."""
    from pxr import Vt

    if isinstance(value, dict):
        return {str(k): _vt(v) for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple)):
        if all(isinstance(v, str) for v in value):
            return Vt.StringArray(list(value))
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            return Vt.DoubleArray([float(v) for v in value])
        return json.dumps(value)
    return value


def _color(v):
    from pxr import Gf

    return Gf.Vec3f(*(float(x) for x in np.clip(v, 0.0, None)))


def _preview_surface(stage, path, fit: LobeFit):
    from pxr import Sdf, UsdShade

    shader = UsdShade.Shader.Define(stage, path)
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(_color(np.clip(fit.diffuse, 0.0, 1.0)))
    shader.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(1)
    shader.CreateInput("specularColor", Sdf.ValueTypeNames.Color3f).Set(_color(np.clip(fit.specular, 0.0, 1.0)))
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(float(fit.roughness))
    shader.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(0.0)
    shader.CreateInput("opacity", Sdf.ValueTypeNames.Float).Set(1.0)
    return shader.CreateOutput("surface", Sdf.ValueTypeNames.Token)


def _abc_network(stage, material, params):
    from pxr import Sdf, UsdShade

    base = material.GetPath()
    bsdf = UsdShade.Shader.Define(stage, base.AppendChild("abc_bsdf"))
    bsdf.CreateIdAttr("ND_abc_bsdf")
    bsdf.CreateInput("kd", Sdf.ValueTypeNames.Color3f).Set(_color(params.kd))
    bsdf.CreateInput("A", Sdf.ValueTypeNames.Color3f).Set(_color(params.A))
    bsdf.CreateInput("B", Sdf.ValueTypeNames.Float).Set(float(params.B))
    bsdf.CreateInput("C", Sdf.ValueTypeNames.Float).Set(float(params.C))
    bsdf.CreateInput("eta", Sdf.ValueTypeNames.Float).Set(float(params.eta))
    bsdf.CreateInput("k", Sdf.ValueTypeNames.Float).Set(float(CONVENTIONS[params.convention]))
    out = bsdf.CreateOutput("out", Sdf.ValueTypeNames.Token)
    surface = UsdShade.Shader.Define(stage, base.AppendChild("surface"))
    surface.CreateIdAttr("ND_surface")
    surface.CreateInput("bsdf", Sdf.ValueTypeNames.Token).ConnectToSource(out)
    material.CreateSurfaceOutput("mtlx").ConnectToSource(surface.CreateOutput("out", Sdf.ValueTypeNames.Token))


def _openpbr_network(stage, material, fit: LobeFit):
    from pxr import Sdf, UsdShade

    pbr = UsdShade.Shader.Define(stage, material.GetPath().AppendChild("open_pbr_surface"))
    pbr.CreateIdAttr("ND_open_pbr_surface_surfaceshader")
    pbr.CreateInput("base_weight", Sdf.ValueTypeNames.Float).Set(1.0)
    pbr.CreateInput("base_color", Sdf.ValueTypeNames.Color3f).Set(_color(np.clip(fit.diffuse, 0.0, 1.0)))
    pbr.CreateInput("base_metalness", Sdf.ValueTypeNames.Float).Set(0.0)
    pbr.CreateInput("specular_weight", Sdf.ValueTypeNames.Float).Set(fit.specular_weight)
    pbr.CreateInput("specular_color", Sdf.ValueTypeNames.Color3f).Set(_color(fit.specular_color))
    pbr.CreateInput("specular_roughness", Sdf.ValueTypeNames.Float).Set(float(fit.roughness))
    pbr.CreateInput("specular_ior", Sdf.ValueTypeNames.Float).Set(float(fit.ior))
    material.CreateSurfaceOutput("mtlx").ConnectToSource(pbr.CreateOutput("out", Sdf.ValueTypeNames.Token))


def _preview_scene(stage, root, material) -> None:
    from pxr import Gf, UsdGeom, UsdLux, UsdShade

    UsdGeom.Xform.Define(stage, root.AppendChild("Preview"))
    sphere = UsdGeom.Sphere.Define(stage, root.AppendPath("Preview/Sphere"))
    sphere.CreateRadiusAttr(1.0)
    sphere.CreateExtentAttr([(-1.0, -1.0, -1.0), (1.0, 1.0, 1.0)])
    UsdShade.MaterialBindingAPI.Apply(sphere.GetPrim()).Bind(material)
    sun = UsdLux.DistantLight.Define(stage, root.AppendPath("Preview/Sun"))
    sun.CreateIntensityAttr(3.0)
    sun.CreateAngleAttr(1.0)
    UsdGeom.XformCommonAPI(sun.GetPrim()).SetRotate(Gf.Vec3f(-45.0, 30.0, 0.0))
    UsdLux.DomeLight.Define(stage, root.AppendPath("Preview/Environment")).CreateIntensityAttr(0.3)
    camera = UsdGeom.Camera.Define(stage, root.AppendPath("Preview/Camera"))
    camera.CreateFocalLengthAttr(50.0)
    UsdGeom.XformCommonAPI(camera.GetPrim()).SetTranslate(Gf.Vec3d(0.0, 0.0, 5.0))


def build_stage(job, path: Path):
    """The stage for ``job`` (not saved); sidecar names come from ``job.files``."""
    from pxr import Kind, Sdf, Tf, Usd, UsdGeom, UsdShade

    from brdfx import __version__

    params = job.rgb_parameters("USD")
    preview_fit = job.lobe_fit("usd_preview")
    openpbr_fit = job.lobe_fit("open_pbr")

    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    ident = Tf.MakeValidIdentifier(job.stem)
    root_path = Sdf.Path("/" + ident)
    root = UsdGeom.Xform.Define(stage, root_path)
    stage.SetDefaultPrim(root.GetPrim())
    Usd.ModelAPI(root.GetPrim()).SetKind(Kind.Tokens.component)
    UsdGeom.Scope.Define(stage, root_path.AppendChild("Looks"))

    material = UsdShade.Material.Define(stage, root_path.AppendPath(f"Looks/{ident}"))
    material.CreateSurfaceOutput().ConnectToSource(_preview_surface(stage, material.GetPath().AppendChild(
        "PreviewSurface"), preview_fit))
    _abc_network(stage, material, params)
    fallback = UsdShade.Material.Define(stage, root_path.AppendPath(f"Looks/{ident}_openpbr"))
    fallback.CreateSurfaceOutput().ConnectToSource(_preview_surface(stage, fallback.GetPath().AppendChild(
        "PreviewSurface"), preview_fit))
    _openpbr_network(stage, fallback, openpbr_fit)

    prim = material.GetPrim()
    for role, attr in ASSET_ATTRIBUTES.items():
        if role in job.files:
            prim.CreateAttribute(attr, Sdf.ValueTypeNames.Asset, custom=True).Set(Sdf.AssetPath("./" + job.files[role]))
    record = {"artifact_id": job.artifact_id, "artifact_kind": job.primary.kind, "abc_convention": params.convention,
              "provenance": _vt(job.provenance), "provenance_json": json.dumps(job.provenance, sort_keys=True),
              "preview_fit": _vt(preview_fit.to_dict()), "openpbr_fit": _vt(openpbr_fit.to_dict()),
              "brdfx_version": __version__}
    prim.SetCustomDataByKey("brdfx", record)
    root.GetPrim().SetAssetInfo({"name": job.stem, "version": __version__,
                                 "identifier": Sdf.AssetPath("./" + path.name),
                                 "brdfx": {"artifact_id": job.artifact_id, "provenance": _vt(job.provenance)}})
    if job.options.get("preview_scene"):
        _preview_scene(stage, root_path, material)
    return stage


def write(job, staging: Path) -> list[str]:
    """Write ``<stem>.usda`` (and ``<stem>.usdz`` with the ``usdz`` option) into ``staging``."""
    name = f"{job.stem}.usda"
    stage = build_stage(job, staging / name)
    stage.GetRootLayer().Save()
    job.files["usd"] = name
    written = [name]
    if job.options.get("usdz"):
        usdz = f"{job.stem}.usdz"
        _package(staging, name, usdz)
        written.append(usdz)
    return written


def _package(staging: Path, layer: str, usdz: str) -> None:
    """``usdz``: the stage ``layer`` first, then every file staged beside it under its relative path.

    ``UsdUtils.CreateNewUsdzPackage`` would take only the files the stage's asset attributes name (the
    ``model.onnx`` of each artifact), leaving out ``artifact.json`` (hash, reference pairs, provenance) and
    the ``.mtlx``'s GLSL implementation; ``Sdf.ZipFileWriter`` writes the usdz layout (stored, 64-byte
    aligned) with all of them, so the package is as complete as the folder.
    """
    from pxr import Sdf

    from brdfx.errors import InputError

    sidecars = sorted(str(p.relative_to(staging)) for p in staging.rglob("*")
                      if p.is_file() and p.name not in (layer, usdz))
    writer = Sdf.ZipFileWriter.CreateNew(str(staging / usdz))
    for rel in [layer, *sidecars]:
        if not writer.AddFile(str(staging / rel), rel):
            writer.Discard()
            raise InputError(f"{usdz}: USD could not package {rel}")
    if not writer.Save():
        raise InputError(f"{usdz}: USD could not write the package")
