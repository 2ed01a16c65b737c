"""Sampling plans: which in-plane (theta_i, theta_r) pairs are measured (Tables 1, 3 and 4).

DS1-DS3 take incident angles from -60° to 60° at the plan's theta_i interval; for each, theta_r runs
from -60° to 60° at the diffuse interval, plus the glossy interval inside the glossy region around the
mirror direction. DS4 is Table 4's six pairs.

The glossy region is |theta_r - theta_i| <= 7° (the mirror direction is theta_r = theta_i). With DS1's
1° glossy steps this gives 15 glossy angles per incident angle, 37 angles in all away from the
±60° limits and 909 pairs, the paper's "about 900 pairs, 35-36 per incident angle". The same region
defines where relative RMSE (Eq. 5) is reported. Every plan's pairs lie on DS1's, so a DS1 measurement
contains DS2-DS4.

A plan file is a CSV with a header ``theta_i,theta_r`` and one pair per row (degrees).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from brdfx.errors import InputError

GLOSSY_HALF_WIDTH_DEG = 7.0
ANGLE_LIMIT_DEG = 60.0


@dataclass(frozen=True)
class Plan:
    """A named list of in-plane angle pairs, in degrees."""

    name: str
    theta_i: np.ndarray
    theta_r: np.ndarray
    description: str = ""

    def __len__(self) -> int:
        return len(self.theta_i)

    def pairs(self) -> np.ndarray:
        return np.stack([self.theta_i, self.theta_r], axis=1)

    def select(self, measurement):
        """The samples of ``measurement`` on this plan's pairs; a one-line error if any pair is missing."""
        have = {(float(a), float(b)): k for k, (a, b) in
                enumerate(zip(np.round(measurement.theta_i, 6), np.round(measurement.theta_r, 6)))}
        idx = []
        for a, b in zip(np.round(self.theta_i, 6), np.round(self.theta_r, 6)):
            k = have.get((float(a), float(b)))
            if k is None:
                raise InputError(f"measurement {measurement.name!r} has no sample at theta_i={a:g}, "
                                 f"theta_r={b:g}, which plan {self.name} needs")
            idx.append(k)
        mask = np.zeros(len(measurement), dtype=bool)
        mask[idx] = True
        return measurement.subset(mask)


def glossy_mask(theta_i: np.ndarray, theta_r: np.ndarray) -> np.ndarray:
    """True where theta_r lies in the glossy region around the mirror direction theta_r = theta_i."""
    return np.abs(np.asarray(theta_r) - np.asarray(theta_i)) <= GLOSSY_HALF_WIDTH_DEG + 1e-9


def grid_plan(name: str, incident_step: float, diffuse_step: float, glossy_step: float,
              description: str = "") -> Plan:
    """A Table 1/3 plan: theta_i at ``incident_step``, theta_r at ``diffuse_step`` plus ``glossy_step``
    within the glossy region, all within ±60°."""
    lim = ANGLE_LIMIT_DEG
    ti_all, tr_all = [], []
    for ti in np.arange(-lim, lim + 1e-9, incident_step):
        diffuse = np.arange(-lim, lim + 1e-9, diffuse_step)
        k = np.floor(GLOSSY_HALF_WIDTH_DEG / glossy_step + 1e-9)
        glossy = ti + glossy_step * np.arange(-k, k + 1)
        tr = np.unique(np.round(np.concatenate([diffuse, glossy[np.abs(glossy) <= lim + 1e-9]]), 6))
        ti_all.append(np.full(len(tr), ti))
        tr_all.append(tr)
    return Plan(name, np.round(np.concatenate(ti_all), 6), np.concatenate(tr_all), description)


def _builtin() -> dict[str, Plan]:
    return {
        "DS1": grid_plan("DS1", 5, 5, 1, "Table 1: theta_i every 5°, theta_r every 5° (diffuse) and 1° (glossy)"),
        "DS2": grid_plan("DS2", 15, 10, 2, "Table 3: theta_i every 15°, theta_r every 10° (diffuse) and 2° (glossy)"),
        "DS3": grid_plan("DS3", 30, 20, 3, "Table 3: theta_i every 30°, theta_r every 20° (diffuse) and 3° (glossy)"),
        "DS4": Plan("DS4", np.full(6, 30.0), np.array([-60.0, -20.0, 20.0, 28.0, 36.0, 60.0]),
                    "Table 4: theta_i = 30°, six reflected angles"),
    }


BUILTIN_PLANS = ("DS1", "DS2", "DS3", "DS4")


def builtin_plan(name: str) -> Plan:
    """A built-in plan (DS1-DS4, case-insensitive)."""
    try:
        return _builtin()[name.upper()]
    except KeyError:
        raise InputError(f"unknown plan {name!r} (built-in: {', '.join(BUILTIN_PLANS)})") from None
