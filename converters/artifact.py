"""The ``artifact`` format: the brdfx artifact folders themselves (``artifact.json`` + ``model.onnx``).

The RGB ABC artifact is written as ``<stem>.brdfx`` and a spectral model as ``<stem>-spectral.brdfx``
(both made by :func:`brdfx.artifact.document.write_abc_artifact`, or copied from the artifact being converted),
so the other formats can point at them by relative paths.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Mapping
from pathlib import Path

from brdfx.converters import Written

REQUIRES: tuple[str, ...] = ()


def write(job, staging: Path, refs: Mapping[str, str]) -> Written:
    """Copy the job's artifact folders into ``staging``; publishes ``onnx`` / ``spectral_onnx`` (the graphs)
    and ``artifact`` / ``spectral_artifact`` (the folders)."""
    files, published = [], {}
    for role, art, folder in (("onnx", job.rgb, f"{job.stem}.brdfx"),
                              ("spectral_onnx", job.spectral, f"{job.stem}-spectral.brdfx")):
        if art is None:
            continue
        shutil.copytree(art.path, staging / folder)
        os.chmod(staging / folder, 0o755)  # the cache's folder was made private by mkdtemp
        published[role] = f"{folder}/{art.onnx_path.name}"
        published[role.replace("onnx", "artifact")] = folder
        files += sorted(f"{folder}/{p.name}" for p in (staging / folder).iterdir())
    return Written(files, published)
