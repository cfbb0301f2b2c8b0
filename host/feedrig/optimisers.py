"""The optimisers of a tuning run: the built-in ones by name, a plug-in (an optimiser
object, a class or factory, or ``module:name`` naming one), the evaluation budget, one
tuning run (:func:`tune`) and several algorithms over seeds (:func:`compare_algorithms`).

A **factory** is called as ``factory(space, rng, *, population, generations,
target_fitness, max_evaluations)`` (``population`` None unless given) and returns an
optimiser; a class whose ``__init__`` takes those is one. Whatever it returns is checked
against the optimiser contract (:func:`feedrig.optim.check_optimiser`; docs/tuning.md,
"The optimiser contract") before anything runs. The budget is held by the driver
(:func:`feedrig.optim.run_optimiser`) for every algorithm, exactly.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np

from feedrig.optim import (
    AGA,
    CMAES,
    AGAConfig,
    DifferentialEvolution,
    EvalResult,
    GainSpace,
    Gains,
    LoopOptimiser,
    Optimiser,
    OptimiserContractError,
    Progress,
    TuneResult,
    check_optimiser,
    matched_budget,
    run_optimiser,
)
from feedrig.plugins import is_plugin_name, load_plugin

__all__ = ["ALGORITHMS", "DEFAULT_POPULATION", "Algorithm", "algorithm_label", "resolve_algorithm",
           "make_optimiser", "default_budget", "budget_limits", "tune", "compare_algorithms"]

#: algorithm names of ``feedrig tune --algorithm``
ALGORITHMS: tuple[str, ...] = ("aga", "aga-prose", "ga", "cmaes", "de")

#: default population of each algorithm when --population is not given
DEFAULT_POPULATION: dict[str, int] = {"aga": 50, "aga-prose": 50, "ga": 50, "cmaes": 8, "de": 50}

#: what names an algorithm: a built-in name, ``module:name``, an optimiser object, or a factory
Algorithm = Any


def _is_optimiser_object(obj: Any) -> bool:
    """An optimiser (not a class, not a plain factory): it has ask/tell or run_loop."""
    return not isinstance(obj, type) and (callable(getattr(obj, "run_loop", None))
                                          or callable(getattr(obj, "ask", None)))


def algorithm_label(algorithm: Algorithm) -> str:
    """How results name an algorithm: its built-in name or ``module:name`` as given, else
    the optimiser's ``name``, else the factory's module and qualified name."""
    if isinstance(algorithm, str):
        return algorithm
    name = getattr(algorithm, "name", None)
    if _is_optimiser_object(algorithm) and isinstance(name, str) and name:
        return name
    mod = getattr(algorithm, "__module__", None) or type(algorithm).__module__
    return f"{mod}:{getattr(algorithm, '__qualname__', type(algorithm).__qualname__)}"


def resolve_algorithm(algorithm: Algorithm) -> Any:
    """A built-in name (returned as is), else the plug-in: ``module:name`` imported, an
    optimiser object or a factory (a callable) returned as is; ValueError for an unknown name
    or a ``module:name`` that does not load (the message says what failed)."""
    if isinstance(algorithm, str):
        if algorithm in ALGORITHMS:
            return algorithm
        if not is_plugin_name(algorithm):
            raise ValueError(f"algorithm must be one of {', '.join(ALGORITHMS)} or MODULE:NAME of your own "
                             f"optimiser (got {algorithm!r})")
        obj = load_plugin(algorithm)
        if not (callable(obj) or _is_optimiser_object(obj)):
            raise ValueError(f"{algorithm!r} is a {type(obj).__name__}: not an optimiser, its class or a factory")
        return obj
    if callable(algorithm) or _is_optimiser_object(algorithm):
        return algorithm
    raise ValueError(f"algorithm must be a name, MODULE:NAME, an optimiser or a factory of one "
                     f"(got {type(algorithm).__name__})")


def make_optimiser(
    algorithm: Algorithm,
    space: GainSpace,
    rng: np.random.Generator,
    *,
    population: int | None = None,
    generations: int = 100,
    target_fitness: float | None = None,
    max_evaluations: int | None = None,
    whole_generations: bool = False,
) -> Optimiser | LoopOptimiser:
    """An optimiser by name, or a plug-in's (:func:`resolve_algorithm`): an optimiser object
    is checked and returned; a factory is called with the space, ``rng`` and the keyword
    settings and its optimiser checked (:class:`~feedrig.optim.OptimiserContractError` naming
    what it lacks). ``population``: the AGA/GA population, CMA-ES's lambda, DE's members
    (rounded to a multiple of 5, DE's ``popsize * 5``); ``None``: 50 (CMA-ES: its default 8).
    ``whole_generations``: the built-in ones end at the last whole generation that fits the
    budget instead of using it exactly (``feedrig reproduce``'s rule, the paper study's)."""
    algo = resolve_algorithm(algorithm)
    if not isinstance(algo, str):
        if _is_optimiser_object(algo):
            opt = algo
        else:
            try:
                opt = algo(space, rng, population=population, generations=int(generations),
                           target_fitness=target_fitness, max_evaluations=max_evaluations)
            except TypeError as e:
                raise OptimiserContractError(
                    f"factory {algorithm_label(algorithm)} must take (space, rng, *, population, generations, "
                    f"target_fitness, max_evaluations) (docs/tuning.md, 'The optimiser contract'): {e}") from None
        check_optimiser(opt)
        return opt  # type: ignore[no-any-return]
    n = DEFAULT_POPULATION[algo] if population is None else int(population)
    if n < 4:
        raise ValueError(f"population must be >= 4 (got {n})")
    if algo in ("aga", "aga-prose", "ga"):
        return AGA(space, rng, AGAConfig(variant=algo, population=n, generations=int(generations),
                                         target_fitness=target_fitness, max_evaluations=max_evaluations,
                                         whole_generations=whole_generations))
    if algo == "cmaes":
        return CMAES(space, rng, popsize=n, max_generations=int(generations), max_evaluations=max_evaluations,
                     target_fitness=target_fitness, whole_generations=whole_generations)
    return DifferentialEvolution(space, rng, popsize=max(1, int(round(n / space.dim))),
                                 generations=int(generations), max_evaluations=max_evaluations,
                                 target_fitness=target_fitness, whole_generations=whole_generations)


def default_budget(population: int | None = None, generations: int = 100) -> int:
    """The evaluation budget every algorithm gets by default in ``feedrig
    tune``, ``feedrig compare`` and ``feedrig reproduce``:
    ``matched_budget(population, generations)`` = population x (generations + 1),
    the worst case of a generational run; ``population=None`` is the AGA's
    default population (50), so the defaults give 5050 whatever the algorithm
    (CMA-ES's own lambda of 8 does not shrink its budget)."""
    n = DEFAULT_POPULATION["aga"] if population is None else int(population)
    return matched_budget(n, int(generations))


def budget_limits(budget: int) -> dict[str, int]:
    """The keyword arguments of :func:`tune` / :func:`make_optimiser` for a run
    at ``budget`` evaluations: ``max_evaluations=budget`` and a generation
    limit that does not bind before the budget does (every generation
    evaluates at most its population, so ``budget`` generations are never
    reached first unless a generation finds nothing new to evaluate)."""
    b = int(budget)
    return {"generations": max(b, 1), "max_evaluations": b}


def tune(
    evaluate_batch: Callable[[list[Gains]], Sequence[EvalResult]],
    algorithm: Algorithm = "aga",
    *,
    seed: int = 0,
    space: GainSpace | None = None,
    population: int | None = None,
    generations: int = 100,
    target_fitness: float | None = None,
    max_evaluations: int | None = None,
    progress: Callable[[Progress], None] | None = None,
    whole_generations: bool = False,
) -> TuneResult:
    """One tuning run; every random draw from ``numpy.random.default_rng(seed)`` (a plug-in
    factory gets that Generator; an optimiser object given ready-made has its own).
    ``algorithm``: a built-in name, ``module:name``, an optimiser object or a factory
    (:func:`make_optimiser`). ``max_evaluations`` is held exactly by the driver."""
    rng = np.random.default_rng(seed)
    opt = make_optimiser(algorithm, space or GainSpace(), rng, population=population, generations=generations,
                         target_fitness=target_fitness, max_evaluations=max_evaluations,
                         whole_generations=whole_generations)
    return run_optimiser(opt, evaluate_batch, progress=progress, max_evaluations=max_evaluations)


def compare_algorithms(
    evaluate_batch: Callable[[list[Gains]], Sequence[EvalResult]],
    algorithms: Sequence[Algorithm],
    seeds: Sequence[int],
    budget: int,
    *,
    space: GainSpace | None = None,
    population: int | None = None,
    on_run: Callable[[str, int, TuneResult], None] | None = None,
) -> dict[str, list[TuneResult]]:
    """Every algorithm (built-in names, ``module:name``, classes or factories; an optimiser
    object runs only once, so not here) over ``seeds`` at ``budget`` evaluations each, as
    ``feedrig compare`` runs them: {label (:func:`algorithm_label`): [TuneResult per seed]};
    ``on_run(label, seed, result)`` after each run."""
    labels = [algorithm_label(a) for a in algorithms]
    if len(set(labels)) != len(labels):
        raise ValueError(f"an algorithm is given twice ({', '.join(labels)})")
    for a in algorithms:
        if _is_optimiser_object(a):
            raise ValueError(f"{algorithm_label(a)}: an optimiser object runs once; give its class or a factory "
                             "to run it on several seeds")
    out: dict[str, list[TuneResult]] = {lab: [] for lab in labels}
    for a, lab in zip(algorithms, labels):
        for s in seeds:
            res = tune(evaluate_batch, a, seed=int(s), space=space, population=population, **budget_limits(budget))
            out[lab].append(res)
            if on_run is not None:
                on_run(lab, int(s), res)
    return out
