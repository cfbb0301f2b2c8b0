"""Plug-ins: an optimiser or an objective named ``module:name`` (imported with
:mod:`importlib`), and the objective contract.

An **objective** is a callable taking the step metrics of one trial -- the dict
:func:`feedrig.metrics.step_metrics` returns, every key of it (``iae``, ``itae``,
``iso``, ``overshoot_pct``, ``settling_time_s``, ``rise_time_s``, ``fitness`` (the
paper's Eq. 5), ...) -- and returning the trial's fitness: a finite number >= 0,
bigger is better, 0 the score of an infeasible trial. It is called for a feasible
trial only (a faulted, refused or diverged one scores 0 without it) and on a copy of
the metrics. The optimiser contract is :func:`feedrig.optim.check_optimiser`'s.
docs/research.md ("Your own optimiser", "Your own objective") has examples.
"""

from __future__ import annotations

import importlib
import math
import numbers
from typing import Any, Callable, Mapping

__all__ = ["Objective", "is_plugin_name", "load_plugin", "resolve_objective", "objective_label",
           "objective_fitness", "check_picklable"]

#: an objective: the step metrics of one trial -> its fitness (>= 0, bigger is better)
Objective = Callable[[Mapping[str, Any]], float]


def is_plugin_name(text: object) -> bool:
    """Whether ``text`` is a ``module:name`` reference (the built-in names have no colon)."""
    return isinstance(text, str) and ":" in text


def load_plugin(spec: str) -> Any:
    """The object ``spec`` = ``module:name`` names (``name`` may be dotted:
    ``pkg.mod:Class.factory``), imported with importlib; ValueError saying what failed
    (the form, the import with its error, the missing name)."""
    mod_name, sep, attr = spec.partition(":")
    mod_name, attr = mod_name.strip(), attr.strip()
    if not sep or not mod_name or not attr or ":" in attr:
        raise ValueError(f"expected MODULE:NAME, e.g. mypkg.search:RandomSearch (got {spec!r})")
    try:
        obj: Any = importlib.import_module(mod_name)
    except Exception as e:  # not found, or the module raised while it was imported
        raise ValueError(f"cannot import module {mod_name!r} of {spec!r}: {type(e).__name__}: {e} "
                         "(is it on PYTHONPATH?)") from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"module {mod_name!r} has no {attr!r} (of {spec!r})")
        obj = getattr(obj, part)
    return obj


def objective_label(objective: Any) -> str:
    """How a run names its objective: the ``module:name`` it was given as, else the
    callable's module and qualified name."""
    if isinstance(objective, str):
        return objective
    label = getattr(objective, "feedrig_label", None)
    if isinstance(label, str):
        return label
    mod = getattr(objective, "__module__", None) or type(objective).__module__
    qn = getattr(objective, "__qualname__", None) or type(objective).__qualname__
    return f"{mod}:{qn}"


def resolve_objective(objective: Any) -> Objective | None:
    """``None`` (the paper's fitness), a callable, or ``module:name`` naming one -> the
    callable (None for None); ValueError when it cannot be loaded or is not callable."""
    if objective is None:
        return None
    if isinstance(objective, str):
        obj = load_plugin(objective)
        if not callable(obj):
            raise ValueError(f"{objective!r} is a {type(obj).__name__}, not a callable objective "
                             "(metrics dict -> fitness)")
        return obj  # type: ignore[no-any-return]
    if not callable(objective):
        raise ValueError(f"objective must be a callable (metrics dict -> fitness) or MODULE:NAME "
                         f"(got {type(objective).__name__})")
    return objective  # type: ignore[no-any-return]


def objective_fitness(objective: Objective, metrics: Mapping[str, Any]) -> float:
    """``objective(metrics)`` (on a copy) as a float, checked: a real number, finite, >= 0;
    ValueError naming the objective and the value otherwise."""
    v = objective(dict(metrics))
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise ValueError(f"objective {objective_label(objective)} returned a {type(v).__name__} ({v!r}); "
                         "it must return the fitness, a finite number >= 0")
    f = float(v)
    if not (math.isfinite(f) and f >= 0.0):
        raise ValueError(f"objective {objective_label(objective)} returned {f!r}; the fitness must be finite "
                         "and >= 0 (bigger is better, 0 infeasible)")
    return f


def check_picklable(obj: Any, what: str) -> None:
    """ValueError when ``obj`` cannot go to another process (a worker process or a Dask
    worker needs it pickled: a function or class defined at a module's top level can be,
    a lambda or a function defined inside another cannot)."""
    import pickle

    try:
        pickle.dumps(obj)
    except Exception as e:
        raise ValueError(f"{what} {objective_label(obj)} cannot be sent to worker processes ({type(e).__name__}: "
                         f"{e}); define it at the top level of a module, or use workers=1 on the linked rig") from None
