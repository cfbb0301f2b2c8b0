"""Frequency-response figures: Bode (magnitude, phase, coherence; margins marked) and
Nyquist with the sensitivity circle. matplotlib is imported here, when a figure is drawn."""

from __future__ import annotations

import math
import os
from typing import Any, Mapping, Sequence

import numpy as np

__all__ = ["plot_bode", "plot_nyquist"]


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_bode(path: str | os.PathLike[str], curves: Sequence[Mapping[str, Any]], *, title: str = "",
              unit: str = "", margins: Mapping[str, Any] | None = None,
              marks: Sequence[Mapping[str, Any]] = ()) -> None:
    """Each curve: {"label", "frequency_hz", "h" (complex), "coherence" (optional)}."""
    plt = _plt()
    has_coh = any(c.get("coherence") is not None for c in curves)
    rows = 3 if has_coh else 2
    fig, ax = plt.subplots(rows, 1, figsize=(8, 2.6 * rows + 0.8), sharex=True,
                           gridspec_kw={"height_ratios": [3, 2, 1][:rows]})
    for c in curves:
        f = np.asarray(c["frequency_hz"])
        h = np.asarray(c["h"])
        style = c.get("style", "-")
        ax[0].semilogx(f, 20 * np.log10(np.abs(h)), style, lw=1.2, label=c["label"])
        ax[1].semilogx(f, np.rad2deg(np.unwrap(np.angle(h))), style, lw=1.2, label=c["label"])
        if has_coh and c.get("coherence") is not None:
            ax[2].semilogx(f, c["coherence"], style, lw=1.0, label=c["label"])
    ax[0].set_ylabel(f"magnitude [dB{' re 1 ' + unit if unit else ''}]")
    ax[1].set_ylabel("phase [deg]")
    if margins:
        gc, pc = margins.get("gain_crossover_hz"), margins.get("phase_crossover_hz")
        if gc:
            ax[0].axvline(gc, color="g", ls=":", lw=1)
            ax[1].axvline(gc, color="g", ls=":", lw=1)
            pm = margins.get("phase_margin_deg")
            ax[1].annotate(f"PM {pm:.1f} deg at {gc:.4g} Hz", (gc, 0.05), xycoords=("data", "axes fraction"),
                           color="g", fontsize=8)
        if pc:
            ax[0].axvline(pc, color="r", ls=":", lw=1)
            ax[1].axvline(pc, color="r", ls=":", lw=1)
            gm = margins.get("gain_margin_db")
            ax[0].annotate(f"GM {gm:.1f} dB at {pc:.4g} Hz", (pc, 0.05), xycoords=("data", "axes fraction"),
                           color="r", fontsize=8)
        ax[0].axhline(0.0, color="k", lw=0.5)
    for m in marks:
        ax[0].axvline(m["frequency_hz"], color=m.get("color", "0.6"), ls="--", lw=0.7)
    if has_coh:
        ax[2].set_ylabel("coherence")
        ax[2].set_ylim(0, 1.05)
    ax[-1].set_xlabel("frequency [Hz]")
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
    ax[0].legend(fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_nyquist(path: str | os.PathLike[str], curves: Sequence[Mapping[str, Any]], *, title: str = "",
                 peak_sensitivity_db: float | None = None) -> None:
    """Open-loop Nyquist curves around -1, with the circle |1 + L| = 1 / Ms of the peak
    sensitivity Ms (the curve touches it) and the unit circle."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 6))
    for c in curves:
        h = np.asarray(c["h"])
        ax.plot(h.real, h.imag, c.get("style", "-"), lw=1.2, label=c["label"])
    t = np.linspace(0, 2 * math.pi, 361)
    ax.plot(np.cos(t), np.sin(t), color="0.7", lw=0.7, label="|L| = 1")
    if peak_sensitivity_db is not None and math.isfinite(peak_sensitivity_db):
        r = 10 ** (-peak_sensitivity_db / 20)
        ax.plot(-1 + r * np.cos(t), r * np.sin(t), "r--", lw=1, label=f"1/Ms, Ms = {peak_sensitivity_db:.2f} dB")
    ax.plot([-1], [0], "r+", ms=12)
    ax.set_xlim(-3, 1.5)
    ax.set_ylim(-2.5, 2.0)
    ax.set_aspect("equal")
    ax.set_xlabel("Re L")
    ax.set_ylabel("Im L")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
