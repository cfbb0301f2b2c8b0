"""feedrig sine: a sine-tracking test and its metrics."""

from __future__ import annotations

import argparse
import math
from typing import Any

from feedrig.cli import RunFailed, UsageError, add_common, emit, float_option, parse_gains, rig_from_args
from feedrig.commands._common import table, write_run_files


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("sine", help="run a sine-tracking test and print its metrics")
    p.add_argument("--gains", required=True, type=parse_gains, metavar="KI,TI,KV,TV,KP|NAME|FILE.json",
                   help="the five gains, a Table 3 name (non_optimized, ga_control_model, aga_rigid_flexible), "
                        "or a gains JSON file (a tune's best_gains.json)")
    p.add_argument("--frequency", type=float_option("--frequency", 0.0, 1.0e4, lo_open=True, unit="Hz"), default=25.0, metavar="HZ", help="sine frequency [Hz] (default 25, as Fig. 18)")
    p.add_argument("--amplitude", type=float_option("--amplitude", 0.0, 10.0, lo_open=True, unit="m"), default=0.05, metavar="M", help="sine amplitude [m] (default 0.05)")
    p.add_argument("--duration", type=float_option("--duration", 0.0, 100.0, lo_open=True, unit="s"), default=0.2, metavar="S", help="recorded length [s] (default 0.2)")
    p.add_argument("--trace-out", metavar="FILE.csv", help="write the trace as CSV")
    p.add_argument("--plot", metavar="FILE.png", help="plot the response with the reference")
    add_common(p)
    p.set_defaults(func=run, attach_ok=True)


def run(args: argparse.Namespace) -> int:
    from feedrig.analysis import sine_report
    from feedrig.rig import SineTest

    test = SineTest(frequency_hz=args.frequency, amplitude_m=args.amplitude, duration_s=args.duration)
    with rig_from_args(args) as rig:
        _check_sampling(rig, test)
        rig.set_gains(args.gains)
        trace = rig.run(test)
    rep = sine_report(trace, args.frequency)
    write_run_files(args, {"sine": trace}, rep, "sine",
                    plot_title=f"sine {args.frequency:g} Hz, {args.amplitude:g} m on {rep['rig']}")
    text = table([("amplitude ratio", rep["amplitude_ratio"], ""), ("phase lag", rep["phase_lag_deg"], "deg"),
                  ("peak tracking error", rep["peak_tracking_error_m"], "m"),
                  ("rms tracking error", rep["rms_tracking_error_m"], "m"),
                  ("peak current", rep["peak_current_a"], "A")])
    if trace.faults:  # one JSON object in all: main() writes it with the reason
        if not args.json:
            emit(args, rep, text)
        raise RunFailed(f"the drive faulted: {', '.join(trace.faults)} at t = {float(trace.t_s[-1]):.6g} s", rep)
    if rep["decimation"] > 1:
        text += (f"\ntrace decimated: one sample every {rep['decimation']} ticks ({rep['sample_period_s']:.6g} s), "
                 "the whole test in the drive's trace buffer")
    emit(args, rep, text)
    return 0


#: fewest samples per sine period for the fit (sine_metrics needs 4; 20 keeps the phase meaningful)
MIN_SAMPLES_PER_PERIOD = 20


def _check_sampling(rig: Any, test: Any) -> None:
    """A long sine is recorded decimated (Rig.run); refuse, before it runs, one whose samples
    would be too sparse to fit a sinusoid, with the longest duration that still works."""
    from feedrig.rig import trace_decimation

    n_ticks = math.floor(test.duration_s / rig.tick_s + 0.5)
    d = trace_decimation(n_ticks, len(rig.channels), 0, rig.trace_capacity)
    per_period = 1.0 / (test.frequency_hz * rig.tick_s * d)
    if per_period < MIN_SAMPLES_PER_PERIOD:
        per_channel = rig.trace_capacity // len(rig.channels)
        # the longest test whose decimation still gives MIN_SAMPLES_PER_PERIOD samples per period
        d_max = max(1, math.floor(1.0 / (test.frequency_hz * rig.tick_s * MIN_SAMPLES_PER_PERIOD)))
        longest = per_channel * d_max * rig.tick_s
        raise UsageError(f"--duration: {test.duration_s:g} s at {test.frequency_hz:g} Hz does not fit the drive's "
                         f"trace buffer ({per_channel} samples per channel) with {MIN_SAMPLES_PER_PERIOD} samples per "
                         f"period (it would get {per_period:.3g}); at most {longest:.4g} s at this frequency")
