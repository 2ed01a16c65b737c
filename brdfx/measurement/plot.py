"""A PNG of in-plane readings: BRDF against theta_r, one curve per theta_i, at a few wavelengths."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from brdfx.fileio import atomic_write_bytes
from brdfx.measurement.core import Measurement

PLOT_WAVELENGTHS_NM = (450.0, 550.0, 650.0)


def plot_readings(measurement: Measurement, path: str | Path, title: str) -> Path:
    """Write the plot atomically to ``path`` (log-scaled BRDF; one panel per wavelength or RGB channel)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if measurement.is_spectral:
        columns = [int(np.argmin(np.abs(measurement.wavelengths_nm - w))) for w in PLOT_WAVELENGTHS_NM]
        labels = [f"{measurement.wavelengths_nm[c]:g} nm" for c in columns]
    else:
        columns, labels = [0, 1, 2], list(measurement.channels)
    incident = measurement.incident_angles
    colours = plt.cm.viridis(np.linspace(0, 1, max(len(incident), 2)))
    fig, axes = plt.subplots(1, len(columns), figsize=(4.2 * len(columns), 3.8), sharey=True, squeeze=False,
                             layout="constrained")
    positive = measurement.values[measurement.values > 0]
    floor = positive.min() * 0.5 if positive.size else 1e-6
    for ax, col, label in zip(axes[0], columns, labels):
        for colour, ti in zip(colours, incident):
            sel = measurement.theta_i == ti
            order = np.argsort(measurement.theta_r[sel])
            ax.plot(measurement.theta_r[sel][order], np.maximum(measurement.values[sel, col][order], floor),
                    "o-", ms=2.5, lw=1, color=colour, label=f"θi {ti:g}°")
        ax.set_yscale("log")
        ax.set_xlabel("θr (°)   (mirror direction θr = θi)")
        ax.set_title(label)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("BRDF (1/sr)")
    if len(incident) <= 13:
        axes[0][-1].legend(fontsize=7, loc="best")
    else:  # too many curves for a legend: the colour scale of theta_i
        scale = plt.cm.ScalarMappable(plt.Normalize(incident.min(), incident.max()), cmap=plt.cm.viridis)
        fig.colorbar(scale, ax=axes[0].tolist(), label="θi (°)", pad=0.01)
    fig.suptitle(title, fontsize=10)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())
