"""Shader generation from a MaterialX document with brdfx's node sources on the search path (tests' helper)."""

from __future__ import annotations

from pathlib import Path

import MaterialX as mx
from MaterialX import PyMaterialXGenShader as mx_gen


def generate(doc, generator, search_dir: Path, environment=None) -> dict[str, tuple[str, str]]:
    """{renderable element: (vertex, pixel source)} from ``generator`` (a MaterialX generator class), the
    folder ``search_dir`` holding the export's GLSL added to the source search path; ``environment`` sets the
    hardware specular environment method (FIS or prefiltered)."""
    gen = generator.create()
    ctx = mx_gen.GenContext(gen)
    if environment is not None:
        ctx.getOptions().hwSpecularEnvironmentMethod = environment
    paths = mx.getDefaultDataSearchPath()
    paths.append(mx.FilePath(str(search_dir)))
    ctx.registerSourceCodeSearchPath(paths)
    out = {}
    for el in mx_gen.findRenderableElements(doc):
        shader = gen.generate(el.getName(), el, ctx)
        vertex = shader.getSourceCode(mx_gen.VERTEX_STAGE) if shader.hasStage(mx_gen.VERTEX_STAGE) else ""
        out[el.getName()] = (vertex, shader.getSourceCode(mx_gen.PIXEL_STAGE))
    return out
