"""The virtual goniospectrophotometer: GSP/1 firmware (:mod:`brdfx.acquisition.gsp.protocol`) on a virtual USB bus.

A GCMS-like instrument (Section 2.2) measuring a built-in simulated material: a two-arm bench with a
tungsten-halogen lamp, a sample holder with a Munsell N9 tile and a lamp shutter
(:class:`brdfx.acquisition.virtual.optics.VirtualBench`), and a 512-pixel silicon-array spectrometer covering
382-777 nm with a cubic wavelength calibration and a 32-bit accumulating ADC
(:class:`brdfx.acquisition.virtual.optics.Detector`; the N9 white gives about 1e5 counts at 560 nm in 100 ms).

Timing: the arms move at 40°/s and settle for 50 ms, the sample holder changes in 0.5 s, a reading takes
the integration time plus 2 ms readout; every delay scales with ``delay_scale`` (0 for tests and
benchmarks). Faults are those of :class:`brdfx.acquisition.virtual.usb_backend.Faults`.
"""

from __future__ import annotations

import zlib

import brdfx.acquisition.gsp.protocol as gsp
from brdfx.acquisition.instrument import polynomial_wavelengths
from brdfx.materials.simulated import MATERIALS
from brdfx.acquisition.virtual.usb_backend import EndpointSpec, Faults, VirtualDevice
from brdfx.acquisition.virtual.optics import Detector, VirtualBench

FIRMWARE_VERSION = "1.3"
MANUFACTURER = "brdfx virtual instruments"
PRODUCT = "GSP-1 virtual goniospectrophotometer"
PIXELS = 512
CALIBRATION_NM = (381.5, 0.78, -1.2e-5, 1.0e-10)  # lambda(p) = c0 + c1 p + c2 p^2 + c3 p^3
ARM_SPEED_DEG_S = 40.0
SETTLE_S = 0.05
TARGET_CHANGE_S = 0.5
SHUTTER_S = 0.02
READOUT_S = 0.002
DEFAULT_INTEGRATION_US = 100_000


def _material_code(material: str) -> int:
    return MATERIALS.index(material) + 1 if material in MATERIALS else zlib.crc32(material.encode()) % 9000 + 1000


def serial_number(material: str) -> str:
    """The serial number string of the virtual instrument measuring ``material`` (a simulated print, or
    for a dense measurement a code derived from its name)."""
    if material in MATERIALS:
        return f"GSP1-{material.upper()}-{_material_code(material):04d}"
    return f"GSP1-DENSE-{_material_code(material):04d}"


class VirtualGoniospectrophotometer(VirtualDevice):
    """GSP/1 firmware measuring ``material`` (a simulated print or a dense measurement,
    :func:`brdfx.acquisition.virtual.sample.open_sample`); ``noise`` scales the detector noise (0: none)."""

    vendor_id = gsp.VENDOR_ID
    product_id = gsp.PRODUCT_ID
    bcd_device = 0x0103
    endpoints = (EndpointSpec(gsp.EP_OUT, max_packet=gsp.MAX_PACKET),
                 EndpointSpec(gsp.EP_IN, max_packet=gsp.MAX_PACKET))

    def __init__(self, material: str, *, seed: int = 0, faults: Faults | None = None, delay_scale: float = 1.0,
                 noise: float = 1.0, address: int = 2):
        super().__init__(MANUFACTURER, PRODUCT, serial_number(material), faults=faults,
                         delay_scale=delay_scale, address=address)
        self.bench = VirtualBench(material, seed)
        self.detector = Detector(polynomial_wavelengths(CALIBRATION_NM, PIXELS), white_counts_per_s=1.0e6, full_scale=2**32 - 1,
                                 pattern_seed=_material_code(material) - 1)
        self.noise = noise
        self.target = gsp.TARGET_SAMPLE
        self.shutter_open = 0
        self.integration_us = DEFAULT_INTEGRATION_US

    def _update_bench(self) -> None:
        self.bench.target = "dark" if not self.shutter_open else \
            ("white" if self.target == gsp.TARGET_WHITE else "sample")

    # -- the protocol ------------------------------------------------------------------------------
    def on_bulk_out(self, endpoint: int, data: bytes) -> None:
        try:
            request = gsp.decode(data)
        except gsp.ProtocolError:
            command, seq = (data[1], data[2]) if len(data) >= 3 else (0, 0)
            self._answer(gsp.Frame(command, seq, gsp.BAD_CRC, b""))
            return
        handler = self._HANDLERS.get(request.command)
        if handler is None:
            self._answer(gsp.Frame(request.command, request.sequence, gsp.UNKNOWN_COMMAND, b""))
            return
        handler(self, request)

    def _answer(self, frame: gsp.Frame, delay_s: float = 0.0) -> None:
        self.respond(gsp.EP_IN, gsp.encode(frame), delay_s)

    def _ok(self, request: gsp.Frame, payload: bytes = b"", delay_s: float = 0.0) -> None:
        self._answer(gsp.Frame(request.command, request.sequence, gsp.OK, payload), delay_s)

    def _fail(self, request: gsp.Frame, status: int) -> None:
        self._answer(gsp.Frame(request.command, request.sequence, status, b""))

    def _expect(self, request: gsp.Frame, size: int) -> bool:
        if len(request.payload) != size:
            self._fail(request, gsp.BAD_LENGTH)
            return False
        return True

    def _identify(self, request: gsp.Frame) -> None:
        if self._expect(request, 0):
            self._ok(request, FIRMWARE_VERSION.encode("ascii"))

    def _set_integration(self, request: gsp.Frame) -> None:
        if self._expect(request, gsp.U32.size):
            (value,) = gsp.U32.unpack(request.payload)
            lo, hi = gsp.INTEGRATION_RANGE_US
            if not lo <= value <= hi:
                self._fail(request, gsp.OUT_OF_RANGE)
                return
            self.integration_us = value
            self._ok(request)

    def _get_calibration(self, request: gsp.Frame) -> None:
        if self._expect(request, 0):
            self._ok(request, gsp.CALIBRATION.pack(PIXELS, *CALIBRATION_NM))

    def _move(self, request: gsp.Frame) -> None:
        if self._expect(request, gsp.MOVE_ARGS.size):
            ti, tr = gsp.MOVE_ARGS.unpack(request.payload)
            if abs(ti) > gsp.ANGLE_LIMIT_MDEG or abs(tr) > gsp.ANGLE_LIMIT_MDEG:
                self._fail(request, gsp.OUT_OF_RANGE)
                return
            travel = self.bench.move(ti, tr)
            self._ok(request, delay_s=travel / ARM_SPEED_DEG_S + SETTLE_S)

    def _set_byte(self, request: gsp.Frame, attribute: str, allowed: tuple[int, ...], delay_s: float) -> None:
        """A one-byte setting: refused (OUT_OF_RANGE) unless in ``allowed``; the bench follows it."""
        if self._expect(request, 1):
            if request.payload[0] not in allowed:
                self._fail(request, gsp.OUT_OF_RANGE)
                return
            setattr(self, attribute, request.payload[0])
            self._update_bench()
            self._ok(request, delay_s=delay_s)

    def _select_target(self, request: gsp.Frame) -> None:
        self._set_byte(request, "target", (gsp.TARGET_SAMPLE, gsp.TARGET_WHITE), TARGET_CHANGE_S)

    def _shutter(self, request: gsp.Frame) -> None:
        self._set_byte(request, "shutter_open", (0, 1), SHUTTER_S)

    def _read_spectrum(self, request: gsp.Frame) -> None:
        if self._expect(request, 0):
            payload = gsp.SPECTRUM_HEADER.pack(self.readings_delivered, self.integration_us, PIXELS) \
                + self.detector.read(self.bench, self.integration_us, self.noise).astype("<u4").tobytes()
            frame = gsp.encode(gsp.Frame(request.command, request.sequence, gsp.OK, payload))
            self.deliver_reading([(gsp.EP_IN, frame)], self.integration_us * 1e-6 + READOUT_S)

    def _status(self, request: gsp.Frame) -> None:
        if self._expect(request, 0):
            self._ok(request, gsp.STATUS.pack(self.bench.theta_i_mdeg, self.bench.theta_r_mdeg, self.target,
                                              self.shutter_open,
                                              self.integration_us, self.readings_delivered))

    _HANDLERS = {gsp.IDENTIFY: _identify, gsp.SET_INTEGRATION: _set_integration,
                 gsp.GET_CALIBRATION: _get_calibration, gsp.MOVE: _move, gsp.SELECT_TARGET: _select_target,
                 gsp.SHUTTER: _shutter, gsp.READ_SPECTRUM: _read_spectrum, gsp.GET_STATUS: _status}
