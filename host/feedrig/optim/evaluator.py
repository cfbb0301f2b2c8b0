"""The ask/tell driver: evaluation results, an in-memory cache, the tuning
result and ``run_optimiser``.

``evaluate_batch`` receives only gain sets that have never been evaluated in
this run (nor in an ``EvalCache`` passed in), each at most once, and returns
one ``EvalResult`` per gain set in the same order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Mapping, Sequence

from numpy.typing import ArrayLike

from ..metrics import step_metrics
from .base import GenerationRecord, LoopOptimiser, Optimiser
from .cache import EvalCache
from .space import Gains

__all__ = [
    "EvalResult",
    "EvalRecord",
    "EvalCache",
    "Progress",
    "TuneResult",
    "TuneInterrupted",
    "run_optimiser",
    "scalar_evaluator",
    "step_eval_result",
]


@dataclass(frozen=True)
class EvalResult:
    """Outcome of one evaluation.  ``reason`` is "" for a good run, else e.g.
    "fault: overcurrent" or "diverged" (with ``fitness`` 0 by convention)."""

    fitness: float
    metrics: Mapping[str, Any] = field(default_factory=dict)
    reason: str = ""

    def __post_init__(self) -> None:
        f = float(self.fitness)
        if not math.isfinite(f):
            raise ValueError(f"EvalResult.fitness must be finite (got {self.fitness})")
        object.__setattr__(self, "fitness", f)

    @property
    def ok(self) -> bool:
        return self.reason == ""


@dataclass(frozen=True)
class EvalRecord:
    """One actual evaluation: its order, the generation that asked for it,
    the gains and the result."""

    index: int
    generation: int
    gains: Gains
    fitness: float
    metrics: Mapping[str, Any]
    reason: str


@dataclass(frozen=True)
class Progress:
    """Passed to the progress hook after every generation."""

    optimiser: str
    generation: int
    max_generations: int | None
    evaluations: int
    best_fitness: float
    mean_fitness: float


@dataclass
class TuneResult:
    optimiser: str
    best_gains: Gains | None
    best_fitness: float
    evaluations: int
    history: list[GenerationRecord]
    records: list[EvalRecord]
    stop_reason: str

    @property
    def best_record(self) -> EvalRecord | None:
        best: EvalRecord | None = None
        for r in self.records:
            if best is None or r.fitness > best.fitness:
                best = r
        return best


EvaluateBatch = Callable[[list[Gains]], Sequence[EvalResult]]


class TuneInterrupted(KeyboardInterrupt):
    """A run stopped by KeyboardInterrupt (SIGINT; ``feedrig`` raises a KeyboardInterrupt for
    SIGTERM too): ``result`` is the run so far (every evaluation whose generation completed, the
    history, the best feasible set so far, stop reason "interrupted"); ``cause`` the
    interrupt itself (``signum`` when it has one)."""

    def __init__(self, result: TuneResult, cause: BaseException) -> None:
        super().__init__("interrupted")
        self.result = result
        self.cause = cause
        self.signum = int(getattr(cause, "signum", 2))


class _Driver:
    def __init__(self, evaluate_batch: EvaluateBatch, cache: EvalCache[Gains, EvalResult]) -> None:
        self.evaluate_batch = evaluate_batch
        self.cache = cache
        self.records: list[EvalRecord] = []
        self.generation = 0

    def batch(self, gains: list[Gains]) -> list[EvalResult]:
        out, _ = self.cache.resolve(gains, self._evaluate)
        return out

    def _evaluate(self, todo: list[Gains]) -> list[EvalResult]:
        """``evaluate_batch`` of gain sets never evaluated in this run, each recorded."""
        results = list(self.evaluate_batch(list(todo)))
        if len(results) != len(todo):
            raise ValueError(
                f"evaluate_batch returned {len(results)} results for {len(todo)} gain sets"
            )
        for g, r in zip(todo, results):
            if not isinstance(r, EvalResult):
                raise ValueError(
                    f"evaluate_batch must return EvalResult objects (got {type(r).__name__})"
                )
            self.records.append(
                EvalRecord(len(self.records), self.generation, g, r.fitness, r.metrics, r.reason)
            )
        return results


def run_optimiser(
    optimiser: Optimiser | LoopOptimiser,
    evaluate_batch: EvaluateBatch,
    *,
    progress: Callable[[Progress], None] | None = None,
    cache: EvalCache[Gains, EvalResult] | None = None,
) -> TuneResult:
    """Drive ``optimiser`` to its stop and return the ``TuneResult``.

    ``evaluations`` and the history's ``evaluations`` count actual calls for a
    gain set (cache hits excluded).  ``progress`` is called after each
    generation with a ``Progress``.
    """
    driver = _Driver(evaluate_batch, EvalCache() if cache is None else cache)
    history: list[GenerationRecord] = []
    name = getattr(optimiser, "name", type(optimiser).__name__)
    max_gen = getattr(optimiser, "max_generations", None)

    def on_generation(rec: GenerationRecord) -> None:
        rec = replace(rec, evaluations=len(driver.records))
        history.append(rec)
        driver.generation = len(history)
        if progress is not None:
            progress(
                Progress(name, rec.generation, max_gen, rec.evaluations, rec.best_fitness,
                         rec.mean_fitness)
            )

    try:
        if isinstance(optimiser, LoopOptimiser) and hasattr(optimiser, "run_loop"):
            optimiser.run_loop(
                lambda gains: [r.fitness for r in driver.batch(gains)], on_generation
            )
        else:
            opt: Optimiser = optimiser  # type: ignore[assignment]
            while not opt.should_stop():
                asked = opt.ask()
                results = driver.batch(asked)
                opt.tell([r.fitness for r in results])
                on_generation(opt.history[-1])
    except KeyboardInterrupt as e:
        if isinstance(e, TuneInterrupted):
            raise
        # the run so far: the best feasible evaluation (the optimiser's own best may be
        # mid-update), every evaluation recorded, the completed generations
        feasible = [r for r in driver.records if not r.reason]
        best = max(feasible, key=lambda r: r.fitness, default=None)
        raise TuneInterrupted(TuneResult(
            optimiser=name, best_gains=best.gains if best is not None else None,
            best_fitness=best.fitness if best is not None else 0.0, evaluations=len(driver.records),
            history=list(history), records=list(driver.records), stop_reason="interrupted"), e) from e
    res = optimiser.result
    return TuneResult(
        optimiser=name,
        best_gains=res.best_gains,
        best_fitness=res.best_fitness,
        evaluations=len(driver.records),
        history=history,
        records=driver.records,
        stop_reason=optimiser.stop_reason,
    )


def scalar_evaluator(func: Callable[[Gains], float]) -> EvaluateBatch:
    """Wrap a per-gain-set fitness function as an ``evaluate_batch``."""

    def evaluate_batch(gains: list[Gains]) -> list[EvalResult]:
        return [EvalResult(float(func(g))) for g in gains]

    return evaluate_batch


def step_eval_result(
    t_s: ArrayLike,
    ref_m: ArrayLike,
    y_m: ArrayLike,
    current_a: ArrayLike | None = None,
    *,
    faulted: bool = False,
    fault_reason: str = "",
    **metric_kwargs: Any,
) -> EvalResult:
    """``EvalResult`` of a step trace: fitness and metrics from
    ``metrics.step_metrics``; reason "fault: <fault_reason>" for a faulted run,
    "diverged" for non-finite samples, "" otherwise."""
    m = step_metrics(t_s, ref_m, y_m, current_a, faulted=faulted, **metric_kwargs)
    if faulted:
        reason = f"fault: {fault_reason}" if fault_reason else "fault"
    elif not m["finite"]:
        reason = "diverged"
    else:
        reason = ""
    return EvalResult(fitness=m["fitness"] if not reason else 0.0, metrics=m, reason=reason)
