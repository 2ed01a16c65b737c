"""The optics behind every virtual instrument: what light reaches the detector, and what it counts.

:class:`VirtualBench` is the physical state of a goniometer bench -- arm angles, the target in the
beam (the sample, a Munsell N9 reference tile, or nothing with the shutter closed) -- and gives the
radiance factor the detector sees, geometry-corrected as the GCMS reports it (Section 2.2):
beta = pi f for the sample (:func:`brdfx.acquisition.virtual.sample.open_sample`: a simulated print's noiseless
physics, or any dense measurement), 0.79 for the N9 tile (a Lambertian of that
reflectance, Eq. 13's white), 0 in the dark.

:class:`Detector` turns beta into counts per pixel:

    counts(p) = dark(p) + S t E(lambda_p) Q(lambda_p) beta(lambda_p) / 0.79 + noise,
    dark(p) = offset + fixed pattern(p) + dark current * t,
    noise ~ s Normal(0, sqrt(read^2 + gain * signal)), s the noise scale (1; 0 turns it off),

E the tungsten-halogen lamp (2856 K Planck, CIE A), Q a silicon quantum efficiency (peak ~700 nm),
S the white's counts at 560 nm per second; rounded and clipped to the ADC's full scale. Noise comes
from a generator seeded by the seed and the bench state (angles in millidegrees, target, integration
time): a reading repeated in the same state repeats exactly, so a resumed run equals an uninterrupted
one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from brdfx.acquisition.instrument import TARGETS
from brdfx.acquisition.virtual.sample import open_sample
from brdfx.materials.simulated import N9_REFLECTANCE

_TARGET_CODES = {name: k for k, name in enumerate(TARGETS)}

MIN_ARM_SEPARATION_DEG = 5.0
"""The light and detector heads come no closer than this: the in-plane angle between l and v,
|theta_i + theta_r| (:mod:`brdfx.geometry`); nearer, the heads' housings touch and the detector head
shadows the beam. Designed plans (:mod:`brdfx.acquisition.design`) keep it."""


def lamp_times_detector(wavelengths_nm: np.ndarray) -> np.ndarray:
    """E(lambda) Q(lambda), normalised to 1 at 560 nm: 2856 K Planck lamp times a silicon QE."""
    c2 = 1.4388e7  # second radiation constant, nm K

    def response(x):
        planck = x ** -5.0 / np.expm1(c2 / (x * 2856.0))
        return planck * np.exp(-0.5 * ((x - 700.0) / 220.0) ** 2)

    w = np.asarray(wavelengths_nm, dtype=np.float64)
    return response(w) / response(560.0)


class VirtualBench:
    """Arm angles and the target in the beam of a virtual goniometer measuring ``material`` (a name
    :func:`brdfx.acquisition.virtual.sample.open_sample` resolves)."""

    def __init__(self, material: str, seed: int = 0):
        self.material = material
        self.sample = open_sample(material)
        self.seed = int(seed)
        self.theta_i_mdeg = 0
        self.theta_r_mdeg = 45_000
        self.target = "dark"

    def move(self, theta_i_mdeg: int, theta_r_mdeg: int) -> float:
        """Set the arms; returns the travel of the arm that moves furthest, in degrees."""
        travel = max(abs(theta_i_mdeg - self.theta_i_mdeg), abs(theta_r_mdeg - self.theta_r_mdeg)) / 1000.0
        self.theta_i_mdeg, self.theta_r_mdeg = int(theta_i_mdeg), int(theta_r_mdeg)
        return travel

    def radiance_factor(self, wavelengths_nm: np.ndarray) -> np.ndarray:
        """beta(lambda) the detector sees in the current state."""
        w = np.asarray(wavelengths_nm, dtype=np.float64)
        if self.target == "dark":
            return np.zeros(len(w))
        if self.target == "white":
            return np.full(len(w), N9_REFLECTANCE)
        return np.pi * self.sample.brdf(self.theta_i_mdeg / 1000.0, self.theta_r_mdeg / 1000.0, w)

    def state_key(self) -> list[int]:
        """Integers identifying the state, for seeding the noise."""
        return [self.seed, _TARGET_CODES[self.target], self.theta_i_mdeg + 2**20, self.theta_r_mdeg + 2**20]


@dataclass
class Detector:
    """A silicon-array spectrometer's pixel response (see the module docstring)."""

    wavelengths_nm: np.ndarray
    white_counts_per_s: float  # S: counts of the N9 white at 560 nm per second of integration
    full_scale: int
    dark_offset: float = 1000.0
    dark_pattern: float = 20.0
    dark_current_per_s: float = 400.0
    read_noise: float = 8.0
    gain: float = 2.0
    pattern_seed: int = 0

    def __post_init__(self) -> None:
        self.wavelengths_nm = np.asarray(self.wavelengths_nm, dtype=np.float64)
        self._response = lamp_times_detector(self.wavelengths_nm)
        rng = np.random.default_rng([0x6753, self.pattern_seed])
        self._pattern = self.dark_pattern * (2 * rng.random(len(self.wavelengths_nm)) - 1)

    def read(self, bench: VirtualBench, integration_us: int, noise: float = 1.0) -> np.ndarray:
        """One spectrum of counts (int64, clipped to ``full_scale``) for the bench's current state, with
        ``noise`` times the noise model (True is 1, False or 0 none)."""
        t = integration_us * 1e-6
        beta = bench.radiance_factor(self.wavelengths_nm)
        signal = self.white_counts_per_s * t * self._response * beta / N9_REFLECTANCE
        counts = self.dark_offset + self._pattern + self.dark_current_per_s * t + signal
        if noise:
            rng = np.random.default_rng(bench.state_key() + [int(integration_us)])
            counts = counts + float(noise) * rng.standard_normal(len(counts)) * np.sqrt(
                self.read_noise ** 2 + self.gain * signal)
        return np.clip(np.rint(counts), 0, self.full_scale).astype(np.int64)
