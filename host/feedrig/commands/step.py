"""feedrig step: one step test, its metrics, optionally its trace and a plot."""

from __future__ import annotations

import argparse
from typing import Any

from feedrig.cli import RunFailed, add_common, emit, float_option, parse_gains, rig_from_args
from feedrig.commands._common import table, write_run_files


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("step", help="run a step test and print its metrics")
    p.add_argument("--gains", required=True, type=parse_gains, metavar="KI,TI,KV,TV,KP|NAME|FILE.json",
                   help="the five gains, a Table 3 name (non_optimized, ga_control_model, aga_rigid_flexible), "
                        "or a gains JSON file (a tune's best_gains.json)")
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
    text = step_text(rep)
    if trace.faults:  # one JSON object in all: main() writes it with the reason
        if not args.json:
            emit(args, rep, text + f"\nfaults: {', '.join(trace.faults)}")
        raise RunFailed(f"the drive faulted: {', '.join(trace.faults)} at t = {rep['fault_time_s']:.6g} s", rep)
    emit(args, rep, text)
    return 0


def step_text(rep: dict[str, Any]) -> str:
    """The metrics table; a time that was not reached says so instead of showing the
    fitness's stand-in (the test length), and a fault time is never shown as a settling time."""
    faulted = bool(rep["faults"])
    if rep["settled"]:
        settling: tuple[str, Any, str] = ("settling time (2 %)", rep["settling_time_s"], "s")
    elif faulted:
        settling = ("settling time (2 %)", "not settled", f"(faulted at {rep['fault_time_s']:.6g} s)")
    else:
        settling = ("settling time (2 %)", "not settled", f"(outside the 2 % band at the end of the {rep['settling_time_s']:.6g} s test)")
    rise: tuple[str, Any, str] = (("rise time (10-90 %)", rep["rise_time_s"], "s") if rep["rise_reached"]
                                  else ("rise time (10-90 %)", "rise not reached", ""))
    rows = [settling, ("overshoot", rep["overshoot_pct"], "%"), rise,
            ("IAE", rep["iae"], "m s"), ("ISO", rep["iso"], "m^2 s"), ("fitness (Eq. 5)", rep["fitness"], ""),
            ("steady-state error", rep["steady_state_error_m"], "m"),
            ("peak current", rep["peak_current_a"], "A")]
    text = table(rows)
    if rep.get("decimation", 1) > 1:
        text += (f"\ntrace decimated: one sample every {rep['decimation']} ticks "
                 f"({rep['sample_period_s']:.6g} s), the whole test in the drive's trace buffer")
    return text

