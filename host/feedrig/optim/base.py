"""Shared pieces of the optimisers: the ask/tell protocol, the per-generation
history record and a base class that caches fitness by the exact gene tuple (an
:class:`~feedrig.optim.cache.EvalCache`) so that an individual whose genes did not change is
never asked for again."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Callable, Protocol, Sequence, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from .cache import EvalCache
from .space import GainSpace, Gains

__all__ = [
    "GenerationRecord",
    "OptimResult",
    "Optimiser",
    "LoopOptimiser",
    "PopulationOptimiser",
    "GeneKey",
    "OptimiserContractError",
    "check_optimiser",
]

GeneKey = tuple[float, ...]


@dataclass(frozen=True)
class GenerationRecord:
    """One generation.  ``best_fitness`` is the best fitness seen so far
    (monotone); ``population_best`` and ``mean_fitness`` are over this
    generation's population; ``evaluations`` counts evaluations so far."""

    generation: int
    best_fitness: float
    mean_fitness: float
    population_best: float
    evaluations: int


@dataclass(frozen=True)
class OptimResult:
    best_gains: Gains | None
    best_fitness: float
    generations: int
    evaluations: int


@runtime_checkable
class Optimiser(Protocol):
    """Ask/tell optimiser that maximises fitness."""

    name: str
    space: GainSpace
    history: list[GenerationRecord]
    stop_reason: str
    max_generations: int | None

    def ask(self) -> list[Gains]: ...

    def tell(self, fitnesses: Sequence[float]) -> None: ...

    def should_stop(self) -> bool: ...

    @property
    def result(self) -> OptimResult: ...


@runtime_checkable
class LoopOptimiser(Protocol):
    """Optimiser that runs its own loop (scipy's differential evolution)."""

    name: str
    space: GainSpace
    history: list[GenerationRecord]
    stop_reason: str
    max_generations: int | None

    def run_loop(
        self,
        batch_fitness: Callable[[list[Gains]], list[float]],
        on_generation: Callable[[GenerationRecord], None] | None = None,
    ) -> None: ...

    @property
    def result(self) -> OptimResult: ...


class OptimiserContractError(TypeError):
    """An object given as an optimiser that does not meet the optimiser contract
    (docs/tuning.md, "The optimiser contract"); the message names what is missing."""


#: the attributes every optimiser has: (name, what it must be)
_CONTRACT_ATTRIBUTES: tuple[tuple[str, str], ...] = (
    ("name", "str"),
    ("space", "GainSpace"),
    ("history", "list of GenerationRecord"),
    ("stop_reason", "str"),
    ("max_generations", "int or None"),
    ("result", "OptimResult (a property)"),
)
_ASK_TELL: tuple[str, ...] = ("ask", "tell", "should_stop")


def _label(opt: object) -> str:
    name = getattr(opt, "name", None)
    cls = type(opt).__qualname__
    return f"{name!r} ({cls})" if isinstance(name, str) and name else cls


def check_optimiser(opt: object) -> None:
    """Raise :class:`OptimiserContractError` naming every attribute or method of the
    optimiser contract that ``opt`` lacks (or has of the wrong kind): ``name`` (str),
    ``space`` (GainSpace), ``history`` (list), ``stop_reason`` (str), ``max_generations``
    (int or None), ``result`` and either ``ask()``, ``tell(fitnesses)`` and
    ``should_stop()`` (an ask/tell optimiser) or ``run_loop(batch_fitness,
    on_generation)`` (one that runs its own loop); ``max_evaluations``, when present, an
    int >= 1 or None. Reads the attributes without calling ``result``."""
    import inspect

    problems: list[str] = []
    for attr, what in _CONTRACT_ATTRIBUTES:
        try:
            v = inspect.getattr_static(opt, attr)
        except AttributeError:
            problems.append(f"attribute {attr!r} ({what})")
            continue
        if attr == "result":
            continue
        v = getattr(opt, attr)
        if attr == "name":
            ok = isinstance(v, str) and bool(v)
        elif attr == "space":
            ok = isinstance(v, GainSpace)
        elif attr == "history":
            ok = isinstance(v, list)
        elif attr == "stop_reason":
            ok = isinstance(v, str)
        else:
            ok = v is None or (isinstance(v, (int, np.integer)) and not isinstance(v, bool))
        if not ok:
            problems.append(f"attribute {attr!r} must be a {what} (got {type(v).__name__})")
    if hasattr(opt, "max_evaluations"):
        me = getattr(opt, "max_evaluations")
        if me is not None and (not isinstance(me, (int, np.integer)) or isinstance(me, bool) or me < 1):
            problems.append(f"attribute 'max_evaluations' must be an int >= 1 or None (got {me!r})")
    loop = callable(getattr(opt, "run_loop", None))
    if not loop:
        absent = [m for m in _ASK_TELL if not callable(getattr(opt, m, None))]
        if absent:
            sig = {"ask": "ask()", "tell": "tell(fitnesses)", "should_stop": "should_stop()"}
            problems.append("method " + ", ".join(sig[m] for m in absent)
                            + " (or run_loop(batch_fitness, on_generation) instead of ask/tell/should_stop)")
    if problems:
        raise OptimiserContractError(
            f"optimiser {_label(opt)} does not meet the optimiser contract (docs/tuning.md, "
            f"'The optimiser contract'): missing or wrong: {'; '.join(problems)}")


def _check_optional_positive_int(name: str, v: int | None) -> None:
    if v is not None and (not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1):
        raise ValueError(f"{name} must be an integer >= 1 or None (got {v!r})")


class PopulationOptimiser(ABC):
    """Base for generation-wise optimisers in normalised coordinates.

    Subclasses implement ``_propose()`` (the next population, shape (n, 5), in
    [0, 1]) and ``_update(population, fitness)``.  ``ask()`` returns only the
    individuals whose exact gene tuple has no cached fitness (each at most once
    per generation); ``tell()`` takes their fitnesses in the same order.

    Stopping: after ``max_generations`` generations following the initial one
    (generation 0), at ``target_fitness``, or at ``max_evaluations``: once it is
    spent (the driver, :func:`~feedrig.optim.run_optimiser`, scores of the last
    generation only what fits, so the budget is used exactly), or, with
    ``whole_generations``, as soon as the next generation could exceed it (every
    generation is scored whole, and the run may end short of the budget: the
    paper study's rule, kept by ``feedrig reproduce``). Either way the stop reason
    is ``"evaluation budget"``.
    """

    name: str = "population"

    def __init__(
        self,
        space: GainSpace,
        *,
        batch_size: int,
        max_generations: int | None,
        target_fitness: float | None,
        max_evaluations: int | None,
        whole_generations: bool = False,
    ) -> None:
        if not isinstance(space, GainSpace):
            raise ValueError(f"space must be a GainSpace (got {type(space).__name__})")
        _check_optional_positive_int("batch_size", batch_size)
        if max_generations is not None and (
            not isinstance(max_generations, (int, np.integer)) or max_generations < 0
        ):
            raise ValueError(f"max_generations must be an integer >= 0 or None (got {max_generations!r})")
        _check_optional_positive_int("max_evaluations", max_evaluations)
        if max_evaluations is not None and max_evaluations < batch_size:
            raise ValueError(
                f"max_evaluations must be >= the population size {batch_size} (got {max_evaluations})"
            )
        if target_fitness is not None and not math.isfinite(target_fitness):
            raise ValueError(f"target_fitness must be finite or None (got {target_fitness})")
        self.space = space
        self.batch_size = int(batch_size)
        self.max_generations = None if max_generations is None else int(max_generations)
        self.target_fitness = target_fitness
        self.max_evaluations = max_evaluations
        self.whole_generations = bool(whole_generations)
        self.history: list[GenerationRecord] = []
        self.stop_reason = ""
        self.evaluations = 0
        self._cache: EvalCache[GeneKey, float] = EvalCache(max_size=None)
        self._pending_pop: NDArray[np.float64] | None = None
        self._pending_keys: list[GeneKey] = []
        self._best_key: GeneKey | None = None
        self._best_fitness = -math.inf

    # -- subclass hooks ----------------------------------------------------------
    @abstractmethod
    def _propose(self) -> NDArray[np.float64]:
        """The next population in normalised coordinates, shape (n, dim)."""

    @abstractmethod
    def _update(self, population: NDArray[np.float64], fitness: NDArray[np.float64]) -> None:
        """Take the fitness of every member of the proposed population."""

    # -- ask / tell ----------------------------------------------------------------
    @property
    def generation(self) -> int:
        """Number of completed generations (the initial population is generation 0)."""
        return len(self.history)

    def cached_fitness(self, key: GeneKey) -> float | None:
        return self._cache.get(key)

    def ask(self) -> list[Gains]:
        if self._pending_pop is not None:
            raise RuntimeError(f"{self.name}: ask() called twice without tell()")
        pop = np.clip(np.asarray(self._propose(), dtype=np.float64), 0.0, 1.0)
        if pop.ndim != 2 or pop.shape[1] != self.space.dim or pop.shape[0] > self.batch_size:
            raise RuntimeError(f"{self.name}: bad proposed population shape {pop.shape}")
        keys = self._cache.missing(tuple(float(v) for v in row) for row in pop)
        self._pending_pop = pop
        self._pending_keys = keys
        return [self.space.from_unit(np.array(k)) for k in keys]

    def tell(self, fitnesses: Sequence[float]) -> None:
        if self._pending_pop is None:
            raise RuntimeError(f"{self.name}: tell() called without ask()")
        fs = [float(f) for f in fitnesses]
        if len(fs) != len(self._pending_keys):
            raise ValueError(
                f"{self.name}: tell() needs {len(self._pending_keys)} fitnesses (got {len(fs)})"
            )
        for i, f in enumerate(fs):
            if not math.isfinite(f):
                raise ValueError(f"{self.name}: fitnesses[{i}] must be finite (got {f})")
        for k, f in zip(self._pending_keys, fs):
            self._cache.put(k, f)
        self.evaluations += len(fs)
        pop = self._pending_pop
        keys = [tuple(float(v) for v in row) for row in pop]
        fit = np.array([self._cache.get(k) for k in keys], dtype=np.float64)
        self._pending_pop = None
        self._pending_keys = []
        i_best = int(np.argmax(fit))
        if fit[i_best] > self._best_fitness:
            self._best_fitness = float(fit[i_best])
            self._best_key = keys[i_best]
        self._update(pop, fit)
        self.history.append(
            GenerationRecord(
                generation=len(self.history),
                best_fitness=self._best_fitness,
                mean_fitness=float(np.mean(fit)),
                population_best=float(fit[i_best]),
                evaluations=self.evaluations,
            )
        )

    def _extra_stop(self) -> str:
        """Subclass stop reason ("" to go on)."""
        return ""

    def should_stop(self) -> bool:
        if self.stop_reason:
            return True
        reason = ""
        if self.target_fitness is not None and self._best_fitness >= self.target_fitness:
            reason = "target fitness reached"
        elif self.max_generations is not None and self.generation > self.max_generations:
            reason = "generation limit"
        elif self.max_evaluations is not None and (
            self.evaluations + (self.batch_size if self.whole_generations else 0) > self.max_evaluations
            or self.evaluations >= self.max_evaluations
        ):
            reason = "evaluation budget"
        else:
            reason = self._extra_stop()
        self.stop_reason = reason
        return bool(reason)

    @property
    def result(self) -> OptimResult:
        best = None if self._best_key is None else self.space.from_unit(np.array(self._best_key))
        return OptimResult(
            best_gains=best,
            best_fitness=self._best_fitness,
            generations=self.generation,
            evaluations=self.evaluations,
        )
