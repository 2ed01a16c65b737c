"""GSP/1: the USB protocol of brdfx's virtual goniospectrophotometer (host and firmware share it).

The instrument is a two-arm in-plane goniometer (light arm at theta_i, detector arm at theta_r, signed
degrees, mirror direction theta_r = theta_i; see :mod:`brdfx.model.geometry`) with a grating spectrometer
behind the detector arm, a lamp shutter and a two-position sample holder (the sample and a Munsell N9
reference-white tile). Like the GCMS of the paper (Section 2.2) its firmware reports counts
proportional to the *radiance factor*, already corrected for the change in illuminated and viewed
area with rotation; the host turns them into a BRDF with Eq. 13.

USB descriptors
    Device: bcdUSB 2.00, class 0xFF (vendor specific), ``VENDOR_ID`` 0x1209 (pid.codes, open-source
    vendor id), ``PRODUCT_ID`` 0xB4DF, bcdDevice = firmware version (0x0103 = 1.3); strings
    1 manufacturer, 2 product, 3 serial number (language 0x0409). One configuration (value 1, bus
    powered, 100 mA), one interface (number 0, class 0xFF), two bulk endpoints of 512 bytes:
    ``EP_OUT`` 0x01 (host -> device, requests) and ``EP_IN`` 0x81 (device -> host, responses).

Framing (every integer little-endian)
    ``SYNC`` 0xA5 | command u8 | sequence u8 | status u8 | length u16 | payload[length] | crc u16

    ``crc`` is CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over the bytes from *command* to the end
    of the payload. A request carries status 0. The device answers every request with exactly one
    response frame echoing command and sequence; a response longer than 512 bytes spans several bulk
    packets and the host reads until it holds 8 + length bytes. Requests are at most 512 bytes.

Commands (request payload -> response payload)
    ``IDENTIFY`` 0x01: - -> firmware version, ASCII.
    ``SET_INTEGRATION`` 0x02: u32 integration time in µs (1 000 .. 10 000 000) -> -.
    ``GET_CALIBRATION`` 0x03: - -> u16 pixel count, 4 x f64 wavelength polynomial c0..c3 (nm,
    lambda(p) = c0 + c1 p + c2 p^2 + c3 p^3 for pixel p, the convention of Ocean Optics EEPROM slots 1-4).
    ``MOVE`` 0x04: i32 theta_i, i32 theta_r in millidegrees (|angle| <= 85 000) -> -; answers when the
    arms have settled.
    ``SELECT_TARGET`` 0x05: u8 0 = sample, 1 = reference white -> -.
    ``SHUTTER`` 0x06: u8 0 = closed (dark reading), 1 = open -> -.
    ``READ_SPECTRUM`` 0x07: - -> u32 reading counter, u32 integration time µs, u16 pixel count,
    u32 counts[pixel count] (the detector accumulates, so counts do not clip at 16 bits).
    ``GET_STATUS`` 0x08: - -> i32 theta_i, i32 theta_r (millidegrees), u8 target, u8 shutter,
    u32 integration time µs, u32 readings taken.

Status codes
    ``OK`` 0, ``UNKNOWN_COMMAND`` 1, ``BAD_LENGTH`` 2, ``BAD_CRC`` 3, ``OUT_OF_RANGE`` 4.
    A response with a nonzero status has an empty payload.
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass

VENDOR_ID = 0x1209
PRODUCT_ID = 0xB4DF
EP_OUT = 0x01
EP_IN = 0x81
MAX_PACKET = 512
SYNC = 0xA5
HEADER = struct.Struct("<BBBBH")
CRC = struct.Struct("<H")
FRAME_OVERHEAD = HEADER.size + CRC.size

IDENTIFY = 0x01
SET_INTEGRATION = 0x02
GET_CALIBRATION = 0x03
MOVE = 0x04
SELECT_TARGET = 0x05
SHUTTER = 0x06
READ_SPECTRUM = 0x07
GET_STATUS = 0x08
COMMAND_NAMES = {IDENTIFY: "IDENTIFY", SET_INTEGRATION: "SET_INTEGRATION", GET_CALIBRATION: "GET_CALIBRATION",
                 MOVE: "MOVE", SELECT_TARGET: "SELECT_TARGET", SHUTTER: "SHUTTER",
                 READ_SPECTRUM: "READ_SPECTRUM", GET_STATUS: "GET_STATUS"}

OK, UNKNOWN_COMMAND, BAD_LENGTH, BAD_CRC, OUT_OF_RANGE = 0, 1, 2, 3, 4
STATUS_NAMES = {OK: "ok", UNKNOWN_COMMAND: "unknown command", BAD_LENGTH: "bad payload length",
                BAD_CRC: "bad CRC", OUT_OF_RANGE: "argument out of range"}

TARGET_SAMPLE, TARGET_WHITE = 0, 1
INTEGRATION_RANGE_US = (1_000, 10_000_000)
ANGLE_LIMIT_MDEG = 85_000

CALIBRATION = struct.Struct("<H4d")
MOVE_ARGS = struct.Struct("<ii")
U8 = struct.Struct("<B")
U32 = struct.Struct("<I")
SPECTRUM_HEADER = struct.Struct("<IIH")
STATUS = struct.Struct("<iiBBII")


class ProtocolError(Exception):
    """A frame that does not follow GSP/1 (bad sync, length or CRC, wrong echo, error status)."""


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor); check value
    ``crc16(b"123456789") == 0x29B1``."""
    return binascii.crc_hqx(data, 0xFFFF)


@dataclass(frozen=True)
class Frame:
    command: int
    sequence: int
    status: int
    payload: bytes


def encode(frame: Frame) -> bytes:
    """The bytes of one frame."""
    body = HEADER.pack(SYNC, frame.command, frame.sequence, frame.status, len(frame.payload)) + frame.payload
    return body + CRC.pack(crc16(body[1:]))


def frame_length(header: bytes) -> int:
    """Total frame length announced by the first ``HEADER.size`` bytes (checks the sync byte)."""
    if len(header) < HEADER.size:
        raise ProtocolError(f"short frame ({len(header)} bytes)")
    sync, _, _, _, length = HEADER.unpack_from(header)
    if sync != SYNC:
        raise ProtocolError(f"bad sync byte 0x{sync:02x}")
    return HEADER.size + length + CRC.size


def decode(data: bytes) -> Frame:
    """Parse one complete frame; ProtocolError on bad sync, length or CRC."""
    total = frame_length(data)
    if len(data) != total:
        raise ProtocolError(f"frame length {len(data)} bytes, header announces {total}")
    _, command, sequence, status, _ = HEADER.unpack_from(data)
    (crc,) = CRC.unpack_from(data, total - CRC.size)
    if crc != crc16(data[1:total - CRC.size]):
        raise ProtocolError("CRC mismatch")
    return Frame(command, sequence, status, bytes(data[HEADER.size:total - CRC.size]))
