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
from .base import GenerationRecord, LoopOptimiser, Optimiser, OptimiserContractError, check_optimiser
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


class _BudgetSpent(BaseException):
    """Raised through a loop optimiser's own loop once the budget is spent (a BaseException,
    so an ``except Exception`` in that loop does not swallow it)."""


class _Driver:
    def __init__(self, evaluate_batch: EvaluateBatch, cache: EvalCache[Gains, EvalResult],
                 budget: int | None, name: str) -> None:
        self.evaluate_batch = evaluate_batch
        self.cache = cache
        self.budget = budget
        self.name = name
        self.records: list[EvalRecord] = []
        self.generation = 0
        #: the evaluations of a batch cut short by the budget (scored, never told to the optimiser)
        self.cut: list[EvalRecord] | None = None

    def batch(self, gains: Sequence[Gains]) -> list[EvalResult] | None:
        """The results of ``gains``; None when the budget leaves room for only part of the gain
        sets this run has not scored yet: the first that fit are scored (``cut``), the rest not."""
        gains = list(gains)
        for i, g in enumerate(gains):
            if not isinstance(g, Gains):
                raise OptimiserContractError(
                    f"optimiser {self.name!r}: the gain sets it asks for must be Gains objects "
                    f"(item {i} is a {type(g).__name__})")
        if self.budget is not None:
            new = self.cache.missing(gains)
            left = self.budget - len(self.records)
            if len(new) > left:
                before = len(self.records)
                self.cache.resolve(new[:max(left, 0)], self._evaluate)
                self.cut = self.records[before:]
                return None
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


def _check_budget(budget: object) -> int | None:
    if budget is None:
        return None
    if not isinstance(budget, int) or isinstance(budget, bool) or budget < 1:
        raise ValueError(f"max_evaluations must be an integer >= 1 or None (got {budget!r})")
    return int(budget)


def run_optimiser(
    optimiser: Optimiser | LoopOptimiser,
    evaluate_batch: EvaluateBatch,
    *,
    progress: Callable[[Progress], None] | None = None,
    cache: EvalCache[Gains, EvalResult] | None = None,
    max_evaluations: int | None = None,
) -> TuneResult:
    """Drive ``optimiser`` to its stop and return the ``TuneResult``.

    The optimiser is checked first against the optimiser contract
    (:func:`~feedrig.optim.base.check_optimiser`; docs/tuning.md, "The optimiser
    contract"): an :class:`OptimiserContractError` names what it lacks.

    ``evaluations`` and the history's ``evaluations`` count actual calls for a
    gain set (cache hits excluded).  ``progress`` is called after each
    generation with a ``Progress``.

    The budget -- ``max_evaluations``, else the optimiser's own ``max_evaluations``
    attribute, else none -- is held here, exactly, for every algorithm: never more
    evaluations than the budget. A batch that does not fit whole is cut: the first
    gain sets this run has not scored that fit are scored (in the order asked; they
    are in ``records`` and in a last ``GenerationRecord``), the rest not, the
    optimiser is not told (it needs every fitness of its batch), the run ends with
    stop reason ``"evaluation budget"`` and its best is the best of the optimiser's
    and of that last part. A run that ends before the budget is spent ended by the
    optimiser's own choice, its ``stop_reason`` says which.
    """
    check_optimiser(optimiser)
    name = str(optimiser.name)
    budget = _check_budget(max_evaluations if max_evaluations is not None
                           else getattr(optimiser, "max_evaluations", None))
    driver = _Driver(evaluate_batch, EvalCache() if cache is None else cache, budget, name)
    history: list[GenerationRecord] = []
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

    def loop_batch(gains: list[Gains]) -> list[float]:
        res = driver.batch(gains)
        if res is None:
            raise _BudgetSpent()
        return [r.fitness for r in res]

    try:
        if callable(getattr(optimiser, "run_loop", None)):
            try:
                optimiser.run_loop(loop_batch, on_generation)
            except _BudgetSpent:
                pass
        else:
            opt: Optimiser = optimiser  # type: ignore[assignment]
            while not opt.should_stop():
                asked = opt.ask()
                results = driver.batch(asked)
                if results is None:  # the budget is spent inside this batch
                    break
                n_hist = len(opt.history)
                opt.tell([r.fitness for r in results])
                if len(opt.history) != n_hist + 1 or not isinstance(opt.history[-1], GenerationRecord):
                    raise OptimiserContractError(
                        f"optimiser {name!r}: tell() must append one GenerationRecord to history "
                        f"(history went from {n_hist} to {len(opt.history)} entries)")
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
    if not (hasattr(res, "best_gains") and hasattr(res, "best_fitness")):
        raise OptimiserContractError(
            f"optimiser {name!r}: result must be an OptimResult (best_gains, best_fitness, generations, "
            f"evaluations; got {type(res).__name__})")
    best_gains, best_fitness = res.best_gains, float(res.best_fitness)
    stop_reason = str(optimiser.stop_reason)
    if driver.cut is not None:  # the budget ended the run inside a batch
        stop_reason = "evaluation budget"
        part = driver.cut
        top = max(part, key=lambda r: r.fitness, default=None)
        if top is not None and top.fitness > best_fitness:
            best_gains, best_fitness = top.gains, top.fitness
        if part:
            prev = history[-1].best_fitness if history else -math.inf
            fs = [r.fitness for r in part]
            on_generation(GenerationRecord(len(history), max(prev, max(fs)), math.fsum(fs) / len(fs), max(fs),
                                           len(driver.records)))
    return TuneResult(
        optimiser=name,
        best_gains=best_gains,
        best_fitness=best_fitness,
        evaluations=len(driver.records),
        history=history,
        records=driver.records,
        stop_reason=stop_reason,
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
