"""Evaluations on a Dask cluster (``feedrig tune --dask ADDRESS``, ``feedrig compare --dask
ADDRESS``): a batch's gain sets are split into chunks, each chunk scored on a Dask worker by
the same code a local run uses (:class:`feedrig.rigset.RigSet` rigs, the native batch path
on the linked rig), and the results put back in batch order.

Every result is a pure function of the gain set, the rig, the payloads, the step and the seed
(each test starts from rest with the plant re-seeded), so which worker scored it does not
matter: a run over a cluster gives the local run's result bit for bit for the same seed
(tests/host/test_dask.py, with a ``LocalCluster`` and with ``dask scheduler`` plus two
``dask worker`` processes). The optimiser itself runs in the calling process.

Each worker opens the rigs of a run once and keeps them for the run's later chunks (an
attribute of the Dask worker, keyed by the run's spec); a worker needs the feedrig package
with its native module importable (docs/tuning.md, "On a Dask cluster").
"""

from __future__ import annotations

import threading
from typing import Any, Callable, Sequence

from feedrig.optim import EvalResult, Gains

__all__ = ["DaskEvaluator", "connect"]

_ATTR = "_feedrig_rigsets"


def connect(address: str) -> Any:
    """A ``distributed.Client`` for ``address`` (``tcp://HOST:PORT``, or a scheduler file
    path ending in ``.json``); ValueError with the address when it cannot connect."""
    try:
        from distributed import Client
    except ImportError as e:  # pragma: no cover - the lock installs it
        raise ValueError("--dask: dask.distributed is not installed (pip install 'feedrig[dask]')") from e
    if address.endswith(".json"):
        from pathlib import Path

        if not Path(address).is_file():
            raise ValueError(f"--dask: no scheduler file {address!r} (dask scheduler --scheduler-file writes it)")
    try:
        if address.endswith(".json"):
            return Client(scheduler_file=address, timeout="10s")
        return Client(address, timeout="10s")
    except (OSError, TimeoutError, ValueError) as e:
        raise ValueError(f"--dask: cannot reach a Dask scheduler at {address!r} ({type(e).__name__}: {e})") from None


def _worker_rigset(spec: Any, threads: int, make_rigset: Callable[[Any], Any]) -> Any:
    """This Dask worker's rigs for ``spec`` (opened on first use by ``make_rigset``, kept for the run)."""
    from distributed import get_worker

    w = get_worker()
    cache = getattr(w, _ATTR, None)
    if cache is None:
        cache = {}
        setattr(w, _ATTR, cache)
        setattr(w, _ATTR + "_lock", threading.Lock())
    with getattr(w, _ATTR + "_lock"):
        entry = cache.get(spec)
        if entry is None:
            rs = make_rigset(spec)
            nb = None
            from feedrig.batch import NativeBatch, supported

            if supported(spec):
                nb = NativeBatch(spec, threads, rs.payloads_kg)
            entry = cache[spec] = (rs, nb, threading.Lock())
    return entry


def _score_chunk(spec: Any, threads: int, gains: list[Gains],
                 make_rigset: Callable[[Any], Any]) -> tuple[list[EvalResult], int]:
    """A chunk's results on this worker, and the rig runs it took."""
    rs, nb, lock = _worker_rigset(spec, threads, make_rigset)
    with lock:  # one chunk at a time on a worker's rigs
        before = rs.runs + (nb.runs if nb is not None else 0)
        if nb is not None:
            res = nb.evaluate(gains, rs.evaluate)
        else:
            res = [rs.evaluate(g) for g in gains]
        return res, rs.runs + (nb.runs if nb is not None else 0) - before


def _close_spec(spec: Any, dask_worker: Any = None) -> bool:
    cache = getattr(dask_worker, _ATTR, None) or {}
    entry = cache.pop(spec, None)
    if entry is not None:
        entry[0].close()
    return True


class DaskEvaluator:
    """Score batches of gain sets for one run (``spec``, a ``feedrig.rigset.RigSpec``) on the
    cluster behind ``client``: chunks of ``chunk`` gain sets (default: the batch split evenly
    over the workers' threads), ``threads`` native threads per chunk on the linked rig.
    ``make_rigset`` opens a worker's rigs for the spec (``feedrig.tuning.make_rigset``: a module
    function, so it travels to the workers by name, and this module does not import the tuner)."""

    def __init__(self, client: Any, spec: Any, make_rigset: Callable[[Any], Any], *, threads: int = 1,
                 chunk: int | None = None) -> None:
        self.client = client
        self.make_rigset = make_rigset
        self.spec = spec
        self.threads = max(1, int(threads))
        self.chunk = chunk
        self.runs = 0
        self.chunks = 0

    def workers(self) -> int:
        info = self.client.scheduler_info()
        return max(1, sum(int(w.get("nthreads", 1)) for w in info.get("workers", {}).values()))

    def evaluate(self, gains: Sequence[Gains]) -> list[EvalResult]:
        todo = list(gains)
        if not todo:
            return []
        k = self.chunk or max(1, -(-len(todo) // self.workers()))
        parts = [todo[i:i + k] for i in range(0, len(todo), k)]
        futs = [self.client.submit(_score_chunk, self.spec, self.threads, p, self.make_rigset, pure=False) for p in parts]
        out: list[EvalResult] = []
        for res, runs in self.client.gather(futs):
            out.extend(res)
            self.runs += int(runs)
        self.chunks += len(parts)
        return out

    def close(self) -> None:
        """Close the run's rigs on every worker."""
        try:
            self.client.run(_close_spec, self.spec)
        except Exception:  # a worker gone: its rigs went with it
            pass
