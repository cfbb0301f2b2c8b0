"""feedrig score: the step metrics and the paper's fitness of a trace read from CSV.

A trace written by ``feedrig step --trace-out`` (or ``--out DIR``) scores exactly as the
step did; a measured one in the generic layout (``time_s, reference_m, position_m[,
current_a]``, docs/research.md) scores as the drive's own step would."""

from __future__ import annotations

import argparse
from typing import Any
from pathlib import Path

from feedrig.cli import UsageError, emit, float_option

__all__ = ["add_parser", "run"]


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("score", help="step metrics and fitness of a recorded or measured trace (CSV)")
    p.add_argument("--trace", required=True, metavar="FILE.csv",
                   help="the trace: the project's CSV (t_s, ref_m, encoder_m, ...; `feedrig step --trace-out`) or "
                        "the generic one (time_s, reference_m, position_m[, current_a])")
    p.add_argument("--amplitude", type=float_option("--amplitude", -10.0, 10.0, nonzero=True, unit="m"), default=None,
                   metavar="M", help="the step's height [m] as `feedrig step --amplitude` gave it (default: the "
                                     "reference's final value less its first)")
    p.add_argument("--faulted", action="store_true",
                   help="the drive faulted during this trace (a CSV does not record it): the fitness is 0, as "
                        "the step's was")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout, nothing else")
    p.set_defaults(func=run)


def read_trace_option(value: str) -> Any:
    """``--trace FILE.csv`` read into a Trace (the project's CSV or the generic layout); a folder or a
    bad file is a usage error naming the option, the file, and the row and column."""
    from feedrig.rig import Trace
    from feedrig.trace_csv import TraceCsvError

    path = Path(value)
    if path.is_dir():
        raise UsageError(f"--trace: {path} is a folder, expected a CSV file")
    try:
        return Trace.from_csv(path)
    except TraceCsvError as e:
        raise UsageError(f"--trace: {e}") from None


def run(args: argparse.Namespace) -> int:
    from feedrig.analysis import step_report
    from feedrig.commands.step import step_text
    trace = read_trace_option(args.trace)
    if args.faulted:
        trace.faults = ["faulted (given by --faulted)"]
    rep = step_report(trace, amplitude_m=args.amplitude)
    rep["trace_file"] = str(Path(args.trace))
    rep["csv_layout"] = trace.metadata["csv_layout"]
    rep["samples"] = trace.n_samples
    text = step_text(rep) + f"\ntrace: {args.trace} ({rep['csv_layout']} layout, {trace.n_samples} samples, " \
                            f"{trace.sample_period_s:.6g} s apart)"
    emit(args, rep, text)
    return 0
