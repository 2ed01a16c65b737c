"""Ocean Optics USB2000 / USB4000 spectrometers over their "OOI" USB protocol, via pyusb.

The protocol is the one Ocean Optics documents for these models (and python-seabreeze implements):
commands are written to the bulk OUT endpoint, query answers come back on a "low-speed" IN endpoint,
spectra on the "high-speed" IN endpoint(s). Vendor id 0x2457.

* ``0x01`` initialise (no answer);
* ``0x02`` set integration time: USB2000 u16 milliseconds, USB4000 u32 microseconds (little-endian);
* ``0x05 <slot>`` query an EEPROM slot: 17 bytes ``05 <slot> <ASCII, NUL-terminated>``. Slot 0 holds
  the serial number, slots 1-4 the wavelength polynomial lambda(p) = c0 + c1 p + c2 p^2 + c3 p^3 (nm);
* ``0x09`` request a spectrum: the pixels, then one sync byte 0x69. USB2000 (PID 0x1002, full speed,
  EP 0x02 out / 0x87 query / 0x82 spectra): 2048 12-bit pixels sent as 64-byte packets in pairs, the
  low bytes of 64 pixels then their high bytes (whose upper nibble is not guaranteed to be 0).
  USB4000 (PID 0x1022, EP 0x01 out / 0x81 query; high speed: the first 2048 bytes on 0x86, the rest
  on 0x82): 3840 16-bit little-endian pixels;
* ``0xFE`` query status (USB4000): 16 bytes, u16 pixels, u32 integration time µs, ..., byte 14 the
  USB speed (0x80 high speed).

:class:`OOISpectrometer` reads the calibration and serial from the EEPROM, sets the integration time,
reads spectra and reports the device's provenance; the acquisition run resamples the pixels to the
measurement's bands. :class:`OperatorStage` is the goniometer for a bench without motors: it asks the
operator to set each position and target at a prompt.
"""

from __future__ import annotations

import errno
import struct
from typing import TextIO
from dataclasses import dataclass

import numpy as np
import usb.core
import usb.util

from brdfx.errors import BrdfxError, DeviceError
from brdfx.acquisition.instrument import polynomial_wavelengths, usb_failure, usb_identity

VENDOR_ID = 0x2457
DRIVER_NAME = "brdfx.ooi"
DRIVER_VERSION = "1.0.0"
CMD_INIT, CMD_INTEGRATION, CMD_QUERY_EEPROM, CMD_SPECTRUM, CMD_STATUS = 0x01, 0x02, 0x05, 0x09, 0xFE
SYNC_BYTE = 0x69
EEPROM_ANSWER = 17


@dataclass(frozen=True)
class OOIModel:
    """The per-model facts the protocol depends on."""

    name: str
    product_id: int
    ep_out: int
    ep_query: int
    ep_spectrum: int
    ep_spectrum_first: int | None  # high speed: the first 2048 bytes arrive here
    pixels: int
    full_scale: int
    integration_range_us: tuple[int, int]
    integration_ms_u16: bool  # USB2000: u16 ms; USB4000: u32 µs
    interleaved_64: bool  # USB2000's LSB/MSB packet layout

    @property
    def raw_length(self) -> int:
        return 2 * self.pixels + 1


USB2000 = OOIModel("USB2000", 0x1002, 0x02, 0x87, 0x82, None, 2048, 4095, (3_000, 65_535_000), True, True)
USB4000 = OOIModel("USB4000", 0x1022, 0x01, 0x81, 0x82, 0x86, 3840, 65535, (10, 65_535_000), False, False)
MODELS = {m.product_id: m for m in (USB2000, USB4000)}


def find_devices(backend=None) -> list[usb.core.Device]:
    """Every USB2000/USB4000 on the bus (``usb.core.NoBackendError`` if pyusb has no backend)."""
    return list(usb.core.find(find_all=True, idVendor=VENDOR_ID, backend=backend,
                              custom_match=lambda d: d.idProduct in MODELS))


def read_serial_or_none(dev: usb.core.Device) -> str | None:
    """The serial-number string descriptor, or None if the device has none or cannot be read."""
    if not dev.iSerialNumber:
        return None
    try:
        return usb.util.get_string(dev, dev.iSerialNumber)
    except (usb.core.USBError, ValueError):
        return None


def _string(dev: usb.core.Device, index: int) -> str | None:
    """A string descriptor (GET_DESCRIPTOR over the control endpoint); None for index 0 (no string)."""
    return usb.util.get_string(dev, index) if index else None


def decode_spectrum(raw: bytes, model: OOIModel) -> np.ndarray:
    """Pixel counts from a spectrum transfer (sync byte included); ValueError if it is malformed."""
    if len(raw) != model.raw_length:
        raise ValueError(f"{len(raw)} bytes, expected {model.raw_length}")
    if raw[-1] != SYNC_BYTE:
        raise ValueError(f"sync byte 0x{raw[-1]:02x}, expected 0x{SYNC_BYTE:02x}")
    data = np.frombuffer(raw, dtype=np.uint8, count=2 * model.pixels)
    if model.interleaved_64:
        blocks = data.reshape(-1, 2, 64)  # per 64 pixels: 64 low bytes, then 64 high bytes
        low, high = blocks[:, 0, :].reshape(-1), blocks[:, 1, :].reshape(-1) & 0x0F
        return low.astype(np.int64) | (high.astype(np.int64) << 8)
    return data.view("<u2").astype(np.int64)


class OOISpectrometer:
    """An Ocean Optics USB2000/USB4000 opened through pyusb."""

    def __init__(self, dev: usb.core.Device, label: str, integration_time_us: int = 100_000):
        self.dev = dev
        self.label = label
        self.model = MODELS[dev.idProduct]
        try:
            dev.set_configuration()
            usb.util.claim_interface(dev, 0)
            self.manufacturer = _string(dev, dev.iManufacturer) or ""
            self.product = _string(dev, dev.iProduct) or ""
            serial_string = _string(dev, dev.iSerialNumber)
        except usb.core.USBError as exc:
            raise usb_failure(exc, label, VENDOR_ID) from None
        self._command(bytes([CMD_INIT]))
        self.eeprom_serial = self.read_eeprom(0)
        self.serial_number = serial_string or self.eeprom_serial
        try:
            self.coefficients = [float(self.read_eeprom(slot)) for slot in (1, 2, 3, 4)]
        except ValueError:
            raise DeviceError(f"{label}: EEPROM slots 1-4 do not hold a wavelength calibration") from None
        self.wavelengths_nm = polynomial_wavelengths(self.coefficients, self.model.pixels)
        self.integration_time_us = 0
        self.set_integration_time_us(integration_time_us)
        self.full_scale = self.model.full_scale

    @classmethod
    def open(cls, backend=None, serial: str | None = None, label: str = "ooi") -> "OOISpectrometer":
        for dev in find_devices(backend):
            if serial is None:
                return cls(dev, label)
            candidate = cls(dev, label)
            if serial in (candidate.serial_number, candidate.eeprom_serial):
                return candidate
            candidate.close()
        wanted = f" with serial {serial}" if serial else ""
        raise DeviceError(f"{label}: no Ocean Optics USB2000/USB4000{wanted} found (VID {VENDOR_ID:04x}; "
                         f"see 'brdfx devices')")

    # -- transport ---------------------------------------------------------------------------------
    def _usb(self, action, *args):
        try:
            return action(*args)
        except usb.core.USBError as exc:
            raise usb_failure(exc, self.label, VENDOR_ID) from None

    def _command(self, data: bytes) -> None:
        self._usb(self.dev.write, self.model.ep_out, data, 1000)

    def _garbage(self, what: str, detail: str) -> BrdfxError:
        return DeviceError(f"{self.label}: firmware answered garbage to {what} ({detail})")

    def read_eeprom(self, slot: int) -> str:
        """The ASCII content of EEPROM ``slot`` (command 0x05)."""
        self._command(bytes([CMD_QUERY_EEPROM, slot]))
        answer = bytes(self._usb(self.dev.read, self.model.ep_query, 64, 1000))
        if len(answer) != EEPROM_ANSWER or answer[0] != CMD_QUERY_EEPROM or answer[1] != slot:
            raise self._garbage(f"EEPROM query {slot}", f"{answer[:4].hex()}..., {len(answer)} bytes")
        text = answer[2:].split(b"\0", 1)[0]
        try:
            return text.decode("ascii").strip()
        except UnicodeDecodeError:
            raise self._garbage(f"EEPROM query {slot}", "not ASCII") from None

    def query_status(self) -> dict:
        """USB4000 status (command 0xFE): pixels, integration time, USB speed."""
        self._command(bytes([CMD_STATUS]))
        answer = bytes(self._usb(self.dev.read, self.model.ep_query, 64, 1000))
        if len(answer) != 16:
            raise self._garbage("status query", f"{len(answer)} bytes")
        pixels, integration = struct.unpack_from("<HI", answer)
        return {"pixels": pixels, "integration_time_us": integration, "high_speed": answer[14] == 0x80}

    # -- Spectrometer ------------------------------------------------------------------------------
    def set_integration_time_us(self, microseconds: int) -> None:
        lo, hi = self.model.integration_range_us
        if not lo <= microseconds <= hi:
            raise DeviceError(f"{self.label}: integration time {microseconds} µs outside the "
                             f"{self.model.name}'s {lo}-{hi} µs")
        if self.model.integration_ms_u16:
            microseconds = round(microseconds / 1000) * 1000
            self._command(struct.pack("<BH", CMD_INTEGRATION, microseconds // 1000))
        else:
            self._command(struct.pack("<BI", CMD_INTEGRATION, microseconds))
        self.integration_time_us = int(microseconds)

    def _read_raw_spectrum(self) -> bytes:
        m = self.model
        timeout = self.integration_time_us // 1000 + 1000
        self.dev.write(m.ep_out, bytes([CMD_SPECTRUM]), 1000)
        raw = b""
        if m.ep_spectrum_first is not None and self._high_speed:
            raw = bytes(self.dev.read(m.ep_spectrum_first, 2048, timeout))
        while len(raw) < m.raw_length:
            chunk = bytes(self.dev.read(m.ep_spectrum, m.raw_length - len(raw), timeout))
            raw += chunk
            if len(chunk) == 1 and chunk[0] == SYNC_BYTE:
                break
        return raw

    def read_counts(self) -> np.ndarray:
        """One spectrum (command 0x09), decoded to pixel counts; a stalled endpoint is cleared and the
        spectrum requested once more."""
        for attempt in (0, 1):
            try:
                raw = self._read_raw_spectrum()
                break
            except usb.core.USBError as exc:
                if exc.errno == errno.EPIPE and attempt == 0:
                    for ep in (self.model.ep_spectrum, self.model.ep_spectrum_first):
                        if ep is not None:
                            self._usb(self.dev.clear_halt, ep)
                    continue
                raise usb_failure(exc, self.label, VENDOR_ID) from None
        try:
            return decode_spectrum(raw, self.model)
        except ValueError as exc:
            raise self._garbage("a spectrum request", str(exc)) from None

    @property
    def _high_speed(self) -> bool:
        if not hasattr(self, "_speed_cache"):
            self._speed_cache = self.query_status()["high_speed"]
        return self._speed_cache

    def provenance(self) -> dict:
        return {
            "name": f"Ocean Optics {self.model.name}",
            "model": self.model.name,
            **usb_identity(self.dev, driver=DRIVER_NAME, driver_version=DRIVER_VERSION,
                           manufacturer=self.manufacturer, product=self.product, serial_number=self.serial_number),
            "calibration": {"wavelength_polynomial_nm": self.coefficients, "pixels": self.model.pixels,
                            "source": "EEPROM slots 1-4"},
            "integration_time_us": self.integration_time_us,
        }

    def close(self) -> None:
        try:
            usb.util.dispose_resources(self.dev)
        except usb.core.USBError:  # already gone (disconnected): nothing left to release
            pass


class OperatorStage:
    """A manual goniometer: the operator sets each position and target and confirms at a prompt.

    Prompts go to ``prompt_stream``, answers come from ``input_stream`` (the command line gives stderr
    and stdin); an empty line confirms, ``q`` (or end of input) stops the run as Ctrl-C does, keeping the journal.
    ``interactive`` tells the run to leave stderr to the prompts (no progress bar).
    """

    interactive = True

    def __init__(self, input_stream: TextIO, prompt_stream: TextIO):
        self.input = input_stream
        self.prompt = prompt_stream

    def _ask(self, text: str) -> None:
        self.prompt.write(f"{text} -- press Enter when done (q to stop): ")
        self.prompt.flush()
        answer = self.input.readline()
        if not answer or answer.strip().lower() == "q":
            raise KeyboardInterrupt

    def move_to(self, theta_i_deg: float, theta_r_deg: float) -> None:
        self._ask(f"set the light arm to theta_i = {theta_i_deg:g}° and the detector to theta_r = {theta_r_deg:g}°")

    def select(self, target: str) -> None:
        self._ask({"dark": "close the lamp shutter (dark reading)",
                   "white": "place the Munsell N9 reference tile and open the shutter",
                   "sample": "place the sample and open the shutter"}[target])

    def provenance(self) -> dict:
        return {"goniometer": "manual: positions and targets set by the operator at prompts"}
