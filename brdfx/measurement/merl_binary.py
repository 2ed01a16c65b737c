"""MERL ``.binary`` BRDF tables (Matusik et al. 2003): read, look up, write, and query in-plane (Section 3.2).

A MERL file tabulates an isotropic BRDF over Rusinkiewicz half/difference angles:

    header   3 little-endian int32: the dimensions 90 (theta_h), 90 (theta_d), 180 (phi_d)
    data     3 blocks (R, G, B) of 90*90*180 little-endian float64, index
             k_phi_d + 180 * (k_theta_d + 90 * k_theta_h)

with the index mapping of MERL's reference reader ``BRDFRead.cpp`` (each index truncated, then clamped):

    k_theta_h = int(sqrt(theta_h / (pi/2)) * 90)     non-linear: fine bins near the specular peak
    k_theta_d = int(theta_d / (pi/2) * 90)
    k_phi_d   = int(phi_d / pi * 180)                 phi_d in [0, pi); phi_d < 0 -> phi_d + pi (reciprocity)

A stored value times the channel's scale (R 1/1500, G 1.15/1500, B 1.66/1500) is the BRDF in 1/sr;
a negative stored value means "no data" (NaN in a :class:`MerlTable`). The half/difference
decomposition is :func:`brdfx.model.geometry.half_diff_vectors` (the same rotations as ``BRDFRead.cpp``).

:func:`write_merl_binary` tabulates a function of (l, v) at the bin centres, the inverse of the index
mapping at the middle of each index interval (so reading a bin centre back hits its own bin exactly);
directions below the horizon are written as "no data".
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from brdfx.errors import InputError
from brdfx.fileio import atomic_write_bytes
from brdfx.model.geometry import directions_from_half_diff, half_diff_angles
from brdfx import __version__
from brdfx.model.geometry import inplane_directions
from brdfx.measurement.core import Measurement
from brdfx.measurement.plan_file import get_plan

RES_THETA_H = 90
RES_THETA_D = 90
RES_PHI_D = 180
SHAPE = (RES_THETA_H, RES_THETA_D, RES_PHI_D)
CHANNEL_SCALE = np.array([1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0])
HEADER_BYTES = 3 * 4
EXPECTED_BYTES = HEADER_BYTES + 3 * RES_THETA_H * RES_THETA_D * RES_PHI_D * 8
NO_DATA = -1.0
FORMAT = "merl-binary"
CITATION = ("Matusik, Pfister, Brand, McMillan, 'A Data-Driven Reflectance Model', ACM TOG 22(3) 2003 "
            "(MERL BRDF database, table layout of BRDFRead.cpp)")


def bin_indices(theta_h: np.ndarray, theta_d: np.ndarray, phi_d: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Table indices of half/difference angles (radians), exactly as ``BRDFRead.cpp`` computes them."""
    th = np.sqrt(np.maximum(np.asarray(theta_h, dtype=np.float64), 0.0) / (np.pi / 2)) * RES_THETA_H
    td = np.asarray(theta_d, dtype=np.float64) / (np.pi / 2) * RES_THETA_D
    pd = np.asarray(phi_d, dtype=np.float64)
    pd = np.where(pd < 0.0, pd + np.pi, pd) / np.pi * RES_PHI_D
    return tuple(np.clip(np.trunc(x), 0, n - 1).astype(np.intp)
                 for x, n in ((th, RES_THETA_H), (td, RES_THETA_D), (pd, RES_PHI_D)))


def bin_centres() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The angles (radians) at the middle of each index interval: theta_h [90], theta_d [90], phi_d [180]."""
    k_h = (np.arange(RES_THETA_H) + 0.5) / RES_THETA_H
    theta_h = k_h * k_h * (np.pi / 2)
    theta_d = (np.arange(RES_THETA_D) + 0.5) / RES_THETA_D * (np.pi / 2)
    phi_d = (np.arange(RES_PHI_D) + 0.5) / RES_PHI_D * np.pi
    return theta_h, theta_d, phi_d


@dataclass(frozen=True)
class MerlTable:
    """A MERL table in 1/sr: ``rgb`` [3, 90, 90, 180] (channel, theta_h, theta_d, phi_d), NaN = no data."""

    rgb: np.ndarray
    name: str = "merl"
    file: str | None = None

    def evaluate(self, l: np.ndarray, v: np.ndarray) -> np.ndarray:
        """RGB BRDF [N, 3] (1/sr) at directions l, v [N, 3] by nearest-bin lookup; 0 below the horizon,
        NaN where the table has no data."""
        l = np.atleast_2d(np.asarray(l, dtype=np.float64))
        v = np.atleast_2d(np.asarray(v, dtype=np.float64))
        i, j, k = bin_indices(*half_diff_angles(l, v))
        out = self.rgb[:, i, j, k].T
        above = (l[:, 2] > 0) & (v[:, 2] > 0)
        return np.where(above[:, None], out, 0.0)

    def inplane_measurement(self, plan: str = "DS1"):
        """The in-plane RGB measurement of Section 3.2 on a plan's pairs (default DS1).

        Incident and reflected directions lie in one plane (reflected azimuth 0° or 180° relative to
        the incident one) at the signed angles of :func:`brdfx.model.geometry.inplane_directions`. Pairs
        whose bin has no data are left out and the count is recorded in the provenance.
        """

        p = get_plan(plan)
        values = self.evaluate(*inplane_directions(p.theta_i, p.theta_r))
        keep = np.all(np.isfinite(values), axis=1)
        where = self.file or self.name
        if not keep.any():
            raise InputError(f"{where}: the table has no data at any of plan {p.name}'s in-plane pairs")
        processing = [f"in-plane query (Section 3.2) on plan {p.name}'s {len(p)} pairs, nearest bin of "
                      f"the 90x90x180 half/difference table",
                      "MERL channel scales R 1/1500, G 1.15/1500, B 1.66/1500"]
        if not keep.all():
            processing.append(f"left out {int((~keep).sum())} pairs whose bins have no data")
        provenance = {"source": "imported", "format": FORMAT, "plan": p.name,
                      "sample": {"id": self.name, "description": f"MERL table {self.name}"},
                      "processing": processing, "citation": CITATION,
                      "software": {"name": "brdfx", "version": __version__}}
        if self.file is not None:
            provenance["file"] = Path(self.file).name
        return Measurement(theta_i=p.theta_i[keep], theta_r=p.theta_r[keep], values=values[keep],
                           name=self.name, provenance=provenance)


def read_merl_binary(path: str | os.PathLike) -> MerlTable:
    """Read a MERL ``.binary`` file; a one-line BrdfxError for a wrong size, wrong dimensions or bad values."""
    path = Path(path)
    try:
        size = path.stat().st_size
        with path.open("rb") as fh:
            header = fh.read(HEADER_BYTES)
            if len(header) < HEADER_BYTES or size != EXPECTED_BYTES:
                dims = np.frombuffer(header, "<i4") if len(header) == HEADER_BYTES else None
                _check_dims(path, dims)
                raise InputError(f"{path}: a MERL table is {EXPECTED_BYTES} bytes (12-byte header + 3 x 90x90x180 "
                                 f"float64), this file has {size} bytes (truncated or not a MERL file)")
            _check_dims(path, np.frombuffer(header, "<i4"))
            data = np.frombuffer(fh.read(), "<f8").reshape((3,) + SHAPE)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if not np.all(np.isfinite(data)):
        c, i, j, k = np.argwhere(~np.isfinite(data))[0]
        raise InputError(f"{path}: NaN or infinite value in channel {'RGB'[c]} at bin "
                         f"(theta_h {i}, theta_d {j}, phi_d {k})")
    rgb = np.where(data < 0.0, np.nan, data * CHANNEL_SCALE[:, None, None, None])
    return MerlTable(rgb=rgb, name=path.name.split(".")[0], file=str(path))


def _check_dims(path: Path, dims: np.ndarray | None) -> None:
    if dims is not None and tuple(int(d) for d in dims) != SHAPE:
        raise InputError(f"{path}: MERL header dimensions {'x'.join(str(int(d)) for d in dims)}, expected "
                         f"{'x'.join(map(str, SHAPE))} (isotropic theta_h x theta_d x phi_d)")


def write_merl_binary(path: str | os.PathLike,
                      rgb_function: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> Path:
    """Tabulate ``rgb_function(l, v) -> [N, 3]`` (1/sr) at the bin centres and write a MERL file atomically.

    Values are divided by the channel scales; bins whose directions fall below the horizon are
    written as -1 (no data). Evaluated one theta_h row (16 200 directions) at a time.
    """
    theta_h, theta_d, phi_d = bin_centres()
    td, pd = np.meshgrid(theta_d, phi_d, indexing="ij")
    table = np.empty((3,) + SHAPE)
    for i, th in enumerate(theta_h):
        l, v = directions_from_half_diff(th, td.reshape(-1), pd.reshape(-1))
        values = np.asarray(rgb_function(l, v), dtype=np.float64).reshape(-1, 3) / CHANNEL_SCALE
        below = (l[:, 2] <= 0) | (v[:, 2] <= 0)
        values[below] = NO_DATA
        table[:, i] = values.T.reshape(3, RES_THETA_D, RES_PHI_D)
    if not np.all(np.isfinite(table)):
        raise InputError(f"{path}: the function gave NaN or infinite values; nothing written")
    data = np.array(SHAPE, dtype="<i4").tobytes() + table.astype("<f8").tobytes()
    return atomic_write_bytes(path, data)
