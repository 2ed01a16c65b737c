"""Measurement files -> :class:`~brdfx.measurement.core.Measurement`: one dispatcher, one reader per format.

Formats (:func:`read_measurement` picks one by extension and content):

* ``.meas``: brdfx's own JSON document (:meth:`Measurement.load`, ``schemas/measurement.schema.json``).
* **Goniospectrophotometer CSV** (``gcms-csv``, :func:`read_gcms_csv`), the shape of the paper's GCMS
  export (Section 2.2): optional ``# key: value`` metadata lines, then the header
  ``sample,theta_i,theta_r,390,400,...,730`` and one row per (sample, theta_i, theta_r): spectral
  radiance factor beta at 10 nm steps. ``sample`` is the material id, or ``N9`` on the rows of the
  Munsell N9 reference white. The reader keeps |theta_i|, |theta_r| <= 60° and 400-700 nm, as the paper
  does, and converts with Eq. 13 (Appendix B), f = 0.79/pi * beta_material / beta_N9, where beta_N9 is
  taken (1) at the same geometry, else (2) interpolated linearly in theta_r between the N9 rows at the
  same theta_i (constant beyond the outermost ones), else (3) the mean over all N9 rows; the counts of
  each case are recorded in the provenance.
* **Plain CSV** (``plain-csv``, :func:`read_plain_csv`): header ``theta_i,theta_r`` then ``r,g,b`` or one
  column per wavelength ``400nm,410nm,...`` (uniform steps); values are BRDF in 1/sr, taken as they are.
* **MERL** ``.binary`` (:mod:`brdfx.measurement.merl_binary`): queried in-plane on DS1's pairs (Section 3.2).

Angles are the signed in-plane angles of :mod:`brdfx.model.geometry` (mirror direction theta_r = theta_i), in
degrees. Every problem with a file is a one-line :class:`~brdfx.errors.BrdfxError` naming the file, and
the line and column where there is one.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import brdfx.measurement.merl_binary as merl_binary
from brdfx.errors import InputError
from brdfx.measurement.core import MAX_WAVELENGTH_NM, Measurement
from brdfx import __version__

GCMS_FORMAT = "gcms-csv"
PLAIN_FORMAT = "plain-csv"
REFERENCE_WHITE_ID = "N9"
REFERENCE_WHITE_NAME = "Munsell N9"
REFERENCE_WHITE_REFLECTANCE = 0.79  # Eq. 13 (the sheet's 78.66 %, rounded as in the paper)
GCMS_ANGLE_LIMIT_DEG = 60.0
GCMS_WAVELENGTH_RANGE_NM = (400.0, 700.0)
GCMS_STEP_NM = 10.0
RGB_COLUMNS = ("r", "g", "b")

# ``# key: value`` metadata -> provenance (keys case-insensitive; others are kept in "notes")
_INSTRUMENT_KEYS = ("instrument", "model", "serial_number", "firmware", "light_source")
_TOP_KEYS = {"operator": "operator", "date": "started", "started": "started", "finished": "finished",
             "notes": "notes"}
_WAVELENGTH_COLUMN = re.compile(r"^(\d+(?:\.\d+)?)(nm)?$")


def read_measurement(path: str | os.PathLike) -> Measurement:
    """Read any supported measurement file, choosing the reader by extension and content."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file" if not path.exists() else f"{path}: not a file")
    if path.suffix.lower() == ".meas":
        return Measurement.load(path)
    if path.suffix.lower() == ".binary" or _starts_with_merl_header(path):
        return merl_binary.read_merl_binary(path).inplane_measurement()
    text = _read_text(path)
    if text.lstrip().startswith("{"):
        return Measurement.load(path)
    table = _CsvTable.parse(path, text)
    first = table.header[0].lower()
    if first == "sample":
        return _gcms_from_table(table)
    if first == "theta_i":
        return _plain_from_table(table)
    raise InputError(f"{path}: unrecognised file (expected a .meas document, a MERL .binary table, or a CSV whose "
                     f"header starts with 'sample,theta_i,theta_r' (goniospectrophotometer) or 'theta_i,theta_r' "
                     f"(plain); line {table.header_line} starts with {table.header[0]!r})")


def read_gcms_csv(path: str | os.PathLike) -> Measurement:
    """Read a goniospectrophotometer CSV (radiance factor + Munsell N9 rows), crop and apply Eq. 13."""
    path = Path(path)
    return _gcms_from_table(_CsvTable.parse(path, _read_text(path)))


def read_plain_csv(path: str | os.PathLike) -> Measurement:
    """Read a plain CSV of BRDF values (1/sr): ``theta_i,theta_r`` then ``r,g,b`` or ``<n>nm`` columns."""
    path = Path(path)
    return _plain_from_table(_CsvTable.parse(path, _read_text(path)))


# -- text and table parsing ----------------------------------------------------------------------

def _starts_with_merl_header(path: Path) -> bool:
    try:
        with path.open("rb") as fh:
            head = fh.read(12)
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    return len(head) == 12 and tuple(np.frombuffer(head, "<i4")) == merl_binary.SHAPE


def _read_text(path: Path) -> str:
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if not data.strip():
        raise InputError(f"{path}: the file is empty")
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise InputError(f"{path}: UTF-16 encoded text; save the file as UTF-8")
    if b"\x00" in data[:4096]:
        raise InputError(f"{path}: binary data, not a text measurement file")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise InputError(f"{path}: line {line}: not UTF-8 text (byte 0x{data[exc.start]:02x}); "
                         f"save the file as UTF-8") from None


@dataclass
class _CsvTable:
    """A CSV file split into metadata, header and data lines, with the file's line numbers.

    Fields are separated by commas, without quoting; ``#`` lines are comments, and ``# key: value``
    lines before the header are metadata.
    """

    path: Path
    metadata: dict[str, str]
    header: list[str]
    header_line: int
    rows: list[str]  # the data lines as text
    lines: np.ndarray  # file line number of each data line

    @classmethod
    def parse(cls, path: Path, text: str) -> "_CsvTable":
        metadata: dict[str, str] = {}
        header: list[str] | None = None
        header_line = 0
        rows, lines = [], []
        for number, line in enumerate(text.splitlines(), start=1):
            stripped = line.strip()
            if not stripped:
                continue
            if stripped.startswith("#"):
                if header is None and ":" in stripped:
                    key, value = stripped[1:].split(":", 1)
                    metadata[key.strip().lower()] = value.strip()
                continue
            if header is None:
                header, header_line = [f.strip() for f in stripped.split(",")], number
                continue
            rows.append(stripped)
            lines.append(number)
        if header is None:
            raise InputError(f"{path}: no header line (only comments)")
        if not rows:
            raise InputError(f"{path}: a header but no data rows")
        return cls(path, metadata, header, header_line, rows, np.asarray(lines))

    def column(self, index: int) -> list[str]:
        """One column's fields as stripped text."""
        return [row.split(",")[index].strip() for row in self.rows]

    def numbers(self, first_column: int) -> np.ndarray:
        """The columns from ``first_column`` on as float64 [rows, columns] (numpy's C parser); a ragged row or
        a cell that is not a number is reported with its line and column."""
        cells = [row.split(",", first_column)[-1] for row in self.rows] if first_column else self.rows
        width = len(self.header) - first_column
        try:
            data = np.loadtxt(cells, delimiter=",", dtype=np.float64, comments=None, ndmin=2)
            if data.shape == (len(cells), width):
                return data
        except ValueError:
            pass
        data = np.empty((len(cells), width))
        for r, (row, number) in enumerate(zip(cells, self.lines)):
            fields = row.split(",")
            if len(fields) != width:
                raise InputError(f"{self.path}: line {number}: {len(fields) + first_column} fields, the header "
                                 f"(line {self.header_line}) has {len(self.header)}")
            for c, cell in enumerate(fields):
                try:
                    data[r, c] = float(cell)
                except ValueError:
                    what = "empty" if not cell.strip() else f"{cell.strip()!r} is not a number"
                    column = self.header[first_column + c]
                    raise InputError(f"{self.path}: line {number}: column {column!r}: {what}") from None
        return data  # cells numpy refuses but Python's float() reads, such as 1_000

    def check_header(self, expected: tuple[str, ...], layout: str) -> None:
        got = tuple(h.lower() for h in self.header[:len(expected)])
        if got != expected:
            missing = [e for e in expected if e not in got]
            problem = f"missing column {missing[0]!r}" if missing else "columns out of order"
            raise InputError(f"{self.path}: line {self.header_line}: {problem}; the header must start with "
                             f"{','.join(expected)} ({layout})")


def _check_samples(table: _CsvTable, theta: np.ndarray, values: np.ndarray, columns: list[str],
                   rows: np.ndarray | None = None) -> None:
    """NaN/inf, |angle| > 90°, negative values and duplicate pairs, reported with line and column.

    ``theta`` [N, 2] and ``values`` [N, C] belong to the table rows ``rows`` (all rows if None); the
    names of the C value columns are ``columns``.
    """
    lines = table.lines if rows is None else table.lines[rows]
    where = str(table.path)
    names = ["theta_i", "theta_r"] + list(columns)
    both = np.concatenate([theta, values], axis=1)
    bad = ~np.isfinite(both)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise InputError(f"{where}: line {lines[r]}: column {names[c]!r} is {both[r, c]} (finite numbers needed)")
    bad = np.abs(theta) > 90.0
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise InputError(f"{where}: line {lines[r]}: {names[c]} = {theta[r, c]:g}° is beyond ±90° "
                         f"(signed in-plane angles in degrees expected)")
    bad = values < 0.0
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise InputError(f"{where}: line {lines[r]}: column {columns[c]!r} is negative ({values[r, c]:g})")
    _, first, inverse = np.unique(theta, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    dup = np.flatnonzero(first[inverse] != np.arange(len(theta)))
    if dup.size:
        r = dup[0]
        raise InputError(f"{where}: line {lines[r]}: duplicate pair theta_i={theta[r, 0]:g}, "
                         f"theta_r={theta[r, 1]:g} (first on line {lines[first[inverse[r]]]})")


def _wavelength_grid(table: _CsvTable, names: list[str], *, bare_numbers: bool) -> np.ndarray:
    """Wavelengths from column names ``<n>nm`` (or bare ``<n>`` if allowed), strictly uniform steps."""
    waves = []
    for name in names:
        m = _WAVELENGTH_COLUMN.match(name.lower())
        if not m or (m.group(2) is None and not bare_numbers):
            form = "'<n>' or '<n>nm'" if bare_numbers else "'<n>nm' (e.g. 400nm)"
            raise InputError(f"{table.path}: line {table.header_line}: column {name!r} is not a wavelength "
                             f"(expected {form})")
        waves.append(float(m.group(1)))
        if not 0 < waves[-1] <= MAX_WAVELENGTH_NM:
            raise InputError(f"{table.path}: line {table.header_line}: column {name!r}: wavelengths must be in "
                             f"(0, {MAX_WAVELENGTH_NM:g}] nm")
    w = np.asarray(waves)
    steps = np.diff(w)
    if len(w) > 1 and (np.any(steps <= 0) or np.ptp(steps) > 1e-9):
        raise InputError(f"{table.path}: line {table.header_line}: wavelength columns "
                         f"{', '.join(f'{x:g}' for x in w)} nm are not strictly increasing in uniform steps")
    return w


def _provenance(table: _CsvTable, fmt: str, sample_id: str, processing: list[str] | None = None) -> dict:
    meta = dict(table.metadata)
    prov: dict = {"source": "imported", "file": table.path.name, "format": fmt,
                  "sample": {"id": sample_id}}
    if "description" in meta:
        prov["sample"]["description"] = meta.pop("description")
    instrument = {k if k != "instrument" else "name": meta.pop(k) for k in _INSTRUMENT_KEYS if k in meta}
    if instrument:
        prov["instrument"] = instrument
    for key, target in _TOP_KEYS.items():
        if key in meta:
            prov[target] = meta.pop(key)
    meta.pop("reference_reflectance", None)
    meta.pop("sample", None)
    if meta:
        extra = "; ".join(f"{k}: {v}" for k, v in meta.items())
        prov["notes"] = f"{prov['notes']}; {extra}" if "notes" in prov else extra
    if processing:
        prov["processing"] = processing
    prov["software"] = {"name": "brdfx", "version": __version__}
    return prov


# -- goniospectrophotometer CSV ------------------------------------------------------------------

def _gcms_from_table(table: _CsvTable) -> Measurement:
    path = table.path
    table.check_header(("sample", "theta_i", "theta_r"), "goniospectrophotometer CSV")
    waves = _wavelength_grid(table, table.header[3:], bare_numbers=True)
    lo, hi = GCMS_WAVELENGTH_RANGE_NM
    if len(waves) < 2 or abs(waves[1] - waves[0] - GCMS_STEP_NM) > 1e-9:
        raise InputError(f"{path}: line {table.header_line}: goniospectrophotometer wavelengths must be in "
                         f"{GCMS_STEP_NM:g} nm steps")
    if waves[0] > lo + 1e-9 or waves[-1] < hi - 1e-9 or np.min(np.abs(waves - lo)) > 1e-9:
        raise InputError(f"{path}: line {table.header_line}: wavelengths {waves[0]:g}-{waves[-1]:g} nm do not "
                         f"cover {lo:g}-{hi:g} nm at 10 nm")
    samples = np.array(table.column(0))
    if np.any(samples == ""):
        raise InputError(f"{path}: line {table.lines[np.argmax(samples == '')]}: column 'sample' is empty")
    is_white = np.char.upper(samples) == REFERENCE_WHITE_ID
    materials = sorted({str(s) for s in samples[~is_white]})
    if not materials:
        raise InputError(f"{path}: only reference-white rows (sample {REFERENCE_WHITE_ID}), no material rows")
    if len(materials) > 1:
        raise InputError(f"{path}: more than one material ({', '.join(materials[:4])}); one material per file, "
                         f"plus its {REFERENCE_WHITE_ID} rows")
    if not is_white.any():
        raise InputError(f"{path}: no Munsell N9 reference-white rows (sample {REFERENCE_WHITE_ID}); Eq. 13 needs them")
    reflectance = _reference_reflectance(table)

    data = table.numbers(1)
    theta, beta = data[:, :2], data[:, 2:]
    columns = table.header[3:]
    for rows in (np.flatnonzero(~is_white), np.flatnonzero(is_white)):
        _check_samples(table, theta[rows], beta[rows], columns, rows)

    lim = GCMS_ANGLE_LIMIT_DEG
    inside = np.all(np.abs(theta) <= lim + 1e-9, axis=1)
    band = (waves >= lo - 1e-9) & (waves <= hi + 1e-9)
    mat = ~is_white & inside
    white = is_white & inside
    if not mat.any():
        raise InputError(f"{path}: no material rows with |theta_i|, |theta_r| <= {lim:g}°")
    if not white.any():
        raise InputError(f"{path}: no {REFERENCE_WHITE_ID} rows with |theta_i|, |theta_r| <= {lim:g}°")
    theta_m, beta_m = theta[mat], beta[mat][:, band]
    theta_w, beta_w = theta[white], beta[white][:, band]
    if np.any(beta_w <= 0.0):
        r, c = np.argwhere(beta_w <= 0.0)[0]
        line = table.lines[np.flatnonzero(white)[r]]
        raise InputError(f"{path}: line {line}: the {REFERENCE_WHITE_ID} radiance factor is 0 at "
                         f"{waves[band][c]:g} nm; Eq. 13 divides by it")
    with np.errstate(all="ignore"):  # extreme radiance factors overflow: refused below, no warning
        beta_n9, counts = _reference_white_at(theta_m, theta_w, beta_w)
        values = reflectance / np.pi * beta_m / beta_n9  # Eq. 13
    if not np.all(np.isfinite(values)):
        r = int(np.argwhere(~np.isfinite(values))[0, 0])
        raise InputError(f"{path}: line {table.lines[np.flatnonzero(mat)[r]]}: Eq. 13 overflows (radiance factors "
                         f"beyond the float range relative to the {REFERENCE_WHITE_ID} rows)")
    equation = (f"Eq. 13: f = {reflectance:g}/pi * beta_material / beta_N9; beta_N9 at the same geometry, else "
                f"interpolated linearly in theta_r at the same theta_i (constant beyond the outermost N9 "
                f"rows), else the mean of all N9 rows")
    processing = [
        f"cropped to |theta_i|, |theta_r| <= {lim:g}° ({int(mat.sum())} of {int((~is_white).sum())} material rows, "
        f"{int(white.sum())} of {int(is_white.sum())} {REFERENCE_WHITE_ID} rows)",
        f"cropped to {lo:g}-{hi:g} nm ({int(band.sum())} of {len(waves)} bands)",
        f"Eq. 13 with Munsell N9 {reflectance:g}: beta_N9 at the same geometry for {counts[0]} pairs, "
        f"interpolated at the same theta_i for {counts[1]}, mean of all N9 rows for {counts[2]}",
    ]
    provenance = _provenance(table, GCMS_FORMAT, materials[0], processing)
    provenance.setdefault("instrument", {})["reference_white"] = f"{REFERENCE_WHITE_NAME} ({reflectance:g})"
    reference_white = {"name": REFERENCE_WHITE_NAME, "reflectance": reflectance,
                       "theta_i_deg": theta_w[:, 0].tolist(), "theta_r_deg": theta_w[:, 1].tolist(),
                       "values": beta_w.tolist(), "equation": equation}
    return Measurement(theta_i=theta_m[:, 0], theta_r=theta_m[:, 1], values=values, wavelengths_nm=waves[band],
                       name=materials[0], provenance=provenance, reference_white=reference_white).checked(str(path))


def _reference_reflectance(table: _CsvTable) -> float:
    text = table.metadata.get("reference_reflectance")
    if text is None:
        return REFERENCE_WHITE_REFLECTANCE
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0.0 < value <= 1.0:
        raise InputError(f"{table.path}: '# reference_reflectance: {text}' must be a number in (0, 1]")
    return value


def _reference_white_at(theta_m: np.ndarray, theta_w: np.ndarray, beta_w: np.ndarray
                        ) -> tuple[np.ndarray, tuple[int, int, int]]:
    """beta_N9 [N, C] for each material pair by the rule of the module docstring, and the count per case."""
    out = np.empty((len(theta_m), beta_w.shape[1]))
    exact = {(a, b): k for k, (a, b) in enumerate(np.round(theta_w, 6).tolist())}
    index = np.array([exact.get((a, b), -1) for a, b in np.round(theta_m, 6).tolist()])
    same = index >= 0
    out[same] = beta_w[index[same]]
    interpolated = 0
    rest = np.flatnonzero(~same)
    for ti in np.unique(theta_m[rest, 0]):
        rows = rest[theta_m[rest, 0] == ti]
        at_ti = np.flatnonzero(np.abs(theta_w[:, 0] - ti) < 1e-6)
        if at_ti.size == 0:
            continue
        order = at_ti[np.argsort(theta_w[at_ti, 1])]
        for c in range(beta_w.shape[1]):
            out[rows, c] = np.interp(theta_m[rows, 1], theta_w[order, 1], beta_w[order, c])
        same[rows] = True
        interpolated += len(rows)
    mean = ~same
    out[mean] = beta_w.mean(axis=0)
    return out, (int(np.sum(index >= 0)), interpolated, int(mean.sum()))


# -- plain CSV -----------------------------------------------------------------------------------

def _plain_from_table(table: _CsvTable) -> Measurement:
    table.check_header(("theta_i", "theta_r"), "plain CSV")
    columns = table.header[2:]
    if not columns:
        raise InputError(f"{table.path}: line {table.header_line}: no value columns after theta_i,theta_r "
                         f"(expected r,g,b or 400nm,410nm,...)")
    lowered = tuple(c.lower() for c in columns)
    if lowered == RGB_COLUMNS:
        waves = None
    elif any(c in RGB_COLUMNS for c in lowered):
        raise InputError(f"{table.path}: line {table.header_line}: RGB columns must be exactly r,g,b "
                         f"(got {','.join(columns)})")
    else:
        waves = _wavelength_grid(table, columns, bare_numbers=False)
    data = table.numbers(0)
    theta, values = data[:, :2], data[:, 2:]
    _check_samples(table, theta, values, columns)
    name = table.metadata.get("sample") or table.path.stem
    provenance = _provenance(table, PLAIN_FORMAT, name)
    return Measurement(theta_i=theta[:, 0], theta_r=theta[:, 1], values=values, wavelengths_nm=waves,
                       name=name, provenance=provenance).checked(str(table.path))
