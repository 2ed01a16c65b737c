"""Device specs: which instrument ``--device`` names, how to open it, and what ``brdfx devices`` lists.

* ``sim:<material>`` -- the virtual GSP-1 goniospectrophotometer (:mod:`brdfx.acquisition.gsp.sim`) measuring a
  simulated material (gold, gonio, cn, mag) or any dense measurement (``merl/<name>``, ``loew2012/<name>``,
  a measurement file; :mod:`brdfx.acquisition.virtual.sample`), on a virtual USB bus, driven by
  :mod:`brdfx.acquisition.gsp.driver`.
* ``sim-ooi:<material>[:usb2000|:usb4000]`` -- an emulated Ocean Optics spectrometer
  (:mod:`brdfx.acquisition.ooi.sim`, USB4000 by default) driven by :mod:`brdfx.acquisition.ooi.driver`, on a simulated motorised stage.
* ``ooi`` or ``ooi:<serial>`` -- a real Ocean Optics USB2000/USB4000 through pyusb's default (libusb)
  backend; the operator sets the goniometer and the targets at prompts (:class:`brdfx.acquisition.ooi.driver.OperatorStage`).
* ``gsp`` or ``gsp:<serial>`` -- a GSP/1 instrument on real USB.

Simulated devices take ``seed``, ``noise`` (the detector noise's scale, 0 = none), ``delay_scale``
(instrument timing; 0 = no waiting) and ``faults`` (:class:`brdfx.acquisition.virtual.usb_backend.Faults`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TextIO

from brdfx.errors import BrdfxError, DeviceError
from brdfx.acquisition.instrument import Instrument

SIM_MATERIALS = ("gold", "gonio", "cn", "mag")


@dataclass(frozen=True)
class DeviceEntry:
    spec: str
    description: str
    serial_number: str


def _material(spec: str, rest: str) -> str:
    if not rest:
        raise DeviceError(f"--device {spec}: name the sample ({', '.join(SIM_MATERIALS)}, merl/<name>, "
                         f"loew2012/<name> or a measurement file)")
    return rest


def _no_backend(spec: str) -> BrdfxError:
    return DeviceError(f"--device {spec}: pyusb finds no USB backend (install libusb-1.0, e.g. "
                      f"'apt-get install libusb-1.0-0'); the virtual instruments sim:<material> need none")


def open_instrument(spec: str, *, seed: int = 0, delay_scale: float = 1.0, faults: list[str] | None = None,
                    integration_time_us: int | None = None, noise: float = 1.0,
                    operator_streams: tuple[TextIO, TextIO] | None = None) -> Instrument:
    """Open the instrument ``spec`` names (see the module docstring).

    ``operator_streams`` (answers in, prompts out) serve a bench without motors (``ooi``), whose operator
    sets each position at a prompt.
    """
    import usb.core

    from brdfx.acquisition.virtual.usb_backend import Faults, VirtualUSBBackend

    kind, _, rest = spec.partition(":")
    fault_plan = Faults.parse(faults)
    if faults and kind not in ("sim", "sim-ooi"):
        raise DeviceError(f"--fault works with simulated devices only, not {spec}")
    try:
        if kind == "sim":
            from brdfx.acquisition.gsp.sim import VirtualGoniospectrophotometer
            from brdfx.acquisition.gsp.driver import GspInstrument

            device = VirtualGoniospectrophotometer(_material(spec, rest), seed=seed, faults=fault_plan,
                                                   delay_scale=delay_scale, noise=noise)
            gsp = GspInstrument.open(VirtualUSBBackend([device]), label=spec)
            instrument = Instrument(goniometer=gsp, spectrometer=gsp, simulated=True,
                                    noise_seed=seed if noise else None, noise_scale=noise)
        elif kind == "sim-ooi":
            from brdfx.acquisition.ooi.driver import OOISpectrometer
            from brdfx.acquisition.ooi.sim import SimulatedStage, VirtualOOISpectrometer
            from brdfx.acquisition.virtual.optics import VirtualBench

            material, _, model = rest.partition(":")
            bench = VirtualBench(_material(spec, material), seed=seed)
            try:
                device = VirtualOOISpectrometer(model or "usb4000", bench, faults=fault_plan, delay_scale=delay_scale,
                                                noise=noise)
            except ValueError as exc:  # an unknown model
                raise DeviceError(f"--device {spec}: {exc}") from None
            spectrometer = OOISpectrometer.open(VirtualUSBBackend([device]), label=spec)
            instrument = Instrument(goniometer=SimulatedStage(bench, delay_scale), spectrometer=spectrometer,
                                    simulated=True, noise_seed=seed if noise else None, noise_scale=noise)
        elif kind == "ooi":
            from brdfx.acquisition.ooi.driver import OOISpectrometer, OperatorStage

            if operator_streams is None:
                raise DeviceError(f"--device {spec}: a manual goniometer needs an operator (prompt streams)")
            spectrometer = OOISpectrometer.open(None, serial=rest or None, label=spec)
            instrument = Instrument(goniometer=OperatorStage(*operator_streams), spectrometer=spectrometer)
        elif kind == "gsp":
            from brdfx.acquisition.gsp.driver import GspInstrument

            gsp = GspInstrument.open(None, serial=rest or None, label=spec)
            instrument = Instrument(goniometer=gsp, spectrometer=gsp)
        else:
            raise DeviceError(f"--device {spec}: unknown device (sim:<material>, sim-ooi:<material>, "
                             f"ooi[:<serial>], gsp[:<serial>]; see 'brdfx devices')")
    except usb.core.NoBackendError:
        raise _no_backend(spec) from None
    if integration_time_us is not None:
        instrument.spectrometer.set_integration_time_us(integration_time_us)
    return instrument


def list_devices() -> tuple[list[DeviceEntry], str | None]:
    """Instruments found on real USB and the virtual ones; the second item explains a missing backend."""
    import usb.core

    import brdfx.acquisition.gsp.driver as gsp

    import brdfx.acquisition.ooi.driver as ooi
    from brdfx.acquisition.gsp.sim import PRODUCT, serial_number

    found: list[DeviceEntry] = []
    note = None
    try:
        for dev in ooi.find_devices():
            serial = ooi.read_serial_or_none(dev)
            model = ooi.MODELS[dev.idProduct].name
            found.append(DeviceEntry(f"ooi:{serial}" if serial else "ooi", f"Ocean Optics {model} "
                                     f"(bus {dev.bus} address {dev.address})", serial or "?"))
        for dev in gsp.find_devices():
            serial = gsp.read_serial(dev, "gsp")
            found.append(DeviceEntry(f"gsp:{serial}", f"GSP/1 instrument (bus {dev.bus} address {dev.address})",
                                     serial))
    except usb.core.NoBackendError:
        note = "no USB backend (libusb) available: real instruments cannot be listed"
    except BrdfxError as exc:
        note = str(exc)
    for material in SIM_MATERIALS:
        found.append(DeviceEntry(f"sim:{material}", f"{PRODUCT} measuring simulated {material}",
                                 serial_number(material)))
    return found, note
