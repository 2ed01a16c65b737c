"""``brdfx acquire --device SPEC --plan PLAN -o OUT.meas``: take a measurement run with a USB instrument.

Dark and Munsell N9 reference-white readings, then one reading per plan pair, each journaled to
``OUT.meas.journal`` as it arrives; the Measurement (Eq. 13 applied, raw counts kept, provenance read
from the device) is written atomically, with a plot ``OUT.png`` beside it. A disconnect, timeout or
Ctrl-C stops the run (exit 2, or 130 for Ctrl-C) and ``--resume`` continues it.
"""

from __future__ import annotations

import argparse
import sys


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--device", required=True,
                        help="sim:<material> (virtual GSP-1), sim-ooi:<material>[:usb2000|:usb4000], "
                             "ooi[:<serial>] (Ocean Optics, operator-set goniometer), gsp[:<serial>]")
    parser.add_argument("--plan", default="DS4", help="DS1-DS4 or a CSV plan file (default DS4)")
    parser.add_argument("-o", "--output", required=True, help="the measurement file to write (.meas)")
    parser.add_argument("--sample-id", help="the sample's identifier (recorded in the provenance)")
    parser.add_argument("--operator", help="who took the measurement (recorded in the provenance)")
    parser.add_argument("--integration-ms", type=float, help="integration time in ms (default: the device's)")
    parser.add_argument("--resume", action="store_true", help="continue an interrupted run from its journal")
    parser.add_argument("--seed", type=int, default=0, help="noise seed of a simulated device (default 0)")
    parser.add_argument("--delay-scale", type=float, default=1.0,
                        help="timing of a simulated device: 1 realistic, 0 no waiting (default 1)")
    parser.add_argument("--fault", action="append", default=[],
                        help="simulated devices: inject a fault, e.g. disconnect@3, timeout@5, stall@2, "
                             "garbage@4, busy, access (N = readings delivered first)")
    parser.add_argument("--no-plot", action="store_true", help="do not write the PNG plot")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..acquisition import RunInterrupted, run_acquisition
    from ..device_registry import open_instrument
    from ..plans import get_plan

    plan = get_plan(args.plan)
    output = Path(args.output)
    integration = None if args.integration_ms is None else round(args.integration_ms * 1000)
    instrument = open_instrument(args.device, seed=args.seed, delay_scale=args.delay_scale, faults=args.fault,
                                 integration_time_us=integration)
    try:
        result = run_acquisition(instrument, plan, output, device=args.device, sample_id=args.sample_id,
                                 operator=args.operator, resume=args.resume,
                                 progress=not getattr(instrument.goniometer, "interactive", False))
    except RunInterrupted as exc:
        print(f"brdfx acquire: {'' if exc.exit_code == 130 else 'error: '}{exc}", file=sys.stderr)
        return exc.exit_code
    finally:
        instrument.close()
    m = result.measurement
    inst = m.provenance["instrument"]
    plot = None
    if not args.no_plot:
        from ..readings_plot import plot_readings

        plot = plot_readings(m, output.with_suffix(".png"),
                             f"{m.name}: {plan.name} from {inst.get('product', '?')} {inst.get('serial_number', '')}")
    peak = int(m.values.mean(axis=1).argmax())
    print(f"{output}: {len(m)} readings (plan {plan.name}, {result.readings_taken} taken now in "
          f"{result.seconds:.1f} s) from {inst.get('product', '?')} serial {inst.get('serial_number', '?')}, "
          f"{len(m.channels)} bands {m.wavelengths_nm[0]:g}-{m.wavelengths_nm[-1]:g} nm")
    print(f"  BRDF {m.values.min():.4g}-{m.values.max():.4g} 1/sr; brightest at theta_i={m.theta_i[peak]:g}°, "
          f"theta_r={m.theta_r[peak]:g}°" + (f"; plot {plot}" if plot else ""))
    if "notes" in m.provenance:
        print(f"  warning: {m.provenance['notes']}", file=sys.stderr)
    return 0
