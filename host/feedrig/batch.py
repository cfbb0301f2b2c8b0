"""The tuner's batch evaluation path on the linked rig: a population's gain sets scored
in one native call, over threads.

:class:`NativeBatch` holds ``threads`` sets of linked rigs (firmware core + plant, one
per payload) inside the native module (``feedrig._native.BatchEvaluator``). One call
releases the GIL and runs every gain set of a batch as :class:`feedrig.tuning.RigEvaluator`
runs it serially -- the gains pushed, the step test from rest, the trace, the step metrics
and the paper fitness (Eq. 5) -- with the metrics computed natively, bit for bit equal
to :func:`feedrig.metrics.step_metrics` on the same trace (``_native.step_metrics``;
tests/host/test_batch_eval.py). The results become the same :class:`EvalResult` objects
(the same rows, keys and order) the Python path builds. A user objective
(``RigSpec.objective``, :mod:`feedrig.plugins`) scores the natively computed metrics -- every
key of ``step_metrics``, equal to Python's -- in Python, so its fitness is the Python path's.

What the native path does not score itself (a gain set the drive refuses, a capture that
did not complete, a run ended by a transport fault) comes back unscored and is run
through the ordinary Python path (``fallback``), which gives the result it always gave.

Worker processes remain for the links that need them (LCM, CAN): this path is the linked
rig's only (:func:`supported`).
"""

from __future__ import annotations

import math
from typing import Any, Callable, Sequence

import numpy as np

from feedrig.optim import EvalResult, Gains
from feedrig.optim.space import GENE_NAMES
from feedrig.rigset import metric_fields, score_feasible

__all__ = ["NativeBatch", "supported", "native_step_metrics"]

def supported(spec: Any) -> bool:
    """Whether the batch path can score ``spec`` (a ``feedrig.rigset.RigSpec``): the
    linked rig, the step objective (the paper's fitness or a user objective), the fitness
    channels recorded."""
    if spec.link != "linked" or spec.commissioning is not None or spec.link_options:
        return False
    if "ref_m" not in spec.channels or "encoder_m" not in spec.channels:
        return False
    from feedrig import _native  # type: ignore[attr-defined]

    return hasattr(_native, "BatchEvaluator")


def native_step_metrics(t_s: Any, ref_m: Any, y_m: Any, current_a: Any | None, *, step_start_s: float,
                        amplitude_m: float, faulted: bool = False) -> dict[str, Any]:
    """``feedrig.metrics.step_metrics`` with ``step_start_s`` and ``amplitude_m`` given,
    computed natively (the same dict, bit for bit; ValueError where it raises one)."""
    from feedrig import _native  # type: ignore[attr-defined]

    return dict(_native.step_metrics(t_s, ref_m, y_m, current_a, step_start_s, amplitude_m, faulted))


class NativeBatch:
    """``threads`` sets of the spec's linked rigs in the native module, scoring whole
    batches. ``tick_s``: the rig's tick; ``payloads_kg``: the payloads as the rows name them."""

    def __init__(self, spec: Any, threads: int, payloads_kg: Sequence[float]) -> None:
        from feedrig import _native  # type: ignore[attr-defined]
        from feedrig.rig import trace_decimation

        self.spec = spec
        self.payloads_kg = list(payloads_kg)
        self.threads = max(1, int(threads))
        self._be = _native.BatchEvaluator(str(spec.rig), list(spec.payloads), int(spec.seed),
                                          list(spec.envelope.params().items()), self.threads)
        self.tick_s = tick_s = 1.0 / float(_native.rig_info(str(spec.rig), None)["tick_hz"])
        # the capture Rig.run arms for this step (no pre-trigger; the whole test recorded)
        n_ticks = math.floor(spec.duration_s / tick_s + 0.5)
        chans = tuple(spec.channels)
        per = int(_native.TRACE_CAPACITY) // max(1, len(chans))
        decimation = 1 if n_ticks <= per else trace_decimation(n_ticks, len(chans), 0)
        self._args = (list(chans), decimation, 0, -(-n_ticks // decimation), n_ticks,
                      float(spec.amplitude_m), float(spec.duration_s), True)
        self.runs = 0
        self.fallbacks = 0
        #: gain sets scored by the calling thread and by the other threads, over all batches
        self.sets_calling_thread = 0
        self.sets_other_threads = 0

    def evaluate(self, gains: Sequence[Gains], fallback: Callable[[Gains], EvalResult]) -> list[EvalResult]:
        """One EvalResult per gain set, in order (each run once)."""
        if not gains:
            return []
        if any(type(g) is not Gains for g in gains):
            self.fallbacks += len(gains)
            return [fallback(g) for g in gains]
        arr = np.array([g.as_tuple() for g in gains], dtype=np.float64)
        raw = self._be.evaluate(arr, list(GENE_NAMES), *self._args)
        counts = list(self._be.last_counts)
        self.sets_calling_thread += int(counts[0])
        self.sets_other_threads += int(sum(counts[1:]))
        out: list[EvalResult] = []
        for g, r in zip(gains, raw):
            if r is None:
                self.fallbacks += 1
                out.append(fallback(g))
                continue
            runs, loads = r
            self.runs += int(runs)
            out.append(self._result(loads))
        return out

    def _result(self, loads: Sequence[tuple[Any, ...]]) -> EvalResult:
        """``RigSet.evaluate``'s EvalResult from the native rows (same keys, same order)."""
        spec = self.spec
        n = len(self.payloads_kg)
        rows: list[dict[str, Any]] = []
        for p, (faulted, faults, first_fault, tick, m) in zip(self.payloads_kg, loads):
            row: dict[str, Any] = {"payload_kg": p}
            if faulted:
                first = first_fault or faults[0]
                row.update(fitness=0.0, reason=f"fault: {first}", faults=list(faults),
                           fault_time_s=float(tick) * self.tick_s)
                if m is not None:
                    row.update(metric_fields(m))
            else:  # every key of step_metrics, bit for bit: a user objective scores them as in Python
                score_feasible(row, m, spec.objective)
            rows.append(row)
            if row["reason"]:
                reason = row["reason"] if n == 1 else f"{row['reason']} ({p:g} kg)"
                return EvalResult(0.0, {"combine": spec.combine, "loads": rows}, reason)
        fs = [float(r["fitness"]) for r in rows]
        f = min(fs) if spec.combine == "worst" else math.fsum(fs) / len(fs)
        metrics: dict[str, Any] = {"combine": spec.combine, "loads": rows}
        if n > 1:
            metrics["worst_payload_kg"] = self.payloads_kg[int(np.argmin(fs))]
        return EvalResult(f, metrics, "")
