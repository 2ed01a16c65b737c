"""The Ocean Optics driver (OOI protocol) against its USB-level emulation, through pyusb."""

from __future__ import annotations

import errno
import io
import re
import struct

import numpy as np
import pytest
import usb.core

from brdfx.errors import BrdfxError
from brdfx.acquisition.instrument import BandResampler
from brdfx.acquisition.ooi.driver import USB2000, USB4000, OOISpectrometer, OperatorStage, decode_spectrum
from brdfx.acquisition.ooi.sim import VirtualOOISpectrometer
from brdfx.acquisition.virtual.usb_backend import Faults, VirtualUSBBackend
from brdfx.acquisition.virtual.optics import VirtualBench


def _open(model: str, target: str = "white", **kw):
    bench = VirtualBench("gold")
    bench.target = target
    device = VirtualOOISpectrometer(model, bench, delay_scale=0, **kw)
    return device, OOISpectrometer.open(VirtualUSBBackend([device]), label=f"sim-ooi:gold:{model}")


def test_usb2000_packet_layout_decodes():
    counts = (np.arange(2048) * 7919) % 4096
    raw = bytearray(2 * 2048 + 1)
    for p, c in enumerate(counts):  # per 64 pixels: 64 LSBs, then 64 MSBs with a dirty upper nibble
        base = (p // 64) * 128 + p % 64
        raw[base], raw[base + 64] = c & 0xFF, (c >> 8) | 0xA0
    raw[-1] = 0x69
    assert np.array_equal(decode_spectrum(bytes(raw), USB2000), counts)
    raw[-1] = 0x00
    with pytest.raises(ValueError, match="sync byte"):
        decode_spectrum(bytes(raw), USB2000)


@pytest.mark.parametrize("model", ["usb2000", "usb4000"])
def test_driver_reads_calibration_serial_and_spectra(model):
    device, spec = _open(model)
    m = {"usb2000": USB2000, "usb4000": USB4000}[model]
    coefficients = [float(device.eeprom[k]) for k in (1, 2, 3, 4)]  # the EEPROM's ASCII slots
    p = np.arange(m.pixels)
    assert np.allclose(spec.wavelengths_nm, sum(c * p ** k for k, c in enumerate(coefficients)), rtol=0, atol=1e-9)
    assert spec.serial_number == device.eeprom[0]  # USB2000: from EEPROM slot 0 (no serial string descriptor)
    assert (spec.dev.iSerialNumber != 0) == (model == "usb4000")
    prov = spec.provenance()
    assert (prov["vendor_id"], prov["product_id"], prov["manufacturer"], prov["product"]) == \
        (0x2457, m.product_id, "Ocean Optics", m.name)
    assert prov["calibration"]["wavelength_polynomial_nm"] == coefficients and prov["driver"] == "brdfx.ooi"
    spec.set_integration_time_us(250_000)
    assert device.integration_us == 250_000  # USB2000 as u16 ms, USB4000 as u32 µs
    counts = spec.read_counts()
    exact = device.detector.read(device.bench, 250_000, noise=False)
    assert counts.shape == (m.pixels,) and np.all(counts <= m.full_scale)
    sigma = np.sqrt(6.0 ** 2 + exact)  # read noise and shot noise (an upper bound: exact includes the dark)
    assert np.all(np.abs(counts - exact) < 6 * sigma + 1) and np.corrcoef(counts, exact)[0, 1] > 0.99


def test_integration_time_encoding_on_the_wire():
    # the emulated firmware accepts only the documented encodings: USB4000 <BI µs, USB2000 <BH ms
    device, spec = _open("usb4000")
    spec.set_integration_time_us(12_345)
    assert device.integration_us == 12_345
    assert spec.query_status() == {"pixels": 3840, "integration_time_us": 12_345, "high_speed": True}
    with pytest.raises(BrdfxError, match="outside the USB4000's"):
        spec.set_integration_time_us(0)
    device2, spec2 = _open("usb2000")
    spec2.set_integration_time_us(20_400)
    assert device2.integration_us == spec2.integration_time_us == 20_000  # whole milliseconds
    device2.on_bulk_out(USB2000.ep_out, struct.pack("<BI", 0x02, 7))  # a 32-bit value is not the USB2000's
    assert device2.integration_us == 20_000


def test_band_resampler_is_the_mean_of_the_pixels_in_each_band():
    _, spec = _open("usb4000")
    grid = np.arange(400.0, 701.0, 10.0)
    counts = spec.read_counts()
    bands = BandResampler(spec.wavelengths_nm, grid)(counts)
    for k, w in enumerate(grid):
        inside = (spec.wavelengths_nm >= w - 5) & (spec.wavelengths_nm < w + 5)
        assert bands[k] == pytest.approx(counts[inside].mean(), rel=1e-12)
    with pytest.raises(BrdfxError, match="spectrometer covers"):
        BandResampler(spec.wavelengths_nm, np.arange(300.0, 701.0, 10.0))


def test_faults_through_the_ooi_protocol():
    device, spec = _open("usb4000", faults=Faults.parse("stall@1,garbage@2,disconnect@4"))
    first = spec.read_counts()
    assert np.array_equal(spec.read_counts(), first)  # stall on EP 0x86: cleared, spectrum requested again
    with pytest.raises(BrdfxError, match="firmware answered garbage to a spectrum request"):
        spec.read_counts()
    spec.read_counts()
    with pytest.raises(BrdfxError, match="device disconnected"):
        spec.read_counts()


@pytest.mark.parametrize("fault, code, message", [
    ("access", errno.EACCES, 'ATTR{idVendor}=="2457", MODE="0666"'), ("busy", errno.EBUSY, "device busy")])
def test_permission_and_busy_errors(fault, code, message):
    bench = VirtualBench("gold")
    backend = VirtualUSBBackend([VirtualOOISpectrometer("usb4000", bench, faults=Faults.parse(fault), delay_scale=0)])
    with pytest.raises(usb.core.USBError) as info:
        dev = usb.core.find(idVendor=0x2457, backend=backend)
        dev.set_configuration()
        usb.util.claim_interface(dev, 0)
    assert info.value.errno == code
    with pytest.raises(BrdfxError, match=re.escape(message)):
        OOISpectrometer.open(backend, label="ooi")


def test_device_not_found():
    with pytest.raises(BrdfxError, match="no Ocean Optics USB2000/USB4000 with serial NOPE found"):
        OOISpectrometer.open(VirtualUSBBackend([VirtualOOISpectrometer("usb4000", VirtualBench("gold"))]),
                             serial="NOPE")
    with pytest.raises(BrdfxError, match="no Ocean Optics"):
        OOISpectrometer.open(VirtualUSBBackend([]))


def test_operator_stage_prompts_and_stops_on_q():
    prompts = io.StringIO()
    stage = OperatorStage(io.StringIO("\n\nq\n"), prompts)
    stage.move_to(30, -20)
    stage.select("white")
    assert "theta_i = 30°" in prompts.getvalue() and "theta_r = -20°" in prompts.getvalue()
    assert "Munsell N9" in prompts.getvalue()
    with pytest.raises(KeyboardInterrupt):
        stage.select("dark")
    with pytest.raises(KeyboardInterrupt):  # end of input stops too
        OperatorStage(io.StringIO(""), io.StringIO()).move_to(0, 0)


def test_acquire_with_an_emulated_usb2000(tmp_path, capsys):
    import brdfx.materials.simulated as simulated
    from brdfx.cli.main import main
    from brdfx.model.geometry import inplane_directions
    from brdfx.measurement.core import Measurement

    out = tmp_path / "cn.meas"
    assert main(["acquire", "--device", "sim-ooi:cn:usb2000", "--plan", "DS4", "-o", str(out), "--delay-scale", "0",
                 "--integration-ms", "200", "--no-plot"]) == 0
    assert "serial USB2E4711" in capsys.readouterr().out
    m = Measurement.load(out)
    inst = m.provenance["instrument"]
    assert (inst["product_id"], inst["serial_number"], inst["integration_time_us"]) == (0x1002, "USB2E4711", 200_000)
    l, v = inplane_directions(m.theta_i, m.theta_r)
    truth = simulated.simulate_brdf("cn", l, v, m.wavelengths_nm)
    assert np.median(np.abs(m.values - truth) / truth) < 0.03
