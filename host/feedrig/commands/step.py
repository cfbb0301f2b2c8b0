"""feedrig step: one step test, its metrics, optionally its trace and a plot."""

from __future__ import annotations

import argparse
from feedrig.cli import RunFailed, add_common, emit, float_option, parse_gains, rig_from_args
from feedrig.commands._common import table, write_run_files


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("step", help="run a step test and print its metrics")
    p.add_argument("--gains", required=True, type=parse_gains, metavar="KI,TI,KV,TV,KP",
                   help="the five gains, or a Table 3 name: non_optimized, ga_control_model, aga_rigid_flexible")
    p.add_argument("--amplitude", type=float_option("--amplitude", -10.0, 10.0, nonzero=True, unit="m"), default=0.1, metavar="M", help="step height [m] (default 0.1)")
    p.add_argument("--duration", type=float_option("--duration", 0.0, 100.0, lo_open=True, unit="s"), default=0.1, metavar="S", help="recorded length [s] (default 0.1)")
    p.add_argument("--trace-out", metavar="FILE.csv", help="write the trace as CSV")
    p.add_argument("--plot", metavar="FILE.png", help="plot the response with the reference")
    add_common(p)
    p.set_defaults(func=run, attach_ok=True)


def run(args: argparse.Namespace) -> int:
    from feedrig.analysis import step_report
    from feedrig.rig import StepTest

    test = StepTest(amplitude_m=args.amplitude, duration_s=args.duration)
    with rig_from_args(args) as rig:
        rig.set_gains(args.gains)
        trace = rig.run(test)
    rep = step_report(trace, amplitude_m=args.amplitude)
    write_run_files(args, {"step": trace}, rep, "step", plot_title=f"step {args.amplitude:g} m on {rep['rig']}")
    text = table([("settling time (2 %)", rep["settling_time_s"], "s"), ("overshoot", rep["overshoot_pct"], "%"),
                  ("rise time (10-90 %)", rep["rise_time_s"], "s"), ("IAE", rep["iae"], "m s"),
                  ("ISO", rep["iso"], "m^2 s"), ("fitness (Eq. 5)", rep["fitness"], ""),
                  ("steady-state error", rep["steady_state_error_m"], "m"),
                  ("peak current", rep["peak_current_a"], "A")])
    if trace.faults:  # one JSON object in all: main() writes it with the reason
        if not args.json:
            emit(args, rep, text + f"\nfaults: {', '.join(trace.faults)}")
        raise RunFailed(f"the drive faulted: {', '.join(trace.faults)}", rep)
    emit(args, rep, text)
    return 0

