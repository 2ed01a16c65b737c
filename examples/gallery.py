"""Render the README's gallery: the four built-in prints and a few MERL materials, as shaded spheres.

    .venv/bin/python examples/gallery.py [OUT_DIR]      (default docs/gallery)

Each material is fitted with the ABC model once (cached, see brdfx.pipeline), rendered by
``brdfx.render.quick.render`` through onnxruntime to ``<OUT_DIR>/<name>.png`` (160 px), and all tiles are
combined with their names into ``<OUT_DIR>/gallery.png``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from brdfx.render.quick import BACKGROUND, render, tone_map

MATERIALS = ["gold", "gonio", "cn", "mag", "merl/blue-acrylic", "merl/gold-metallic-paint", "merl/red-fabric",
             "merl/chrome-steel", "loew2012/gold-metallic-paint"]
SIZE = 160


def combine(tiles: list[Path], labels: list[str], out: Path) -> Path:
    """One labelled row-major grid of the tiles (matplotlib, Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = 5
    rows = -(-len(tiles) // cols)
    face = tone_map(BACKGROUND) / 255.0
    fig, axes = plt.subplots(rows, cols, figsize=(cols * 1.9, rows * 2.1), facecolor=face)
    for ax in np.ravel(axes):
        ax.axis("off")
    for ax, tile, label in zip(np.ravel(axes), tiles, labels):
        ax.imshow(plt.imread(tile))
        ax.set_title(label, color="white", fontsize=8)
    fig.tight_layout(pad=0.3)
    fig.savefig(out, dpi=80, facecolor=face)
    plt.close(fig)
    return out


def main(out_dir: str = "docs/gallery") -> int:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tiles = []
    for name in MATERIALS:
        tiles.append(render(name, out / f"{name.replace('/', '_')}.png", size=SIZE))
        print(tiles[-1], flush=True)
    print(combine(tiles, MATERIALS, out / "gallery.png"))
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
