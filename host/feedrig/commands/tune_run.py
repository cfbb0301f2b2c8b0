"""What ``feedrig tune`` and its commissioning objective (:mod:`feedrig.commands.tune_commissioning`)
share: option checkers, the progress bar, the text summary, and the run folder of an
interrupted tune (run.json state, the evaluations so far)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any, Callable

from feedrig.cli import Interrupted, float_option, int_option
from feedrig.commands._common import EvalLog, interrupt_info, run_record, signals_ignored, table
from feedrig.tuning_outputs import GENE_UNITS, history_json, write_generations_csv, write_history_csv, write_json

__all__ = ["int_arg", "float_arg", "progress_bar", "show_progress", "tune_text", "write_run_state",
           "save_interrupted", "interrupted_tune"]


def int_arg(name: str, lo: int, hi: int | None = None) -> Callable[[str], int]:
    """An integer option in [lo, hi] (cli.int_option: the one place options are checked)."""
    return int_option(name, lo, hi)


def float_arg(name: str, positive: bool = False, allow_inf: bool = False,
           hi: float | None = None) -> Callable[[str], float]:
    """A finite number (> 0 with ``positive``; 'off' for infinity with ``allow_inf``)."""
    return float_option(name, 0.0 if positive else None, hi, lo_open=positive, off=allow_inf)


class progress_bar:
    """A tqdm bar on stderr (generation, best and mean fitness, evaluations
    per second) when ``enabled``; a no-op otherwise."""

    def __init__(self, enabled: bool, total: int | None, desc: str) -> None:
        self.bar: Any = None
        self.t0 = time.perf_counter()
        if enabled:
            from tqdm import tqdm  # only with a terminal to draw on

            self.bar = tqdm(total=total, desc=desc, unit="gen", file=sys.stderr, leave=False)

    def __call__(self, p: Any) -> None:
        if self.bar is None:
            return
        dt = max(time.perf_counter() - self.t0, 1e-9)
        self.bar.update(1)
        self.bar.set_postfix_str(f"gen {p.generation} best {p.best_fitness:.4g} mean {p.mean_fitness:.4g} "
                                 f"{p.evaluations / dt:.0f} eval/s", refresh=False)

    def __enter__(self) -> progress_bar:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.close()


def show_progress(args: argparse.Namespace) -> bool:
    """A progress bar on stderr: a terminal, no --json, no --no-progress."""
    return (not args.json) and (not args.no_progress) and sys.stderr.isatty()


def tune_text(r: dict[str, Any]) -> str:
    """The text output of a finished tune: the best gains, before and after, the run folder."""
    rows: list[tuple[str, Any, str]] = []
    if r["best_gains"]:
        for k, v in r["best_gains"].items():
            rows.append((k, v, GENE_UNITS[k]))
    rows += [("best fitness", r["best_fitness"], ""),
             ("non-optimised fitness", r["before"]["fitness"], r["before"]["reason"]),
             ("evaluations", r["evaluations"], f"of a budget of {r['budget']} ({r['infeasible']} infeasible)"),
             ("generations", r["generations"], r["stop_reason"]),
             ("tune wall time", r["tune_wall_s"], "s")]
    if r["after"]:
        a, b = r["after"]["loads"][0], r["before"]["loads"][0]
        for key, unit in (("settling_time_s", "s"), ("overshoot_pct", "%"), ("iae", "m s")):
            rows.append((f"{key} before -> after", f"{b.get(key, float('nan')):.4g} -> {a.get(key, float('nan')):.4g}", unit))
    return table(rows) + f"\nrun folder: {r['run_dir']}"


# ---- an interrupted tune -------------------------------------------------------------------------


def write_run_state(out: Path, args: argparse.Namespace, state: str, **extra: Any) -> dict[str, Any]:
    """run.json with ``state`` (running, interrupted; write_tune_folder writes complete)."""
    rec = run_record(args, {"kind": "tune", "state": state})
    for k in ("space", "travel_window", "payloads", "resumed_from"):
        rec["arguments"].pop(k, None)
    rec.update({k: v for k, v in extra.items() if v is not None})
    write_json(out / "run.json", rec)
    return rec


def save_interrupted(out: Path, args: argparse.Namespace, e: BaseException, partial: Any, log: EvalLog,
                      payloads: list[float], resumed: dict[str, Any] | None) -> dict[str, Any]:
    """The run folder of an interrupted tune: run.json (state interrupted, the signal and
    reason), evaluations.jsonl (every evaluation finished), history.csv / history.json /
    generations.csv (the evaluations and generations of the completed batches), best_so_far.json
    and result.json. No gain files (.h, .dcf, best_gains.json): the run has no result yet.
    Returns the JSON object of the command's output."""
    files = ["run.json", EvalLog.NAME, "result.json"]
    best = log.best()
    intr = interrupt_info(e, out, evaluations=len(log.entries),
                          resume=f"feedrig tune --resume {out}")
    write_run_state(out, args, "interrupted", interrupted=intr, resumed=resumed)
    if partial is not None:
        write_history_csv(out / "history.csv", partial, payloads)
        write_json(out / "history.json", history_json(partial))
        write_generations_csv(out / "generations.csv", partial.history)
        files += ["history.csv", "history.json", "generations.csv"]
    best_d = None
    if best is not None:
        best_d = {"gains": best[0].as_dict(), "fitness": best[1], "algorithm": args.algorithm, "seed": args.seed,
                  "note": "best feasible gain set so far of an interrupted tune (not a finished result)"}
        write_json(out / "best_so_far.json", best_d)
        files.append("best_so_far.json")
    result = {"state": "interrupted", "interrupted": intr, "algorithm": args.algorithm, "seed": args.seed,
              "evaluations": len(log.entries),
              "generations": len(partial.history) if partial is not None else 0,
              "best_so_far": best_d, "run_dir": str(out), "files": files}
    write_json(out / "result.json", result)
    if not args.json:
        sys.stdout.write(f"tune interrupted ({intr['reason']}) after {len(log.entries)} evaluations"
                         + (f", best fitness so far {best[1]:.6g}" if best else "")
                         + f"\nrun folder: {out}\nresume: feedrig tune --resume {out}\n")
        sys.stdout.flush()
    return result


def interrupted_tune(e: BaseException, res: Any, ev: Any, log: EvalLog, out: Path, args: argparse.Namespace,
                     resumed: dict[str, Any] | None) -> Interrupted:
    """A tune stopped by SIGINT/SIGTERM (``e``): with the signals ignored, the finished part of
    the batch in flight into the evaluation log, the run folder saved (:func:`save_interrupted`,
    the run so far from ``e.result`` or ``res``); returns the :class:`~feedrig.cli.Interrupted`
    to raise, with what the folder holds."""
    with signals_ignored():
        partial = getattr(e, "result", res)
        log.append(ev.partial_results())  # the finished part of the batch in flight
        log.close()
        payload = save_interrupted(out, args, e, partial, log, list(ev.payloads_kg), resumed)
    return Interrupted(int(getattr(e, "signum", 2)), payload)
