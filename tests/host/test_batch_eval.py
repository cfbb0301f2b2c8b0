"""The batch evaluation path (feedrig.batch, native batch.cpp / step_metrics.cpp): the native
step metrics equal feedrig.metrics.step_metrics bit for bit on the same trace, and a batch
scored over threads gives exactly the EvalResults of the serial Python path (the same
fitness, rows, keys, order and reasons), on both paper rigs, with feasible, faulted and
diverged gain sets, one payload or several."""

from __future__ import annotations

import math
import struct
from typing import Any

import numpy as np
import pytest

from feedrig import _native
from feedrig.batch import NativeBatch, native_step_metrics
from feedrig.metrics import step_metrics
from feedrig.optim import Gains
from feedrig.optim.space import PAPER_TABLE3, GainSpace
from feedrig.rig import open_rig
from feedrig.rigset import RigSet
from feedrig.tuning import RigEvaluator, tune

RIGS = ("paper-rigid", "paper-flexible")


def _bits(v: Any) -> Any:
    """A value with floats as their bit patterns (NaN == NaN, 0.0 != -0.0), types kept."""
    if isinstance(v, float):
        return ("f", struct.pack("<d", v))
    if isinstance(v, dict):
        return [(k, _bits(x)) for k, x in v.items()]  # keys in order
    if isinstance(v, (list, tuple)):
        return [type(v).__name__, *(_bits(x) for x in v)]
    return (type(v).__name__, v)


def _same(a: Any, b: Any) -> None:
    assert _bits(a) == _bits(b), f"\n{a}\n!=\n{b}"


def _population(n: int, seed: int, widen: float = 30.0) -> list[Gains]:
    """Random gain sets over the default space widened `widen` times each way (many fault or
    diverge there), and Table 3's three."""
    rng = np.random.default_rng(seed)
    sp = GainSpace()
    out = list(PAPER_TABLE3.values())
    for _ in range(n):
        vals = []
        for name in sp.names:
            gr = getattr(sp, name)
            lo, hi = math.log(gr.low / widen), math.log(gr.high * widen)
            vals.append(math.exp(rng.uniform(lo, hi)))
        out.append(Gains(*vals))
    return out


@pytest.mark.parametrize("rig", RIGS)
def test_native_metrics_equal_python_on_rig_traces(rig: str) -> None:
    seen = set()
    with open_rig(rig, channels=("ref_m", "encoder_m", "i_meas_a")) as r:
        r.set_params({"travel_min_m": -1e6, "travel_max_m": 1e6, "following_error_m": 1e6})  # let them diverge
        for g in _population(25, 1, widen=100.0):
            try:
                r.set_gains(g)
            except ValueError:
                continue
            tr = r.run(__import__("feedrig").StepTest(0.1, 0.1))
            y = tr["encoder_m"]
            seen.add("finite" if np.isfinite(y).all() else "nonfinite")
            for faulted in (False, True):
                py = step_metrics(tr.t_s, tr["ref_m"], y, tr["i_meas_a"], step_start_s=0.0, amplitude_m=0.1,
                                  faulted=faulted)
                nat = native_step_metrics(tr.t_s, tr["ref_m"], y, tr["i_meas_a"], step_start_s=0.0,
                                          amplitude_m=0.1, faulted=faulted)
                _same(nat, {k: py[k] for k in nat})
                assert set(nat) == set(py)
    assert "finite" in seen


def test_native_metrics_equal_python_on_edge_traces() -> None:
    rng = np.random.default_rng(7)
    t = np.arange(2000) * 50e-6
    ref = np.full(t.size, 0.1)
    base = 0.1 * (1.0 - np.exp(-t / 3e-3) * np.cos(t * 2e3))
    cases: list[tuple[np.ndarray, np.ndarray | None, float]] = []
    cases.append((base, rng.standard_normal(t.size), 0.1))
    cases.append((base + 1e-4 * rng.standard_normal(t.size), None, 0.1))  # never settles
    y = base.copy()
    y[1500:] = np.nan  # diverged
    cases.append((y, rng.standard_normal(t.size), 0.1))
    y = base.copy()
    y[-1] = np.inf
    cases.append((y, None, 0.1))
    cur = rng.standard_normal(t.size)
    cur[10] = np.nan  # a non-finite current: not finite, fitness 0
    cases.append((base, cur, 0.1))
    cases.append((np.full(t.size, 1e300) * np.linspace(1, 2, t.size), None, 0.1))  # integrals overflow to inf
    cases.append((np.zeros(t.size), None, 0.1))  # never moves
    cases.append((-base, None, -0.1))  # a negative step (ref below)
    cases.append((base[:7], None, 0.1))  # fewer than 8 samples: numpy's plain sum
    cases.append((base[:130], None, 0.1))
    for y, cur, amp in cases:
        n = y.size
        r = np.full(n, amp)
        for faulted in (False, True):
            py = step_metrics(t[:n], r, y, None if cur is None else cur[:n], step_start_s=0.0, amplitude_m=amp,
                              faulted=faulted)
            nat = native_step_metrics(t[:n], r, y, None if cur is None else cur[:n], step_start_s=0.0,
                                      amplitude_m=amp, faulted=faulted)
            _same(nat, {k: py[k] for k in nat})
    # a step start inside the trace (the window is a suffix)
    py = step_metrics(t, ref, base, None, step_start_s=0.01, amplitude_m=0.1)
    _same(native_step_metrics(t, ref, base, None, step_start_s=0.01, amplitude_m=0.1),
          {k: py[k] for k in native_step_metrics(t, ref, base, None, step_start_s=0.01, amplitude_m=0.1)})
    # bad input: the same refusals
    with pytest.raises(ValueError, match="step_start_s"):
        native_step_metrics(t, ref, base, None, step_start_s=1.0, amplitude_m=0.1)
    with pytest.raises(ValueError, match="amplitude_m"):
        native_step_metrics(t, ref, base, None, step_start_s=0.0, amplitude_m=0.0)
    with pytest.raises(ValueError, match="uniform"):
        native_step_metrics(t ** 1.5, ref, base, None, step_start_s=0.0, amplitude_m=0.1)


def _python_results(rig: str, gains: list[Gains], loads: tuple[float | None, ...] = (None,),
                    combine: str = "worst") -> list[Any]:
    ev = RigEvaluator(rig, "linked", loads=list(loads), combine=combine, workers=1, native_batch=False)
    rs = RigSet(ev.spec)
    try:
        return [rs.evaluate(g) for g in gains]
    finally:
        rs.close()


def _batch(rig: str, gains: list[Gains], loads: tuple[float | None, ...] = (None,),
           combine: str = "worst", threads: int = 2) -> tuple[list[Any], list[Gains]]:
    """The native batch's results and the gain sets it left to the Python path (the refused)."""
    ev = RigEvaluator(rig, "linked", loads=list(loads), combine=combine, workers=threads)
    nb = NativeBatch(ev.spec, threads, ev.payloads_kg)
    rs = RigSet(ev.spec)
    fell: list[Gains] = []

    def fallback(g: Gains) -> Any:
        fell.append(g)
        return rs.evaluate(g)

    try:
        got = nb.evaluate(gains, fallback)
    finally:
        rs.close()
    assert nb.runs + rs.runs == sum(len(r.metrics.get("loads", [])) for r in got)
    return got, fell


@pytest.mark.parametrize("rig", RIGS)
def test_batch_equals_serial_python_path(rig: str) -> None:
    gains = _population(60, 3)
    expect = _python_results(rig, gains)
    got, fell = _batch(rig, gains)
    reasons = {r.reason.split(":")[0] for r in expect}
    assert "" in reasons and "fault" in reasons, reasons  # feasible and infeasible sets in the batch
    assert len(got) == len(expect)
    for a, b in zip(got, expect):
        assert a.reason == b.reason
        _same(a.fitness, b.fitness)
        _same(dict(a.metrics), dict(b.metrics))
    # only what the drive refuses goes the Python way (the refusal's text is the drive's)
    assert all(r.reason.startswith("refused") for g, r in zip(gains, expect) if g in fell)
    assert len(fell) < len(gains) // 2


@pytest.mark.parametrize("combine", ["worst", "mean"])
def test_batch_equals_serial_with_payloads(combine: str) -> None:
    gains = _population(12, 5, widen=5.0)
    loads = (0.0, 20.0)
    expect = _python_results("paper-flexible", gains, loads, combine)
    got, _ = _batch("paper-flexible", gains, loads, combine)
    assert any(r.reason for r in expect) and any(not r.reason for r in expect)
    for a, b in zip(got, expect):
        assert a.reason == b.reason
        _same(a.fitness, b.fitness)
        _same(dict(a.metrics), dict(b.metrics))


def test_refused_gains_fall_back_to_the_python_path() -> None:
    ev = RigEvaluator("paper-rigid", "linked", workers=2)
    nb = NativeBatch(ev.spec, 2, ev.payloads_kg)
    bad = Gains(1e12, 0.005, 261.0, 0.0012, 208.0)  # far past the firmware's range for ki
    called: list[Gains] = []

    def fallback(g: Gains) -> Any:
        called.append(g)
        return _python_results("paper-rigid", [g])[0]

    got = nb.evaluate([PAPER_TABLE3["non_optimized"], bad], fallback)
    assert called == [bad]
    assert got[1].reason.startswith("refused:"), got[1].reason
    _same(dict(got[0].metrics), dict(_python_results("paper-rigid", [PAPER_TABLE3["non_optimized"]])[0].metrics))


def test_tune_on_batch_path_equals_python_path() -> None:
    runs = []
    for native in (True, False):
        with RigEvaluator("paper-flexible", "linked", workers=2 if native else 1, native_batch=native) as ev:
            assert ev.native_batch is native
            res = tune(ev, "aga", seed=4, population=12, generations=6)
            runs.append((res, ev.rig_runs))
    (a, ra), (b, rb) = runs
    assert a.best_gains == b.best_gains and ra == rb
    _same(a.best_fitness, b.best_fitness)
    assert [(r.gains, r.reason) for r in a.records] == [(r.gains, r.reason) for r in b.records]
    for x, y in zip(a.records, b.records):
        _same(dict(x.metrics), dict(y.metrics))
    assert [h.best_fitness for h in a.history] == [h.best_fitness for h in b.history]


def test_batch_evaluator_refuses_bad_construction() -> None:
    from feedrig.rig import resolve_rig

    with pytest.raises(ValueError, match="threads"):
        _native.BatchEvaluator(str(resolve_rig("paper-rigid")), [None], 0, [], 0)


def test_batch_path_equals_the_process_pool() -> None:
    """The worker processes (still the split links' way) and the native threads agree."""
    runs = []
    for native in (True, False):
        with RigEvaluator("paper-rigid", "linked", workers=2, native_batch=native, chunks_per_worker=3) as ev:
            if not native:
                ev.wait_ready()
            runs.append(tune(ev, "de", seed=2, population=10, generations=3))
            if native:  # the batch path ran it (which thread scored what depends on the machine's load)
                assert ev.native_batch and ev._native is not None and ev._native.runs > 0
            else:
                assert ev.chunks_pool > 0  # the worker process really ran some of it
    a, b = runs
    assert [(r.gains, r.reason) for r in a.records] == [(r.gains, r.reason) for r in b.records]
    for x, y in zip(a.records, b.records):
        _same(x.fitness, y.fitness)
        _same(dict(x.metrics), dict(y.metrics))
    assert a.history == b.history
