"""``brdfx eval ARTIFACT``: evaluate an artifact at directions, in-plane angles or the rows of a CSV file.

Directions: ``--wi x,y,z --wo x,y,z`` (unit vectors to 1e-3, shading frame, z = normal; others are refused). Angles:
``--theta-i DEG --theta-r DEG`` (signed in-plane, mirror at theta_r = theta_i; comma lists allowed).
``--wavelength NM`` for spectral models. A CSV (``--input``) has a header with columns
``wi_x,wi_y,wi_z,wo_x,wo_y,wo_z`` or ``theta_i,theta_r`` and optionally ``wavelength_nm``. The result
is CSV: the input columns and f (1/sr) per output channel, printed or written with ``-o``.
"""

from __future__ import annotations

import argparse

from brdfx.cli.outputs import add_force_option

DIRECTION_COLUMNS = ("wi_x", "wi_y", "wi_z", "wo_x", "wo_y", "wo_z")
ANGLE_COLUMNS = ("theta_i", "theta_r")
UNIT_TOLERANCE = 1e-3
"""How far from 1 the length of a --wi/--wo (or CSV) direction may be (typed-in decimals, float rounding)."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("artifact", help="artifact directory (<name>.brdfx)")
    parser.add_argument("--wi", help="direction toward the light x,y,z")
    parser.add_argument("--wo", help="direction toward the viewer x,y,z")
    parser.add_argument("--theta-i", help="incident angle(s) in degrees, comma separated")
    parser.add_argument("--theta-r", help="reflected angle(s) in degrees, comma separated")
    parser.add_argument("--wavelength", help="wavelength(s) in nm (spectral models), comma separated")
    parser.add_argument("--input", help="CSV of inputs (columns wi_x..wo_z or theta_i,theta_r[,wavelength_nm])")
    parser.add_argument("-o", "--output", help="write the CSV here instead of printing it")
    add_force_option(parser)


def _numbers(text: str, what: str, count: int | None = None):
    import numpy as np

    from brdfx.errors import InputError

    try:
        values = np.array([float(x) for x in text.split(",")], dtype=np.float64)
    except ValueError:
        raise InputError(f"{what}: {text!r} is not a comma-separated list of numbers") from None
    if not np.all(np.isfinite(values)) or (count is not None and len(values) != count):
        raise InputError(f"{what}: expected {count or 'finite'} numbers, got {text!r}")
    return values


def _read_csv(path: str) -> dict:
    import numpy as np

    from brdfx.errors import InputError
    from brdfx.fileio import read_csv_rows

    rows = read_csv_rows(path, "input")
    if len(rows) < 2:
        raise InputError(f"{path}: expected a header line and at least one row")
    header = [h.strip() for h in rows[0]]
    columns = {}
    for name in header:
        if name in columns or not name:
            raise InputError(f"{path}: duplicate or empty column name {name!r}")
        columns[name] = []
    for line, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            raise InputError(f"{path}: line {line}: {len(row)} cells, the header has {len(header)}")
        for name, cell in zip(header, row):
            try:
                value = float(cell)
            except ValueError:
                raise InputError(f"{path}: line {line}: column {name}: {cell[:40]!r} is not a number") from None
            if not np.isfinite(value):
                raise InputError(f"{path}: line {line}: column {name}: {cell.strip()[:40]!r} (finite numbers needed)")
            columns[name].append(value)
    return {k: np.asarray(v) for k, v in columns.items()}


def run(args: argparse.Namespace) -> int:
    import sys

    import numpy as np

    from brdfx.errors import BrdfxError, InputError
    from brdfx.fileio import atomic_write_text, refuse_existing
    from brdfx.artifact.runtime import load

    if args.output:
        refuse_existing([args.output], force=args.force)
    try:
        model = load(args.artifact)
    except BrdfxError as exc:  # an artifact that fails validation is unusable input here (exit 2, as export/render)
        raise InputError(str(exc)) from None
    wavelength = _numbers(args.wavelength, "--wavelength") if args.wavelength else None
    if args.input:
        if args.wi or args.wo or args.theta_i or args.theta_r:
            raise InputError("give either --input or directions/angles on the command line, not both")
        cols = _read_csv(args.input)
        if "wavelength_nm" in cols:
            wavelength = cols["wavelength_nm"]
    elif args.wi or args.wo:
        if not (args.wi and args.wo):
            raise InputError("--wi and --wo go together")
        if model.artifact.signature != "direction":
            raise InputError(f"{args.artifact}: an {model.artifact.kind} model ({model.artifact.signature} signature) "
                             f"takes angles: use --theta-i/--theta-r (and --wavelength), not --wi/--wo")
        wi, wo = _numbers(args.wi, "--wi", 3), _numbers(args.wo, "--wo", 3)
        cols = dict(zip(DIRECTION_COLUMNS, np.concatenate([wi, wo])[:, None]))
    elif args.theta_i and args.theta_r:
        ti, tr = np.broadcast_arrays(_numbers(args.theta_i, "--theta-i"), _numbers(args.theta_r, "--theta-r"))
        cols = {"theta_i": ti, "theta_r": tr}
    else:
        raise InputError("give --wi/--wo, --theta-i/--theta-r, or --input CSV")
    if "wavelength_nm" in model.input_names and wavelength is None:
        raise InputError(f"{args.artifact}: a spectral model needs --wavelength NM (or a wavelength_nm column)")
    if all(c in cols for c in DIRECTION_COLUMNS):
        wi = np.stack([cols[c] for c in DIRECTION_COLUMNS[:3]], axis=1)
        wo = np.stack([cols[c] for c in DIRECTION_COLUMNS[3:]], axis=1)
        for name, d in (("wi", wi), ("wo", wo)):
            length = np.linalg.norm(d, axis=1)
            if not np.all(np.abs(length - 1.0) <= UNIT_TOLERANCE):
                row = int(np.argmax(np.abs(length - 1.0)))
                where = f"{args.input}: row {row + 1}: " if args.input else ""
                raise InputError(f"{where}{name} = {','.join(f'{x:g}' for x in d[row])} has length {length[row]:.6g}; "
                                 f"directions are unit vectors")
        f = model.evaluate_directions(wi, wo, wavelength)
        inputs = {c: cols[c] for c in DIRECTION_COLUMNS}
    elif all(c in cols for c in ANGLE_COLUMNS):
        f = model.evaluate_inplane(cols["theta_i"], cols["theta_r"], wavelength)
        inputs = {c: cols[c] for c in ANGLE_COLUMNS}
    else:
        raise InputError(f"{args.input}: needs columns {','.join(DIRECTION_COLUMNS)} or {','.join(ANGLE_COLUMNS)}")
    n = len(f)
    if wavelength is not None:
        inputs["wavelength_nm"] = wavelength
    inputs = {k: np.broadcast_to(v, (n,)) for k, v in inputs.items()}
    channels = model.artifact.document["model"].get("parameters", {}).get("channels", [])
    names = [f"f_{c}" for c in channels] if f.shape[1] > 1 and len(channels) == f.shape[1] else (
        ["f"] if f.shape[1] == 1 else [f"f_{i}" for i in range(f.shape[1])])
    lines = [",".join(list(inputs) + names)]
    for i in range(n):
        lines.append(",".join([f"{float(v[i]):.9g}" for v in inputs.values()] + [f"{x:.9g}" for x in f[i]]))
    text = "\n".join(lines) + "\n"
    if args.output:
        atomic_write_text(args.output, text)
        print(f"wrote {args.output} ({n} rows)", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0
