"""feedrig fit: rig-file keys fitted to a measured step; a calibrated rig file written out."""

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
    p = sub.add_parser("fit", help="fit rig-file keys to a measured step trace; write a calibrated rig file")
    p.add_argument("--trace", required=True, metavar="FILE.csv",
                   help="the measured step (the project's CSV or the generic time_s, reference_m, position_m[, "
                        "current_a]: docs/research.md)")
    p.add_argument("--gains", required=True, type=parse_gains, metavar="KI,TI,KV,TV,KP|NAME|FILE.json",
                   help="the gains the measured step ran with")
    p.add_argument("--free", required=True, type=_free_option, metavar="KEY[,KEY...]",
                   help="the rig-file keys to fit, dotted (mechanics.mass_kg,friction.viscous_n_s_m)")
    p.add_argument("--bounds", action="append", type=_bounds_option, default=[], metavar="KEY=LOW:HIGH",
                   help="a free key's range (repeatable; default a quarter to four times the rig's value)")
    p.add_argument("--amplitude", type=float, default=None, metavar="M",
                   help="the step's height [m] (default: read from the trace's reference)")
    p.add_argument("--max-evaluations", type=_max_evals, default=200, metavar="N",
                   help="simulated steps at most (default 200)")
    add_common(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from feedrig.fit import fit_rig
    from feedrig.rig import Trace
    from feedrig.trace_csv import TraceCsvError
    from feedrig.tuning_outputs import default_run_dir, write_json

    if args.link != "linked":
        raise UsageError(f"--link: fit simulates on the linked rig (got {args.link}); the result is the same rig "
                         "file on every link")
    if args.amplitude is not None and not (math.isfinite(args.amplitude) and args.amplitude != 0.0):
        raise UsageError(f"--amplitude: must be a finite non-zero height [m] (got {args.amplitude})")
    bounds = dict(args.bounds)
    if len(bounds) != len(args.bounds):
        raise UsageError("--bounds: a key is given twice")
    path = Path(args.trace)
    if path.is_dir():
        raise UsageError(f"--trace: {path} is a folder, expected a CSV file")
    try:
        trace = Trace.from_csv(path)
    except TraceCsvError as e:
        raise UsageError(f"--trace: {e}") from None
    show = not args.json and sys.stderr.isatty()

    def progress(n: int, rms_m: float) -> None:
        if show:
            sys.stderr.write(f"\rfit: {n} simulated steps, rms residual {rms_m:.4g} m   ")
            sys.stderr.flush()

    try:
        res = fit_rig(args.rig, trace, args.gains, args.free, bounds=bounds, amplitude_m=args.amplitude,
                      payload_kg=args.load_kg, max_evaluations=args.max_evaluations, progress=progress)
    except ValueError as e:
        msg = str(e)
        opt = next((o for o in ("free", "bounds", "trace") if msg.startswith(o + ":")), None)
        raise UsageError(f"--{msg}" if opt else msg) from None
    if show:
        sys.stderr.write("\n")
    out = Path(args.out) if args.out else default_run_dir("fit", args.seed)
    out.mkdir(parents=True, exist_ok=True)
    rig_out = out / "calibrated.toml"
    shutil.copyfile(res.rig_file or "", rig_out)
    result: dict[str, Any] = res.as_dict()
    result.update({"rig_file": str(rig_out), "trace_file": str(path), "run_dir": str(out)})
    write_json(out / "fit.json", result)
    _plot(args, trace, res, out / "fit.png")
    lines = [f"{'key':<32} {'start':>12} {'fitted':>12} {'95 % interval':>30}"]
    for k in res.fitted:
        lo, hi = res.ci95[k]
        lines.append(f"{k:<32} {res.start[k]:>12.6g} {res.fitted[k]:>12.6g} {f'[{lo:.6g}, {hi:.6g}]':>30}")
    lines.append(f"rms residual {res.rms_start_m:.4g} m at the start, {res.rms_fit_m:.4g} m fitted "
                 f"({res.samples} samples, {res.evaluations} simulated steps)")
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
