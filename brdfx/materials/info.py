"""One entry of the built-in material list (``brdfx materials``)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class MaterialInfo:
    name: str
    kind: str  # "measurement" or "parameters"
    description: str
    source: str
