"""Pieces the sub-commands share: writing traces, plots and the run record
(the rig is opened from the common options by ``feedrig.cli.rig_from_args``)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any, Mapping, Sequence

from feedrig.rig import Trace

__all__ = ["write_run_files", "table", "run_record", "EvalLog", "signals_ignored", "interrupt_info"]


def table(rows: Sequence[tuple[str, Any, str]]) -> str:
    def fmt(v: Any) -> str:
        if isinstance(v, float):
            return "nan" if math.isnan(v) else f"{v:.6g}"
        return "-" if v is None else str(v)

    w = max(len(r[0]) for r in rows)
    return "\n".join(f"{name:<{w}}  {fmt(v):>12} {unit}" for name, v, unit in rows)


def run_record(args: argparse.Namespace, extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The configuration, seed and versions of a run, for its results folder."""
    from feedrig.provenance import source_commit, versions

    cfg = {k: (str(v) if not isinstance(v, (int, float, str, bool, type(None), list, dict)) else v)
           for k, v in vars(args).items() if k != "func" and not k.startswith("_")}
    argv = list(getattr(args, "_argv", sys.argv[1:]))
    rec = {"command": "feedrig " + " ".join(argv), "argv": argv, "arguments": cfg, "seed": args.seed,
           "versions": versions(), "source_commit": source_commit()}
    if extra:
        rec.update(extra)
    return rec


def write_run_files(args: argparse.Namespace, traces: Mapping[str, Trace], result: Mapping[str, Any],
                    stem: str, plot_title: str = "") -> None:
    """--trace-out / --plot when given, and the whole record under --out DIR."""
    from feedrig.plots import plot_responses

    only = next(iter(traces.values()))
    if getattr(args, "out", None):  # first: --plot / --trace-out may name a file in it
        Path(args.out).mkdir(parents=True, exist_ok=True)
    if getattr(args, "trace_out", None):
        only.to_csv(args.trace_out)
    if getattr(args, "plot", None):
        plot_responses(traces, args.plot, title=plot_title)
    if getattr(args, "out", None):
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        for label, tr in traces.items():
            tr.to_csv(out / f"{stem}-{label}.csv" if len(traces) > 1 else out / f"{stem}.csv")
        plot_responses(traces, out / f"{stem}.png", title=plot_title)
        from feedrig.cli import _finite

        (out / f"{stem}.json").write_text(json.dumps(_finite(dict(result)), indent=2, default=str) + "\n")
        (out / "run.json").write_text(json.dumps(_finite(run_record(args, {"rig_metadata": only.metadata})),
                                                 indent=2, default=str) + "\n")


# ---- interrupts and the evaluation log ---------------------------------------------------------


class signals_ignored:
    """SIGINT and SIGTERM ignored inside (saving a run folder after an interrupt: a second
    Ctrl-C does not cut it short); the handlers are put back after."""

    def __enter__(self) -> signals_ignored:
        import signal

        self.old = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, *exc: object) -> None:
        import signal

        for s, h in self.old.items():
            signal.signal(s, h)


def interrupt_info(e: BaseException, run_dir: Path, **extra: Any) -> dict[str, Any]:
    """The ``interrupted`` record of a run folder: the signal, the reason, when."""
    import signal
    from datetime import datetime, timezone

    from feedrig.cli import signal_name

    signum = int(getattr(e, "signum", signal.SIGINT))
    return {"signal": signal_name(signum), "exit_status": 128 + signum,
            "reason": f"interrupted by {signal_name(signum)}",
            "at_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"), "run_dir": str(run_dir), **extra}


class EvalLog:
    """``evaluations.jsonl`` of a tune's run folder: one JSON line per gain set evaluated, in the
    order the optimiser's evaluations were finished (gains, fitness, reason, metrics; floats
    written with ``repr`` precision, NaN as ``NaN``), appended and flushed as each batch ends
    (and, on an interrupt, the finished part of the batch in progress), so an interrupted or
    killed run loses at most the batch in flight. ``feedrig tune --resume DIR`` reads it back
    (:meth:`read`) into the evaluator's cache and runs the tune again from its seed: the
    optimiser asks for the same gain sets in the same order (a run is a pure function of its
    seed and the results), gets the recorded results without running them, and goes on where
    the run stopped -- the same result as an uninterrupted run, bit for bit, with no
    optimiser state pickled. ``evaluate``: the evaluator (``RigEvaluator.evaluate``)."""

    NAME = "evaluations.jsonl"

    def __init__(self, path: Path, evaluate: Any, known: Sequence[Any] = ()) -> None:
        self.path = Path(path)
        self.evaluate = evaluate
        self.entries: list[tuple[Any, Any]] = []
        self._seen: set[Any] = set()
        for g, r in known:
            self._seen.add(g)
            self.entries.append((g, r))
        self._f = open(self.path, "a")  # noqa: SIM115 (kept open for the run)

    def __call__(self, gains: list[Any]) -> list[Any]:
        res = list(self.evaluate(gains))
        self.append(zip(gains, res))
        return res

    def append(self, pairs: Any) -> None:
        import signal

        from feedrig.cli import _json_default

        new: list[tuple[Any, Any]] = []
        keys: set[Any] = set()
        lines = []
        for g, r in pairs:
            if g in self._seen or g in keys:
                continue
            keys.add(g)
            new.append((g, r))
            lines.append(json.dumps({"gains": g.as_dict(), "fitness": r.fitness, "reason": r.reason,
                                     "metrics": dict(r.metrics)}, default=_json_default) + "\n")
        if not lines:
            return
        # the write and the record of what is written are one step for a signal (delivered
        # after it): no half line, and nothing counted as logged that is not in the file (an
        # interrupt before this point logs these again from the evaluator's partial results)
        held = {signal.SIGINT, signal.SIGTERM}
        old = signal.pthread_sigmask(signal.SIG_BLOCK, held)
        try:
            self._f.write("".join(lines))
            self._f.flush()
            for g, r in new:
                self._seen.add(g)
                self.entries.append((g, r))
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)

    def best(self) -> tuple[Any, float] | None:
        """The best feasible gain set logged so far and its fitness."""
        ok = [(g, r.fitness) for g, r in self.entries if not r.reason]
        return max(ok, key=lambda x: x[1]) if ok else None

    def close(self) -> None:
        self._f.close()

    @staticmethod
    def read(path: Path) -> list[tuple[Any, Any]]:
        """The evaluations of a log, in order (a last line cut short by a kill is left out)."""
        from feedrig.optim import EvalResult, gains_from_dict

        out: list[tuple[Any, Any]] = []
        try:
            lines = Path(path).read_text().splitlines()
        except FileNotFoundError:
            return out
        for i, ln in enumerate(lines):
            try:
                d = json.loads(ln)
                out.append((gains_from_dict(d["gains"]), EvalResult(d["fitness"], d["metrics"], d["reason"])))
            except (ValueError, KeyError, TypeError) as e:
                if i == len(lines) - 1:
                    break
                raise ValueError(f"{path}: line {i + 1} is not an evaluation ({e})") from None
        return out
