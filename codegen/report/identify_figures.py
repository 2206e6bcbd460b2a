"""The figures of ``tflm-codegen identify``: the fitted tip deflection against the measured
one, and the residual's spectrum."""

from __future__ import annotations

import numpy as np
import scipy.signal

from tflm_codegen.identify.identify import Identification
from tflm_codegen.report.figures import figure, png

__all__ = ["fit_png", "residual_png"]


def fit_png(result: Identification) -> bytes:
    """w(L) measured and simulated by the identified model (mm) over time, and their
    difference (µm)."""
    record = result.record
    time = np.arange(record.slider_position.size) * record.sample_time
    fig, ax = figure(2, f"identify: w(L) of {record.source} (fit "
                        f"{result.fit['tip_deflection']:.2f} %)")
    ax[0].plot(time, result.tip_measured * 1e3, lw=0.6, label="measured")
    ax[0].plot(time, result.tip_simulated * 1e3, lw=0.6, label="identified model")
    ax[0].set_ylabel("w(L) (mm)")
    ax[0].legend(fontsize="small")
    ax[1].plot(time, (result.tip_measured - result.tip_simulated) * 1e6, lw=0.4)
    ax[1].set_ylabel("measured - model (µm)")
    ax[1].set_xlabel("t (s)")
    return png(fig)


def residual_png(result: Identification) -> bytes:
    """Power spectral density of the residual (Welch) next to that of the measurement and
    the white level of the residual's RMS, with the identified frequencies marked."""
    fs = 1.0 / result.record.sample_time
    residual = result.tip_measured - result.tip_simulated
    fig, ax = figure(1, "identify: spectrum of the w(L) residual")
    for signal, label in ((result.tip_measured, "measured w(L)"), (residual, "residual")):
        f, density = scipy.signal.welch(signal, fs=fs, nperseg=min(1024, signal.size))
        ax[0].semilogy(f, density, lw=0.8, label=label)
    ax[0].axhline(2.0 * result.tip_residual_rms**2 / fs, color="k", lw=0.6, ls=":",
                  label="white noise of the residual's RMS")
    for frequency in result.frequencies["identified"]:
        ax[0].axvline(frequency, color="grey", lw=0.5, ls="--")
    ax[0].set_xlabel("f (Hz)")
    ax[0].set_ylabel("PSD (m²/Hz)")
    ax[0].legend(fontsize="small")
    return png(fig)
