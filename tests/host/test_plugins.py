"""Optimisers and objectives as plug-ins (issue 24): the optimiser contract checked at the
start of a run, the evaluation budget held exactly by the driver for every algorithm, a user
optimiser and a user objective -- both written here, not in the package -- through ``tune``,
``compare`` and ``reproduce`` from Python and from the command line (``module:name``), and every
step metric kept in the results so a run can be re-scored.

The command-line tests import this file as the module ``test_plugins`` (``tests/host`` on
PYTHONPATH): ``--algorithm test_plugins:RandomSearch``, ``--objective test_plugins:small_overshoot``."""

from __future__ import annotations

import json
import math
import os
import struct
import subprocess
import sys
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import pytest

from feedrig.optim import (
    AGA,
    AGAConfig,
    GainSpace,
    Gains,
    GenerationRecord,
    OptimiserContractError,
    OptimResult,
    check_optimiser,
    run_optimiser,
    scalar_evaluator,
)

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
SPACE = GainSpace()


# ---- a user optimiser and user objectives (not in the package) ---------------------------------


class RandomSearch:
    """Uniform random search: ``population`` gain sets per generation, the best kept. It does
    not count its evaluations against a budget: the driver holds the budget."""

    def __init__(self, space: GainSpace, rng: np.random.Generator, *, population: int | None = None,
                 generations: int = 100, target_fitness: float | None = None,
                 max_evaluations: int | None = None) -> None:
        self.name = "random-search"
        self.space = space
        self.rng = rng
        self.batch = population or 10
        self.max_generations: int | None = generations
        self.history: list[GenerationRecord] = []
        self.stop_reason = ""
        self._asked: list[Gains] = []
        self._best: tuple[Gains | None, float] = (None, -math.inf)
        self._evaluations = 0

    def ask(self) -> list[Gains]:
        self._asked = [self.space.from_unit(u) for u in self.space.sample_unit(self.rng, self.batch)]
        return list(self._asked)

    def tell(self, fitnesses: Sequence[float]) -> None:
        fs = [float(f) for f in fitnesses]
        for g, f in zip(self._asked, fs):
            if f > self._best[1]:
                self._best = (g, f)
        self._evaluations += len(fs)
        self.history.append(GenerationRecord(len(self.history), self._best[1], float(np.mean(fs)), max(fs),
                                             self._evaluations))

    def should_stop(self) -> bool:
        if self.max_generations is not None and len(self.history) > self.max_generations:
            self.stop_reason = "generation limit"
        return bool(self.stop_reason)

    @property
    def result(self) -> OptimResult:
        return OptimResult(self._best[0], self._best[1], len(self.history), self._evaluations)


class EndlessLoop:
    """An optimiser that runs its own loop and never stops by itself (as scipy's dual_annealing
    went on past its budget): the driver ends it at the budget."""

    def __init__(self, space: GainSpace, rng: np.random.Generator, **_: Any) -> None:
        self.name = "endless-loop"
        self.space = space
        self.rng = rng
        self.history: list[GenerationRecord] = []
        self.stop_reason = ""
        self.max_generations = None
        self._best: tuple[Gains | None, float] = (None, -math.inf)

    def run_loop(self, batch_fitness: Callable[[list[Gains]], list[float]],
                 on_generation: Callable[[GenerationRecord], None] | None = None) -> None:
        n = 0
        while True:
            gains = [self.space.from_unit(u) for u in self.space.sample_unit(self.rng, 7)]
            try:
                fs = batch_fitness(gains)
            except Exception:  # a careless loop: the driver's stop is no Exception, it goes through
                continue
            n += len(fs)
            for g, f in zip(gains, fs):
                if f > self._best[1]:
                    self._best = (g, f)
            rec = GenerationRecord(len(self.history), self._best[1], float(np.mean(fs)), max(fs), n)
            self.history.append(rec)
            if on_generation is not None:
                on_generation(rec)

    @property
    def result(self) -> OptimResult:
        return OptimResult(self._best[0], self._best[1], len(self.history), 0)


class MissingTell(RandomSearch):
    """Fails the contract: no tell()."""

    tell = None  # type: ignore[assignment]


def small_overshoot(metrics: Mapping[str, Any]) -> float:
    """Rewards a small overshoot only (a user objective of the step metrics)."""
    return 1.0 / (1.0 + float(metrics["overshoot_pct"]))


def itae_objective(metrics: Mapping[str, Any]) -> float:
    """1 / ITAE: a metric the paper's fitness does not use."""
    return 1.0 / max(float(metrics["itae"]), 1e-12)


def toy_fitness(g: Gains) -> float:
    return 1.0 / (1.0 + abs(math.log(g.kp / 300.0)) + abs(math.log(g.kv / 100.0)))


def _bits(v: Any) -> Any:
    if isinstance(v, float):
        return ("f", struct.pack("<d", v))
    if isinstance(v, dict):
        return [(k, _bits(x)) for k, x in v.items()]
    if isinstance(v, (list, tuple)):
        return [type(v).__name__, *(_bits(x) for x in v)]
    return (type(v).__name__, v)


# ---- the contract --------------------------------------------------------------------------------


@pytest.mark.unit
def test_contract_refuses_an_object_missing_a_method() -> None:
    bad = MissingTell(SPACE, np.random.default_rng(0))
    with pytest.raises(OptimiserContractError, match=r"missing or wrong: method tell\(fitnesses\)"):
        check_optimiser(bad)
    with pytest.raises(OptimiserContractError, match=r"tell\(fitnesses\)"):
        run_optimiser(bad, scalar_evaluator(toy_fitness))  # checked before anything is evaluated
    from feedrig.optimisers import tune

    with pytest.raises(OptimiserContractError, match=r"'random-search' \(MissingTell\).*tell\(fitnesses\)"):
        tune(scalar_evaluator(toy_fitness), MissingTell, seed=0, max_evaluations=20)

    class Bare:
        name = "bare"

        def ask(self) -> list[Gains]:
            return []

    with pytest.raises(OptimiserContractError) as e:
        check_optimiser(Bare())
    for what in ("'space'", "'history'", "'stop_reason'", "'max_generations'", "'result'", "tell(fitnesses)",
                 "should_stop()"):
        assert what in str(e.value), (what, str(e.value))
    for opt in (AGA(SPACE, np.random.default_rng(0)), RandomSearch(SPACE, np.random.default_rng(0)),
                EndlessLoop(SPACE, np.random.default_rng(0))):
        check_optimiser(opt)


@pytest.mark.unit
def test_contract_tell_must_record_a_generation() -> None:
    class Forgetful(RandomSearch):
        def tell(self, fitnesses: Sequence[float]) -> None:
            pass

    with pytest.raises(OptimiserContractError, match="tell\\(\\) must append one GenerationRecord"):
        run_optimiser(Forgetful(SPACE, np.random.default_rng(0)), scalar_evaluator(toy_fitness))


@pytest.mark.unit
def test_plugin_names_load_or_say_why(monkeypatch: pytest.MonkeyPatch) -> None:
    from feedrig.optimisers import make_optimiser, resolve_algorithm

    monkeypatch.syspath_prepend(str(HERE))
    assert resolve_algorithm("test_plugins:RandomSearch").__name__ == "RandomSearch"
    opt = make_optimiser("test_plugins:RandomSearch", SPACE, np.random.default_rng(0), population=6)
    assert opt.name == "random-search" and opt.batch == 6  # type: ignore[attr-defined]
    for spec, why in (("no_such_module_x:Foo", "cannot import module 'no_such_module_x'"),
                      ("test_plugins:NoSuchThing", "has no 'NoSuchThing'"), ("pso", "MODULE:NAME"),
                      ("test_plugins:", "expected MODULE:NAME")):
        with pytest.raises(ValueError, match=why):
            resolve_algorithm(spec)


# ---- the budget, held by the driver ----------------------------------------------------------------


@pytest.mark.unit
@pytest.mark.parametrize("alg", ["aga", "aga-prose", "ga", "cmaes", "de", RandomSearch, EndlessLoop])
def test_driver_holds_the_budget_exactly(alg: Any) -> None:
    from feedrig.optimisers import budget_limits, tune

    calls: list[Gains] = []

    def counting(gains: list[Gains]) -> list[Any]:
        calls.extend(gains)
        return scalar_evaluator(toy_fitness)(gains)

    res = tune(counting, alg, seed=3, population=10, **budget_limits(97))
    assert res.evaluations == len(calls) == len(res.records) == 97
    assert res.stop_reason == "evaluation budget"
    assert res.history[-1].evaluations == 97
    assert res.best_fitness == max(r.fitness for r in res.records)
    assert res.best_gains == max(res.records, key=lambda r: r.fitness).gains


@pytest.mark.unit
def test_whole_generations_keep_the_paper_studys_rule() -> None:
    """whole_generations: the AGA ends at the last whole generation that fits (as before the
    driver held the budget), and the run up to there is the budget-exact run's, bit for bit."""
    from feedrig.optimisers import budget_limits, tune

    ev = scalar_evaluator(toy_fitness)
    whole = tune(ev, "aga", seed=3, population=10, whole_generations=True, **budget_limits(97))
    exact = tune(ev, "aga", seed=3, population=10, **budget_limits(97))
    assert whole.evaluations <= 97 and whole.evaluations + 10 > 97 and whole.stop_reason == "evaluation budget"
    assert exact.evaluations == 97
    n = whole.evaluations
    assert [(r.gains, r.fitness) for r in exact.records[:n]] == [(r.gains, r.fitness) for r in whole.records]
    assert exact.history[:len(whole.history)] == whole.history
    # a generation limit that binds first: the same run either way
    a = run_optimiser(AGA(SPACE, np.random.default_rng(1), AGAConfig(population=10, generations=4,
                                                                      max_evaluations=50)), ev)
    b = run_optimiser(AGA(SPACE, np.random.default_rng(1), AGAConfig(population=10, generations=4,
                                                                      max_evaluations=50,
                                                                      whole_generations=True)), ev)
    assert a.stop_reason == b.stop_reason == "generation limit" and a.history == b.history


# ---- on a rig: tune, compare, reproduce from Python ------------------------------------------------


@pytest.fixture(scope="module")
def rigid() -> Any:
    from feedrig.tuning import RigEvaluator

    with RigEvaluator("paper-rigid", "linked", workers=1) as ev:
        yield ev


@pytest.mark.rig
def test_user_optimiser_through_tune_and_compare_in_python(rigid: Any) -> None:
    from feedrig.optimisers import compare_algorithms, tune

    res = tune(rigid, RandomSearch, seed=2, population=8, generations=1000, max_evaluations=30)
    assert res.optimiser == "random-search" and res.evaluations == 30 and res.stop_reason == "evaluation budget"
    assert res.best_fitness > 0.0 and res.best_gains is not None
    # a ready-made object (its own Generator)
    obj = RandomSearch(SPACE, np.random.default_rng(2), population=8)
    res2 = tune(rigid, obj, max_evaluations=30)
    assert res2.evaluations == 30 and res2.best_fitness == res.best_fitness
    runs = compare_algorithms(rigid, ["aga", RandomSearch], [0, 1], 30, population=8)
    assert list(runs) == ["aga", f"{__name__}:RandomSearch"]
    assert [r.evaluations for rs in runs.values() for r in rs] == [30] * 4
    with pytest.raises(ValueError, match="runs once"):
        compare_algorithms(rigid, [obj], [0, 1], 30)


@pytest.mark.rig
def test_reproduce_study_takes_a_user_optimiser(tmp_path: Path) -> None:
    from feedrig.reproduce import QUICK, ReproduceConfig, check_optimisers
    from feedrig.reproduce.studies import study_optimisers

    cfg = ReproduceConfig(**{**QUICK, "algorithms": ("ga", RandomSearch)})
    check_optimisers(cfg)
    res = study_optimisers(cfg)
    label = f"{__name__}:RandomSearch"
    assert res["algorithms"] == ["ga", label]
    ours = [r for r in res["runs"] if r["algorithm"] == label]
    assert len(ours) == cfg.seeds and all(r["evaluations"] == cfg.budget for r in ours)
    # the GA keeps the paper study's whole generations: never over, short by less than one
    ga = [r["evaluations"] for r in res["runs"] if r["algorithm"] == "ga"]
    assert all(cfg.budget - cfg.population < e <= cfg.budget for e in ga), ga
    with pytest.raises(OptimiserContractError, match="tell"):
        check_optimisers(ReproduceConfig(**{**QUICK, "algorithms": ("ga", MissingTell)}))


# ---- objectives ----------------------------------------------------------------------------------


@pytest.mark.rig
def test_every_step_metric_is_kept_and_a_run_can_be_rescored(rigid: Any) -> None:
    from feedrig.metrics import step_metrics
    from feedrig.optim import PAPER_TABLE3
    from feedrig.rigset import STEP_METRIC_KEYS, rescore, row_step_metrics

    tr = rigid.traces(PAPER_TABLE3["aga_rigid_flexible"])[0].trace
    m = step_metrics(tr.t_s, tr["ref_m"], tr["encoder_m"], tr.channels.get("i_meas_a"), step_start_s=0.0,
                     amplitude_m=0.1)
    assert tuple(m) == STEP_METRIC_KEYS  # every key, in step_metrics' order
    r = rigid.score(PAPER_TABLE3["aga_rigid_flexible"])
    row = r.metrics["loads"][0]
    assert _bits(row_step_metrics(row)) == _bits(m)
    assert row["step_fitness"] == row["fitness"] == r.fitness
    assert rescore(r.metrics, lambda mm: mm["fitness"]) == r.fitness
    assert rescore(r.metrics, itae_objective) == itae_objective(m)


@pytest.mark.rig
def test_user_objective_is_bit_for_bit_on_the_batch_and_python_paths() -> None:
    from feedrig.optim import PAPER_TABLE3
    from feedrig.rigset import rescore
    from feedrig.tuning import RigEvaluator

    rng = np.random.default_rng(7)
    gains = list(PAPER_TABLE3.values()) + [SPACE.from_unit(u) for u in SPACE.sample_unit(rng, 12)]
    got = []
    for native in (True, False):
        with RigEvaluator("paper-flexible", "linked", workers=2 if native else 1, native_batch=native,
                          objective=itae_objective) as ev:
            assert ev.native_batch is native
            got.append(ev.evaluate(gains))
            assert ev.describe()["objective"] == f"{__name__}:itae_objective"
    a, b = got
    assert any(r.reason for r in a) and any(not r.reason for r in a)
    for x, y in zip(a, b):
        assert x.reason == y.reason and _bits(x.fitness) == _bits(y.fitness)
        assert _bits(dict(x.metrics)) == _bits(dict(y.metrics))
        if not x.reason:
            assert x.fitness == rescore(x.metrics, itae_objective) != x.metrics["loads"][0]["step_fitness"]


@pytest.mark.unit
def test_objective_must_return_a_fitness() -> None:
    from feedrig.plugins import objective_fitness, resolve_objective

    m = {"overshoot_pct": 1.0}
    assert objective_fitness(small_overshoot, m) == 0.5
    for bad, why in ((lambda _: -1.0, "finite and >= 0"), (lambda _: math.nan, "finite and >= 0"),
                     (lambda _: "1", "returned a str")):
        with pytest.raises(ValueError, match=why):
            objective_fitness(bad, m)
    with pytest.raises(ValueError, match="not a callable"):
        resolve_objective("math:pi")


@pytest.mark.rig
def test_user_objective_changes_the_result() -> None:
    """Rewarding only a small overshoot gives a best with less overshoot than the paper's fitness
    (paper-flexible, seed 1: 11.4 % with the paper's fitness, 0 with this one), at the cost of the
    paper's fitness (the same AGA run, the same first generation)."""
    from feedrig.optimisers import tune
    from feedrig.tuning import RigEvaluator

    runs = []
    for objective in (None, small_overshoot):
        with RigEvaluator("paper-flexible", "linked", workers=1, objective=objective) as ev:
            runs.append(tune(ev, "aga", seed=1, population=10, generations=4))
    paper, ours = (r.best_record.metrics["loads"][0] for r in runs)  # type: ignore[union-attr]
    assert ours["overshoot_pct"] < paper["overshoot_pct"] and paper["overshoot_pct"] > 1.0, (ours, paper)
    assert runs[1].best_fitness == 1.0 / (1.0 + ours["overshoot_pct"])
    assert runs[0].best_fitness == paper["step_fitness"] > ours["step_fitness"]  # the paper's fitness traded off
    assert runs[0].records[0].gains == runs[1].records[0].gains  # the same seed, the same first generation


# ---- the command line ----------------------------------------------------------------------------


def _cli(args: list[str], tmp_path: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), *filter(None, [env.get("PYTHONPATH")])])
    return subprocess.run([sys.executable, "-m", "feedrig", *args], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=300)


@pytest.mark.rig
def test_cli_tune_and_compare_with_a_user_optimiser_and_objective(tmp_path: Path) -> None:
    p = _cli(["tune", "--rig", "paper-rigid", "--algorithm", "test_plugins:RandomSearch", "--population", "8",
              "--generations", "50", "--max-evaluations", "30", "--workers", "1", "--json", "--no-plots",
              "--out", str(tmp_path / "tune")], tmp_path)
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    assert r["algorithm"] == "test_plugins:RandomSearch" and r["budget"] == r["evaluations"] == 30
    assert r["stop_reason"] == "evaluation budget"
    hist = json.loads((tmp_path / "tune" / "history.json").read_text())
    assert len(hist["evaluations"]) == 30 and "itae" in hist["evaluations"][0]["metrics"]["loads"][0]

    p = _cli(["compare", "--rig", "paper-rigid", "--algorithms", "aga,test_plugins:RandomSearch", "--runs", "2",
              "--budget", "30", "--population", "8", "--workers", "1", "--objective", "test_plugins:small_overshoot",
              "--bootstrap-resamples", "100", "--json", "--no-plots", "--out", str(tmp_path / "cmp")], tmp_path)
    assert p.returncode == 0, p.stderr
    c = json.loads(p.stdout)
    assert c["algorithms"] == ["aga", "test_plugins:RandomSearch"]
    assert c["evaluations"] == {"aga": [30, 30], "test_plugins:RandomSearch": [30, 30]}
    assert c["objective"] == "test_plugins:small_overshoot"
    assert all(0.0 < f <= 1.0 for v in c["best_fitness"].values() for f in v)  # 1 / (1 + overshoot)


@pytest.mark.unit
@pytest.mark.parametrize("argv, flag, why", [
    (["tune", "--algorithm", "no_such_module_x:Foo"], "--algorithm", "cannot import module 'no_such_module_x'"),
    (["tune", "--algorithm", "test_plugins:Nope"], "--algorithm", "has no 'Nope'"),
    (["tune", "--algorithm", "test_plugins:MissingTell"], "--algorithm", "tell(fitnesses)"),
    (["compare", "--algorithms", "aga,test_plugins:Nope", "--runs", "2"], "--algorithms", "has no 'Nope'"),
    (["tune", "--objective", "no_such_module_x:f"], "--objective", "cannot import module"),
    (["compare", "--objective", "test_plugins:RandomSearch_nope"], "--objective", "has no"),
])
def test_cli_bad_plugin_is_a_usage_error(argv: list[str], flag: str, why: str, monkeypatch: pytest.MonkeyPatch,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    from feedrig.cli import main

    monkeypatch.syspath_prepend(str(HERE))
    code = main([*argv, "--rig", "paper-rigid"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert flag in err and why in err, err
