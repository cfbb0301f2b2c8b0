"""feedrig sine: a sine-tracking test and its metrics."""

from __future__ import annotations

import argparse

from feedrig.cli import RunFailed, add_common, emit, float_option, parse_gains, rig_from_args
from feedrig.commands._common import table, write_run_files


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("sine", help="run a sine-tracking test and print its metrics")
    p.add_argument("--gains", required=True, type=parse_gains, metavar="KI,TI,KV,TV,KP",
                   help="the five gains, or a Table 3 name")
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
        raise RunFailed(f"the drive faulted: {', '.join(trace.faults)}", rep)
    emit(args, rep, text)
    return 0
