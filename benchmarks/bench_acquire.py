"""Benchmark: a simulated DS1 run (909 pairs + dark + white) through the full USB stack, delays 0.

Three timings in one process, same device model and seed:

* baseline -- the virtual instrument's physics and detector called directly (no USB): for each
  reading, set the bench and compute the spectrum (:class:`brdfx.acquisition.virtual.optics.Detector`);
* USB stack -- the same readings through the GSP/1 driver, pyusb and the virtual backend (MOVE +
  READ_SPECTRUM per pair, framing, CRC, descriptors), no journal;
* full run -- ``run_acquisition`` as ``brdfx acquire`` runs it: USB stack, band resampling, the journal
  (written, flushed, fsync'd in the background) in a temporary folder, Eq. 13 and the atomic .meas write.

Target: full run <= 5 s. The protocol overhead per reading is (USB stack - baseline) / readings.
Run: ``.venv/bin/python benchmarks/bench_acquire.py`` (the machine may be shared: figures vary).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from brdfx.acquisition.run import WHITE_GEOMETRY_DEG, run_acquisition
from brdfx.acquisition.gsp.sim import VirtualGoniospectrophotometer
from brdfx.acquisition.gsp.driver import GspInstrument
from brdfx.acquisition.instrument import Instrument
from brdfx.measurement.plan_file import get_plan
from brdfx.acquisition.virtual.usb_backend import VirtualUSBBackend

TARGET_S = 5.0
MATERIAL = "gold"


def _open() -> tuple[VirtualGoniospectrophotometer, GspInstrument]:
    device = VirtualGoniospectrophotometer(MATERIAL, seed=1, delay_scale=0)
    return device, GspInstrument.open(VirtualUSBBackend([device]), label=f"sim:{MATERIAL}")


def baseline(pairs) -> float:
    device, _ = _open()
    bench, detector, t_us = device.bench, device.detector, device.integration_us
    start = time.perf_counter()
    bench.target = "dark"
    detector.read(bench, t_us)
    bench.target = "white"
    bench.move(*(round(a * 1000) for a in WHITE_GEOMETRY_DEG))
    detector.read(bench, t_us)
    bench.target = "sample"
    for ti, tr in pairs:
        bench.move(round(ti * 1000), round(tr * 1000))
        detector.read(bench, t_us)
    return time.perf_counter() - start


def usb_stack(pairs) -> float:
    _, inst = _open()
    start = time.perf_counter()
    inst.select("dark")
    inst.read_counts()
    inst.move_to(*WHITE_GEOMETRY_DEG)
    inst.select("white")
    inst.read_counts()
    inst.select("sample")
    for ti, tr in pairs:
        inst.move_to(ti, tr)
        inst.read_counts()
    return time.perf_counter() - start


def full_run(plan, folder: Path) -> float:
    _, inst = _open()
    start = time.perf_counter()
    run_acquisition(Instrument(inst, inst, simulated=True), plan, folder / "ds1.meas", device=f"sim:{MATERIAL}",
                    progress=False)
    return time.perf_counter() - start


def main() -> None:
    plan = get_plan("DS1")
    pairs = [(float(a), float(b)) for a, b in plan.pairs()]
    n = len(pairs) + 2
    t_base = baseline(pairs)
    t_usb = usb_stack(pairs)
    with tempfile.TemporaryDirectory(dir=Path.cwd()) as tmp:
        t_full = full_run(plan, Path(tmp))
    rows = [
        ("baseline: physics + detector, no USB", t_base, None),
        ("USB stack: GSP/1 + pyusb + virtual backend", t_usb, t_usb / t_base),
        ("full run: + resampling, journal, Eq. 13, .meas", t_full, t_full / t_base),
    ]
    print(f"DS1 acquisition, {n} readings ({len(pairs)} pairs + dark + white), {MATERIAL}, instrument delays 0")
    print(f"{'stage':<50} {'seconds':>8} {'ms/reading':>11} {'x baseline':>11}")
    for label, t, ratio in rows:
        print(f"{label:<50} {t:8.2f} {t / n * 1e3:11.2f} {'' if ratio is None else f'{ratio:11.2f}'}")
    print(f"protocol overhead per reading (USB stack - baseline): {(t_usb - t_base) / n * 1e3:.2f} ms")
    verdict = "meets" if t_full <= TARGET_S else "MISSES"
    print(f"target: full run <= {TARGET_S:g} s -> {t_full:.2f} s {verdict} the target")


if __name__ == "__main__":
    main()
