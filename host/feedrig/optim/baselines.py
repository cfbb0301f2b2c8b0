"""Baseline optimisers on the same fitness, space and budget as the AGA.

* ``CMAES`` -- CMA-ES from the ``cma`` package, ask/tell, in normalised
  coordinates with ``bounds=[0, 1]``.  Its normal draws go through a Generator
  derived from ours (cma's ``randn`` option), so cma never touches numpy's
  global random state.
* ``DifferentialEvolution`` -- ``scipy.optimize.differential_evolution`` in its
  own loop (vectorised, deferred updating: one batch per generation), with
  ``rng`` derived from ours and ``polish=False``.

Both minimise ``-F`` (not ``1/F``: a faulted run has F = 0, and -F keeps the
ordering of F and stays finite).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
from numpy.typing import NDArray

from .base import GenerationRecord, OptimResult, PopulationOptimiser
from .space import GainSpace, Gains

__all__ = ["matched_budget", "CMAES", "DifferentialEvolution"]


def matched_budget(population: int = 50, generations: int = 100) -> int:
    """Evaluations of a generational run: the initial population plus
    ``generations`` generations of ``population`` each (the AGA's worst case)."""
    if population < 1 or generations < 0:
        raise ValueError(
            f"population must be >= 1 and generations >= 0 (got {population}, {generations})"
        )
    return population * (generations + 1)


def _child_rng(rng: np.random.Generator) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator (got {type(rng).__name__})")
    return np.random.default_rng(int(rng.integers(0, 2**63 - 1)))


class CMAES(PopulationOptimiser):
    """CMA-ES (``cma.CMAEvolutionStrategy``) as an ask/tell optimiser.

    ``x0`` defaults to a uniform random point of [0, 1]^5 drawn from ``rng``;
    ``sigma0 = 0.3`` (a third of the normalised range).  With ``popsize=None``
    cma's default ``4 + floor(3 ln 5) = 8`` is used.  Stops like the AGA
    (generation limit, target, evaluation budget) and, in addition, on cma's
    own termination criteria (reported as ``"cma: <criterion>"``).
    """

    def __init__(
        self,
        space: GainSpace,
        rng: np.random.Generator,
        *,
        popsize: int | None = None,
        sigma0: float = 0.3,
        x0: NDArray[np.float64] | None = None,
        max_generations: int | None = None,
        max_evaluations: int | None = None,
        target_fitness: float | None = None,
        whole_generations: bool = False,
    ) -> None:
        import cma  # local: only the baselines need it

        if popsize is not None and (not isinstance(popsize, int) or popsize < 2):
            raise ValueError(f"popsize must be an integer >= 2 or None (got {popsize!r})")
        if not (math.isfinite(sigma0) and 0.0 < sigma0 <= 1.0):
            raise ValueError(f"sigma0 must be in (0, 1] (got {sigma0})")
        if max_generations is None and max_evaluations is None:
            raise ValueError("CMAES needs max_generations or max_evaluations")
        self._rng = _child_rng(rng)
        lam = popsize if popsize is not None else 4 + int(3 * math.log(space.dim))
        super().__init__(
            space,
            batch_size=lam,
            max_generations=max_generations,
            target_fitness=target_fitness,
            max_evaluations=max_evaluations,
            whole_generations=whole_generations,
        )
        self.name = "cmaes"
        start = self._rng.random(space.dim) if x0 is None else np.asarray(x0, dtype=np.float64)
        if start.shape != (space.dim,) or not np.all((start >= 0.0) & (start <= 1.0)):
            raise ValueError(f"x0 must have shape ({space.dim},) and lie in [0, 1] (got {start})")
        gen = self._rng

        def randn(*shape: int) -> NDArray[np.float64]:
            return gen.standard_normal(shape)

        opts = {
            "bounds": [0.0, 1.0],
            "popsize": lam,
            "randn": randn,
            "seed": float("nan"),
            "verbose": -9,
            "verb_disp": 0,
            "verb_log": 0,
            "maxiter": float("inf"),
            "maxfevals": float("inf"),
        }
        self.es = cma.CMAEvolutionStrategy(list(start), sigma0, opts)
        self._solutions: list[NDArray[np.float64]] = []

    def _propose(self) -> NDArray[np.float64]:
        self._solutions = [np.asarray(x, dtype=np.float64) for x in self.es.ask()]
        return np.vstack(self._solutions)

    def _update(self, population: NDArray[np.float64], fitness: NDArray[np.float64]) -> None:
        self.es.tell(self._solutions, [-float(f) for f in fitness])

    #: cma's criteria that fire on a flat fitness landscape
    FLAT_STOPS = frozenset({"tolfun", "tolfunhist", "tolflatfitness"})

    def _extra_stop(self) -> str:
        stop = set(self.es.stop())
        if self._best_fitness <= 0.0:
            # nothing feasible yet (every trial faulted: F = 0 everywhere):
            # a flat landscape is no convergence; cma widens sigma on flat
            # fitness, so go on until the generation or evaluation limit
            stop -= self.FLAT_STOPS
        return "cma: " + ", ".join(sorted(stop)) if stop else ""


class DifferentialEvolution:
    """``scipy.optimize.differential_evolution`` maximising F (minimising -F).

    Population ``popsize * 5`` (default 10 * 5 = 50, as the AGA); ``generations``
    iterations after the initial population; with ``max_evaluations`` the
    iterations are capped at ``ceil(max_evaluations / (popsize*5)) - 1``: the
    driver (:func:`~feedrig.optim.run_optimiser`) scores of the last one only what
    fits, so the budget is used exactly (``whole_generations``: at
    ``max_evaluations // (popsize*5) - 1``, whole generations only).  ``tol = atol = 0`` by default so DE does not
    stop early on its own convergence test (it still does when its population
    energies are all equal).  History: generation 0 is the initial population,
    then one record per iteration from scipy's callback (mean over the
    population after selection).
    """

    def __init__(
        self,
        space: GainSpace,
        rng: np.random.Generator,
        *,
        popsize: int = 10,
        generations: int = 100,
        max_evaluations: int | None = None,
        target_fitness: float | None = None,
        strategy: str = "best1bin",
        mutation: float | tuple[float, float] = (0.5, 1.0),
        recombination: float = 0.7,
        tol: float = 0.0,
        whole_generations: bool = False,
    ) -> None:
        if not isinstance(space, GainSpace):
            raise ValueError(f"space must be a GainSpace (got {type(space).__name__})")
        if not isinstance(popsize, int) or popsize < 1:
            raise ValueError(f"popsize must be an integer >= 1 (got {popsize!r})")
        if not isinstance(generations, int) or generations < 0:
            raise ValueError(f"generations must be an integer >= 0 (got {generations!r})")
        self.space = space
        self.name = "de"
        self._rng = _child_rng(rng)
        self.members = max(5, popsize * space.dim)
        self.popsize = popsize
        maxiter = generations
        if max_evaluations is not None:
            if max_evaluations < self.members:
                raise ValueError(
                    f"max_evaluations must be >= the population size {self.members} "
                    f"(got {max_evaluations})"
                )
            per = self.members
            cap = (max_evaluations // per if whole_generations else -(-max_evaluations // per)) - 1
            maxiter = min(maxiter, cap)
        self.max_generations: int | None = maxiter
        self.max_evaluations = max_evaluations
        self.target_fitness = target_fitness
        self.strategy = strategy
        self.mutation = mutation
        self.recombination = recombination
        self.tol = tol
        self.history: list[GenerationRecord] = []
        self.stop_reason = ""
        self.evaluations = 0
        self._best_fitness = -math.inf
        self._best_gains: Gains | None = None

    def run_loop(
        self,
        batch_fitness: Callable[[list[Gains]], list[float]],
        on_generation: Callable[[GenerationRecord], None] | None = None,
    ) -> None:
        from scipy.optimize import differential_evolution

        def record(rec: GenerationRecord) -> None:
            self.history.append(rec)
            if on_generation is not None:
                on_generation(rec)

        def func(x: NDArray[np.float64]) -> NDArray[np.float64]:
            cols = np.atleast_2d(np.asarray(x, dtype=np.float64).T)  # (S, dim)
            gains = [self.space.from_unit(row) for row in cols]
            fs = np.array([float(f) for f in batch_fitness(gains)], dtype=np.float64)
            if fs.shape != (len(gains),) or not np.all(np.isfinite(fs)):
                raise ValueError("batch_fitness must return one finite fitness per gain set")
            self.evaluations += len(gains)
            i = int(np.argmax(fs))
            if fs[i] > self._best_fitness:
                self._best_fitness = float(fs[i])
                self._best_gains = gains[i]
            if not self.history:  # the initial population
                record(
                    GenerationRecord(0, self._best_fitness, float(np.mean(fs)), float(fs[i]),
                                     self.evaluations)
                )
            return -fs

        def callback(intermediate_result: object) -> bool:
            pe = np.asarray(getattr(intermediate_result, "population_energies"), dtype=np.float64)
            record(
                GenerationRecord(
                    generation=len(self.history),
                    best_fitness=self._best_fitness,
                    mean_fitness=float(-np.mean(pe)),
                    population_best=float(-np.min(pe)),
                    evaluations=self.evaluations,
                )
            )
            if self.target_fitness is not None and self._best_fitness >= self.target_fitness:
                self.stop_reason = "target fitness reached"
                return True
            return False

        if self.max_generations == 0:
            # scipy needs maxiter >= 1 to do anything useful; evaluate the
            # initial population only.
            init = self._rng.random((self.members, self.space.dim))
            func(init.T)
            self.stop_reason = "generation limit"
            return
        res = differential_evolution(
            func,
            bounds=[(0.0, 1.0)] * self.space.dim,
            strategy=self.strategy,
            maxiter=self.max_generations,
            popsize=self.popsize,
            tol=self.tol,
            atol=0.0,
            mutation=self.mutation,
            recombination=self.recombination,
            rng=self._rng,
            callback=callback,
            polish=False,
            init="latinhypercube",
            updating="deferred",
            vectorized=True,
        )
        if not self.stop_reason:
            nit = int(getattr(res, "nit", 0))
            self.stop_reason = (
                "generation limit" if nit >= (self.max_generations or 0) else f"de: {res.message}"
            )

    @property
    def result(self) -> OptimResult:
        return OptimResult(
            best_gains=self._best_gains,
            best_fitness=self._best_fitness,
            generations=len(self.history),
            evaluations=self.evaluations,
        )
