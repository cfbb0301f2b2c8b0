"""The one "never evaluate twice" cache of the tuner: an optimiser's fitness by gene tuple
(:class:`~feedrig.optim.base.PopulationOptimiser`), a run's results by gain set
(:func:`~feedrig.optim.evaluator.run_optimiser`) and an evaluator's across runs
(:class:`~feedrig.tuning.RigEvaluator`) are each an :class:`EvalCache`, and each fills it
through :meth:`EvalCache.resolve` (or :meth:`EvalCache.missing` where asking and answering
are two calls, as in ask/tell)."""

from __future__ import annotations

from collections import OrderedDict
from typing import Callable, Generic, Hashable, Iterable, Sequence, TypeVar

__all__ = ["EvalCache"]

K = TypeVar("K", bound=Hashable)
V = TypeVar("V")


class EvalCache(Generic[K, V]):
    """A least-recently-used map ``key -> result`` keyed by the exact key (gain values or gene
    tuples); ``max_size`` None: unbounded."""

    def __init__(self, max_size: int | None = 100_000) -> None:
        if max_size is not None and (not isinstance(max_size, int) or max_size < 1):
            raise ValueError(f"max_size must be an integer >= 1 (got {max_size!r})")
        self.max_size = max_size
        self._d: OrderedDict[K, V] = OrderedDict()

    def __len__(self) -> int:
        return len(self._d)

    def __contains__(self, key: object) -> bool:
        return key in self._d

    def get(self, key: K) -> V | None:
        r = self._d.get(key)
        if r is not None:
            self._d.move_to_end(key)
        return r

    def put(self, key: K, result: V) -> None:
        self._d[key] = result
        self._d.move_to_end(key)
        while self.max_size is not None and len(self._d) > self.max_size:
            self._d.popitem(last=False)

    def missing(self, keys: Iterable[K]) -> list[K]:
        """The keys without a result, each once, in the order first seen."""
        seen: set[K] = set()
        todo: list[K] = []
        for k in keys:
            if k not in self._d and k not in seen:
                seen.add(k)
                todo.append(k)
        return todo

    def resolve(self, keys: Sequence[K], compute: Callable[[list[K]], Sequence[V]]) -> tuple[list[V], list[K]]:
        """One result per key, in order: ``compute`` is called once, with :meth:`missing`
        (not at all when nothing is missing), and must return one result per key it gets;
        those are cached. Returns (the results, the keys computed)."""
        todo = self.missing(keys)
        fresh: dict[K, V] = {}
        if todo:
            results = list(compute(list(todo)))
            if len(results) != len(todo):
                raise ValueError(f"{len(results)} results for {len(todo)} keys")
            fresh = dict(zip(todo, results))
            for k, r in zip(todo, results):
                self.put(k, r)
        out: list[V] = []
        for k in keys:
            hit = fresh[k] if k in fresh else self.get(k)
            assert hit is not None
            out.append(hit)
        return out, todo
