"""The five studies: Table 3 steps (Fig. 16), the 25 Hz sine (Fig. 18), payloads (Figs. 20/21),
the optimisers over N seeds (Fig. 15) and the current-limit sensitivity; each returns its rows,
claims and (studies 1-3) traces."""

from __future__ import annotations

import math
import signal
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from scipy.stats import mannwhitneyu

from feedrig.metrics import peak_overshoot, sine_metrics, step_report, vibration_metrics
from feedrig.optim.space import PAPER_TABLE3, GainSpace
from feedrig.reproduce.claims import optimiser_claims, payload_claims, sine_claims, step_claims, unique
from feedrig.reproduce.config import ReproduceConfig
from feedrig.reproduce.facts import rig_facts
from feedrig.reproduce.paper import GAIN_SETS, PAPER
from feedrig.rig import SineTest, StepTest, Trace, open_rig
from feedrig.optimisers import algorithm_label, resolve_algorithm
from feedrig.tuning import RigEvaluator, budget_limits, check_link_pairs, compare_stats, make_optimiser, tune

__all__ = ["study_step", "study_sine", "study_payload", "study_optimisers", "study_current_limit",
           "check_optimisers", "median_run"]


# ---- study 1: steps -----------------------------------------------------------------------------


def _step_row(rig_name: str, name: str, tr: Trace, amplitude_m: float, paper: Mapping[str, Any] | None) -> dict[str, Any]:
    rep = step_report(tr, amplitude_m=amplitude_m)
    ifm = rep.get("interferometer", {})
    row = {
        "rig": rig_name, "gain_set": name, "gains": rep["gains"], "payload_kg": rep["payload_kg"],
        "encoder": {k: rep[k] for k in ("settling_time_s", "settled", "overshoot_pct", "rise_time_s", "iae",
                                         "iso", "fitness", "steady_state_error_m")},
        "interferometer": {k: ifm.get(k) for k in ("settling_time_s", "overshoot_pct", "rise_time_s", "iae",
                                                    "fitness")},
        "peak_current_a": rep["peak_current_a"], "faults": rep["faults"], "limit_events": rep["limit_events"],
    }
    row["interferometer"]["settled"] = bool(ifm.get("settling_time_s", math.inf) < float(tr.t_s[-1]))
    row["paper"] = dict(paper) if paper is not None else None
    return row


def study_step(cfg: ReproduceConfig) -> tuple[dict[str, Any], dict[str, dict[str, Trace]]]:
    """Study 1: Table 3 on the rigid and the flexible rig (Fig. 16)."""
    test = StepTest(cfg.step_amplitude_m, cfg.step_duration_s)
    rows: list[dict[str, Any]] = []
    traces: dict[str, dict[str, Trace]] = {}
    facts: dict[str, dict[str, Any]] = {}
    paper = PAPER["fig16_step"]["gain_sets"]
    for rig in unique([cfg.rigid_rig, cfg.rig]):
        with open_rig(rig, link=cfg.link, seed=cfg.seed) as r:
            name = str(r.info["name"])
            facts[name] = rig_facts(rig)
            traces[name] = {}
            for gs in GAIN_SETS:
                r.set_gains(PAPER_TABLE3[gs])
                tr = r.run(test)
                traces[name][gs] = tr
                rows.append(_step_row(name, gs, tr, cfg.step_amplitude_m, paper[gs]))
    return {"test": {"kind": "step", "amplitude_m": cfg.step_amplitude_m, "duration_s": cfg.step_duration_s},
            "rows": rows, "claims": step_claims(rows), "rigs": facts}, traces



# ---- study 2: sine ------------------------------------------------------------------------------


def _sine_row(rig_name: str, name: str, tr: Trace, cfg: ReproduceConfig) -> dict[str, Any]:
    t = tr.t_s
    row: dict[str, Any] = {"rig": rig_name, "gain_set": name, "gains": tr.metadata.get("gains"),
                           "faults": list(tr.faults)}
    cur = tr.channels.get("i_meas_a")
    row["peak_current_a"] = float(np.max(np.abs(cur))) if cur is not None else None
    for sensor, ch in (("encoder", "encoder_m"), ("interferometer", "interferometer_m")):
        m = sine_metrics(t, tr["ref_m"], tr[ch], cfg.sine_frequency_hz)
        whole = peak_overshoot(t, tr[ch], cfg.sine_amplitude_m)
        steady = peak_overshoot(t, tr[ch], cfg.sine_amplitude_m, m["window_start_s"])
        row[sensor] = {
            "amplitude_ratio": m["amplitude_ratio"], "phase_lag_deg": m["phase_lag_deg"],
            "delay_s": m["phase_lag_deg"] / 360.0 / cfg.sine_frequency_hz,
            "peak_tracking_error_m": m["peak_tracking_error_m"], "rms_tracking_error_m": m["rms_tracking_error_m"],
            "peak_m": whole["peak_m"], "peak_overshoot_pct": whole["peak_overshoot_pct"],
            "peak_overshoots": whole["overshoots"],
            "steady_peak_m": steady["peak_m"], "steady_peak_overshoot_pct": steady["peak_overshoot_pct"],
            "steady_peak_overshoots": steady["overshoots"],
            "window_start_s": m["window_start_s"], "window_periods": m["window_periods"],
        }
    return row


def study_sine(cfg: ReproduceConfig) -> tuple[dict[str, Any], dict[str, dict[str, Trace]]]:
    """Study 2: the three gain sets on the 25 Hz, 50 mm sine (Fig. 18)."""
    test = SineTest(cfg.sine_frequency_hz, cfg.sine_amplitude_m, cfg.sine_duration_s)
    rows: list[dict[str, Any]] = []
    traces: dict[str, dict[str, Trace]] = {}
    for rig in unique([cfg.rigid_rig, cfg.rig]):
        with open_rig(rig, link=cfg.link, seed=cfg.seed) as r:
            name = str(r.info["name"])
            traces[name] = {}
            for gs in GAIN_SETS:
                r.set_gains(PAPER_TABLE3[gs])
                tr = r.run(test)
                traces[name][gs] = tr
                rows.append(_sine_row(name, gs, tr, cfg))
    return {"test": {"kind": "sine", "frequency_hz": cfg.sine_frequency_hz, "amplitude_m": cfg.sine_amplitude_m,
                     "duration_s": cfg.sine_duration_s}, "rows": rows, "claims": sine_claims(rows)}, traces



# ---- study 3: payloads ---------------------------------------------------------------------------


def _payload_rows(cfg: ReproduceConfig, i_limit_a: float | None) -> tuple[list[dict[str, Any]], dict[str, Trace]]:
    test = StepTest(cfg.step_amplitude_m, cfg.step_duration_s)
    rows: list[dict[str, Any]] = []
    traces: dict[str, Trace] = {}
    for p in cfg.payloads_kg:
        with open_rig(cfg.rig, link=cfg.link, seed=cfg.seed, payload_kg=p) as r:
            if i_limit_a is not None:
                r.set_params({"i_limit_a": i_limit_a})
            r.set_gains(PAPER_TABLE3[cfg.payload_gain_set])
            tr = r.run(test)
            rig_name = str(r.info["name"])
        row = _step_row(rig_name, cfg.payload_gain_set, tr, cfg.step_amplitude_m, None)
        row.pop("paper")
        row["payload_kg"] = float(p)
        row["i_limit_a"] = i_limit_a
        enc_ts = row["encoder"]["settling_time_s"] if row["encoder"]["settled"] else None
        row["vibration"] = vibration_metrics(tr, cfg.step_amplitude_m, enc_ts)
        rows.append(row)
        traces[f"{p:g} kg"] = tr
    return rows, traces


def study_payload(cfg: ReproduceConfig) -> tuple[dict[str, Any], dict[str, Trace]]:
    """Study 3: the AGA gains at 0, 10, 20 kg on the flexible rig (Figs. 20/21);
    with ``cfg.payload_limit_a`` the same again with that current-command limit
    (a sensitivity check: its claims are reported, not counted)."""
    rows, traces = _payload_rows(cfg, None)
    res: dict[str, Any] = {
        "rig": rows[0]["rig"], "gain_set": cfg.payload_gain_set, "gains": PAPER_TABLE3[cfg.payload_gain_set].as_dict(),
        "test": {"kind": "step", "amplitude_m": cfg.step_amplitude_m, "duration_s": cfg.step_duration_s},
        "rows": rows, "claims": payload_claims(rows),
        "rig_by_payload": [rig_facts(cfg.rig, p) for p in cfg.payloads_kg]}
    if cfg.payload_limit_a is not None:
        lrows, _ = _payload_rows(cfg, cfg.payload_limit_a)
        res["limited"] = {"i_limit_a": cfg.payload_limit_a, "rows": lrows, "claims": payload_claims(lrows)}
    return res, traces



# ---- study 4: optimisers ---------------------------------------------------------------------------

_EVAL: Any = None


def _evaluator_kwargs(cfg: ReproduceConfig) -> dict[str, Any]:
    return {"rig": cfg.rig, "link": cfg.link, "amplitude_m": cfg.step_amplitude_m,
            "duration_s": cfg.step_duration_s, "seed": cfg.seed}


def _pool_worker_init(kw: dict[str, Any]) -> None:
    """A pool worker: Ctrl-C (sent to the whole process group) is the calling process's to
    handle (it saves the report so far and ends the pool); then its evaluator."""

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _worker_init(kw)


def _worker_init(kw: dict[str, Any]) -> None:
    global _EVAL
    _EVAL = RigEvaluator(kw.pop("rig"), kw.pop("link"), workers=1, **kw)
    _EVAL.start()


def _population(cfg: ReproduceConfig, alg: str) -> int | None:
    return cfg.cmaes_population if alg == "cmaes" else cfg.population


def _one_run(task: tuple[Any, int, int | None, int]) -> dict[str, Any]:
    """One tuning run on this process's evaluator: (algorithm, seed, population, budget)."""

    alg, seed, pop, budget = task
    assert _EVAL is not None
    t0 = time.perf_counter()
    # the generation limit never binds before the budget does (as feedrig compare and tune); the
    # paper study's rule: whole generations, a run ends at the last one that fits the budget
    res = tune(_EVAL, alg, seed=seed, population=pop, whole_generations=True, **budget_limits(budget))
    return {"algorithm": algorithm_label(alg), "seed": seed, "best_fitness": float(res.best_fitness),
            "evaluations": int(res.evaluations), "generations": len(res.history), "stop_reason": res.stop_reason,
            "infeasible": sum(1 for r in res.records if r.reason),
            "best_gains": res.best_gains.as_dict() if res.best_gains is not None else None,
            "history": [[h.generation, h.evaluations, h.best_fitness, h.mean_fitness] for h in res.history],
            "wall_s": time.perf_counter() - t0}


#: this Dask worker's evaluators, by evaluator settings (opened on a run's first task, kept)
_DASK_EVALS: dict[tuple[tuple[str, Any], ...], Any] = {}
_DASK_LOCK = threading.Lock()


def _dask_one_run(kw: dict[str, Any], task: tuple[Any, int, int | None, int]) -> dict[str, Any]:
    """One tuning run on a Dask worker: the worker's evaluator for ``kw`` (one run at a time per
    worker process, whatever its thread count: the runs share that evaluator)."""
    global _EVAL
    key = tuple(sorted(kw.items()))
    with _DASK_LOCK:
        ev = _DASK_EVALS.get(key)
        if ev is None:
            ev = RigEvaluator(kw["rig"], kw["link"], workers=1,
                              **{k: v for k, v in kw.items() if k not in ("rig", "link")})
            ev.start()
            _DASK_EVALS[key] = ev
        _EVAL = ev
        try:
            return _one_run(task)
        finally:
            _EVAL = None


def _runs_on_dask(cfg: ReproduceConfig, kw: dict[str, Any], tasks: list[tuple[Any, int, int | None, int]],
                  runs: list[dict[str, Any]], progress: Callable[[int, int, str], None] | None) -> None:
    """Study 4's runs as Dask tasks, one per (algorithm, seed), results in task order."""
    from feedrig.distributed import connect

    client = connect(cfg.dask) if isinstance(cfg.dask, str) else cfg.dask
    try:
        futs = [client.submit(_dask_one_run, dict(kw), tk, pure=False) for tk in tasks]
        for i, (tk, f) in enumerate(zip(tasks, futs)):
            runs.append(f.result())
            if progress:
                progress(i + 1, len(tasks), f"{tk[0]} seed {tk[1]}")
    except BaseException:
        client.cancel(futs)
        raise
    finally:
        if isinstance(cfg.dask, str):
            client.close()


def check_optimisers(cfg: ReproduceConfig) -> None:

    check_link_pairs(cfg.link, cfg.workers)  # one evaluator per worker process, all open at once
    labels = [algorithm_label(a) for a in cfg.algorithms]
    if len(set(labels)) != len(labels):
        raise ValueError(f"an algorithm is given twice ({', '.join(labels)})")
    for a in cfg.algorithms:
        # a built-in name, MODULE:NAME, or (from Python) a plug-in's class or factory
        make_optimiser(resolve_algorithm(a), GainSpace(), np.random.default_rng(0), population=_population(cfg, a),
                       whole_generations=True, **budget_limits(cfg.budget))


def study_optimisers(cfg: ReproduceConfig, progress: Callable[[int, int, str], None] | None = None,
                     runs: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    """Study 4: every algorithm over ``cfg.seeds`` seeds at ``cfg.budget``
    evaluations on the tuner's RigEvaluator (one evaluator per worker
    process; each run is a pure function of its algorithm and seed, so the
    result does not depend on the number of workers)."""
    global _EVAL


    check_optimisers(cfg)
    seeds = [cfg.seed + i for i in range(cfg.seeds)]
    tasks = [(a, s, _population(cfg, a), cfg.budget) for a in cfg.algorithms for s in seeds]
    kw = _evaluator_kwargs(cfg)
    runs = [] if runs is None else runs  # the caller's list: it keeps the runs an interrupt cuts short
    t0 = time.perf_counter()
    if cfg.dask is not None:
        with RigEvaluator(kw["rig"], kw["link"], workers=1, amplitude_m=kw["amplitude_m"],
                          duration_s=kw["duration_s"], seed=kw["seed"]) as ev:
            table3 = {g: ev.score(PAPER_TABLE3[g]).fitness for g in GAIN_SETS}
            info = ev.describe()
        _runs_on_dask(cfg, kw, tasks, runs, progress)
    elif cfg.workers <= 1:
        _worker_init(dict(kw))
        try:
            table3 = {g: _EVAL.score(PAPER_TABLE3[g]).fitness for g in GAIN_SETS}
            info = _EVAL.describe()
            for i, tk in enumerate(tasks):
                runs.append(_one_run(tk))
                if progress:
                    progress(i + 1, len(tasks), f"{tk[0]} seed {tk[1]}")
        finally:
            # closed before study 5 opens its rig (over CAN only one pair may be open)
            _EVAL.close()
            _EVAL = None
    else:
        with RigEvaluator(kw["rig"], kw["link"], workers=1, amplitude_m=kw["amplitude_m"],
                          duration_s=kw["duration_s"], seed=kw["seed"]) as ev:
            table3 = {g: ev.score(PAPER_TABLE3[g]).fitness for g in GAIN_SETS}
            info = ev.describe()
        pool = ProcessPoolExecutor(max_workers=cfg.workers, mp_context=get_context("spawn"),
                                   initializer=_pool_worker_init, initargs=(dict(kw),))
        try:
            futs = [pool.submit(_one_run, tk) for tk in tasks]
            for i, (tk, f) in enumerate(zip(tasks, futs)):
                runs.append(f.result())
                if progress:
                    progress(i + 1, len(tasks), f"{tk[0]} seed {tk[1]}")
        except BaseException:
            # interrupted (or a run failed): the runs in flight are dropped, the workers ended now
            # (shutdown would wait for every task)
            for proc in list(getattr(pool, "_processes", {}).values()):
                proc.terminate()
            pool.shutdown(wait=True, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
    wall = time.perf_counter() - t0
    info["workers"] = cfg.workers
    if cfg.dask is not None:
        info["dask"] = cfg.dask if isinstance(cfg.dask, str) else "a distributed.Client"
    algs = [algorithm_label(a) for a in cfg.algorithms]
    best = {a: [r["best_fitness"] for r in runs if r["algorithm"] == a] for a in algs}
    pooled = np.concatenate([np.asarray(v, dtype=np.float64) for v in best.values()])
    reach = float(cfg.reach) if cfg.reach is not None else float(np.median(pooled))
    stats = compare_stats(best, reach)
    for a in algs:
        x = np.asarray(best[a], dtype=np.float64)
        stats[a]["reached_table3_aga"] = int(np.sum(x >= table3["aga_rigid_flexible"]))
        stats[a]["mean_evaluations"] = float(np.mean([r["evaluations"] for r in runs if r["algorithm"] == a]))
        stats[a]["median_run_seed"] = median_run(runs, a)["seed"]
        gs = [r["best_gains"] for r in runs if r["algorithm"] == a and r["best_gains"]]
        stats[a]["median_best_gains"] = ({k: float(np.median([g[k] for g in gs])) for k in gs[0]} if gs else None)
    tests: dict[str, Any] = {}
    for x_name, y_name in (("aga", "ga"), ("aga-prose", "ga"), ("aga", "aga-prose")):
        if x_name in best and y_name in best:
            tests[f"{x_name} vs {y_name}"] = _rank_test(best[x_name], best[y_name], mannwhitneyu)
    return {
        "evaluator": info, "algorithms": algs, "reference": algs[0],
        "seeds": seeds, "budget": cfg.budget, "population": cfg.population,
        "cmaes_population": cfg.cmaes_population if cfg.cmaes_population is not None else 8,
        "de_members": 5 * max(1, int(round(cfg.population / 5))),
        "generations_equivalent": cfg.generations,
        "reach_fitness": reach, "reach_rule": "given with --reach" if cfg.reach is not None else
        "the median of the best fitness of all runs of all algorithms",
        "table3_fitness": table3, "stats": stats, "rank_tests": tests, "runs": runs, "wall_s": wall,
        "claims": optimiser_claims(best, tests), "rig_facts": rig_facts(cfg.rig),
        "kp_range": [GainSpace().kp.low, GainSpace().kp.high],
    }


def _rank_test(x: Sequence[float], y: Sequence[float], mwu: Any) -> dict[str, Any]:
    a, b = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if np.ptp(np.concatenate([a, b])) == 0.0:
        return {"p_two_sided": 1.0, "p_greater": 1.0, "u_statistic": float(a.size * b.size) / 2.0}
    two = mwu(a, b, alternative="two-sided")
    gt = mwu(a, b, alternative="greater")
    return {"p_two_sided": float(two.pvalue), "p_greater": float(gt.pvalue), "u_statistic": float(two.statistic)}


def median_run(runs: Sequence[Mapping[str, Any]], alg: str) -> Mapping[str, Any]:
    """The run whose best fitness is the median (the lower middle one for an even count)."""
    mine = sorted((r for r in runs if r["algorithm"] == alg), key=lambda r: (r["best_fitness"], r["seed"]))
    return mine[(len(mine) - 1) // 2]



# ---- study 5: current limit (sensitivity) ------------------------------------------------------------


def study_current_limit(cfg: ReproduceConfig) -> dict[str, Any]:
    """Study 5 (a sensitivity check, not a fit): study 1's steps on the flexible
    rig with a current-command limit pushed as the firmware's ``i_limit_a``."""
    test = StepTest(cfg.step_amplitude_m, cfg.step_duration_s)
    rows: list[dict[str, Any]] = []
    for lim in cfg.current_limits_a:
        with open_rig(cfg.rig, link=cfg.link, seed=cfg.seed) as r:
            r.set_params({"i_limit_a": lim})
            name = str(r.info["name"])
            for gs in GAIN_SETS:
                r.set_gains(PAPER_TABLE3[gs])
                row = _step_row(name, gs, r.run(test), cfg.step_amplitude_m, None)
                row.pop("paper")
                row["i_limit_a"] = lim
                rows.append(row)
    return {"rig": rows[0]["rig"] if rows else cfg.rig, "limits_a": list(cfg.current_limits_a), "rows": rows,
            "rig_facts": rig_facts(cfg.rig)}
