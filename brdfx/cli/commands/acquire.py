"""``brdfx acquire --device SPEC --plan PLAN -o OUT.meas``: take a measurement run with a USB instrument.

Dark and Munsell N9 reference-white readings, then one reading per plan pair, each journaled to
``OUT.meas.journal`` as it arrives; the Measurement (Eq. 13 applied, raw counts kept, provenance read
from the device) is written atomically, with a plot ``OUT.meas.png`` beside it. A disconnect, timeout or
Ctrl-C stops the run (exit 2, or 130 for Ctrl-C) and ``--resume`` continues it. An existing ``OUT.meas``
is replaced only with ``--force`` (alias ``--overwrite``). ``--plan adaptive:N`` chooses each pair from the readings before it
(:mod:`brdfx.design`).
"""

from __future__ import annotations

import argparse
import sys

from brdfx.cli.outputs import add_force_option


def configure(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.description = (
        "Take a measurement run with a USB instrument: a dark reading, the Munsell N9 white,\n"
        "then one reading per plan pair; Eq. 13 gives the BRDF. Every reading is journaled to\n"
        "OUTPUT.journal as it arrives, so an interrupted run continues with --resume.\n"
        "Writes OUTPUT and a plot OUTPUT.png; an existing OUTPUT is kept unless --force.")
    parser.epilog = ("examples:\n"
                     "  brdfx devices                  # the instruments found\n"
                     "  brdfx acquire --device sim:gold --plan DS4 -o gold.meas --sample-id G1 --operator Ada\n"
                     "  brdfx acquire --device sim:gold --plan DS1 -o gold.meas --resume   # after an interruption\n"
                     "  brdfx acquire --device sim:merl/nylon --plan adaptive:12 -o nylon.meas   # adaptive design")
    parser.add_argument("--device", required=True, metavar="SPEC",
                        help="sim:MATERIAL (virtual GSP-1; gold, gonio, cn, mag, or any dense measurement: "
                             "merl/NAME, loew2012/NAME, a measurement file), "
                             "sim-ooi:MATERIAL[:usb2000|:usb4000] (emulated Ocean Optics), "
                             "ooi[:SERIAL] (Ocean Optics; you set the goniometer at prompts), gsp[:SERIAL]")
    parser.add_argument("--plan", default="DS4", metavar="PLAN",
                        help="DS1-DS4, a CSV plan file, or adaptive:N (at most N readings, each chosen from the "
                             "earlier ones; default DS4)")
    adaptive = parser.add_argument_group("adaptive plans (--plan adaptive:N)")
    adaptive.add_argument("--target-rrmse", type=float, metavar="X",
                          help="stop before N readings once the predicted glossy relative RMSE is below X")
    adaptive.add_argument("--prior", metavar="P", help="the design's prior: loew2012 (default, the 100 published "
                                                       "fits), loew2012/NAME, or a material (its ABC fit)")
    parser.add_argument("-o", "--output", required=True, metavar="OUTPUT", help="the measurement file to write (.meas)")
    add_force_option(parser, "--overwrite")
    parser.add_argument("--resume", action="store_true",
                        help="continue an interrupted run from OUTPUT.journal (same device, plan and settings)")
    parser.add_argument("--sample-id", metavar="ID", help="the sample's identifier (recorded in the provenance)")
    parser.add_argument("--operator", metavar="NAME", help="who took the measurement (recorded in the provenance)")
    parser.add_argument("--integration-ms", type=float, metavar="MS",
                        help="integration time in ms (default: the device's)")
    parser.add_argument("--no-plot", action="store_true", help="do not write the PNG plot")
    sim = parser.add_argument_group("simulated devices (sim:, sim-ooi:)")
    sim.add_argument("--seed", type=int, default=0, metavar="N", help="noise seed (default 0)")
    sim.add_argument("--noise", type=float, default=1.0, metavar="S",
                     help="scale of the detector noise model: 1 realistic (default), 0 none")
    sim.add_argument("--delay-scale", type=float, default=1.0, metavar="X",
                     help="instrument timing: 1 realistic, 0 no waiting (default 1)")
    sim.add_argument("--fault", action="append", default=[], metavar="KIND[@N]",
                     help="inject a fault: disconnect@N, timeout@N, stall@N, garbage@N (after N readings), "
                          "busy, access (when opening); repeatable")


def run(args: argparse.Namespace) -> int:
    import math
    from pathlib import Path

    from brdfx.acquisition.devices import open_instrument
    from brdfx.acquisition.run import check_output, plan_label, run_acquisition
    from brdfx.fileio import refuse_existing
    from brdfx.acquisition.virtual.usb_backend import Faults
    from brdfx.cli.progress import progress_bar
    from brdfx.errors import InputError

    if args.integration_ms is not None and not (math.isfinite(args.integration_ms) and args.integration_ms > 0):
        raise InputError(f"--integration-ms: expected a positive number of milliseconds, not {args.integration_ms:g}")
    if not (math.isfinite(args.delay_scale) and args.delay_scale >= 0):
        raise InputError(f"--delay-scale: expected a number >= 0, not {args.delay_scale:g}")
    if not (math.isfinite(args.noise) and args.noise >= 0):
        raise InputError(f"--noise: expected a scale >= 0, not {args.noise:g}")
    plan = _plan(args)
    budget = plan.budget if hasattr(plan, "budget") else len(plan)
    for kind, n in Faults.parse(args.fault).reading.items():
        if n >= budget + 2:
            print(f"brdfx acquire: warning: --fault {kind}@{n} will not happen: the run takes {budget + 2} "
                  f"readings (dark, white and {budget} samples)", file=sys.stderr)
    output = Path(args.output)
    check_output(output, resume=args.resume, overwrite=args.force)  # before the device is opened
    if not args.no_plot:
        refuse_existing([f"{output}.png"], force=args.force or args.resume)
    integration = None if args.integration_ms is None else round(args.integration_ms * 1000)
    instrument = open_instrument(args.device, seed=args.seed, delay_scale=args.delay_scale, faults=args.fault,
                                 integration_time_us=integration, noise=args.noise,
                                 operator_streams=(sys.stdin, sys.stderr))
    interactive = getattr(instrument.goniometer, "interactive", False)  # stderr belongs to the prompts
    try:
        with progress_bar(f"acquire {plan_label(plan)}", "reading") as bar:
            result = run_acquisition(instrument, plan, output, device=args.device, sample_id=args.sample_id,
                                     operator=args.operator, resume=args.resume, overwrite=args.force,
                                     progress=None if interactive else bar)
    finally:
        instrument.close()
    m = result.measurement
    inst = m.provenance["instrument"]
    plot = None
    if not args.no_plot:
        from brdfx.measurement.plot import plot_readings

        plot = plot_readings(m, Path(f"{output}.png"),
                             f"{m.name}: {plan_label(plan)} from {inst.get('product', '?')} {inst.get('serial_number', '')}")
    peak = int(m.values.mean(axis=1).argmax())
    print(f"{output}: {len(m)} readings (plan {plan_label(plan)}; {result.readings_taken} taken now of the run's "
          f"{len(m) + 2} with dark and white, in {result.seconds:.1f} s) from {inst.get('product', '?')} serial {inst.get('serial_number', '?')}, "
          f"{len(m.channels)} bands {m.wavelengths_nm[0]:g}-{m.wavelengths_nm[-1]:g} nm")
    print(f"  BRDF {m.values.min():.4g}-{m.values.max():.4g} 1/sr; brightest at theta_i={m.theta_i[peak]:g}°, "
          f"theta_r={m.theta_r[peak]:g}°" + (f"; plot {plot}" if plot else ""))
    if "design" in m.provenance:
        d = m.provenance["design"]
        print(f"  adaptive: stopped at {d['stopped']} after {len(m)} readings; predicted glossy relative RMSE "
              f"{d['predicted_rrmse']:.4f}; prior {d['prior']['name']}")
    if "notes" in m.provenance:
        print(f"  warning: {m.provenance['notes']}", file=sys.stderr)
    return 0


def _plan(args: argparse.Namespace):
    """The fixed plan, or the adaptive rule of ``adaptive:N``."""
    from brdfx.errors import InputError
    from brdfx.measurement.plan_file import get_plan

    kind, sep, n = args.plan.partition(":")
    if not (sep and kind.lower() == "adaptive"):
        if args.target_rrmse is not None or args.prior is not None:
            raise InputError("--target-rrmse and --prior go with --plan adaptive:N")
        return get_plan(args.plan)
    from brdfx.acquisition.design import AdaptiveRule, load_prior

    if not n.isdigit() or int(n) < 1:
        raise InputError(f"--plan {args.plan}: expected adaptive:N with N a number of readings")
    if args.target_rrmse is not None and not (args.target_rrmse > 0 and args.target_rrmse < 1e300):
        raise InputError(f"--target-rrmse: expected a positive number, not {args.target_rrmse:g}")
    return AdaptiveRule(load_prior(args.prior), int(n), target_rrmse=args.target_rrmse)
