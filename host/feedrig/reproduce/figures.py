"""The report's figures (PNG): Figs. 15, 16, 18, 20/21 on this model and the current-limit
sensitivity. matplotlib is imported only when a figure is drawn."""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from feedrig.reproduce.paper import ALG_LABELS, ALGORITHMS, GAIN_LABELS, GAIN_SETS, PAPER
from feedrig.reproduce.studies import median_run
from feedrig.rig import Trace

try:
    from PIL import Image
except ImportError:  # pragma: no cover - Pillow comes with matplotlib
    Image = None  # type: ignore[assignment]

__all__ = ["plot_steps", "plot_sines", "plot_payloads", "plot_convergence", "plot_current_limit"]

_COLORS = {"non_optimized": "tab:blue", "ga_control_model": "tab:orange", "aga_rigid_flexible": "tab:green"}
_DPI = 90


def _save(fig: Any, path: Path) -> None:
    """Save a figure as a small PNG: rendered at _DPI, then reduced to a
    256-colour palette (line plots lose nothing visible, the file shrinks 3-4x)."""

    buf = io.BytesIO()
    fig.savefig(buf, dpi=_DPI, format="png")
    if Image is None:  # pragma: no cover - Pillow comes with matplotlib
        Path(path).write_bytes(buf.getvalue())
        return
    buf.seek(0)
    with Image.open(buf) as im:
        im.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(path, optimize=True)


def _plt() -> Any:
    """pyplot on the Agg backend, imported when the first figure is drawn (not when the
    package is: the CLI starts without matplotlib)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_steps(traces: Mapping[str, Mapping[str, Trace]], path: Path, amplitude_m: float) -> None:
    """Fig. 16: per rig the whole response and a zoom on the 2 % band (encoder solid, interferometer dashed)."""
    plt = _plt()
    rigs = list(traces)
    fig, axes = plt.subplots(len(rigs), 2, figsize=(10, 3.3 * len(rigs)), squeeze=False)
    for i, rig in enumerate(rigs):
        for j in range(2):
            ax = axes[i][j]
            first = next(iter(traces[rig].values()))
            ax.plot(first.t_s * 1e3, first["ref_m"] * 1e3, "k--", lw=0.9, label="reference")
            for gs, tr in traces[rig].items():
                c = _COLORS.get(gs)
                ax.plot(tr.t_s * 1e3, tr["encoder_m"] * 1e3, color=c, lw=1.3, label=f"{GAIN_LABELS[gs]} (encoder)")
                ax.plot(tr.t_s * 1e3, tr["interferometer_m"] * 1e3, color=c, lw=0.9, ls=":",
                        label=f"{GAIN_LABELS[gs]} (interferometer)")
            ax.grid(True, alpha=0.3)
            if j == 1:
                a = amplitude_m * 1e3
                for k in (0.98, 1.02):
                    ax.axhline(a * k, color="grey", lw=0.7)
                ax.set_ylim(a * 0.95, a * 1.03)
                ax.set_title(f"{rig}: zoom on the 2 % band", fontsize=9)
            else:
                ax.set_title(f"{rig}: {amplitude_m * 1e3:g} mm step (as Fig. 16)", fontsize=9)
                ax.set_ylabel("position [mm]")
            if i == len(rigs) - 1:
                ax.set_xlabel("time [ms]")
    axes[0][0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_sines(traces: Mapping[str, Mapping[str, Trace]], path: Path, amplitude_m: float) -> None:
    """Fig. 18: per rig the tracking (encoder) and the tracking error."""
    plt = _plt()
    rigs = list(traces)
    fig, axes = plt.subplots(len(rigs), 2, figsize=(10, 3.3 * len(rigs)), squeeze=False)
    for i, rig in enumerate(rigs):
        first = next(iter(traces[rig].values()))
        ax, ae = axes[i]
        ax.plot(first.t_s * 1e3, first["ref_m"] * 1e3, "k--", lw=0.9, label="reference")
        for gs, tr in traces[rig].items():
            c = _COLORS.get(gs)
            ax.plot(tr.t_s * 1e3, tr["encoder_m"] * 1e3, color=c, lw=1.2, label=GAIN_LABELS[gs])
            ae.plot(tr.t_s * 1e3, (tr["ref_m"] - tr["encoder_m"]) * 1e3, color=c, lw=1.1, label=GAIN_LABELS[gs])
        for k in (-1, 1):
            ax.axhline(k * amplitude_m * 1e3, color="grey", lw=0.7)
        ax.set_title(f"{rig}: 25 Hz, {amplitude_m * 1e3:g} mm sine (as Fig. 18), encoder", fontsize=9)
        ax.set_ylabel("position [mm]")
        ae.set_title(f"{rig}: tracking error r - x (encoder)", fontsize=9)
        ae.set_ylabel("error [mm]")
        for a in (ax, ae):
            a.grid(True, alpha=0.3)
            if i == len(rigs) - 1:
                a.set_xlabel("time [ms]")
    axes[0][0].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_payloads(traces: Mapping[str, Trace], path: Path, amplitude_m: float, rig: str) -> None:
    """Figs. 20/21: the responses at each payload, the zoom, interferometer - encoder."""
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    first = next(iter(traces.values()))
    a = amplitude_m * 1e3
    for ax in axes[:2]:
        ax.plot(first.t_s * 1e3, first["ref_m"] * 1e3, "k--", lw=0.9, label="reference")
    for (label, tr), c in zip(traces.items(), ("tab:blue", "tab:orange", "tab:red", "tab:purple", "tab:brown")):
        for ax in axes[:2]:
            ax.plot(tr.t_s * 1e3, tr["encoder_m"] * 1e3, color=c, lw=1.3, label=f"{label} (encoder)")
            ax.plot(tr.t_s * 1e3, tr["interferometer_m"] * 1e3, color=c, lw=0.9, ls=":", label=f"{label} (interferometer)")
        axes[2].plot(tr.t_s * 1e3, (tr["interferometer_m"] - tr["encoder_m"]) * 1e6, color=c, lw=1.1, label=label)
    axes[0].set_title(f"{rig}: {a:g} mm step, AGA gains, by payload (as Fig. 20)", fontsize=9)
    axes[0].set_ylabel("position [mm]")
    axes[0].legend(fontsize=7, loc="lower right")
    for k in (0.98, 1.02):
        axes[1].axhline(a * k, color="grey", lw=0.7)
    axes[1].set_ylim(a * 0.95, a * 1.03)
    axes[1].set_title("zoom on the 2 % band", fontsize=9)
    axes[2].set_title("vibration: interferometer - encoder", fontsize=9)
    axes[2].set_ylabel("[um]")
    axes[2].legend(fontsize=7)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("time [ms]")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_convergence(opt: Mapping[str, Any], path: Path) -> None:
    """Fig. 15: the median run of each algorithm (best so far solid, population
    mean dotted) against the evaluations; right, every run's best fitness."""
    plt = _plt()
    runs = opt["runs"]
    algs = list(opt["algorithms"])
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 5.0), gridspec_kw={"width_ratios": [1.6, 1]})
    colors = dict(zip(ALGORITHMS, ("tab:blue", "tab:green", "tab:olive", "tab:purple", "tab:red")))
    for a in algs:
        r = median_run(runs, a)
        h = np.asarray(r["history"], dtype=np.float64)
        c = colors.get(a)
        a1.plot(h[:, 1], h[:, 2], color=c, lw=1.6, label=f"{ALG_LABELS.get(a, a)} (seed {r['seed']}): best")
        if a in ("ga", "aga", "aga-prose"):
            a1.plot(h[:, 1], h[:, 3], color=c, lw=0.9, ls=":", label=f"{ALG_LABELS.get(a, a)}: population mean")
    a1.axhline(opt["table3_fitness"]["aga_rigid_flexible"], color="k", ls="--", lw=0.8,
               label="Table 3 AGA gains on this rig")
    a1.set_xlabel("evaluations")
    a1.set_ylabel("fitness F (Eq. 5)")
    a1.set_title(f"median run of {len(opt['seeds'])} per algorithm, {opt['budget']} evaluations (as Fig. 15)",
                 fontsize=9)
    a1.grid(True, alpha=0.3)
    a1.legend(fontsize=6.5, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=3, frameon=False)
    data = [[r["best_fitness"] for r in runs if r["algorithm"] == a] for a in algs]
    a2.boxplot(data, tick_labels=algs)
    for i, d in enumerate(data):
        a2.plot(np.full(len(d), i + 1.0), d, "k.", alpha=0.4, ms=3)
    a2.axhline(opt["reach_fitness"], color="r", ls="--", lw=0.8, label=f"reach F = {opt['reach_fitness']:.4g}")
    a2.set_ylabel("best fitness of a run")
    a2.grid(True, alpha=0.3)
    a2.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_current_limit(cl: Mapping[str, Any], path: Path) -> None:
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.6))
    lims = list(cl["limits_a"])
    xs = np.arange(len(lims))
    for gs in GAIN_SETS:
        rows = [r for r in cl["rows"] if r["gain_set"] == gs]
        a1.plot(xs, [1e3 * r["encoder"]["settling_time_s"] for r in rows], "o-", color=_COLORS[gs], label=GAIN_LABELS[gs])
        a2.plot(xs, [r["encoder"]["overshoot_pct"] for r in rows], "o-", color=_COLORS[gs], label=GAIN_LABELS[gs])
        ps = PAPER["fig16_step"]["gain_sets"][gs]
        a1.axhline(1e3 * ps["settling_time_s"], color=_COLORS[gs], ls=":", lw=0.9)
    labels = ["none" if not math.isfinite(v) else f"{v:g}" for v in lims]
    for a in (a1, a2):
        a.set_xticks(xs, labels)
        a.set_xlabel("current-command limit i_limit_a [A]")
        a.grid(True, alpha=0.3)
    a1.set_ylabel("settling time, encoder [ms]\n(dotted: the paper's Fig. 16)")
    a2.set_ylabel("overshoot, encoder [%]")
    a1.legend(fontsize=7)
    fig.suptitle(f"{cl['rig']}: sensitivity to a current limit (not a fit)", fontsize=9)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
