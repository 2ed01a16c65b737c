"""The virtual USB bus and the GSP/1 instrument, driven through pyusb exactly as hardware is."""

from __future__ import annotations

import errno
import struct
import time

import numpy as np
import pytest
import usb.core
import usb.util

import brdfx.acquisition.gsp.protocol as gsp
from brdfx.errors import BrdfxError
from brdfx.acquisition.gsp.sim import CALIBRATION_NM, PIXELS, VirtualGoniospectrophotometer
from brdfx.acquisition.gsp.driver import GspInstrument
from brdfx.acquisition.virtual.usb_backend import Faults, VirtualUSBBackend
from brdfx.acquisition.virtual.optics import VirtualBench


def _backend(**kw):
    device = VirtualGoniospectrophotometer("gold", delay_scale=0, **kw)
    return device, VirtualUSBBackend([device])


def test_pyusb_enumerates_descriptors_and_strings():
    device, backend = _backend()
    dev = usb.core.find(idVendor=gsp.VENDOR_ID, idProduct=gsp.PRODUCT_ID, backend=backend)
    assert dev is not None and (dev.bcdDevice, dev.bDeviceClass, dev.bcdUSB) == (0x0103, 0xFF, 0x0200)
    cfg = dev[0]
    intf = cfg[(0, 0)]
    assert [ep.bEndpointAddress for ep in intf] == [gsp.EP_OUT, gsp.EP_IN]
    assert all(usb.util.endpoint_type(ep.bmAttributes) == usb.util.ENDPOINT_TYPE_BULK for ep in intf)
    assert usb.util.get_string(dev, dev.iSerialNumber) == "GSP1-GOLD-0001"
    assert usb.util.get_string(dev, dev.iManufacturer) == "brdfx virtual instruments"
    # the raw GET_DESCRIPTOR answers follow USB 2.0 section 9.6
    raw = bytes(dev.ctrl_transfer(0x80, 0x06, 0x0100, 0, 18))
    fields = struct.unpack("<BBHBBBBHHHBBBB", raw)
    assert fields[0:2] == (18, 1) and fields[7:10] == (gsp.VENDOR_ID, gsp.PRODUCT_ID, 0x0103)
    cfg_raw = bytes(dev.ctrl_transfer(0x80, 0x06, 0x0200, 0, 255))
    assert struct.unpack_from("<H", cfg_raw, 2)[0] == len(cfg_raw) == 9 + 9 + 2 * 7
    assert bytes(dev.ctrl_transfer(0x80, 0x06, 0x0300, 0, 255)) == bytes([4, 3, 0x09, 0x04])
    with pytest.raises(usb.core.USBError) as info:  # unknown descriptor: the control pipe stalls
        dev.ctrl_transfer(0x80, 0x06, 0x0309, 0x0409, 255)
    assert info.value.errno == errno.EPIPE


def test_frames_crc_and_round_trip():
    assert gsp.crc16(b"123456789") == 0x29B1  # CRC-16/CCITT-FALSE check value
    frame = gsp.Frame(gsp.MOVE, 7, 0, gsp.MOVE_ARGS.pack(30_000, -20_000))
    data = gsp.encode(frame)
    assert data[0] == gsp.SYNC and len(data) == gsp.FRAME_OVERHEAD + 8 and gsp.decode(data) == frame
    broken = bytearray(data)
    broken[7] ^= 0x01
    with pytest.raises(gsp.ProtocolError, match="CRC"):
        gsp.decode(bytes(broken))


def test_firmware_status_codes_over_bulk_transfers():
    device, backend = _backend()
    dev = usb.core.find(idVendor=gsp.VENDOR_ID, backend=backend)
    dev.set_configuration()

    def ask(raw: bytes) -> gsp.Frame:
        dev.write(gsp.EP_OUT, raw, 100)
        return gsp.decode(bytes(dev.read(gsp.EP_IN, 4096, 100)))

    assert ask(gsp.encode(gsp.Frame(0x7E, 1, 0, b""))).status == gsp.UNKNOWN_COMMAND
    bad = bytearray(gsp.encode(gsp.Frame(gsp.IDENTIFY, 2, 0, b"")))
    bad[-1] ^= 0xFF
    assert ask(bytes(bad)).status == gsp.BAD_CRC
    assert ask(gsp.encode(gsp.Frame(gsp.MOVE, 3, 0, b"\0"))).status == gsp.BAD_LENGTH
    reply = ask(gsp.encode(gsp.Frame(gsp.GET_CALIBRATION, 4, 0, b"")))
    assert reply.status == gsp.OK and gsp.CALIBRATION.unpack(reply.payload) == (PIXELS, *CALIBRATION_NM)
    with pytest.raises(usb.core.USBTimeoutError) as info:  # nothing pending: the read times out
        dev.read(gsp.EP_IN, 4096, 10)
    assert info.value.errno == errno.ETIMEDOUT


def test_driver_reads_provenance_and_refuses_out_of_range():
    _, backend = _backend()
    inst = GspInstrument.open(backend, label="sim:gold")
    prov = inst.provenance()
    assert (prov["vendor_id"], prov["product_id"], prov["bcd_device"], prov["firmware"]) == (0x1209, 0xB4DF, "1.03", "1.3")
    assert prov["serial_number"] == "GSP1-GOLD-0001" and prov["calibration"]["wavelength_polynomial_nm"] == list(CALIBRATION_NM)
    p = np.arange(PIXELS)
    assert np.allclose(inst.wavelengths_nm, sum(c * p ** k for k, c in enumerate(CALIBRATION_NM)))
    with pytest.raises(BrdfxError, match="MOVE refused: argument out of range"):
        inst.move_to(90.0, 0.0)
    with pytest.raises(BrdfxError, match="no GSP/1 instrument with serial X found"):
        GspInstrument.open(backend, serial="X")


def test_noise_is_realistic_and_reproducible():
    device, backend = _backend(seed=3)
    inst = GspInstrument.open(backend)
    inst.move_to(45.0, 0.0)
    inst.select("white")
    noisy = inst.read_counts()
    assert np.array_equal(noisy, inst.read_counts())  # same state, same reading
    exact = device.detector.read(device.bench, inst.integration_time_us, noise=False)
    dark = device.detector.read(VirtualBench("gold"), inst.integration_time_us, noise=False)  # target "dark"
    signal = exact - dark
    z = (noisy - exact) / np.sqrt(device.detector.read_noise ** 2 + device.detector.gain * signal)
    assert 0.85 < z.std() < 1.15 and abs(z.mean()) < 0.15
    white_560 = signal[np.argmin(np.abs(inst.wavelengths_nm - 560))]
    assert 0.95e5 < white_560 < 1.05e5  # the documented 1e5 counts in 100 ms
    other = GspInstrument.open(VirtualUSBBackend([VirtualGoniospectrophotometer("gold", seed=4, delay_scale=0)]))
    other.move_to(45.0, 0.0)
    other.select("white")
    assert not np.array_equal(noisy, other.read_counts())


def test_timing_follows_the_delay_scale():
    device, backend = _backend()
    device.delay_scale = 1.0
    inst = GspInstrument.open(backend)
    inst.set_integration_time_us(40_000)
    t = time.perf_counter()
    inst.read_counts()
    assert time.perf_counter() - t >= 0.040
    device.delay_scale = 0.0
    t = time.perf_counter()
    inst.move_to(-60.0, 60.0)  # 120° of travel: 3 s at scale 1
    assert time.perf_counter() - t < 0.5


@pytest.mark.parametrize("fault, code", [("access", errno.EACCES), ("busy", errno.EBUSY)])
def test_open_faults_raise_libusb_errnos(fault, code):
    device, backend = _backend(faults=Faults.parse(fault))
    dev = usb.core.find(idVendor=gsp.VENDOR_ID, backend=backend)
    with pytest.raises(usb.core.USBError) as info:
        dev.set_configuration()
        usb.util.claim_interface(dev, 0)
    assert info.value.errno == code
    with pytest.raises(BrdfxError, match="permission denied.*udev rule.*1209" if fault == "access" else "device busy"):
        GspInstrument.open(backend, label="sim:gold")


@pytest.mark.parametrize("fault, message", [("disconnect@2", "device disconnected"), ("timeout@2", "timed out"),
                                            ("garbage@2", "firmware answered garbage to READ_SPECTRUM")])
def test_reading_faults(fault, message):
    device, backend = _backend(faults=Faults.parse(fault))
    inst = GspInstrument.open(backend, label="sim:gold")
    inst.read_counts()
    inst.read_counts()
    with pytest.raises(BrdfxError, match=message):
        inst.read_counts()
    if fault.startswith("disconnect"):
        assert list(usb.core.find(find_all=True, backend=backend)) == []


def test_stalled_endpoint_is_cleared_and_the_reading_repeated():
    clean = GspInstrument.open(_backend()[1])
    device, backend = _backend(faults=Faults.parse("stall@1"))
    inst = GspInstrument.open(backend)
    first = inst.read_counts()
    second = inst.read_counts()  # stalls once, recovered by CLEAR_FEATURE(HALT) and a retry
    assert np.array_equal(first, second) and np.array_equal(second, clean.read_counts())
    assert device.readings_delivered == 2 and not device.halted


def test_fault_specs_are_checked():
    assert Faults.parse(["disconnect@3,busy"]).reading == {"disconnect": 3}
    with pytest.raises(BrdfxError, match="expected access, busy"):
        Faults.parse("explode@3")
