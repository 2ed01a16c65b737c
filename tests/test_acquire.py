"""``brdfx acquire`` end to end through pyusb and the virtual instruments: Eq. 13, provenance, journal and
resume, one-line errors."""

from __future__ import annotations

import io
import json
import re

import numpy as np
import pytest

import brdfx.materials.simulated as simulated
from brdfx.acquisition.run import run_acquisition
from brdfx.errors import RunInterrupted
from brdfx.cli.main import main
from brdfx.acquisition.gsp.sim import VirtualGoniospectrophotometer
from brdfx.model.geometry import inplane_directions
from brdfx.acquisition.gsp.driver import GspInstrument
from brdfx.acquisition.instrument import Instrument
from brdfx.acquisition.journal import read_journal
from brdfx.measurement.core import Measurement
from brdfx.acquisition.ooi.driver import OOISpectrometer, OperatorStage
from brdfx.acquisition.ooi.sim import VirtualOOISpectrometer
from brdfx.measurement.plan_file import get_plan
from brdfx.acquisition.virtual.usb_backend import VirtualUSBBackend
from brdfx.acquisition.virtual.optics import VirtualBench


def _acquire(tmp_path, *extra, device="sim:gold", plan="DS4", out="gold.meas"):
    return main(["acquire", "--device", device, "--plan", plan, "-o", str(tmp_path / out), "--delay-scale", "0",
                 *extra])


def _without_times(doc: dict) -> dict:
    doc = json.loads(json.dumps(doc))
    for key in ("started", "finished"):
        doc["provenance"].pop(key)
    return doc


def test_eq13_recovers_the_physics_exactly_without_noise(tmp_path):
    device = VirtualGoniospectrophotometer("gonio", noise=False, delay_scale=0)
    gsp = GspInstrument.open(VirtualUSBBackend([device]))
    m = run_acquisition(Instrument(gsp, gsp, simulated=True), get_plan("DS3"), tmp_path / "g.meas", device="t",
                        progress=False).measurement
    # independent reference: the detector-response-weighted mean of the physical BRDF over each band's pixels
    px = gsp.wavelengths_nm
    response = device.detector._response
    l, v = inplane_directions(m.theta_i, m.theta_r)
    f_px = simulated.simulate_brdf("gonio", l, v, px)
    expected = np.empty_like(m.values)
    for k, w in enumerate(m.wavelengths_nm):
        inside = (px >= w - 5) & (px < w + 5)
        expected[:, k] = (f_px[:, inside] * response[inside]).sum(axis=1) / response[inside].sum()
    # counts are integers: Eq. 13's only error is rounding, at most 1 count in sample - dark (band means)
    white_net = np.array(m.raw["white"]) - np.array(m.raw["dark"])
    assert np.all(np.abs(m.values - expected) <= 0.79 / np.pi * 1.0 / white_net + 1e-4 * expected)
    assert m.values.shape == (len(get_plan("DS3")), 31)


def test_acquire_ds4_measures_the_material_with_provenance_and_plot(tmp_path, capsys):
    assert _acquire(tmp_path, "--sample-id", "GOLD-42", "--operator", "Ada") == 0
    out = capsys.readouterr().out
    assert "6 readings (plan DS4" in out and "GSP1-GOLD-0001" in out
    m = Measurement.load(tmp_path / "gold.meas")  # schema-validated
    plan = get_plan("DS4")
    assert np.array_equal(m.theta_i, plan.theta_i) and np.array_equal(m.theta_r, plan.theta_r)
    l, v = inplane_directions(m.theta_i, m.theta_r)
    truth = simulated.simulate_brdf("gold", l, v, m.wavelengths_nm)
    rel = np.abs(m.values - truth) / truth
    assert np.median(rel) < 0.01 and rel.max() < 0.1
    p = m.provenance
    assert (p["source"], p["simulated"], p["plan"], p["operator"], p["sample"]["id"]) == \
        ("acquired", True, "DS4", "Ada", "GOLD-42")
    inst = p["instrument"]
    assert (inst["vendor_id"], inst["product_id"], inst["serial_number"], inst["bcd_device"]) == \
        (0x1209, 0xB4DF, "GSP1-GOLD-0001", "1.03")
    assert inst["driver"] == "brdfx.gsp" and inst["integration_time_us"] == 100_000
    assert p["started"] <= p["finished"]
    assert m.reference_white["reflectance"] == 0.79 and m.reference_white["theta_i_deg"] == [45.0]
    # Eq. 13 from the raw counts kept in the file
    raw = m.raw
    f = 0.79 / np.pi * (np.array(raw["sample"]) - raw["dark"]) / (np.array(raw["white"]) - raw["dark"])
    assert np.allclose(m.values, np.maximum(f, 0), rtol=1e-12)
    png = (tmp_path / "gold.meas.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    assert not (tmp_path / "gold.meas.journal").exists()  # a complete run's readings are all in the .meas


@pytest.mark.parametrize("k", [1, 4])
def test_disconnect_then_resume_equals_an_uninterrupted_run(tmp_path, capsys, k):
    assert _acquire(tmp_path, "--seed", "5", "--sample-id", "S", out="ref.meas") == 0
    assert _acquire(tmp_path, "--seed", "5", "--sample-id", "S", "--fault", f"disconnect@{k}") == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "device disconnected" in err and f"after {k} of 8 readings" in err and "--resume" in err
    state = read_journal(tmp_path / "gold.meas.journal")
    assert not state.complete and (state.dark is not None) + (state.white is not None) + len(state.samples) == k
    assert not (tmp_path / "gold.meas").exists()
    with open(tmp_path / "gold.meas.journal", "a") as fh:  # a record cut short by a crash mid-write
        fh.write('{"type":"sample","index":%d,"theta_i":30.0,"pix' % (k - 2))
    assert _acquire(tmp_path, "--seed", "5") == 2  # an interrupted journal is never overwritten
    assert "continue it with --resume" in capsys.readouterr().err
    assert _acquire(tmp_path, "--seed", "5", "--sample-id", "S", "--resume") == 0
    assert "{} taken now".format(8 - k) in capsys.readouterr().out
    done = Measurement.load(tmp_path / "gold.meas")
    ref = Measurement.load(tmp_path / "ref.meas")
    assert _without_times(done.to_document()) == _without_times(ref.to_document())
    assert not (tmp_path / "gold.meas.journal").exists()  # complete: every reading is in the .meas now


def test_resume_refuses_another_device_or_plan(tmp_path, capsys):
    assert _acquire(tmp_path, "--fault", "timeout@3") == 2
    assert "timed out" in capsys.readouterr().err
    assert _acquire(tmp_path, "--resume", device="sim:gonio") == 2
    assert "cannot resume with a different device serial (GSP1-GOLD-0001 in the journal, GSP1-GONIO-0002 now)" \
        in capsys.readouterr().err
    assert _acquire(tmp_path, "--resume", plan="DS3") == 2
    assert "cannot resume with a different plan" in capsys.readouterr().err
    assert _acquire(tmp_path, "--resume", out="other.meas") == 2
    assert "no journal to resume" in capsys.readouterr().err


class BenchOperator:
    """Plays the operator at the prompts: does what the last prompt asks on the bench, answers Enter,
    and types q (stop, like Ctrl-C) at prompt number ``quit_at``."""

    def __init__(self, bench: VirtualBench, quit_at: int | None = None):
        self.bench, self.quit_at, self.prompts, self.answered = bench, quit_at, io.StringIO(), 0

    def readline(self) -> str:
        prompt = self.prompts.getvalue().rsplit("(q to stop): ", 2)[-2]
        if self.answered == self.quit_at:
            return "q\n"
        self.answered += 1
        angles = re.findall(r"theta_[ir] = (-?[\d.]+)°", prompt)
        if angles:
            self.bench.move(*(round(float(a) * 1000) for a in angles))
        else:
            self.bench.target = "dark" if "shutter" in prompt and "close" in prompt else \
                "white" if "Munsell N9" in prompt else "sample"
        return "\n"


def test_ctrl_c_at_the_operator_prompt_keeps_the_journal_and_resumes(tmp_path):
    plan = get_plan("DS4")
    bench = VirtualBench("cn")
    ooi = OOISpectrometer.open(VirtualUSBBackend([VirtualOOISpectrometer("usb4000", bench, delay_scale=0)]))

    def instrument(operator: BenchOperator) -> Instrument:
        return Instrument(OperatorStage(operator, operator.prompts), ooi, simulated=True)

    # prompts: dark, white position, white tile, sample, two positions; q at the third position
    with pytest.raises(RunInterrupted) as info:
        run_acquisition(instrument(BenchOperator(bench, quit_at=6)), plan, tmp_path / "cn.meas", device="t",
                        progress=False)
    assert info.value.cause is None and info.value.done == 4
    result = run_acquisition(instrument(BenchOperator(bench)), plan, tmp_path / "cn.meas", device="t",
                             resume=True, progress=False)
    m = result.measurement
    assert result.readings_taken == 4 and len(m) == 6
    assert m.provenance["instrument"]["goniometer"].startswith("manual")
    l, v = inplane_directions(m.theta_i, m.theta_r)
    truth = simulated.simulate_brdf("cn", l, v, m.wavelengths_nm)
    assert np.median(np.abs(m.values - truth) / truth) < 0.05  # the USB4000's noisier 16-bit counts


@pytest.mark.parametrize("args, message", [
    (["--fault", "busy"], "device busy"),
    (["--fault", "access"], 'permission denied opening the USB device; add a udev rule, e.g. echo '
                            '\'SUBSYSTEM=="usb", ATTR{idVendor}=="1209", MODE="0666"\''),
    (["--fault", "garbage@3"], "firmware answered garbage to READ_SPECTRUM"),
    (["--fault", "stall@3"], None),  # recovered: the run completes
])
def test_device_errors_are_one_line_exit_2(tmp_path, capsys, args, message):
    code = _acquire(tmp_path, *args)
    err = capsys.readouterr().err.strip()
    if message is None:
        assert code == 0
        return
    assert code == 2 and message in err.splitlines()[-1] and "Traceback" not in err


def test_devices_and_info(tmp_path, capsys):
    assert main(["devices"]) == 0
    out = capsys.readouterr().out
    assert "sim:gold" in out and "GSP1-GOLD-0001" in out
    assert _acquire(tmp_path, "--sample-id", "G7") == 0
    capsys.readouterr()
    assert main(["info", str(tmp_path / "gold.meas")]) == 0
    out = capsys.readouterr().out
    assert "serial_number: GSP1-GOLD-0001" in out and "vendor_id: 0x1209" in out and "id: G7" in out
    assert main(["info", str(tmp_path / "gold.meas"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["provenance"]["instrument"]["firmware"] == "1.3"
    assert main(["acquire", "--device", "ooi", "--plan", "DS4", "-o", str(tmp_path / "x.meas")]) == 2
    assert "ooi" in capsys.readouterr().err


def test_end_to_end_acquire_fit_export_usd_shows_the_instrument_serial(tmp_path, capsys):
    from pxr import Usd

    assert main(["acquire", "--device", "sim:gonio", "--plan", "DS4", "-o", str(tmp_path / "gonio.meas"),
                 "--delay-scale", "0"]) == 0
    measured = Measurement.load(tmp_path / "gonio.meas")
    assert main(["fit", str(tmp_path / "gonio.meas"), "--plan", "DS4", "-o", str(tmp_path / "fit")]) == 0
    artifact = tmp_path / "fit" / "gonio-DS4.brdfx"  # the plan is in the name
    assert json.loads((artifact / "artifact.json").read_text())["provenance"] == measured.provenance
    capsys.readouterr()
    assert main(["info", str(artifact)]) == 0
    out = capsys.readouterr().out
    assert "serial_number: GSP1-GONIO-0002" in out
    cost = json.loads((artifact / "artifact.json").read_text())["metrics"]["cost"]
    assert f"cost: {float(f'{cost:.4g}')}\n" in out  # metrics shown for reading, 4 digits
    assert main(["info", str(tmp_path / "fit")]) == 2  # the folder holding the artifact
    assert "a folder of artifacts, not one: give one of gonio-DS4.brdfx" in capsys.readouterr().err
    assert main(["export", str(artifact), "--format", "usd", "-o", str(tmp_path / "usd")]) == 0
    capsys.readouterr()
    stage = Usd.Stage.Open(str(tmp_path / "usd" / "gonio-DS4.usda"))
    info = stage.GetDefaultPrim().GetAssetInfo()["brdfx"]["provenance"]
    assert info["instrument"]["serial_number"] == "GSP1-GONIO-0002" and info["source"] == "acquired"
    assert info["instrument"]["vendor_id"] == 0x1209 and info["plan"] == "DS4"


def test_sigint_stops_with_exit_130_and_resume_completes(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "cn.meas"
    cmd = [sys.executable, "-m", "brdfx", "acquire", "--device", "sim:cn", "--plan", "DS3", "-o", str(out),
           "--delay-scale", "0.2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    journal = tmp_path / "cn.meas.journal"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not journal.exists() or journal.read_text().count("\n") < 5):
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert "journal" in err.replace("\r", "\n").strip().splitlines()[-1] and "--resume" in err
    taken = (len(read_journal(journal).samples))
    assert 0 < taken < len(get_plan("DS3")) and not out.exists()
    assert main(["acquire", "--device", "sim:cn", "--plan", "DS3", "-o", str(out), "--delay-scale", "0",
                 "--resume", "--no-plot"]) == 0
    assert not journal.exists() and len(Measurement.load(out)) == len(get_plan("DS3"))


def test_provenance_reaches_the_spectral_exr_header_and_onnx_metadata(tmp_path, capsys):
    import OpenImageIO as oiio
    import onnx

    assert _acquire(tmp_path, device="sim:gonio", out="gonio.meas") == 0
    measured = Measurement.load(tmp_path / "gonio.meas")
    assert main(["fit", str(tmp_path / "gonio.meas"), "--plan", "DS4", "--spectral", "-o", str(tmp_path / "fit")]) == 0
    artifact = tmp_path / "fit" / "gonio-DS4-spectral.brdfx"  # plan and --spectral in the name
    props = {p.key: p.value for p in onnx.load(str(artifact / "model.onnx")).metadata_props}
    onnx_prov = json.loads(props["brdfx.provenance"])
    assert onnx_prov == measured.provenance  # unchanged, the device's serial number included
    assert onnx_prov["instrument"]["serial_number"].startswith("GSP1-")
    assert main(["export", str(artifact), "--format", "exr", "-o", str(tmp_path / "exr")]) == 0
    capsys.readouterr()
    exr = oiio.ImageInput.open(str(tmp_path / "exr" / "gonio-DS4-spectral_inplane.exr"))
    header = json.loads(exr.spec().getattribute("brdfx.provenance"))
    exr.close()
    assert header == measured.provenance  # carried unchanged, serial number included


def test_an_existing_output_is_never_replaced_without_force(tmp_path, capsys):
    assert _acquire(tmp_path, "--sample-id", "FIRST") == 0
    first = (tmp_path / "gold.meas").read_bytes()
    (tmp_path / "notes.txt").write_text("mine")
    capsys.readouterr()
    for out in ("gold.meas", "notes.txt"):
        assert _acquire(tmp_path, "--sample-id", "SECOND", out=out) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "exists" in err and "--force" in err
    assert (tmp_path / "gold.meas").read_bytes() == first and (tmp_path / "notes.txt").read_text() == "mine"
    assert not (tmp_path / "notes.txt.journal").exists()
    assert _acquire(tmp_path, "--sample-id", "SECOND", "--force") == 0
    assert Measurement.load(tmp_path / "gold.meas").provenance["sample"]["id"] == "SECOND"
    assert _acquire(tmp_path, "--sample-id", "THIRD", "--overwrite") == 0  # the older name of --force
    assert Measurement.load(tmp_path / "gold.meas").provenance["sample"]["id"] == "THIRD"


def test_the_plot_is_named_after_the_measurement_and_spares_other_pngs(tmp_path):
    (tmp_path / "gold.png").write_bytes(b"a render the user made")
    assert _acquire(tmp_path) == 0
    assert (tmp_path / "gold.png").read_bytes() == b"a render the user made"
    assert (tmp_path / "gold.meas.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("out, message", [
    ("missing/gold.meas", "the folder {tmp}/missing does not exist"),
    ("afile/gold.meas", "{tmp}/afile is not a folder"),
    ("adir", "{tmp}/adir: is a folder; give the measurement a file name, e.g. {tmp}/adir/gold.meas"),
])
def test_a_bad_output_path_is_refused_before_any_reading(tmp_path, capsys, out, message):
    (tmp_path / "afile").write_text("x")
    (tmp_path / "adir").mkdir()
    assert _acquire(tmp_path, out=out) == 2
    err = capsys.readouterr().err
    assert message.format(tmp=tmp_path) in err and "after" not in err  # nothing measured
    assert sorted(p.name for p in tmp_path.iterdir()) == ["adir", "afile"]  # no stray journal


def test_resume_refuses_another_seed_sample_or_operator(tmp_path, capsys):
    assert _acquire(tmp_path, "--seed", "1", "--sample-id", "S1", "--operator", "Ada",
                    "--fault", "disconnect@4") == 2
    capsys.readouterr()
    for extra, what in ((["--seed", "2"], "noise"), (["--seed", "1", "--sample-id", "S2"], "sample id"),
                        (["--seed", "1", "--operator", "Bob"], "operator")):
        assert _acquire(tmp_path, "--resume", *extra) == 2
        err = capsys.readouterr().err
        assert f"cannot resume with a different {what}" in err and len(err.strip().splitlines()) == 1
    assert _acquire(tmp_path, "--resume", "--seed", "1") == 0  # sample and operator come from the journal
    m = Measurement.load(tmp_path / "gold.meas")
    assert m.provenance["sample"]["id"] == "S1" and m.provenance["operator"] == "Ada"
    assert "seed 1" in m.provenance["instrument"]["noise_model"]


def test_resuming_a_finished_run_says_it_is_complete(tmp_path, capsys):
    assert _acquire(tmp_path) == 0
    before = (tmp_path / "gold.meas").read_bytes()
    capsys.readouterr()
    assert _acquire(tmp_path, "--resume") == 2
    assert "the run is complete" in capsys.readouterr().err
    assert (tmp_path / "gold.meas").read_bytes() == before


@pytest.mark.parametrize("args, message", [
    (["--integration-ms", "-5"], "--integration-ms: expected a positive number of milliseconds"),
    (["--integration-ms", "nan"], "--integration-ms: expected a positive number of milliseconds"),
    (["--integration-ms", "1e9"], "integration time 1000000000000 µs outside"),
    (["--delay-scale", "-1"], "--delay-scale: expected a number >= 0"),
])
def test_bad_settings_are_one_line_errors(tmp_path, capsys, args, message):
    assert _acquire(tmp_path, *args) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_unknown_ooi_model_is_a_one_line_error(tmp_path, capsys):
    assert _acquire(tmp_path, device="sim-ooi:gold:usb9") == 2
    assert "unknown Ocean Optics model 'usb9' (usb2000, usb4000)" in capsys.readouterr().err


@pytest.mark.parametrize("device", ["sim:mag", "sim-ooi:mag"])
@pytest.mark.parametrize("fault", ["disconnect", "timeout", "garbage"])
def test_every_fault_then_resume_is_bit_exact(tmp_path, capsys, device, fault):
    args = ("--seed", "3", "--no-plot")
    assert _acquire(tmp_path, *args, device=device, plan="DS3", out="ref.meas") == 0
    assert _acquire(tmp_path, *args, "--fault", f"{fault}@27", device=device, plan="DS3") == 2
    assert "after 27 of 55 readings" in capsys.readouterr().err
    assert _acquire(tmp_path, *args, "--resume", device=device, plan="DS3") == 0
    done, ref = Measurement.load(tmp_path / "gold.meas"), Measurement.load(tmp_path / "ref.meas")
    assert np.array_equal(done.values, ref.values) and done.raw == ref.raw
    assert done.reference_white == ref.reference_white


def test_info_on_a_journal_tells_how_far_the_run_got(tmp_path, capsys):
    assert _acquire(tmp_path, "--fault", "timeout@3", "--sample-id", "S9") == 2
    capsys.readouterr()
    assert main(["info", str(tmp_path / "gold.meas.journal")]) == 0
    out = capsys.readouterr().out
    assert "3 of 8 readings" in out and "serial GSP1-GOLD-0001" in out and "sample_id: S9" in out
    hint = f"continue it with: brdfx acquire --device sim:gold --plan DS4 -o {tmp_path / 'gold.meas'} " \
           f"--integration-ms 100 --seed 0 --resume"
    assert hint in out
    assert main(hint.split(": ", 1)[1].split()[1:] + ["--delay-scale", "0"]) == 0  # the hint works as given
    capsys.readouterr()
    assert main(["info", str(tmp_path / "gold.meas")]) == 0
    assert "raw readings kept (counts): dark [31], white [31], sample [6 x 31]" in capsys.readouterr().out
    assert not (tmp_path / "gold.meas.journal").exists()  # removed once the run completed


def test_a_fault_beyond_the_run_is_announced(tmp_path, capsys):
    assert _acquire(tmp_path, "--fault", "disconnect@8") == 0  # DS4: 8 readings, numbered 0-7
    assert "--fault disconnect@8 will not happen: the run takes 8 readings" in capsys.readouterr().err
    assert _acquire(tmp_path, "--fault", "disconnect@7", out="b.meas") == 2
