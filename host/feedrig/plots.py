"""Figures: step and sine responses against their reference, mode tables."""

from __future__ import annotations

import os
from typing import Any, Mapping, Sequence

from feedrig.rig import Trace

__all__ = ["plot_responses", "plot_channels"]


def _plt() -> Any:
    """pyplot on the Agg backend, imported when a figure is drawn: importing this module
    changes no backend (a notebook keeps its own) and loads no matplotlib."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_responses(traces: Mapping[str, Trace], path: str | os.PathLike[str], *, title: str = "",
                   channel: str = "encoder_m", show_current: bool = True,
                   scale: float = 1e3, unit: str = "mm") -> None:
    """Overlay the responses of several traces on their (first) reference."""
    plt = _plt()
    n_rows = 2 if show_current else 1
    fig, axes = plt.subplots(n_rows, 1, figsize=(8, 3.2 * n_rows + 0.6), sharex=True, squeeze=False)
    ax = axes[0][0]
    first = next(iter(traces.values()))
    ax.plot(first.t_s * 1e3, first["ref_m"] * scale, "k--", lw=1.0, label="reference")
    for label, tr in traces.items():
        ax.plot(tr.t_s * 1e3, tr[channel] * scale, lw=1.2, label=label + (" (fault)" if tr.faults else ""))
    ax.set_ylabel(f"position [{unit}] ({channel})")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    if title:
        ax.set_title(title)
    if show_current:
        axc = axes[1][0]
        for label, tr in traces.items():
            if "i_meas_a" in tr.channels:
                axc.plot(tr.t_s * 1e3, tr["i_meas_a"], lw=1.0, label=label)
        axc.set_ylabel("current [A]")
        axc.grid(True, alpha=0.3)
    axes[-1][0].set_xlabel("time from the move start [ms]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_channels(trace: Trace, names: Sequence[str], path: str | os.PathLike[str]) -> None:
    plt = _plt()
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 2.0 * len(names) + 0.6), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        ax.plot(trace.t_s * 1e3, trace[name], lw=1.0)
        ax.set_ylabel(name)
        ax.grid(True, alpha=0.3)
    axes[-1][0].set_xlabel("time from the move start [ms]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
