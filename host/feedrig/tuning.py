"""The tuner on rigs: score gain sets by step tests on one or more rigs, inside a
safety envelope, serially or on several worker processes, and drive the
optimisers of :mod:`feedrig.optim` with it.

* :class:`SafetyEnvelope` -- the travel window, the over-current trip and the
  following-error trip every trial runs in (pushed with ``Rig.set_params``
  before the first trial, so the same tuning run is safe on a real drive).
* :class:`RigEvaluator` -- ``evaluate_batch`` for :func:`feedrig.optim.run_optimiser`:
  pushes each gain set to the rig(s), runs the step test, scores the encoder
  with the paper's fitness (Eq. 5, :func:`feedrig.metrics.step_metrics`, the same
  call as ``feedrig step``), combines the payloads (worst case or mean), caches
  by the exact gains (a gain set never runs twice) and splits a batch over
  worker processes deterministically (parallel == serial bit for bit).
* :func:`make_optimiser`, :func:`tune` and :func:`compare_algorithms` -- the algorithms by
  name or plug-in, one tuning run, several over seeds (:mod:`feedrig.optimisers`, here too).
* :func:`compare_stats` -- the statistics of ``feedrig compare``.

docs/tuning.md ("Tuning on a rig") describes the choices.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import asdict
from multiprocessing import get_context
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from feedrig.optim import EvalCache, EvalResult, GainSpace, Gains, GeneRange
from feedrig.optim.space import GENE_NAMES
from feedrig.optimisers import (
    ALGORITHMS,
    DEFAULT_POPULATION,
    budget_limits,
    compare_algorithms,
    default_budget,
    make_optimiser,
    tune,
)
from feedrig.plugins import check_picklable, objective_label, resolve_objective
from feedrig.rigset import (
    COMBINES,
    DEFAULT_MARGIN_M,
    FITNESS_CHANNELS,
    OVERCURRENT_OVER_LIMIT,
    LoadTrace,
    RigSet,
    RigSpec,
    SafetyEnvelope,
    resolve_envelope,
)
from feedrig.rig import DEFAULT_CHANNELS, StepTest, resolve_rig

__all__ = [
    "ALGORITHMS",
    "COMBINES",
    "FITNESS_CHANNELS",
    "DEFAULT_MARGIN_M",
    "OVERCURRENT_OVER_LIMIT",
    "SafetyEnvelope",
    "resolve_envelope",
    "LoadTrace",
    "RigEvaluator",
    "default_workers",
    "DEFAULT_POPULATION",
    "make_optimiser",
    "make_rigset",
    "tune",
    "compare_algorithms",
    "parse_range",
    "space_with_ranges",
    "compare_stats",
    "default_budget",
    "budget_limits",
    "check_link_pairs",
]


def _batch_supported(spec: RigSpec) -> bool:
    from feedrig.batch import supported

    return supported(spec)


def make_rigset(spec: RigSpec) -> Any:
    """The rigs of one process for the spec's objective."""
    if spec.commissioning is None:
        return RigSet(spec)
    from feedrig.commissioning import CommissioningRigSet

    return CommissioningRigSet(spec)


# ---- worker processes ------------------------------------------------------------------
#
# A worker is a spawned process with one duplex pipe: it opens its rigs, says
# ("ready", payloads) (or ("error", exc)), then answers every ("eval", gains)
# with ("ok", results, rig_runs) until it receives None. No helper threads on
# either side: a send or receive happens in the thread that asks for it, so the
# calling process's evaluating thread never waits for a feeder thread to get
# the GIL (concurrent.futures' pool does, up to the 5 ms switch interval).


def _exit_on_term(signum: int, frame: Any) -> None:
    raise SystemExit(128 + signum)


def _worker_main(conn: Any, spec: RigSpec, cpu: int | None = None) -> None:
    import signal

    # a Ctrl-C reaches the whole process group: the calling process decides (it saves the run
    # and ends this worker); SIGTERM (how it ends a worker) unwinds, so the rigs close
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _exit_on_term)
    if cpu is not None and hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, {cpu})
        except OSError:
            pass
    try:
        rs = make_rigset(spec)
    except BaseException as e:  # report, then end
        conn.send(("error", _picklable(e)))
        conn.close()
        return
    conn.send(("ready", list(rs.payloads_kg)))
    try:
        while True:
            msg = conn.recv()
            if msg is None:
                break
            _, gains = msg
            try:
                before, t0 = rs.runs, time.perf_counter()
                res = [rs.evaluate(g) for g in gains]
                conn.send(("ok", res, rs.runs - before, time.perf_counter() - t0))
            except SystemExit:  # SIGTERM: ended by the calling process
                raise
            except BaseException as e:
                conn.send(("error", _picklable(e)))
    except (EOFError, KeyboardInterrupt, BrokenPipeError, SystemExit):
        pass
    finally:
        rs.close()
        conn.close()


def _picklable(e: BaseException) -> BaseException:
    import pickle

    try:
        pickle.loads(pickle.dumps(e))
        return e
    except Exception:
        return RuntimeError(f"{type(e).__name__}: {e}")


class _Worker:
    """The calling process's end of one worker process."""

    def __init__(self, ctx: Any, spec: RigSpec, index: int, cpu: int | None = None) -> None:
        self.conn, child = ctx.Pipe(duplex=True)
        self.proc = ctx.Process(target=_worker_main, args=(child, spec, cpu), name=f"feedrig-tune-worker-{index}",
                                daemon=True)
        self.proc.start()
        child.close()
        self.ready = False
        self.inflight: list[int] = []  # chunk indices sent, in order
        self.busy_s = 0.0  # time the worker spent evaluating [s]

    def _recv(self) -> Any:
        try:
            return self.conn.recv()
        except (EOFError, OSError):
            raise RuntimeError(f"tuning worker {self.proc.name} ended (exit status {self.proc.exitcode})") from None

    def poll_ready(self, block: bool) -> bool:
        if not self.ready and (block or self.conn.poll()):
            msg = self._recv()
            if msg[0] == "error":
                raise msg[1]
            self.ready = True
        return self.ready

    def send(self, chunk: int, gains: list[Gains]) -> None:
        self.conn.send(("eval", gains))
        self.inflight.append(chunk)

    def result(self, block: bool) -> tuple[int, list[EvalResult], int] | None:
        """(chunk, results, rig runs) of the oldest chunk in flight, or None if not there yet."""
        if not self.inflight or not (block or self.conn.poll()):
            return None
        msg = self._recv()
        chunk = self.inflight.pop(0)
        if msg[0] == "error":
            raise msg[1]
        self.busy_s += float(msg[3])
        return chunk, msg[1], int(msg[2])

    def close(self, wait_s: float = 10.0) -> None:
        """Ask the worker to end; after ``wait_s`` (0: at once, e.g. on an interrupt, when it
        may be in the middle of a chunk) SIGTERM, which closes its rigs."""
        try:
            self.conn.send(None)
        except (OSError, BrokenPipeError):
            pass
        self.proc.join(timeout=wait_s)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join(timeout=5.0)
        self.conn.close()


def _cpus() -> list[int]:
    try:
        return sorted(os.sched_getaffinity(0))
    except AttributeError:
        return list(range(os.cpu_count() or 1))


def default_workers() -> int:
    """One worker per core this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


# ---- the evaluator ----------------------------------------------------------------------


class RigEvaluator:
    """``evaluate_batch`` on rigs: Gains -> EvalResult by step tests.

    Parameters: the rig (name or path) and link; ``loads`` the payloads [kg]
    (``None``: the rig's own payload; several: a robust score, combined by
    ``combine`` = ``"worst"`` (min fitness) or ``"mean"``); the step
    (``amplitude_m``, ``duration_s``); ``seed`` for the rig's noise; the
    envelope (a :class:`SafetyEnvelope`, or the pieces the user gave --
    ``travel_m``, ``current_limit_a``, ``following_error_m`` -- completed by
    :func:`resolve_envelope`); ``workers`` evaluating processes (``None``: one
    per core, over CAN one; 1: only this process; N: this process and a pool
    of N - 1 worker processes, every one with its own rigs over its own link);
    ``link_options`` passed to ``open_rig``; ``objective`` a user objective
    (a callable: the step metrics dict of a trial, every key of ``step_metrics`` -> its
    fitness, >= 0, bigger is better; or ``module:name`` naming one; :mod:`feedrig.plugins`)
    scoring every payload's step in place of the paper's fitness (``None``). Over CAN, where every pair is
    drive node 1 / plant node 2 on one interface, more than one pair open at
    once (``workers > 1`` or several ``loads``) is a ValueError
    (:func:`check_link_pairs`) before anything is opened.

    Each result is a pure function of the gain set, the rig, the payloads, the
    step and the seed (every test starts from rest with the plant re-seeded),
    so which process runs it does not matter: a batch is handed out in
    contiguous chunks of 1/(``workers * chunks_per_worker``) of what is left
    (at least one gain set; guided scheduling), the workers taking them from
    the front (two in flight each), this process from the back, until they
    meet; the results are put back in batch order, bit-identical to a serial
    run (only the chunk boundaries depend on timing, never a result). Identical gain sets are never run twice (``cache``);
    ``rig_runs`` counts the step tests actually run, ``evaluations`` the gain
    sets scored.
    """

    def __init__(
        self,
        rig: str | os.PathLike[str] = "paper-flexible",
        link: str = "linked",
        *,
        loads: Sequence[float | None] | None = None,
        combine: str = "worst",
        amplitude_m: float = 0.1,
        duration_s: float = 0.1,
        seed: int = 0,
        workers: int | None = 1,
        envelope: SafetyEnvelope | None = None,
        travel_m: tuple[float, float] | None = None,
        current_limit_a: float | None = None,
        following_error_m: float | None = None,
        channels: Sequence[str] = FITNESS_CHANNELS,
        link_options: Mapping[str, Any] | None = None,
        chunks_per_worker: int = 2,
        mp_context: str = "spawn",
        cache: EvalCache[Gains, EvalResult] | None = None,
        pin_workers: bool = True,
        commissioning: Any = None,
        native_batch: bool = True,
        dask: Any = None,
        objective: Any = None,
    ) -> None:
        if combine not in COMBINES:
            raise ValueError(f"combine must be one of {', '.join(COMBINES)} (got {combine!r})")
        objective_name = objective_label(objective) if objective is not None else None
        user_objective = resolve_objective(objective)
        if user_objective is not None and commissioning is not None:
            raise ValueError("objective: a user objective scores the paper's step test; not with the "
                             "commissioning objective (give one of them)")
        if commissioning is not None:
            # the commissioning objective (feedrig.commissioning.CommissioningConfig): the envelope
            # is the largest move's, the channels the objective's
            amplitude_m = max((m.distance_m for m in commissioning.moves), key=abs)
            duration_s = max(m.duration_s for m in commissioning.moves)
            from feedrig.commissioning import CHANNELS as _CH

            channels = _CH
        StepTest(amplitude_m, duration_s)  # validates
        missing = [c for c in ("ref_m", "encoder_m") if c not in channels]
        if missing:
            raise ValueError(f"channels must include {missing} (the fitness needs them)")
        payloads = tuple(loads) if loads else (None,)
        for p in payloads:
            if p is not None and not (math.isfinite(p) and 0.0 <= p <= 1000.0):
                raise ValueError(f"payloads must be in [0, 1000] kg (got {p!r})")
        if len(set(payloads)) != len(payloads):
            raise ValueError(f"payloads must not repeat (got {list(payloads)})")
        # over CAN the default is one process (one firmware/plant pair per interface)
        self.workers = (1 if link == "can" else default_workers()) if workers is None else int(workers)
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1 (got {workers})")
        check_link_pairs(link, self.workers, len(payloads))
        path = resolve_rig(rig)
        from feedrig import _native  # type: ignore[attr-defined]

        info = _native.rig_info(str(path), None)
        self.rig_name = str(info["name"])
        self.rig_path = path
        self.link = link
        self.envelope = envelope if envelope is not None else resolve_envelope(
            info["drive"], amplitude_m, travel_m=travel_m, current_limit_a=current_limit_a,
            following_error_m=following_error_m)
        self.payloads_kg = [float(_native.rig_info(str(path), p)["payload_kg"]) for p in payloads]
        self.spec = RigSpec(str(path), link, payloads, int(seed), float(amplitude_m), float(duration_s),
                             combine, self.envelope, tuple(channels),
                             tuple(sorted((link_options or {}).items())), commissioning, user_objective)
        self.commissioning = commissioning
        self.objective = user_objective
        self.objective_name = objective_name
        self.combine = combine
        self.amplitude_m = float(amplitude_m)
        self.duration_s = float(duration_s)
        self.seed = int(seed)
        self.chunks_per_worker = max(1, int(chunks_per_worker))
        self.mp_context = mp_context
        self.pin_workers = bool(pin_workers)
        self.cache = EvalCache() if cache is None else cache
        self.rig_runs = 0
        self.evaluations = 0
        self.cache_hits = 0
        self.eval_time_s = 0.0
        #: chunks evaluated in this process and by the pool (diagnostics)
        self.chunks_local = 0
        self.chunks_pool = 0
        #: time this process waited for the workers at the end of batches, and
        #: spent evaluating itself [s] (diagnostics)
        self.wait_s = 0.0
        self.local_busy_s = 0.0
        self._local: RigSet | None = None
        self._workers: list[_Worker] = []
        #: the linked rig's batch path (feedrig.batch): `workers` threads in one native call, no processes
        self._native: Any = None
        self.native_batch = bool(native_batch) and _batch_supported(self.spec)
        if user_objective is not None and (dask is not None or (self.workers > 1 and not self.native_batch)):
            check_picklable(user_objective, "objective")  # it goes to every worker with the spec
        #: a Dask cluster (a distributed.Client or a scheduler address) that scores the batches
        #: (feedrig.distributed); None: this machine
        self.dask = dask
        self._dask: Any = None
        #: the batch being evaluated and its results so far, by position (partial_results())
        self._batch: tuple[list[Gains], dict[int, EvalResult]] | None = None

    # -- lifetime ---------------------------------------------------------------------
    def __enter__(self) -> RigEvaluator:
        return self

    def __exit__(self, et: type[BaseException] | None, *exc: object) -> None:
        # interrupted: the workers are ended at once (their chunks in flight are dropped)
        self.close(wait_s=0.0 if et is not None and issubclass(et, KeyboardInterrupt) else 10.0)

    def start(self) -> None:
        """Open this process's rigs now and, with ``workers > 1``, start the
        ``workers - 1`` worker processes (each opens its own rigs); returns
        without waiting for them."""
        if self._local is None:
            self._local = make_rigset(self.spec)
        if self.dask is not None:
            if self._dask is None:
                from feedrig.distributed import DaskEvaluator, connect

                client = connect(self.dask) if isinstance(self.dask, str) else self.dask
                self._dask = DaskEvaluator(client, self.spec, make_rigset, threads=1)
                self._dask_owned = isinstance(self.dask, str)
            return
        if self.native_batch:
            if self._native is None:
                from feedrig.batch import NativeBatch

                self._native = NativeBatch(self.spec, self.workers, self._local.payloads_kg)
            return
        if self.workers > 1 and not self._workers:
            ctx = get_context(self.mp_context)
            # pin the workers to their own cores when the run takes every core
            # (the default): a worker woken by a pipe write is otherwise often
            # placed on the calling process's core (wake-affine) and the two
            # take turns on it
            cpus = _cpus()
            pin = self.pin_workers and len(cpus) == self.workers
            self._workers = [_Worker(ctx, self.spec, i, cpus[i] if pin else None)
                             for i in range(1, self.workers)]

    def wait_ready(self) -> None:
        """Start, and wait until every worker process has opened its rigs."""
        self.start()
        for w in self._workers:
            w.poll_ready(block=True)

    def close(self, wait_s: float = 10.0) -> None:
        """End the worker processes (``wait_s`` each for a clean end, then SIGTERM) and close
        this process's rigs."""
        for w in self._workers:
            w.close(wait_s)
        self._workers = []
        if self._dask is not None:
            self._dask.close()
            if getattr(self, "_dask_owned", False):
                self._dask.client.close()
            self._dask = None
        if self._local is not None:
            self._local.close()
            self._local = None

    # -- evaluation ---------------------------------------------------------------------
    def __call__(self, gains: list[Gains]) -> list[EvalResult]:
        return self.evaluate(gains)

    def evaluate(self, gains: Sequence[Gains]) -> list[EvalResult]:
        """One EvalResult per gain set, in order; each distinct new set is run once."""
        self.cache_hits += sum(1 for g in gains if g in self.cache)
        out, todo = self.cache.resolve(list(gains), self._evaluate_new)
        if todo:
            self._signal_hook()  # after the results are cached, as a real signal would find them
        return out

    def _evaluate_new(self, todo: list[Gains]) -> list[EvalResult]:
        t0 = time.perf_counter()
        results = self._run_batch(todo)
        self.eval_time_s += time.perf_counter() - t0
        self.evaluations += len(todo)
        return results

    def score(self, gains: Gains) -> EvalResult:
        return self.evaluate([gains])[0]

    def _signal_hook(self) -> None:
        """Tests of interrupts: with ``FEEDRIG_SIGNAL_AFTER_EVALUATIONS=N`` (or ``N:SIGTERM``) in
        the environment, the calling process (never a worker) sends itself SIGINT (SIGTERM) once,
        when a batch ends with N or more gain sets evaluated: a real signal, at a point that does
        not depend on timing. Unset, nothing happens."""
        spec = os.environ.get("FEEDRIG_SIGNAL_AFTER_EVALUATIONS")
        if not spec or getattr(self, "_hook_fired", False):
            return
        import multiprocessing
        import signal

        if multiprocessing.parent_process() is not None:
            return
        n, _, name = spec.partition(":")
        if self.evaluations >= int(n):
            self._hook_fired = True
            os.kill(os.getpid(), getattr(signal, name or "SIGINT"))

    def partial_results(self) -> list[tuple[Gains, EvalResult]]:
        """The gain sets of the batch in progress (or the last one) that have a result, in batch
        order: what an interrupt would otherwise lose of a batch that did not finish."""
        if self._batch is None:
            return []
        todo, done = self._batch
        return [(todo[i], done[i]) for i in sorted(done)]

    def _eval_local(self, gains: list[Gains], at: int = 0) -> list[EvalResult]:
        assert self._local is not None
        before, t0 = self._local.runs, time.perf_counter()
        res = []
        for i, g in enumerate(gains):
            res.append(self._local.evaluate(g))
            if self._batch is not None:
                self._batch[1][at + i] = res[-1]
        self.rig_runs += self._local.runs - before
        self.chunks_local += 1
        self.local_busy_s += time.perf_counter() - t0
        return res

    @property
    def worker_busy_s(self) -> float:
        """Time the worker processes spent evaluating, together [s]."""
        return sum(w.busy_s for w in self._workers)

    def _run_batch(self, todo: list[Gains]) -> list[EvalResult]:
        self.start()
        if self._dask is not None:  # on a Dask cluster (feedrig.distributed)
            t0, runs0 = time.perf_counter(), self._dask.runs
            res = self._dask.evaluate(todo)
            self.rig_runs += self._dask.runs - runs0
            self.chunks_pool += len(todo)
            self.wait_s += time.perf_counter() - t0
            return res
        if self._native is not None:  # the linked rig: one native call over threads (feedrig.batch)
            self._batch = (todo, {})
            nb, loc = self._native, self._local
            assert loc is not None
            t0, runs0, fb0 = time.perf_counter(), nb.runs, loc.runs
            own0, other0 = nb.sets_calling_thread, nb.sets_other_threads
            res = nb.evaluate(todo, loc.evaluate)
            self.rig_runs += nb.runs - runs0 + loc.runs - fb0
            # diagnostics: the gain sets this thread scored, and those the other threads did
            self.chunks_local += nb.sets_calling_thread - own0
            self.chunks_pool += nb.sets_other_threads - other0
            self.local_busy_s += time.perf_counter() - t0
            self._batch[1].update(enumerate(res))
            return res
        self._batch = (todo, {})
        ready = [w for w in self._workers if w.poll_ready(block=False)]
        if not ready:
            # serial, or the workers are still starting: this process does it all
            return self._eval_local(todo)
        # work sharing with guided chunk sizes: every chunk a worker gets is
        # 1/(chunks_per_worker * workers) of what is left (at least one gain
        # set), so chunks shrink towards the end of the batch and nobody waits
        # long for the last one. The workers take chunks from the front, one at
        # a time; this process evaluates single gain sets from the back and,
        # after each, hands a finished worker its next chunk, until front and
        # back meet. Results are kept by their position in the batch, so the
        # outcome does not depend on who ran what.
        parts: dict[int, list[EvalResult]] = {}
        front, back = 0, len(todo)  # todo[front:back] is not handed out yet
        div = self.workers * self.chunks_per_worker

        def feed() -> None:
            nonlocal front
            for w in ready:
                if not w.inflight and front < back:
                    k = max(1, -(-(back - front) // div))
                    w.send(front, todo[front:front + k])
                    front += k

        def collect(block: bool) -> None:
            for w in ready:
                r = w.result(block)
                if r is not None:
                    parts[r[0]] = r[1]
                    if self._batch is not None:
                        self._batch[1].update((r[0] + j, x) for j, x in enumerate(r[1]))
                    self.rig_runs += r[2]
                    self.chunks_pool += 1

        feed()
        while front < back:
            back -= 1
            parts[back] = self._eval_local(todo[back:back + 1], back)
            collect(False)
            feed()
        t_wait = time.perf_counter()
        collect(True)
        self.wait_s += time.perf_counter() - t_wait
        out: list[EvalResult] = []
        for i in sorted(parts):
            out.extend(parts[i])
        assert len(out) == len(todo)
        return out

    def traces(self, gains: Gains, channels: Sequence[str] = DEFAULT_CHANNELS) -> list[LoadTrace]:
        """The step test of ``gains`` on every payload with all ``channels``
        (not cached, not counted as evaluations); run in this process."""
        self.start()
        assert self._local is not None
        before = self._local.runs
        res = self._local.traces(gains, channels)
        self.rig_runs += self._local.runs - before
        return res

    def describe(self) -> dict[str, Any]:
        return {"rig": self.rig_name, "rig_path": str(self.rig_path), "link": self.link,
                "payloads_kg": list(self.payloads_kg), "combine": self.combine,
                "amplitude_m": self.amplitude_m, "duration_s": self.duration_s, "seed": self.seed,
                "workers": self.workers, "channels": list(self.spec.channels),
                "envelope": self.envelope.as_dict(),
                **({"objective": "commissioning", "commissioning": self.commissioning.as_dict()}
                   if self.commissioning is not None else {}),
                **({"objective": self.objective_name} if self.objective is not None else {})}


def check_link_pairs(link: str, workers: int, n_loads: int = 1) -> None:
    """ValueError when ``link`` cannot carry the ``workers x n_loads``
    firmware/plant pairs that would be open at once (each evaluating process
    opens one rig per payload and keeps them all open). Over CAN only one:
    every CAN rig is drive node 1 and plant node 2 on its interface, with its
    own SYNC and PDOs, so a second pair on the same bus would collide."""
    if link == "can" and workers * n_loads > 1:
        got = [f"--workers {workers}"] if workers > 1 else []
        if n_loads > 1:
            got.append(f"{n_loads} loads (--loads)")
        fix = "--workers 1" + (" and a single load" if n_loads > 1 else "")
        raise ValueError(
            "--link can: one drive per CAN interface (every CAN rig is drive node 1 and plant node 2 on the same "
            f"interface, with its own SYNC and PDOs, so two pairs on one bus collide); this run would open "
            f"{workers * n_loads} pairs at once ({' and '.join(got)}); use {fix}, or --link lcm for parallel "
            "or robust tuning")


# ---- gene ranges ---------------------------------------------------------------------------


def parse_range(text: str) -> tuple[str, float, float]:
    """``GENE=LOW:HIGH`` -> (gene, low, high); ValueError with the reason."""
    from feedrig.optim.space import FF_GENE_NAMES

    name, sep, rest = text.partition("=")
    name = name.strip()
    if not sep or name not in (*GENE_NAMES, *FF_GENE_NAMES):
        raise ValueError(f"--range: expected GENE=LOW:HIGH with GENE one of {', '.join(GENE_NAMES)} (or, with the "
                         f"commissioning objective, {', '.join(FF_GENE_NAMES)}) (got {text!r})")
    lo_s, sep2, hi_s = rest.partition(":")
    try:
        if not sep2:
            raise ValueError
        lo, hi = float(lo_s), float(hi_s)
    except ValueError:
        raise ValueError(f"--range {name}: expected LOW:HIGH numbers (got {rest!r})") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"--range {name}: LOW and HIGH must be finite (got {rest!r})")
    if name in FF_GENE_NAMES and not lo >= 0.0:
        raise ValueError(f"--range {name}: LOW must be >= 0 (got {lo:g})")
    if name not in FF_GENE_NAMES and not lo > 0.0:
        raise ValueError(f"--range {name}: LOW must be > 0 (got {lo:g})")
    if not lo < hi:
        raise ValueError(f"--range {name}: LOW must be below HIGH (got {lo:g} >= {hi:g})")
    return name, lo, hi


def space_with_ranges(ranges: Iterable[tuple[str, float, float]], base: GainSpace | None = None) -> GainSpace:
    """``base`` (default GainSpace()) with some genes' ranges replaced (each keeps its log flag)."""
    b = base or GainSpace()
    kw: dict[str, GeneRange] = {n: getattr(b, n) for n in b.names}
    for name, lo, hi in ranges:
        if name not in kw:
            raise ValueError(f"{name}: a gene of the commissioning objective only (its feedforward)")
        kw[name] = GeneRange(lo, hi, log=kw[name].log)
    return type(b)(**kw)


def space_dict(space: GainSpace) -> dict[str, dict[str, Any]]:
    return {n: asdict(getattr(space, n)) for n in space.names}


# ---- compare -------------------------------------------------------------------------------


def compare_stats(best: Mapping[str, Sequence[float]], reach: float | None) -> dict[str, dict[str, Any]]:
    """Per algorithm: mean, std (ddof 1), median, min, max of the best
    fitness over the runs, how many runs reached ``reach``, and the two-sided
    Mann-Whitney U p-value against the first algorithm (None for the first)."""
    from scipy.stats import mannwhitneyu

    names = list(best)
    first = np.asarray(best[names[0]], dtype=np.float64) if names else np.zeros(0)
    out: dict[str, dict[str, Any]] = {}
    for name in names:
        x = np.asarray(best[name], dtype=np.float64)
        st: dict[str, Any] = {
            "runs": int(x.size),
            "mean": float(np.mean(x)),
            "std": float(np.std(x, ddof=1)) if x.size > 1 else 0.0,
            "median": float(np.median(x)),
            "min": float(np.min(x)),
            "max": float(np.max(x)),
            "reached": int(np.sum(x >= reach)) if reach is not None else None,
            "reach_fitness": reach,
        }
        if name == names[0]:
            st["p_value_vs_first"] = None
            st["u_statistic_vs_first"] = None
        else:
            if np.array_equal(x, first) or (np.ptp(np.concatenate([x, first])) == 0.0):
                p, u = 1.0, float(x.size * first.size) / 2.0
            else:
                r = mannwhitneyu(x, first, alternative="two-sided")
                p, u = float(r.pvalue), float(r.statistic)
            st["p_value_vs_first"] = p
            st["u_statistic_vs_first"] = u
        out[name] = st
    return out

