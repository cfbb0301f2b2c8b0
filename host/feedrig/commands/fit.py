"""feedrig fit: rig-file keys fitted to a measured step and/or frequency response; a calibrated rig file
written out."""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
from pathlib import Path
from typing import Any

from feedrig.cli import UsageError, add_common, emit, parse_gains

__all__ = ["add_parser", "run"]


def _bounds_option(s: str) -> tuple[str, tuple[float, float]]:
    key, sep, rng = s.partition("=")
    lo_s, sep2, hi_s = rng.partition(":")
    if not sep or not sep2 or not key.strip():
        raise UsageError(f"--bounds: expected KEY=LOW:HIGH (got {s!r})")
    try:
        lo, hi = float(lo_s), float(hi_s)
    except ValueError:
        raise UsageError(f"--bounds: {key.strip()}: LOW and HIGH must be numbers (got {rng!r})") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise UsageError(f"--bounds: {key.strip()}: LOW must be below HIGH, both finite (got {rng!r})")
    return key.strip(), (lo, hi)


def _free_option(s: str) -> list[str]:
    keys = [k.strip() for k in s.split(",") if k.strip()]
    if not keys:
        raise UsageError("--free: name at least one rig-file key (e.g. mechanics.mass_kg,friction.coulomb_n)")
    if len(set(keys)) != len(keys):
        raise UsageError(f"--free: a key is given twice ({s})")
    return keys


def _max_evals(s: str) -> int:
    try:
        n = int(s)
    except ValueError:
        raise UsageError(f"--max-evaluations: expected an integer (got {s!r})") from None
    if not 3 <= n <= 100_000:
        raise UsageError(f"--max-evaluations: must be in [3, 100000] (got {n})")
    return n


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("fit", help="fit rig-file keys to a measured step trace and/or frequency response; write a "
                                   "calibrated rig file")
    p.add_argument("--trace", default=None, metavar="FILE.csv",
                   help="the measured step (the project's CSV or the generic time_s, reference_m, position_m[, "
                        "current_a]: docs/research.md)")
    p.add_argument("--frf", default=None, metavar="FILE.csv",
                   help="a measured frequency response, as `feedrig frf --csv-out` writes it (frequency_hz, "
                        "magnitude_db, phase_deg[, coherence]); fitted by the rig's model response")
    p.add_argument("--frf-loop", choices=["position", "speed", "current"], default="position",
                   help="--frf: the loop it was measured on (`feedrig frf --loop`; default position)")
    p.add_argument("--frf-response", choices=["plant", "open", "closed", "sensitivity"], default="closed",
                   help="--frf: the response it holds (`feedrig frf --response`; default closed)")
    p.add_argument("--gains", required=True, type=parse_gains, metavar="KI,TI,KV,TV,KP|NAME|FILE.json",
                   help="the gains the measured step (frequency response) ran with")
    p.add_argument("--free", required=True, type=_free_option, metavar="KEY[,KEY...]",
                   help="the rig-file keys to fit, dotted (mechanics.mass_kg,friction.viscous_n_s_m)")
    p.add_argument("--bounds", action="append", type=_bounds_option, default=[], metavar="KEY=LOW:HIGH",
                   help="a free key's range (repeatable; default a quarter to four times the rig's value)")
    p.add_argument("--amplitude", type=float, default=None, metavar="M",
                   help="the step's height [m] (default: read from the trace's reference)")
    p.add_argument("--max-evaluations", type=_max_evals, default=200, metavar="N",
                   help="evaluations at most (each a simulated step and/or a model frequency response; default 200)")
    add_common(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from feedrig.fit import FrfData, fit_rig, read_frf
    from feedrig.tuning_outputs import default_run_dir, write_json

    if args.link != "linked":
        raise UsageError(f"--link: fit simulates on the linked rig (got {args.link}); the result is the same rig "
                         "file on every link")
    if args.amplitude is not None and not (math.isfinite(args.amplitude) and args.amplitude != 0.0):
        raise UsageError(f"--amplitude: must be a finite non-zero height [m] (got {args.amplitude})")
    bounds = dict(args.bounds)
    if len(bounds) != len(args.bounds):
        raise UsageError("--bounds: a key is given twice")
    if args.trace is None and args.frf is None:
        raise UsageError("fit: give --trace FILE.csv (a measured step) or --frf FILE.csv (a measured frequency "
                         "response), or both")
    frf_data: FrfData | None = None
    if args.frf is not None:
        if Path(args.frf).is_dir():
            raise UsageError(f"--frf: {args.frf} is a folder, expected a CSV file")
        try:
            frf_data = read_frf(args.frf, args.frf_loop, args.frf_response)
        except ValueError as e:
            raise UsageError(f"--{e}") from None
    from feedrig.commands.score import read_trace_option

    trace = None if args.trace is None else read_trace_option(args.trace)
    show = not args.json and sys.stderr.isatty()

    def progress(n: int, rms_m: float) -> None:
        if show:
            sys.stderr.write(f"\rfit: {n} evaluations, rms residual {rms_m:.4g}   ")
            sys.stderr.flush()

    try:
        res = fit_rig(args.rig, trace, args.gains, args.free, frf=frf_data, bounds=bounds, amplitude_m=args.amplitude,
                      payload_kg=args.load_kg, max_evaluations=args.max_evaluations, progress=progress)
    except ValueError as e:
        msg = str(e)
        opt = next((o for o in ("free", "bounds", "trace", "frf") if msg.startswith(o + ":")), None)
        raise UsageError(f"--{msg}" if opt else msg) from None
    if show:
        sys.stderr.write("\n")
    out = Path(args.out) if args.out else default_run_dir("fit", args.seed)
    out.mkdir(parents=True, exist_ok=True)
    rig_out = out / "calibrated.toml"
    shutil.copyfile(res.rig_file or "", rig_out)
    result: dict[str, Any] = res.as_dict()
    result.update({"rig_file": str(rig_out), "trace_file": None if args.trace is None else str(Path(args.trace)),
                   "frf_file": args.frf, "run_dir": str(out)})
    write_json(out / "fit.json", result)
    if trace is not None:
        _plot(args, trace, res, out / "fit.png")
    if frf_data is not None:
        _plot_frf(args, frf_data, res, out / "fit_frf.png")
    lines = [f"{'key':<32} {'start':>12} {'fitted':>12} {'95 % interval':>30}"]
    for k in res.fitted:
        lo, hi = res.ci95[k]
        lines.append(f"{k:<32} {res.start[k]:>12.6g} {res.fitted[k]:>12.6g} {f'[{lo:.6g}, {hi:.6g}]':>30}")
    if res.rms_start_m is not None and res.rms_fit_m is not None:
        lines.append(f"step: rms residual {res.rms_start_m:.4g} m at the start, {res.rms_fit_m:.4g} m fitted "
                     f"({res.samples} samples)")
    if res.rms_frf_start is not None and res.rms_frf_fit is not None:
        lines.append(f"frequency response ({res.frf_response}): rms log ratio {res.rms_frf_start:.4g} at the start, "
                     f"{res.rms_frf_fit:.4g} fitted ({res.frf_points} frequencies)")
    lines.append(f"{res.evaluations} evaluations")
    lines += [f"warning: {w}" for w in res.warnings]
    lines.append(f"calibrated rig: {rig_out}")
    emit(args, json.loads(json.dumps(result, default=str)), "\n".join(lines))
    return 0


def _plot(args: argparse.Namespace, trace: Any, res: Any, path: Path) -> None:
    """Measured, start and fitted positions over the step."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from feedrig.rig import StepTest, open_rig

    import numpy as np

    t = trace.t_s
    y = trace["encoder_m"]
    fig, (ax, ax_r) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, height_ratios=(2, 1))
    ax.plot(t, y, label="measured", color="black", lw=1.0)
    for label, rig in (("start", res.base_rig), ("fitted", res.rig_file)):
        with open_rig(rig, payload_kg=args.load_kg) as r:
            r.set_gains(args.gains)
            sim = r.run(StepTest(amplitude_m=res.amplitude_m, duration_s=float(t[-1]) + r.tick_s))
        ls = "--" if label == "start" else "-"
        ax.plot(sim.t_s, sim["encoder_m"], label=label, lw=1.0, ls=ls)
        ax_r.plot(t, y - np.interp(t, sim.t_s, sim["encoder_m"]), label=f"measured - {label}", lw=0.8, ls=ls)
    ax.set_ylabel("position [m]")
    ax.set_title("fit: " + ", ".join(f"{k} = {v:.4g}" for k, v in res.fitted.items()), fontsize=9)
    ax.legend()
    ax.grid(True, alpha=0.3)
    ax_r.set_xlabel("time [s]")
    ax_r.set_ylabel("residual [m]")
    ax_r.legend(fontsize=8)
    ax_r.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_frf(args: argparse.Namespace, data: Any, res: Any, path: Path) -> None:
    """Measured, start and fitted frequency responses (magnitude and phase)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from feedrig.frf import LinearModel

    f = data.frequency_hz
    fig, (ax_m, ax_p) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    curves = [("measured", data.h, "-", "black")]
    for label, rig in (("start", res.base_rig), ("fitted", res.rig_file)):
        h = LinearModel(rig, args.gains, args.load_kg).responses(f)[data.model_key]
        curves.append((label, h, "--" if label == "start" else "-", None))
    for label, h, ls, color in curves:
        ax_m.semilogx(f, 20 * np.log10(np.abs(h)), label=label, ls=ls, color=color, lw=1.0)
        ax_p.semilogx(f, np.angle(h, deg=True), label=label, ls=ls, color=color, lw=1.0)
    ax_m.set_ylabel("magnitude [dB]")
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel("frequency [Hz]")
    ax_m.set_title(f"fit ({data.model_key}): " + ", ".join(f"{k} = {v:.4g}" for k, v in res.fitted.items()),
                   fontsize=9)
    for ax in (ax_m, ax_p):
        ax.grid(True, which="both", alpha=0.3)
    ax_m.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
