"""Render a .mtlx material on a sphere with MaterialX's reference GLSL renderer (PyMaterialXRenderGlsl).

A unit sphere seen orthographically from +z (the eye far away, so V is constant to 1e-6) under a uniform
white environment of radiance 1 (radiance and irradiance maps, filtered importance sampling): each pixel
shows the material's directional albedo at cos(theta_v) = sqrt(1 - r^2), so the mean over the disk
r < R_DISK is the albedo weighted by 2 mu on mu in [sqrt(1 - R_DISK^2), 1]. With ``--light X Y Z`` every
material is rendered once more under one directional light from that direction (irradiance 1 on a surface facing
it; MaterialX's ``directional_light``, the environment black): each pixel then shows f(l, v) (n.l) exactly, the
image :func:`pixel_normals` and the float64 model reproduce. The renderer needs an OpenGL context: run it under
``xvfb-run -a`` on a headless machine.

    xvfb-run -a python tests/mtlx_render.py out/gold/gold.mtlx [more.mtlx ...] [--size 48] [--samples 64] [--nodegraphs]
        [--light X Y Z] [--materials NAME ...]

prints one JSON object {file: {material: [R, G, B] disk mean, material@light: [size][size][RGB] image}};
:func:`render_in_subprocess` runs it from Python. :func:`hybrid_disk_mean_albedo` and :func:`hybrid_directional_albedo`
are an RGB hybrid's references (tests/abc_albedo.py's quadrature of brdfx.model.hybrid.evaluate).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

R_DISK = 0.95
"""Pixels with r < R_DISK (sphere radius 1) are averaged; the silhouette's partial pixels are left out."""
EYE_DISTANCE = 1.0e6


def sphere_obj(path: Path, n_theta: int = 256, n_phi: int = 512) -> Path:
    """A smooth unit UV sphere with exact vertex normals, as Wavefront OBJ."""
    t = np.linspace(0.0, np.pi, n_theta + 1)
    p = np.linspace(0.0, 2.0 * np.pi, n_phi + 1)
    tt, pp = np.meshgrid(t, p, indexing="ij")
    xyz = np.stack([np.sin(tt) * np.cos(pp), np.sin(tt) * np.sin(pp), np.cos(tt)], axis=-1).reshape(-1, 3)
    uv = np.stack([pp / (2 * np.pi), 1.0 - tt / np.pi], axis=-1).reshape(-1, 2)
    idx = np.arange((n_theta + 1) * (n_phi + 1)).reshape(n_theta + 1, n_phi + 1) + 1
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    lines = [f"v {x:.7f} {y:.7f} {z:.7f}" for x, y, z in xyz]
    lines += [f"vt {u:.7f} {v:.7f}" for u, v in uv]
    lines += [f"vn {x:.7f} {y:.7f} {z:.7f}" for x, y, z in xyz]
    lines += [f"f {i}/{i}/{i} {j}/{j}/{j} {k}/{k}/{k}" for i, j, k in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def pixel_normals(size: int) -> tuple[np.ndarray, np.ndarray]:
    """(n [size, size, 3], inside [size, size]): the unit sphere's normal at each pixel centre of a render (row j,
    column i at x = centre[i], y = centre[j]; the view is +z) and whether the centre lies on the sphere."""
    centre = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    x, y = np.meshgrid(centre, centre)
    r2 = x * x + y * y
    return np.stack([x, y, np.sqrt(np.maximum(1.0 - r2, 0.0))], axis=-1), r2 < 1.0


def hybrid_directional_albedo(params, mu: np.ndarray) -> np.ndarray:
    """a(mu) [M, C] of an RGB hybrid (brdfx.model.hybrid.HybridParameters): tests/abc_albedo.py's quadrature over the
    half vectors of its ABC lobe, of the whole float64 hybrid (its diffuse term times exp(g) too)."""
    import abc_albedo
    from brdfx.model import hybrid

    return abc_albedo.directional_albedo(params.abc, mu, brdf=lambda l, v: hybrid.evaluate(params, l, v))


def hybrid_disk_mean_albedo(params, radius: float = R_DISK) -> np.ndarray:
    """The disk mean [C] of an RGB hybrid's albedo, as abc_albedo.disk_mean_albedo: what a render shows."""
    import abc_albedo
    from brdfx.model import hybrid

    return abc_albedo.disk_mean_albedo(params.abc, radius, brdf=lambda l, v: hybrid.evaluate(params, l, v))


def _uniform_environment(radiance: float, *, direct: bool):
    """A LightHandler whose environment (radiance and irradiance maps) is uniform ``radiance``; direct lights on
    (and the environment off) or the environment alone."""
    import MaterialX as mx
    from MaterialX import PyMaterialXRender as mx_render

    handler = mx_render.LightHandler.create()
    colour = mx.Color4(radiance, radiance, radiance, 1.0)
    handler.setEnvRadianceMap(mx_render.createUniformImage(64, 32, 4, mx_render.BaseType.FLOAT, colour))
    handler.setEnvIrradianceMap(mx_render.createUniformImage(64, 32, 4, mx_render.BaseType.FLOAT, colour))
    handler.setDirectLighting(direct)
    handler.setIndirectLighting(not direct)
    return handler


def _directional_lights(stdlib, light):
    """A LightHandler with one directional light from direction ``light`` (irradiance 1) and a black environment,
    and the document holding the light node (for ``registerLights``)."""
    import MaterialX as mx

    to_light = np.asarray(light, dtype=np.float64) / np.linalg.norm(light)
    handler = _uniform_environment(0.0, direct=True)
    light_doc = mx.createDocument()
    light_doc.importLibrary(stdlib)
    sun = light_doc.addNode("directional_light", "sun", "lightshader")
    sun.setInputValue("direction", mx.Vector3(*(-to_light)))  # the direction the light travels
    sun.setInputValue("color", mx.Color3(1.0, 1.0, 1.0))
    sun.setInputValue("intensity", 1.0)
    handler.addLightSource(sun)
    return handler, light_doc


def render_documents(paths: list[Path], size: int = 48, samples: int = 64, nodegraphs: bool = False,
                     light=None, materials=None) -> dict[str, dict[str, list]]:
    """Disk-mean RGB of every material of each document, {str(path): {material: rgb}}. ``nodegraphs`` also
    renders each document without its own genglsl implementations, so that custom nodes render through their
    nodegraphs (what targets without an implementation see), as ``<material>@nodegraph``. ``light`` (a direction
    toward the light) also renders each material (with its implementations) under that directional light alone,
    as ``<material>@light``: the whole image [size][size][RGB], row j at y = centre[j] (:func:`pixel_normals`).
    ``materials`` (names) limits every pass to those materials."""
    import MaterialX as mx
    from MaterialX import PyMaterialXGenGlsl as mx_glsl
    from MaterialX import PyMaterialXGenShader as mx_gen
    from MaterialX import PyMaterialXRender as mx_render
    from MaterialX import PyMaterialXRenderGlsl as mx_rglsl

    stdlib = mx.createDocument()
    mx.loadLibraries(mx.getDefaultDataLibraryFolders(), mx.getDefaultDataSearchPath(), stdlib)
    gen = mx_glsl.GlslShaderGenerator.create()

    renderer = mx_rglsl.GlslRenderer.create(size, size, mx_render.BaseType.FLOAT)
    renderer.initialize()
    renderer.setImageHandler(mx_rglsl.GLTextureHandler.create(mx_render.StbImageLoader.create()))
    lights = _uniform_environment(1.0, direct=False)
    lights.setEnvSampleCount(samples)
    renderer.setLightHandler(lights)
    sun = _directional_lights(stdlib, light) if light is not None else None

    geometry = renderer.getGeometryHandler()
    geometry.addLoader(mx_render.TinyObjLoader.create())
    with tempfile.TemporaryDirectory() as tmp:
        geometry.loadGeometry(mx.FilePath(str(sphere_obj(Path(tmp) / "sphere.obj"))), False)
    camera = renderer.getCamera()
    camera.setViewMatrix(mx_render.Camera.createViewMatrix(mx.Vector3(0, 0, EYE_DISTANCE), mx.Vector3(0, 0, 0),
                                                           mx.Vector3(0, 1, 0)))
    camera.setProjectionMatrix(mx_render.Camera.createOrthographicMatrix(
        -1.0, 1.0, -1.0, 1.0, EYE_DISTANCE - 2.0, EYE_DISTANCE + 2.0))
    camera.setWorldMatrix(mx.Matrix44.IDENTITY)

    centre = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    x, y = np.meshgrid(centre, centre)
    disk = x * x + y * y < R_DISK ** 2
    out: dict[str, dict[str, list[float]]] = {}
    for path, graph in [(p, False) for p in paths] + [(p, True) for p in paths if nodegraphs]:
        doc = mx.createDocument()
        mx.readFromXmlFile(doc, str(path))
        for impl in doc.getImplementations() if graph else []:
            doc.removeImplementation(impl.getName())
        doc.importLibrary(stdlib)
        ctx = mx_gen.GenContext(gen)
        search = mx.getDefaultDataSearchPath()
        search.append(mx.FilePath(str(Path(path).resolve().parent)))
        ctx.registerSourceCodeSearchPath(search)
        options = ctx.getOptions()
        options.hwSpecularEnvironmentMethod = mx_gen.HwSpecularEnvironmentMethod.SPECULAR_ENVIRONMENT_FIS
        options.hwSrgbEncodeOutput = False
        light_ctx = None
        if sun is not None and not graph:
            light_ctx = mx_gen.GenContext(gen)
            light_ctx.registerSourceCodeSearchPath(search)
            light_options = light_ctx.getOptions()
            light_options.hwSpecularEnvironmentMethod = options.hwSpecularEnvironmentMethod
            light_options.hwSrgbEncodeOutput = False
            light_options.hwMaxActiveLightSources = 1
            sun[0].registerLights(sun[1], sun[0].getLightSources(), light_ctx)
        means = out.setdefault(str(path), {})
        for el in mx_gen.findRenderableElements(doc):
            if materials is not None and el.getName() not in materials:
                continue
            renderer.setLightHandler(lights)
            pixels = _render(renderer, gen.generate(el.getName(), el, ctx), size)
            means[el.getName() + ("@nodegraph" if graph else "")] = [float(c) for c in pixels[disk].mean(axis=0)]
            if light_ctx is not None:
                renderer.setLightHandler(sun[0])
                means[el.getName() + "@light"] = _render(renderer, gen.generate(el.getName(), el, light_ctx),
                                                         size).tolist()
    return out


def _render(renderer, shader, size: int) -> np.ndarray:
    """Render ``shader`` and read the image back [size, size, RGB] (row j at y = centre[j])."""
    renderer.createProgram(shader)
    renderer.validateInputs()
    renderer.render()
    image = renderer.captureImage(None)
    return np.array([[image.getTexelColor(i, j).asTuple()[:3] for i in range(size)] for j in range(size)])


def render_in_subprocess(paths: list[Path], size: int = 48, samples: int = 64, nodegraphs: bool = False,
                         timeout: float = 300.0, light=None, materials=None) -> dict[str, dict[str, list]]:
    """:func:`render_documents` in a child process under ``xvfb-run -a`` (an OpenGL context of its own)."""
    cmd = ["xvfb-run", "-a", sys.executable, str(Path(__file__).resolve()), *map(str, paths), "--size", str(size),
           "--samples", str(samples)] + (["--nodegraphs"] if nodegraphs else [])
    if light is not None:
        cmd += ["--light", *(f"{float(x):.9g}" for x in light)]
    if materials is not None:
        cmd += ["--materials", *materials]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    if r.returncode != 0:
        raise RuntimeError(f"MaterialX render failed ({r.returncode}): {r.stderr[-3000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("mtlx", type=Path, nargs="+")
    ap.add_argument("--size", type=int, default=48)
    ap.add_argument("--samples", type=int, default=64, help="environment samples per pixel (FIS)")
    ap.add_argument("--nodegraphs", action="store_true", help="also render custom nodes through their nodegraphs")
    ap.add_argument("--light", type=float, nargs=3, metavar=("X", "Y", "Z"),
                    help="also render under one directional light from this direction (irradiance 1)")
    ap.add_argument("--materials", nargs="+", metavar="NAME", help="render only these materials")
    a = ap.parse_args()
    print(json.dumps(render_documents(a.mtlx, a.size, a.samples, nodegraphs=a.nodegraphs, light=a.light,
                                      materials=a.materials)))


if __name__ == "__main__":
    main()
