"""``brdfx devices``: the instruments found on USB (pyusb's default backend) and the virtual ones."""

from __future__ import annotations

import argparse


def configure(parser: argparse.ArgumentParser) -> None:
    parser.set_defaults()


def run(args: argparse.Namespace) -> int:
    from brdfx.acquisition.devices import list_devices

    entries, note = list_devices()
    width = max(len(e.spec) for e in entries)
    print(f"{'DEVICE':<{width}}  {'SERIAL':<16}  DESCRIPTION")
    for e in entries:
        print(f"{e.spec:<{width}}  {e.serial_number:<16}  {e.description}")
    if note:
        print(f"note: {note}")
    print("use one with: brdfx acquire --device DEVICE --plan DS4 -o out.meas "
          "(also sim-ooi:<material>[:usb2000|:usb4000], an emulated Ocean Optics spectrometer)")
    return 0
