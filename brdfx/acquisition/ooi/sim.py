"""USB-level emulation of Ocean Optics USB2000 / USB4000 spectrometers (the OOI protocol of
:mod:`brdfx.acquisition.ooi.driver`), for testing that driver through pyusb, plus a simulated motorised stage.

The emulated spectrometer looks at a :class:`brdfx.acquisition.virtual.optics.VirtualBench` (the fibre's view of a
goniometer bench) through a :class:`brdfx.acquisition.virtual.optics.Detector` with the model's pixel count, ADC
full scale (USB2000 12 bit, USB4000 16 bit) and an EEPROM holding a serial number and a cubic
wavelength calibration. It implements the commands the driver uses -- 0x01 initialise, 0x02 integration
time, 0x05 EEPROM query, 0x09 spectrum (USB2000: 64-byte LSB/MSB packet pairs with noise in the MSB's
upper nibble; USB4000 high speed: 2048 bytes on EP 0x86, the rest and the sync byte 0x69 on EP 0x82),
0xFE status (USB4000) -- and ignores other commands as the firmware does. The emulated USB2000, like
early units, has no serial-number string descriptor (the driver falls back to EEPROM slot 0).
Faults (:class:`brdfx.acquisition.virtual.usb_backend.Faults`) apply to spectrum requests.

:class:`SimulatedStage` is the goniometer for ``sim-ooi:`` devices: it moves the bench's arms (40°/s,
scaled by ``delay_scale``) and swaps the target.
"""

from __future__ import annotations

import struct

import numpy as np

from brdfx.acquisition.instrument import polynomial_wavelengths
from brdfx.acquisition.ooi.driver import CMD_INIT, CMD_INTEGRATION, CMD_QUERY_EEPROM, CMD_SPECTRUM, CMD_STATUS, SYNC_BYTE, USB2000, \
    USB4000, OOIModel
from brdfx.acquisition.virtual.usb_backend import EndpointSpec, Faults, VirtualDevice
from brdfx.acquisition.virtual.optics import Detector, VirtualBench
import time

ARM_SPEED_DEG_S = 40.0
DEFAULT_INTEGRATION_US = 100_000
# model -> (serial, EEPROM wavelength coefficients c0..c3, white counts at 560 nm per second, bcdDevice)
_UNITS = {
    "USB2000": ("USB2E4711", (339.62, 0.37468, -1.6789e-05, -1.1041e-09), 1500.0, 0x0100),
    "USB4000": ("USB4C01234", (344.2187, 0.2165203, -1.231047e-05, -1.934122e-10), 15000.0, 0x0300),
}
_MODELS = {"usb2000": USB2000, "usb4000": USB4000}


def _eeprom_number(value: float) -> str:
    return f"{value:.6E}"  # the format Ocean Optics writes, 15 bytes at most


class VirtualOOISpectrometer(VirtualDevice):
    """An emulated USB2000 or USB4000 looking at ``bench``."""

    vendor_id = 0x2457

    def __init__(self, model: str, bench: VirtualBench, *, faults: Faults | None = None, delay_scale: float = 1.0,
                 noise: float = 1.0, address: int = 3):
        if model.lower() not in _MODELS:
            raise ValueError(f"unknown Ocean Optics model {model!r} (usb2000, usb4000)")
        self.model: OOIModel = _MODELS[model.lower()]
        m = self.model
        high_speed = m.ep_spectrum_first is not None
        packet = 512 if high_speed else 64
        self.product_id = m.product_id
        self.speed = 3 if high_speed else 2
        self.has_serial_string = high_speed
        serial, coefficients, white_per_s, self.bcd_device = _UNITS[m.name]
        self.endpoints = tuple(EndpointSpec(ep, max_packet=packet) for ep in
                               (m.ep_out, m.ep_query, m.ep_spectrum) + ((m.ep_spectrum_first,) if high_speed else ()))
        super().__init__("Ocean Optics", m.name, serial, faults=faults, delay_scale=delay_scale, address=address)
        self.bench = bench
        self.noise = noise
        self.eeprom = {0: serial, **{k + 1: _eeprom_number(c) for k, c in enumerate(coefficients)}}
        self.detector = Detector(polynomial_wavelengths(coefficients, m.pixels), white_counts_per_s=white_per_s,
                                 full_scale=m.full_scale, read_noise=6.0, gain=1.0, dark_offset=90.0,
                                 dark_pattern=5.0, dark_current_per_s=50.0, pattern_seed=m.product_id)
        self.integration_us = DEFAULT_INTEGRATION_US
        self._msb_noise = np.random.default_rng([m.product_id, 0x4D5342])

    def on_bulk_out(self, endpoint: int, data: bytes) -> None:
        m = self.model
        if endpoint != m.ep_out or not data:
            return
        command = data[0]
        if command == CMD_INIT:
            self.integration_us = DEFAULT_INTEGRATION_US
        elif command == CMD_INTEGRATION:
            if m.integration_ms_u16 and len(data) == 3:
                self.integration_us = struct.unpack_from("<H", data, 1)[0] * 1000
            elif not m.integration_ms_u16 and len(data) == 5:
                self.integration_us = struct.unpack_from("<I", data, 1)[0]
        elif command == CMD_QUERY_EEPROM and len(data) == 2:
            text = self.eeprom.get(data[1], "").encode("ascii")[:14]
            self.respond(m.ep_query, bytes([CMD_QUERY_EEPROM, data[1]]) + text.ljust(15, b"\0"))
        elif command == CMD_STATUS and m.ep_spectrum_first is not None:
            packets = (m.raw_length + 511) // 512
            self.respond(m.ep_query, struct.pack("<HIBBBBBBBBBB", m.pixels, self.integration_us, 0, 0, 0, packets,
                                                 0, 0, 0, 0, 0x80, 0))
        elif command == CMD_SPECTRUM:
            self._spectrum()

    def _spectrum(self) -> None:
        m = self.model
        counts = self.detector.read(self.bench, self.integration_us, self.noise)
        delay = self.integration_us * 1e-6 + 0.004
        if m.interleaved_64:
            low = (counts & 0xFF).astype(np.uint8).reshape(-1, 64)
            high = ((counts >> 8) & 0x0F).astype(np.uint8) | (self._msb_noise.integers(0, 16, m.pixels, dtype=np.uint8) << 4)
            raw = np.stack([low, high.reshape(-1, 64)], axis=1).tobytes() + bytes([SYNC_BYTE])
            self.deliver_reading([(m.ep_spectrum, raw)], delay)
        else:
            raw = counts.astype("<u2").tobytes() + bytes([SYNC_BYTE])
            self.deliver_reading([(m.ep_spectrum_first, raw[:2048]), (m.ep_spectrum, raw[2048:])], delay)


class SimulatedStage:
    """A motorised goniometer stage moving a :class:`~brdfx.acquisition.virtual.optics.VirtualBench`."""

    def __init__(self, bench: VirtualBench, delay_scale: float = 1.0):
        self.bench = bench
        self.delay_scale = delay_scale

    def move_to(self, theta_i_deg: float, theta_r_deg: float) -> None:
        travel = self.bench.move(round(theta_i_deg * 1000), round(theta_r_deg * 1000))
        if self.delay_scale > 0:
            time.sleep(travel / ARM_SPEED_DEG_S * self.delay_scale)

    def select(self, target: str) -> None:
        self.bench.target = target

    def provenance(self) -> dict:
        return {"goniometer": f"simulated motorised stage (virtual bench measuring {self.bench.material})"}
