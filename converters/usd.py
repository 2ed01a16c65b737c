"""USD (``.usda``, ``.usdz`` on request): a UsdShade material any USD viewer shows, plus the MaterialX network.

``/<stem>`` (the default prim, kind component) holds ``Looks/<stem>``, a ``UsdShade.Material`` with

* a ``UsdPreviewSurface`` on the default surface output, metallic workflow, its diffuseColor, metallic,
  roughness and ior matched to the ABC model's directional albedo and lobe shape
  (:mod:`brdfx.converters.lobe_fit`; the fit and its errors are recorded in ``customData`` and reported
  by ``brdfx export``);
* on the ``mtlx`` render context the MaterialX network as UsdShade prims: ``ND_surface`` fed by the
  custom ``ND_abc_bsdf`` node with the artifact's ABC parameters, or for an RGB hybrid ``ND_abc_hybrid_bsdf``
  with its ABC and exp(g) (the nodedefs are in the sidecar ``.mtlx``; usd-core from PyPI has no usdMtlx, so
  the ids stay unresolved there);
* custom asset attributes ``brdfx:artifact``, ``brdfx:spectralArtifact``, ``brdfx:mtlx``,
  ``brdfx:exrInplane``, ``brdfx:exrIsotropic`` pointing at the sidecars by relative paths;
* the provenance, unchanged, in ``customData["brdfx"]["provenance"]`` (and on the default prim's
  ``assetInfo``), with the artifact id.

``Looks/<stem>_openpbr`` carries the same fit as an ``ND_open_pbr_surface_surfaceshader`` for renderers
without the custom node. ``--preview-scene`` adds a sphere mesh (smooth normals; DCCs such as Blender
bind materials on Mesh prims only) bound to the material, a distant and a dome light and a camera.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from brdfx.model.abc import CONVENTIONS
from brdfx.converters import Written

from brdfx.model.hybrid import HybridParameters

from .lobe_fit import SurfaceFit, openpbr_inputs
from .mtlx import hybrid_inputs, job_parameters

REQUIRES = ("artifact", "mtlx", "exr")
SUN_INTENSITY, DOME_RADIANCE = 0.8, 0.2
"""Preview lights, exposure 0. The sun is normalised (its intensity does not depend on its angle); a white
Lambertian facing it shows about 0.8 + 0.2 in Karma's reading of UsdLux (irradiance pi x intensity) and
4 x 0.8 / pi + 0.2 = 1.2 in Blender's (its importer makes a sun of strength 4 x intensity, in W/m^2)."""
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


def _preview_surface(stage, path, fit: SurfaceFit):
    """UsdPreviewSurface, metallic workflow: diffuseColor = base colour (F0 of the metallic part), metallic,
    roughness, ior (what Blender's importer maps onto the Principled BSDF's inputs of the same meaning)."""
    from pxr import Sdf, UsdShade

    shader = UsdShade.Shader.Define(stage, path)
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(_color(fit.base_color))
    shader.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(0)
    shader.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(float(fit.metallic))
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(float(fit.roughness))
    shader.CreateInput("ior", Sdf.ValueTypeNames.Float).Set(float(fit.ior))
    shader.CreateInput("opacity", Sdf.ValueTypeNames.Float).Set(1.0)
    return shader.CreateOutput("surface", Sdf.ValueTypeNames.Token)


def _abc_network(stage, material, model):
    """The ``mtlx`` context's ND_surface <- ND_abc_bsdf (ABC parameters) or ND_abc_hybrid_bsdf (an RGB hybrid: its
    ABC and exp(g)'s inputs, as :func:`converters.mtlx.hybrid_inputs`)."""
    from pxr import Sdf, UsdShade

    hybrid = isinstance(model, HybridParameters)
    params = model.abc if hybrid else model
    base = material.GetPath()
    bsdf = UsdShade.Shader.Define(stage, base.AppendChild("abc_hybrid_bsdf" if hybrid else "abc_bsdf"))
    bsdf.CreateIdAttr("ND_abc_hybrid_bsdf" if hybrid else "ND_abc_bsdf")
    bsdf.CreateInput("kd", Sdf.ValueTypeNames.Color3f).Set(_color(params.kd))
    bsdf.CreateInput("A", Sdf.ValueTypeNames.Color3f).Set(_color(params.A))
    bsdf.CreateInput("B", Sdf.ValueTypeNames.Float).Set(float(params.B))
    bsdf.CreateInput("C", Sdf.ValueTypeNames.Float).Set(float(params.C))
    bsdf.CreateInput("eta", Sdf.ValueTypeNames.Float).Set(float(params.eta))
    bsdf.CreateInput("k", Sdf.ValueTypeNames.Float).Set(float(CONVENTIONS[params.convention]))
    types = {"float": Sdf.ValueTypeNames.Float, "vector2": Sdf.ValueTypeNames.Float2, "vector3": Sdf.ValueTypeNames.Float3}
    for name, (kind, value) in (hybrid_inputs(model).items() if hybrid else ()):
        bsdf.CreateInput(name, types[kind]).Set(float(value) if kind == "float" else tuple(float(x) for x in value))
    out = bsdf.CreateOutput("out", Sdf.ValueTypeNames.Token)
    surface = UsdShade.Shader.Define(stage, base.AppendChild("surface"))
    surface.CreateIdAttr("ND_surface")
    surface.CreateInput("bsdf", Sdf.ValueTypeNames.Token).ConnectToSource(out)
    material.CreateSurfaceOutput("mtlx").ConnectToSource(surface.CreateOutput("out", Sdf.ValueTypeNames.Token))


def _openpbr_network(stage, material, fit: SurfaceFit):
    from pxr import Sdf, UsdShade

    pbr = UsdShade.Shader.Define(stage, material.GetPath().AppendChild("open_pbr_surface"))
    pbr.CreateIdAttr("ND_open_pbr_surface_surfaceshader")
    for name, value in openpbr_inputs(fit).items():
        if np.ndim(value):
            pbr.CreateInput(name, Sdf.ValueTypeNames.Color3f).Set(_color(value))
        else:
            pbr.CreateInput(name, Sdf.ValueTypeNames.Float).Set(float(value))
    material.CreateSurfaceOutput("mtlx").ConnectToSource(pbr.CreateOutput("out", Sdf.ValueTypeNames.Token))


def _sphere_mesh(segments: int = 64, rings: int = 32) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A unit UV sphere (y up): (points [V, 3], faceVertexCounts [F], faceVertexIndices), counter-clockwise
    seen from outside; its normals are its points."""
    theta = np.pi * np.arange(1, rings) / rings
    phi = 2.0 * np.pi * np.arange(segments) / segments
    ring = np.stack([np.sin(theta)[:, None] * np.cos(phi)[None], np.repeat(np.cos(theta)[:, None], segments, 1),
                     -np.sin(theta)[:, None] * np.sin(phi)[None]], axis=-1).reshape(-1, 3)
    points = np.concatenate([[[0.0, 1.0, 0.0]], ring, [[0.0, -1.0, 0.0]]])
    south = len(points) - 1

    def at(i, j):  # ring i (0 = nearest the north pole), segment j
        return 1 + i * segments + j % segments

    faces = [[0, at(0, j), at(0, j + 1)] for j in range(segments)]
    faces += [[at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)] for i in range(rings - 2) for j in range(segments)]
    faces += [[at(rings - 2, j), south, at(rings - 2, j + 1)] for j in range(segments)]
    return points, np.array([len(f) for f in faces]), np.concatenate(faces)


def _preview_scene(stage, root, material) -> None:
    """A smooth unit sphere mesh bound to ``material``, a sun (:data:`SUN_INTENSITY`, normalised, angular
    diameter 0.53 deg) from the upper right front, a white dome of radiance :data:`DOME_RADIANCE` and a
    camera on +z framing the sphere."""
    from pxr import Gf, UsdGeom, UsdLux, UsdShade, Vt

    UsdGeom.Xform.Define(stage, root.AppendChild("Preview"))
    sphere = UsdGeom.Mesh.Define(stage, root.AppendPath("Preview/Sphere"))
    points, counts, indices = _sphere_mesh()
    sphere.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    sphere.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(counts.astype(np.int32)))
    sphere.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(indices.astype(np.int32)))
    sphere.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    sphere.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    sphere.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    sphere.CreateExtentAttr([(-1.0, -1.0, -1.0), (1.0, 1.0, 1.0)])
    UsdShade.MaterialBindingAPI.Apply(sphere.GetPrim()).Bind(material)
    sun = UsdLux.DistantLight.Define(stage, root.AppendPath("Preview/Sun"))
    sun.CreateIntensityAttr(SUN_INTENSITY)
    sun.CreateNormalizeAttr(True)  # unnormalised, Blender 5.0 reads the intensity as the sun disk's radiance
    sun.CreateAngleAttr(0.53)
    UsdGeom.XformCommonAPI(sun.GetPrim()).SetRotate(Gf.Vec3f(-45.0, 30.0, 0.0))
    dome = UsdLux.DomeLight.Define(stage, root.AppendPath("Preview/Environment"))
    dome.CreateIntensityAttr(DOME_RADIANCE)
    dome.CreateColorAttr(Gf.Vec3f(1.0, 1.0, 1.0))  # authored: Blender's importer keeps its world colour otherwise
    camera = UsdGeom.Camera.Define(stage, root.AppendPath("Preview/Camera"))
    camera.CreateFocalLengthAttr(50.0)
    camera.CreateHorizontalApertureAttr(36.0)  # a 36 x 24 mm frame: the sphere fills half its width
    camera.CreateVerticalApertureAttr(24.0)
    UsdGeom.XformCommonAPI(camera.GetPrim()).SetTranslate(Gf.Vec3d(0.0, 0.0, 6.0))


def build_stage(job, path: Path, refs: Mapping[str, str]):
    """The stage for ``job`` (not saved); sidecar names are the ones earlier formats published in ``refs``."""
    from pxr import Kind, Sdf, Tf, Usd, UsdGeom, UsdShade

    from brdfx import __version__

    params = job.rgb_parameters("USD")
    fit = job.surface_fit()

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
        "PreviewSurface"), fit))
    _abc_network(stage, material, job_parameters(job))
    fallback = UsdShade.Material.Define(stage, root_path.AppendPath(f"Looks/{ident}_openpbr"))
    fallback.CreateSurfaceOutput().ConnectToSource(_preview_surface(stage, fallback.GetPath().AppendChild(
        "PreviewSurface"), fit))
    _openpbr_network(stage, fallback, fit)

    prim = material.GetPrim()
    for role, attr in ASSET_ATTRIBUTES.items():
        if role in refs:
            prim.CreateAttribute(attr, Sdf.ValueTypeNames.Asset, custom=True).Set(Sdf.AssetPath("./" + refs[role]))
    record = {"artifact_id": job.artifact_id, "artifact_kind": job.primary.kind, "abc_convention": params.convention,
              "provenance": _vt(job.provenance), "provenance_json": json.dumps(job.provenance, sort_keys=True),
              "surface_fit": _vt(fit.to_dict()),
              "brdfx_version": __version__}
    prim.SetCustomDataByKey("brdfx", record)
    root.GetPrim().SetAssetInfo({"name": job.stem, "version": __version__,
                                 "identifier": Sdf.AssetPath("./" + path.name),
                                 "brdfx": {"artifact_id": job.artifact_id, "provenance": _vt(job.provenance)}})
    if job.options.get("preview_scene"):
        _preview_scene(stage, root_path, material)
    return stage


def write(job, staging: Path, refs: Mapping[str, str]) -> Written:
    """Write ``<stem>.usda`` (and ``<stem>.usdz`` with the ``usdz`` option) into ``staging``; publishes ``usd``."""
    name = f"{job.stem}.usda"
    stage = build_stage(job, staging / name, refs)
    stage.GetRootLayer().Save()
    written = [name]
    if job.options.get("usdz"):
        usdz = f"{job.stem}.usdz"
        _package(staging, name, usdz)
        written.append(usdz)
    return Written(written, {"usd": name})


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
