"""Render a brdfx USD export in Blender: its material on a smooth sphere under a uniform white world.

Run with the Python that has the ``bpy`` wheel (Blender as a module), e.g.::

    .venv-blender/bin/python examples/blender/render_usd_sphere.py out/gold/gold.usda gold gold.exr --size 96

Blender's own USD importer reads the stage (``import_all_materials``: every UsdPreviewSurface becomes a
Principled BSDF), the material named MATERIAL goes on a UV sphere of radius 1 with smooth normals, the
world is a uniform background of radiance 1, and Cycles renders on the CPU through an orthographic camera
whose frame is the sphere's bounding square: each pixel inside the disk sees the directional albedo of the
surface at the view cosine sqrt(1 - r^2). The image is written as a linear float EXR (view transform
"Standard", no look, no denoising), and its pixels as a ``.npy`` beside it ([size, size, 4], top row first).
What the importer made is printed as JSON: the Principled BSDF's input values, and the imported objects
(type, materials bound) before they are replaced by the sphere.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import bpy
import numpy as np

PRINCIPLED_INPUTS = ("Base Color", "Metallic", "Roughness", "IOR", "Specular IOR Level", "Specular Tint",
                     "Coat Weight", "Coat Roughness")


def _principled_inputs(material) -> dict:
    node = next(n for n in material.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    values = {}
    for name in PRINCIPLED_INPUTS:
        v = node.inputs[name].default_value
        values[name] = list(v)[:3] if hasattr(v, "__len__") else float(v)
    values["distribution"] = node.distribution
    return values


def render(usda: Path, material_name: str, out: Path, size: int, samples: int) -> dict:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.usd_import(filepath=str(usda), import_all_materials=True)
    material = bpy.data.materials.get(material_name)
    if material is None:
        raise SystemExit(f"{usda}: no material {material_name!r} "
                         f"(have: {', '.join(m.name for m in bpy.data.materials)})")
    imported = {obj.name: {"type": obj.type, "materials": [m.name for m in getattr(obj.data, "materials", []) if m]}
                for obj in bpy.data.objects}
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj, do_unlink=True)

    bpy.ops.mesh.primitive_uv_sphere_add(segments=128, ring_count=64, radius=1.0)
    sphere = bpy.context.active_object
    bpy.ops.object.shade_smooth()
    sphere.data.materials.append(material)

    scene = bpy.context.scene
    world = bpy.data.worlds.new("uniform")
    world.use_nodes = True  # deprecated in 5.0 (worlds always have nodes) but still needed for the node tree
    background = world.node_tree.nodes["Background"]
    background.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    background.inputs["Strength"].default_value = 1.0
    scene.world = world

    camera = bpy.data.cameras.new("ortho")
    camera.type = "ORTHO"
    camera.ortho_scale = 2.0
    cam = bpy.data.objects.new("camera", camera)
    cam.location = (0.0, 0.0, 5.0)  # looks down -z, the sphere fills the frame's inscribed disk
    scene.collection.objects.link(cam)
    scene.camera = cam

    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.seed = 1
    scene.cycles.filter_width = 0.01  # box-like pixel filter: the disk edge stays within its pixels
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.render.filepath = str(out)
    bpy.ops.render.render(write_still=True)

    image = bpy.data.images.load(str(out))
    pixels = np.array(image.pixels[:], dtype=np.float32).reshape(size, size, 4)[::-1]  # Blender: bottom row first
    np.save(out.with_suffix(".npy"), pixels)
    return {"principled": _principled_inputs(material), "imported_objects": imported}


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("usda", type=Path)
    ap.add_argument("material", help="name of the imported material (the USD Material prim's name)")
    ap.add_argument("out", type=Path, help="linear EXR to write (pixels also as .npy beside it)")
    ap.add_argument("--size", type=int, default=96)
    ap.add_argument("--samples", type=int, default=64)
    args = ap.parse_args(argv)
    print(json.dumps(render(args.usda, args.material, args.out, args.size, args.samples)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
