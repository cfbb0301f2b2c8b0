"""feedrig replay: a recorded run (``--record FILE``, or an lcm-logger capture) back into its
trace and metrics (feedrig.replay)."""

from __future__ import annotations

import argparse
from typing import Any

from feedrig.cli import UsageError, emit, int_option


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("replay", help="read a recorded run (LCM event log) back into its trace and metrics")
    p.add_argument("file", metavar="FILE",
                   help="an LCM event log: `feedrig step --link lcm --record FILE`, or lcm-logger on the drive link")
    p.add_argument("--run", type=int_option("--run", 1, 1_000_000), default=None, metavar="N",
                   help="only the N-th run of the recording (1-based; default: all)")
    p.add_argument("--trace-out", metavar="FILE.csv", help="write the run's trace as CSV (one run: give --run N "
                                                           "when the recording has several)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout, nothing else")
    p.set_defaults(func=run)


def _metrics(trace: Any) -> dict[str, Any]:
    from feedrig.analysis import sine_report, step_report

    test = trace.metadata.get("test") or {}
    kind = test.get("kind")
    if kind == "sine" and test.get("frequency_hz"):
        return sine_report(trace, float(test["frequency_hz"]))
    if kind in ("step", "trapezoid", "scurve"):
        return step_report(trace, amplitude_m=float(test["amplitude_m"]) if kind == "step" else None)
    return {"faults": list(trace.faults), "sample_period_s": trace.sample_period_s}


def run(args: argparse.Namespace) -> int:
    from feedrig.commands._common import table
    from feedrig.replay import ReplayError, read_recording

    try:
        runs = read_recording(args.file)
    except ReplayError as e:
        raise UsageError(str(e)) from None
    if args.run is not None:
        if args.run > len(runs):
            raise UsageError(f"--run: the recording holds {len(runs)} run(s), 1..{len(runs)} (got {args.run})")
        chosen = [(args.run, runs[args.run - 1])]
    else:
        chosen = list(enumerate(runs, 1))
    if args.trace_out:
        if len(chosen) != 1:
            raise UsageError(f"--trace-out: the recording holds {len(runs)} runs: choose one with --run N")
        chosen[0][1].trace.to_csv(args.trace_out)
    out_runs = []
    lines = [f"{args.file}: {len(runs)} run(s) in {runs[0].events} LCM events"]
    for i, r in chosen:
        m = _metrics(r.trace)
        rec = {"run": i, "prefix": r.prefix, "test": r.test, "n_samples": r.trace.n_samples,
               "channels": list(r.trace.channels), "first_tick": r.trace.first_tick,
               "sample_period_s": r.trace.sample_period_s, "faults": list(r.trace.faults),
               "gains": r.trace.metadata.get("gains"), "rig": r.trace.metadata.get("rig"), "metrics": m}
        out_runs.append(rec)
        lines.append(f"run {i}: {r.test.get('kind', '?')} on {rec['rig']} (prefix {r.prefix}), "
                     f"{rec['n_samples']} samples every {rec['sample_period_s']:.6g} s"
                     + (f", faults: {', '.join(rec['faults'])}" if rec["faults"] else ""))
        meta = ("payload_kg", "seed", "sample_period_s", "decimation")
        rows = [(k, v, "") for k, v in m.items()
                if isinstance(v, (int, float)) and not isinstance(v, bool) and k not in meta]
        if rows:
            lines.append(table(rows))
    emit(args, {"file": str(args.file), "format": "lcm", "events": runs[0].events, "n_runs": len(runs),
                "runs": out_runs}, "\n".join(lines))
    return 0
