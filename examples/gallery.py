"""Render the README's gallery: the four built-in prints and a few MERL materials, in Mitsuba 3.

    .venv/bin/python examples/gallery.py [OUT_DIR]      (default docs/gallery)

Each material is fitted with the ABC model once (cached, see brdfx.pipeline; the prints per band, rendered
in llvm_ad_spectral), rendered by ``brdfx.mitsuba.scene.render`` in the preview scene to
``<OUT_DIR>/<name>.png`` (160 px, 512 spp; the linear EXRs are removed), and all tiles are combined with
their names into ``<OUT_DIR>/gallery.png``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from brdfx.mitsuba.scene import render

MATERIALS = ["gold", "gonio", "cn", "mag", "merl/blue-acrylic", "merl/gold-metallic-paint", "merl/red-fabric",
             "merl/chrome-steel", "loew2012/gold-metallic-paint"]
SIZE = 160
SPP = 512


def combine(tiles: list[Path], labels: list[str], out: Path) -> Path:
    """One labelled row-major grid of the tiles (matplotlib, Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = 5
    rows = -(-len(tiles) // cols)
    face = "white"
    fig, axes = plt.subplots(rows, cols, figsize=(cols * 1.9, rows * 2.1), facecolor=face)
    for ax in np.ravel(axes):
        ax.axis("off")
    for ax, tile, label in zip(np.ravel(axes), tiles, labels):
        ax.imshow(plt.imread(tile))
        ax.set_title(label, fontsize=8)
    fig.tight_layout(pad=0.3)
    fig.savefig(out, dpi=80, facecolor=face)
    plt.close(fig)
    return out


def main(out_dir: str = "docs/gallery") -> int:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tiles = []
    for name in MATERIALS:
        image, exr = render(name, out / f"{name.replace('/', '_')}.png", size=SIZE, spp=SPP)
        exr.unlink()
        tiles.append(image)
        print(tiles[-1], flush=True)
    print(combine(tiles, MATERIALS, out / "gallery.png"))
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
