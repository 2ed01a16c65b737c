"""MaterialX documents in the tests: loading one with the standard libraries, and generating its shaders with brdfx's
node sources on the search path."""

from __future__ import annotations

import subprocess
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


def load_document(path: Path):
    """The document at ``path`` with MaterialX's standard libraries imported (for validation and generation)."""
    doc = mx.createDocument()
    mx.readFromXmlFile(doc, str(path))
    stdlib = mx.createDocument()
    mx.loadLibraries(mx.getDefaultDataLibraryFolders(), mx.getDefaultDataSearchPath(), stdlib)
    doc.importLibrary(stdlib)
    return doc


def assert_compiles(code: dict[str, tuple[str, str]], folder: Path) -> None:
    """Every stage of :func:`generate`'s shaders compiles with glslangValidator (written into ``folder``)."""
    for name, (vertex, pixel) in code.items():
        for stage, src in (("vert", vertex), ("frag", pixel)):
            f = folder / f"{name}.{stage}"
            f.write_text(src)
            r = subprocess.run(["glslangValidator", str(f)], capture_output=True, text=True)
            assert r.returncode == 0, f"{name}.{stage}: {r.stdout[-2000:]}"
