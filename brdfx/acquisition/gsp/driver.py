"""Host driver for GSP/1 goniospectrophotometers (:mod:`brdfx.acquisition.gsp.protocol`), over pyusb.

The same code drives hardware through the default libusb backend and the virtual instrument through
:class:`brdfx.acquisition.virtual.usb_backend.VirtualUSBBackend`: ``usb.core.find(..., backend=backend)``,
``dev.set_configuration()``, string descriptors via ``usb.util.get_string``, bulk ``dev.write`` /
``dev.read``. One request is outstanding at a time; a stalled IN endpoint is cleared and the request
sent once more (every GSP/1 command is idempotent); anything else -- disconnect, timeout, a malformed
or mismatched answer -- is a one-line :class:`~brdfx.errors.BrdfxError`.
"""

from __future__ import annotations

import errno

import numpy as np
import usb.core
import usb.util

import brdfx.acquisition.gsp.protocol as gsp
from brdfx.errors import DeviceError
from brdfx.acquisition.instrument import N9_REFLECTANCE, polynomial_wavelengths, usb_failure, usb_identity

DRIVER_NAME = "brdfx.gsp"
DRIVER_VERSION = "1.0.0"
_TARGET_CODES = {"sample": gsp.TARGET_SAMPLE, "white": gsp.TARGET_WHITE}


def find_devices(backend=None) -> list[usb.core.Device]:
    """Every GSP/1 device on the bus (``usb.core.NoBackendError`` if pyusb has no backend)."""
    return list(usb.core.find(find_all=True, idVendor=gsp.VENDOR_ID, idProduct=gsp.PRODUCT_ID, backend=backend))


def read_serial(dev: usb.core.Device, label: str) -> str:
    """The serial-number string descriptor, with one-line errors for permission problems."""
    try:
        return usb.util.get_string(dev, dev.iSerialNumber) or ""
    except usb.core.USBError as exc:
        raise usb_failure(exc, label, dev.idVendor) from None
    except ValueError:  # pyusb: no language ids, i.e. the strings could not be read
        raise DeviceError(f"{label}: cannot read the device's string descriptors (permissions?)") from None


class GspInstrument:
    """A GSP/1 instrument: goniometer, sample holder, shutter and spectrometer in one USB device."""

    def __init__(self, dev: usb.core.Device, label: str):
        self.dev = dev
        self.label = label
        self._sequence = 0
        try:
            dev.set_configuration()
            usb.util.claim_interface(dev, 0)
            self.manufacturer = usb.util.get_string(dev, dev.iManufacturer) or ""
            self.product = usb.util.get_string(dev, dev.iProduct) or ""
            self.serial_number = usb.util.get_string(dev, dev.iSerialNumber) or ""
        except usb.core.USBError as exc:
            raise usb_failure(exc, label, dev.idVendor) from None
        self.firmware = self._transact(gsp.IDENTIFY).decode("ascii", "replace")
        pixels, *coefficients = gsp.CALIBRATION.unpack(self._transact(gsp.GET_CALIBRATION, expect=gsp.CALIBRATION.size))
        self.pixels = pixels
        self.coefficients = [float(c) for c in coefficients]
        self.wavelengths_nm = polynomial_wavelengths(self.coefficients, pixels)
        status = gsp.STATUS.unpack(self._transact(gsp.GET_STATUS, expect=gsp.STATUS.size))
        self.integration_time_us = int(status[4])

    @classmethod
    def open(cls, backend=None, serial: str | None = None, label: str = "gsp") -> "GspInstrument":
        devices = find_devices(backend)
        for dev in devices:
            if serial is None or read_serial(dev, label) == serial:
                return cls(dev, label)
        wanted = f" with serial {serial}" if serial else ""
        raise DeviceError(f"{label}: no GSP/1 instrument{wanted} found "
                         f"(VID {gsp.VENDOR_ID:04x}, PID {gsp.PRODUCT_ID:04x}; see 'brdfx devices')")

    # -- transport ---------------------------------------------------------------------------------
    def _timeout_ms(self, command: int) -> int:
        if command == gsp.READ_SPECTRUM:
            return self.integration_time_us // 1000 + 1000
        if command in (gsp.MOVE, gsp.SELECT_TARGET):
            return 10_000
        return 1000

    def _exchange(self, request: bytes, timeout: int) -> bytes:
        self.dev.write(gsp.EP_OUT, request, timeout)
        data = bytes(self.dev.read(gsp.EP_IN, 16384, timeout))
        total = gsp.frame_length(data)
        while len(data) < total:
            data += bytes(self.dev.read(gsp.EP_IN, total - len(data), timeout))
        return data

    def _transact(self, command: int, payload: bytes = b"", expect: int | None = None) -> bytes:
        """Send one request and return the response payload (one retry after a stalled endpoint)."""
        name = gsp.COMMAND_NAMES.get(command, hex(command))
        timeout = self._timeout_ms(command)
        for attempt in (0, 1):
            self._sequence = (self._sequence + 1) & 0xFF
            request = gsp.encode(gsp.Frame(command, self._sequence, 0, payload))
            try:
                data = self._exchange(request, timeout)
                break
            except usb.core.USBError as exc:
                if exc.errno == errno.EPIPE and attempt == 0:
                    try:
                        self.dev.clear_halt(gsp.EP_IN)
                    except usb.core.USBError as exc2:
                        raise usb_failure(exc2, self.label, self.dev.idVendor) from None
                    continue
                raise usb_failure(exc, self.label, self.dev.idVendor) from None
            except gsp.ProtocolError as exc:
                raise DeviceError(f"{self.label}: firmware answered garbage to {name} ({exc})") from None
        try:
            frame = gsp.decode(data)
        except gsp.ProtocolError as exc:
            raise DeviceError(f"{self.label}: firmware answered garbage to {name} ({exc})") from None
        if (frame.command, frame.sequence) != (command, self._sequence):
            raise DeviceError(f"{self.label}: firmware answered garbage to {name} (response to another request)")
        if frame.status != gsp.OK:
            raise DeviceError(f"{self.label}: {name} refused: {gsp.STATUS_NAMES.get(frame.status, frame.status)}")
        if expect is not None and len(frame.payload) != expect:
            raise DeviceError(f"{self.label}: firmware answered garbage to {name} "
                             f"({len(frame.payload)} payload bytes, expected {expect})")
        return frame.payload

    # -- Goniometer --------------------------------------------------------------------------------
    def move_to(self, theta_i_deg: float, theta_r_deg: float) -> None:
        self._transact(gsp.MOVE, gsp.MOVE_ARGS.pack(round(theta_i_deg * 1000), round(theta_r_deg * 1000)))

    def select(self, target: str) -> None:
        if target == "dark":
            self._transact(gsp.SHUTTER, gsp.U8.pack(0))
            return
        self._transact(gsp.SELECT_TARGET, gsp.U8.pack(_TARGET_CODES[target]))
        self._transact(gsp.SHUTTER, gsp.U8.pack(1))

    # -- Spectrometer ------------------------------------------------------------------------------
    def set_integration_time_us(self, microseconds: int) -> None:
        lo, hi = gsp.INTEGRATION_RANGE_US
        if not lo <= microseconds <= hi:
            raise DeviceError(f"{self.label}: integration time {microseconds} µs outside the GSP/1's {lo}-{hi} µs")
        self._transact(gsp.SET_INTEGRATION, gsp.U32.pack(int(microseconds)))
        self.integration_time_us = int(microseconds)

    def read_counts(self) -> np.ndarray:
        size = gsp.SPECTRUM_HEADER.size + 4 * self.pixels
        payload = self._transact(gsp.READ_SPECTRUM, expect=size)
        _, integration_us, pixels = gsp.SPECTRUM_HEADER.unpack_from(payload)
        if pixels != self.pixels or integration_us != self.integration_time_us:
            raise DeviceError(f"{self.label}: firmware answered garbage to READ_SPECTRUM "
                             f"({pixels} pixels at {integration_us} µs)")
        return np.frombuffer(payload, dtype="<u4", offset=gsp.SPECTRUM_HEADER.size).astype(np.int64)

    def provenance(self) -> dict:
        return {
            "name": self.product,
            "model": "GSP/1 goniospectrophotometer",
            **usb_identity(self.dev, driver=DRIVER_NAME, driver_version=DRIVER_VERSION,
                           manufacturer=self.manufacturer, product=self.product, serial_number=self.serial_number),
            "firmware": self.firmware,
            "calibration": {"wavelength_polynomial_nm": self.coefficients, "pixels": self.pixels},
            "integration_time_us": self.integration_time_us,
            "light_source": "tungsten halogen (2856 K)",
            "reference_white": f"Munsell N9 tile in the sample holder, reflectance {N9_REFLECTANCE}",
            "goniometer": "motorised two-arm in-plane goniometer (GSP/1 MOVE)",
        }

    def close(self) -> None:
        try:
            usb.util.dispose_resources(self.dev)
        except usb.core.USBError:  # already gone (disconnected): nothing left to release
            pass
