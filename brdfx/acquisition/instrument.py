"""What an in-plane goniospectrophotometer is to brdfx, and how its readings become a BRDF.

An :class:`Instrument` pairs a :class:`Goniometer` (sets theta_i and theta_r in the plane, in signed
degrees with the mirror direction at theta_r = theta_i, see :mod:`brdfx.model.geometry`, and chooses what is
in the beam: the sample, the reference white, or nothing with the lamp shutter closed) with a
:class:`Spectrometer` (reads detector counts per pixel, with its pixel wavelength calibration and
integration time). The virtual GSP-1 is both at once (:mod:`brdfx.acquisition.gsp.driver`); an Ocean Optics spectrometer
(:mod:`brdfx.acquisition.ooi.driver`) is paired with a stage or with the operator.

Readings become a BRDF in two steps: :class:`BandResampler` averages detector pixels into the
measurement's wavelength bands, and :func:`brdf_from_counts` applies Appendix B's Eq. 13 with the dark
reading subtracted,

    f = 0.79/pi * beta_material / beta_Munsell,   beta = counts - dark,

the Munsell N9 reference white having reflectance 0.79 (Section 2.2).

:func:`usb_identity` is the provenance every USB driver reads from the device's own descriptors.
:func:`usb_failure` turns a pyusb error into the one-line :class:`~brdfx.errors.BrdfxError` a user
sees (permission, busy, disconnected, timeout, stall), with a udev rule hint for permission errors.
"""

from __future__ import annotations

import errno
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from brdfx.errors import BrdfxError, DeviceError

N9_REFLECTANCE = 0.79
EQ13 = "Eq. 13: f = 0.79/pi * beta_material/beta_Munsell, beta = counts - dark"
TARGETS = ("sample", "white", "dark")


class Goniometer(Protocol):
    """Positions the arms and the sample holder."""

    def move_to(self, theta_i_deg: float, theta_r_deg: float) -> None:
        """Set the light arm to theta_i and the detector arm to theta_r (signed degrees)."""

    def select(self, target: str) -> None:
        """Put ``target`` in the beam: "sample", "white" (the reference tile) or "dark" (shutter closed)."""

    def provenance(self) -> dict:
        """Provenance ``instrument`` fields this part contributes."""


class Spectrometer(Protocol):
    """Reads one spectrum of detector counts."""

    serial_number: str
    wavelengths_nm: np.ndarray  # per pixel, from the device's calibration
    integration_time_us: int

    def set_integration_time_us(self, microseconds: int) -> None:
        """Set the integration time."""

    def read_counts(self) -> np.ndarray:
        """One spectrum of counts [pixels]."""

    def provenance(self) -> dict:
        """Provenance ``instrument`` fields read from the device (USB ids, strings, calibration...)."""

    def close(self) -> None:
        """Release the device."""


@dataclass
class Instrument:
    """A goniometer and a spectrometer used together (one object may be both).

    ``noise_seed`` is a simulated instrument's noise seed: recorded in the provenance's ``noise_model``,
    so a simulated measurement can be reproduced and a resumed run is checked to continue the same noise
    (None: a simulated instrument without noise); ``noise_scale`` its scale.
    """

    goniometer: Goniometer
    spectrometer: Spectrometer
    simulated: bool = False
    noise_seed: int | None = None
    noise_scale: float = 1.0

    @property
    def serial_number(self) -> str:
        return self.spectrometer.serial_number

    def provenance(self) -> dict:
        info = dict(self.spectrometer.provenance())
        if self.goniometer is not self.spectrometer:
            for key, value in self.goniometer.provenance().items():
                info.setdefault(key, value)
        if self.noise_seed is not None:
            info["noise_model"] = (f"brdfx.virtual_optics.Detector shot, read and dark-current noise, "
                                   f"seed {self.noise_seed}"
                                   + (f", scale {self.noise_scale:g}" if self.noise_scale != 1.0 else ""))
        return info

    def close(self) -> None:
        self.spectrometer.close()
        if self.goniometer is not self.spectrometer and hasattr(self.goniometer, "close"):
            self.goniometer.close()


def polynomial_wavelengths(coefficients: list[float], pixels: int) -> np.ndarray:
    """Pixel wavelengths lambda(p) = c0 + c1 p + c2 p^2 + c3 p^3 (nm), the OOI EEPROM convention."""
    p = np.arange(pixels, dtype=np.float64)
    return sum(float(c) * p ** k for k, c in enumerate(coefficients))


class BandResampler:
    """Mean of the detector pixels inside each band of a wavelength grid.

    Band k spans the midpoints to its neighbours (a 10 nm grid gives bands lambda_k +- 5 nm, the
    outer bands are symmetric), so a regular grid's bands tile the range without overlap.
    """

    def __init__(self, pixel_wavelengths_nm: np.ndarray, grid_nm: np.ndarray):
        px = np.asarray(pixel_wavelengths_nm, dtype=np.float64)
        grid = np.asarray(grid_nm, dtype=np.float64)
        mids = (grid[1:] + grid[:-1]) / 2 if len(grid) > 1 else np.array([])
        first = grid[0] - (mids[0] - grid[0] if len(mids) else 5.0)
        last = grid[-1] + (grid[-1] - mids[-1] if len(mids) else 5.0)
        edges = np.concatenate([[first], mids, [last]])
        if px.min() > edges[0] or px.max() < edges[-1]:
            raise DeviceError(f"spectrometer covers {px.min():.1f}-{px.max():.1f} nm, the measurement needs "
                             f"{edges[0]:g}-{edges[-1]:g} nm")
        band = np.searchsorted(edges, px, side="right") - 1
        weights = np.zeros((len(grid), len(px)))
        inside = (band >= 0) & (band < len(grid))
        weights[band[inside], np.nonzero(inside)[0]] = 1.0
        counts = weights.sum(axis=1)
        if np.any(counts == 0):
            raise DeviceError(f"no spectrometer pixel falls in the band at {grid[np.argmin(counts)]:g} nm")
        self.grid_nm = grid
        self.weights = weights / counts[:, None]

    def __call__(self, counts: np.ndarray) -> np.ndarray:
        """Band means [..., bands] of pixel counts [..., pixels]."""
        return np.asarray(counts, dtype=np.float64) @ self.weights.T


def brdf_from_counts(sample: np.ndarray, dark: np.ndarray, white: np.ndarray,
                     reflectance: float = N9_REFLECTANCE) -> np.ndarray:
    """Eq. 13 (Appendix B): f = reflectance/pi * (sample - dark)/(white - dark) in 1/sr, clipped at 0.

    ``sample`` [N, C] and ``white``, ``dark`` [C] are band counts at one integration time.
    """
    net_white = np.asarray(white, dtype=np.float64) - np.asarray(dark, dtype=np.float64)
    if np.any(net_white <= 0):
        band = int(np.argmin(net_white))
        raise DeviceError(f"reference white reading is not above the dark reading (band {band}): "
                         f"is the lamp on and the white tile in place?")
    with np.errstate(all="ignore"):  # counts read back from a damaged journal may overflow: inf, refused later
        net = np.asarray(sample, dtype=np.float64) - np.asarray(dark, dtype=np.float64)
        return np.maximum(reflectance / np.pi * net / net_white, 0.0)


UDEV_HINT = ('add a udev rule, e.g. echo \'SUBSYSTEM=="usb", ATTR{{idVendor}}=="{vid:04x}", MODE="0666"\' '
             '| sudo tee /etc/udev/rules.d/50-brdfx.rules && sudo udevadm control --reload, then replug it')


def usb_failure(exc: Exception, device: str, vendor_id: int | None = None) -> BrdfxError:
    """The one-line error for a pyusb exception raised while talking to ``device``."""
    code = getattr(exc, "errno", None)
    if code == errno.EACCES:
        hint = UDEV_HINT.format(vid=vendor_id) if vendor_id is not None else "check the device node's permissions"
        return DeviceError(f"{device}: permission denied opening the USB device; {hint}")
    if code == errno.EBUSY:
        return DeviceError(f"{device}: device busy (another program has claimed it; close that program)")
    if code in (errno.ENODEV, errno.ENOENT):
        return DeviceError(f"{device}: device disconnected")
    if code == errno.ETIMEDOUT:
        return DeviceError(f"{device}: device timed out (no answer)")
    if code == errno.EPIPE:
        return DeviceError(f"{device}: endpoint stalled and did not recover")
    return DeviceError(f"{device}: USB error: {exc}")


def usb_identity(dev, *, driver: str, driver_version: str, manufacturer: str, product: str,
                 serial_number: str) -> dict:
    """Provenance read from a pyusb device's descriptors: VID/PID, strings, bcdDevice, driver."""
    bcd = int(dev.bcdDevice)
    return {
        "driver": driver,
        "driver_version": driver_version,
        "vendor_id": int(dev.idVendor),
        "product_id": int(dev.idProduct),
        "manufacturer": manufacturer,
        "product": product,
        "serial_number": serial_number,
        "bcd_device": f"{bcd >> 8:x}.{bcd & 0xFF:02x}",
    }

