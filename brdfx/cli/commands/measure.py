"""``brdfx measure ARTIFACT --plan DS1 -o out.csv``: a software measurement (Objective B).

Evaluates an artifact with onnxruntime on a sampling plan and writes the result in the
goniospectrophotometer CSV layout that ``brdfx fit``/``train`` read back (or ``.meas``); see
:mod:`brdfx.software_measurement`.
"""

from __future__ import annotations

import argparse

from brdfx.cli.outputs import add_force_option


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("artifact", help="an artifact directory (<name>.brdfx)")
    parser.add_argument("--plan", default="DS1", help="DS1-DS4 or a plan CSV (header theta_i,theta_r); default DS1")
    parser.add_argument("-o", "--output", required=True,
                        help="output file: .csv (instrument layout) or .meas (brdfx document)")
    parser.add_argument("--layout", choices=["gcms", "plain"], default="gcms",
                        help="CSV layout: gcms (goniospectrophotometer radiance factors + N9 rows, default) or "
                             "plain (theta_i,theta_r,400nm,... in 1/sr)")
    parser.add_argument("--wavelengths", metavar="START:STOP:STEP",
                        help="wavelengths in nm for spectral models (default: the model's bands, or 400:700:10 "
                             "for an MLP); refused outside the model's trained range")
    add_force_option(parser)


def _wavelengths(text: str | None):
    import numpy as np

    from brdfx.errors import InputError

    if text is None:
        return None
    try:
        start, stop, step = (float(x) for x in text.split(":"))
    except ValueError:
        raise InputError(f"--wavelengths {text!r}: expected START:STOP:STEP in nm, e.g. 400:700:10") from None
    if not (np.isfinite([start, stop, step]).all() and step > 0 and stop >= start):
        raise InputError(f"--wavelengths {text!r}: need finite START <= STOP and STEP > 0")
    return np.arange(start, stop + step * 1e-6, step)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from brdfx.materials import SIMULATED
    from brdfx.errors import InputError
    from brdfx.fileio import refuse_existing
    from brdfx.software_measurement import software_measurement, write_software_measurement

    name = args.artifact
    make = {"simulated": f"'brdfx train {name}' (spectral MLP) or 'brdfx fit {name} -o DIR'",
            "merl": f"'brdfx fit {name} -o DIR'", "loew2012": f"'brdfx export {name} --format artifact'"}
    kind = "simulated" if name in SIMULATED else name.split("/", 1)[0] if "/" in name else None
    if kind in make and not Path(name).exists():
        raise InputError(f"{name}: brdfx measure takes an artifact folder, not a material; make one with {make[kind]}")
    refuse_existing([args.output], force=args.force)
    m = software_measurement(args.artifact, args.plan, wavelengths_nm=_wavelengths(args.wavelengths))
    path = write_software_measurement(m, args.output, args.layout)
    what = f"{m.values.shape[1]} wavelengths" if m.is_spectral else "RGB"
    print(f"{path}: software measurement of {m.name!r}, {len(m)} pairs x {what} "
          f"(plan {m.provenance['plan']}; {m.provenance['notes']})")
    return 0
