"""feedrig compare: several tuning algorithms over N seeds at the same
evaluation budget; statistics of the best fitness against the first algorithm:
the paired Wilcoxon signed-rank test (every algorithm runs the same seeds),
both tails, bootstrap intervals of the mean and median difference, effect sizes
(Vargha-Delaney A12, Cliff's delta) -- :mod:`feedrig.stats`, docs/research.md."""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path
from typing import Any

from feedrig.cli import Interrupted, RunFailed, UsageError, add_common, emit
from feedrig.commands._common import interrupt_info, run_record, signals_ignored
from feedrig.commands.tune_run import float_arg, int_arg
from feedrig.commands.tune import (
    add_tuning_options,
    check_tuning_args,
    evaluator_from_args,
    plugin_algorithm,
    progress_bar,
    show_progress,
    user_objective,
)

__all__ = ["add_parser", "run"]


def _runs(s: str) -> int:
    n = int_arg("--runs", 1, 10_000)(s)
    if n < 2:
        raise UsageError(f"--runs: must be at least 2 (got {n}): the standard deviation and the "
                         "Mann-Whitney U test of the best fitness are undefined for one run per algorithm")
    return n


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("compare", help="compare tuning algorithms over several seeds at one evaluation budget")
    p.add_argument("--runs", type=_runs, default=10, metavar="N",
                   help="seeds per algorithm: --seed, --seed + 1, ... (default 10; at least 2: the standard "
                        "deviation and the Mann-Whitney U test are undefined for one run)")
    p.add_argument("--algorithms", default="aga,ga,cmaes,de", metavar="A,B,...",
                   help="algorithms to compare, the first is the reference of the tests (default aga,ga,cmaes,de); "
                        "besides the built-in ones MODULE:NAME, your own optimiser's class or factory "
                        "(docs/research.md, 'Your own optimiser')")
    p.add_argument("--objective", default=None, metavar="paper|MODULE:NAME",
                   help="paper: the paper's fitness of one step (default); MODULE:NAME: your own objective, a "
                        "function of the step metrics dict returning the fitness (docs/research.md)")
    p.add_argument("--budget", type=int_arg("--budget", 1, 10**9), default=None, metavar="EVALS",
                   help="evaluations per run for every algorithm (default population x (generations + 1))")
    p.add_argument("--reach", type=float_arg("--reach"), default=None, metavar="F",
                   help="count the runs whose best fitness reaches F (default: the median of all runs' best "
                        "fitness, so the counts tell the algorithms apart; the count at the fitness of the "
                        "paper's AGA gains, Table 3, is reported beside it)")
    p.add_argument("--bootstrap-resamples", type=int_arg("--bootstrap-resamples", 100, 10**7), default=9999,
                   metavar="N", help="resamples of the bootstrap confidence intervals (default 9999; seeded by --seed)")
    add_tuning_options(p)
    add_common(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from feedrig.optim import PAPER_TABLE3
    from feedrig.tuning import (
        ALGORITHMS,
        DEFAULT_POPULATION,
        budget_limits,
        compare_stats,
        default_budget,
        make_optimiser,
        space_dict,
        tune,
    )
    from feedrig.provenance import copy_rig_file
    from feedrig.rig import resolve_rig
    from feedrig.stats import compare_to_reference, discriminating_reach
    from feedrig.tuning_outputs import default_run_dir, plot_compare, write_json

    algs = [a.strip() for a in args.algorithms.split(",") if a.strip()]
    if not algs:
        raise UsageError("--algorithms: give at least one algorithm")
    bad = [a for a in algs if a not in ALGORITHMS and ":" not in a]
    if bad:
        raise UsageError(f"--algorithms: unknown {', '.join(bad)} (known: {', '.join(ALGORITHMS)}, or MODULE:NAME "
                         "of your own optimiser)")
    if len(set(algs)) != len(algs):
        raise UsageError(f"--algorithms: an algorithm is given twice ({args.algorithms})")
    plugins = {a: plugin_algorithm("--algorithms", a) for a in algs if ":" in a}
    if args.objective is not None and args.objective != "paper":
        if ":" not in args.objective:
            raise UsageError(f"--objective: must be paper or MODULE:NAME of your own objective (got "
                             f"{args.objective!r}; the commissioning objective is feedrig tune's)")
        args._user_objective = user_objective("--objective", args.objective)
    check_tuning_args(args)
    budget = args.budget if args.budget is not None else default_budget(args.population, args.generations)
    # every algorithm gets the same budget; the generation limit is set so
    # that it never binds before the budget does
    limits = budget_limits(budget)
    for a in algs:
        n = args.population or DEFAULT_POPULATION.get(a, 50)
        try:
            make_optimiser(plugins.get(a, a), args.space, np.random.default_rng(0), population=args.population,
                           **limits)
        except (ValueError, TypeError) as e:
            where = f"--algorithms {a}" if a in plugins else a
            raise UsageError(f"{where}: {e} (budget {budget}, population {n})") from None
    out = Path(args.out) if args.out else default_run_dir("compare", args.seed)
    seeds = [args.seed + i for i in range(args.runs)]
    per_run: list[dict[str, Any]] = []
    curves: dict[str, list[list[tuple[int, float]]]] = {a: [] for a in algs}
    t0 = time.perf_counter()
    with evaluator_from_args(args) as ev:
        try:  # an interrupt saves the runs so far (_save_interrupted)
            ev.start()
            paper_reach = ev.score(PAPER_TABLE3["aga_rigid_flexible"]).fitness
            with progress_bar(show_progress(args), len(algs) * len(seeds), "compare") as bar:
                for a in algs:
                    for s in seeds:
                        res = tune(ev, plugins.get(a, a), seed=s, space=args.space, population=args.population,
                                   **limits)
                        per_run.append({"algorithm": a, "seed": s, "best_fitness": res.best_fitness,
                                        "evaluations": res.evaluations, "generations": len(res.history),
                                        "stop_reason": res.stop_reason,
                                        "best_gains": res.best_gains.as_dict() if res.best_gains else None})
                        curves[a].append([(h.evaluations, h.best_fitness) for h in res.history])
                        if bar.bar is not None:
                            bar.bar.update(1)
                            bar.bar.set_postfix_str(f"{a} seed {s} best {res.best_fitness:.4g}", refresh=False)
        except KeyboardInterrupt as e:
            with signals_ignored():
                payload = _save_interrupted(out, args, e, algs, seeds, budget, per_run)
            raise Interrupted(int(getattr(e, "signum", 2)), payload) from None
        info = ev.describe()
        rig_runs = ev.rig_runs
    wall = time.perf_counter() - t0
    best = {a: [r["best_fitness"] for r in per_run if r["algorithm"] == a] for a in algs}
    reach = args.reach if args.reach is not None else discriminating_reach(best)
    stats = compare_stats(best, reach)
    # every algorithm ran the same seeds (the same first generation): the runs are paired
    tests = compare_to_reference(best, {a: seeds for a in algs}, algs[0], np.random.default_rng(args.seed),
                                 resamples=args.bootstrap_resamples)
    for a in algs:
        st = stats[a]
        st.pop("u_statistic_vs_first", None)
        st["reached_paper_aga"] = sum(1 for v in best[a] if v >= paper_reach)
        vs = tests.get(a)
        st["vs_first"] = vs
        st["p_value_vs_first"] = None if vs is None else vs["p_two_sided"]
        st["test_vs_first"] = None if vs is None else vs["test"]
    result: dict[str, Any] = {
        "algorithms": algs, "reference": algs[0], "runs": args.runs, "seeds": seeds, "budget": budget,
        "population": args.population, "objective": info.get("objective", "paper"), "reach_fitness": reach,
        "reach_rule": "given (--reach)" if args.reach is not None else "median of all runs' best fitness",
        "paper_aga_fitness": paper_reach, "stats": stats, "best_fitness": best,
        "evaluations": {a: [r["evaluations"] for r in per_run if r["algorithm"] == a] for a in algs},
        "rig": info["rig"], "link": args.link, "payloads_kg": info["payloads_kg"], "combine": args.combine,
        "envelope": info["envelope"], "space": space_dict(args.space), "rig_runs": rig_runs, "wall_s": wall,
        "run_dir": str(out),
    }
    out.mkdir(parents=True, exist_ok=True)
    rig_file = copy_rig_file(resolve_rig(args.rig), out)
    result["rig_file"] = rig_file
    rec = run_record(args, {"kind": "compare", "budget": budget, "seeds": seeds, "envelope": info["envelope"],
                            "space": result["space"], "payloads_kg": info["payloads_kg"], "rig_file": rig_file})
    for k in ("space", "travel_window", "payloads"):
        rec["arguments"].pop(k, None)
    write_json(out / "run.json", rec)
    _write_runs(out, per_run)
    _write_histories(out, algs, seeds, curves)
    plots = not getattr(args, "no_plots", False)
    result["files"] = ["run.json", "rig.toml", "compare_runs.csv", "compare_runs.json", "compare_histories.csv",
                       *(["compare.png"] if plots else []), "result.json"]
    write_json(out / "result.json", result)
    if plots:  # the figure once the result is written (matplotlib is imported only here)
        plot_compare(best, curves, out / "compare.png", reach=reach,
                     title=f"{info['rig']}: best fitness over {args.runs} seeds, {budget} evaluations")
    lines = [f"{'algorithm':<10} {'mean':>10} {'std':>10} {'median':>10} {'min':>10} {'max':>10} "
             f"{'reached':>8} {'p vs ' + algs[0]:>10} {'p better':>9} {'A12':>6} {'mean diff [95 % CI]':>34}"]
    for a in algs:
        st = stats[a]
        vs = st["vs_first"]
        if vs is None:
            p = pb = e = ci = "-"
        else:
            p, pb, e = f"{vs['p_two_sided']:.3g}", f"{vs['p_greater']:.3g}", f"{vs['a12']:.2f}"
            lo, hi = vs["mean_difference_ci"]
            ci = f"{vs['mean_difference']:.4g} [{lo:.4g}, {hi:.4g}]"
        lines.append(f"{a:<10} {st['mean']:>10.4g} {st['std']:>10.4g} {st['median']:>10.4g} {st['min']:>10.4g} "
                     f"{st['max']:>10.4g} {st['reached']:>3}/{st['runs']:<4} {p:>10} {pb:>9} {e:>6} {ci:>34}")
    lines.append(f"tests against {algs[0]}: Wilcoxon signed-rank, paired by seed (two-sided; 'p better': "
                 f"one-sided, the algorithm better); A12: P(a run beats {algs[0]}'s)")
    lines.append(f"budget {budget} evaluations per run; reach = F >= {reach:.4g} ({result['reach_rule']}); "
                 f"run folder: {out}")
    if all(max(v) <= 0.0 for v in best.values()):
        if not args.json:
            emit(args, result, "\n".join(lines))
        raise RunFailed("no feasible gain set in any run", result)
    emit(args, result, "\n".join(lines))
    return 0


def _save_interrupted(out: Path, args: argparse.Namespace, e: BaseException, algs: list[str],
                      seeds: list[int], budget: int, per_run: list[dict[str, Any]]) -> dict[str, Any]:
    """The run folder of an interrupted compare: run.json (state interrupted, signal, reason),
    compare_runs.csv / compare_runs.json with every run that finished and the run in progress
    (``"interrupted": true``, its evaluations so far and best so far), result.json."""
    from feedrig.tuning_outputs import write_json

    runs = list(per_run)
    part = getattr(e, "result", None)
    if part is not None:
        done = {(r["algorithm"], r["seed"]) for r in runs}
        todo = [(a, s) for a in algs for s in seeds if (a, s) not in done]
        a, s = todo[0] if todo else ("?", -1)
        runs.append({"algorithm": a, "seed": s, "best_fitness": part.best_fitness, "evaluations": part.evaluations,
                     "generations": len(part.history), "stop_reason": "interrupted",
                     "best_gains": part.best_gains.as_dict() if part.best_gains else None, "interrupted": True})
    out.mkdir(parents=True, exist_ok=True)
    intr = interrupt_info(e, out, finished_runs=len(per_run), planned_runs=len(algs) * len(seeds))
    rec = run_record(args, {"kind": "compare", "state": "interrupted", "interrupted": intr, "budget": budget,
                            "seeds": seeds})
    for k in ("space", "travel_window", "payloads"):
        rec["arguments"].pop(k, None)
    write_json(out / "run.json", rec)
    _write_runs(out, runs)
    best = max((r for r in runs if r["best_gains"]), key=lambda r: r["best_fitness"], default=None)
    result = {"state": "interrupted", "interrupted": intr, "algorithms": algs, "seeds": seeds, "budget": budget,
              "runs": runs, "best_so_far": best, "run_dir": str(out),
              "files": ["run.json", "compare_runs.csv", "compare_runs.json", "result.json"]}
    write_json(out / "result.json", result)
    if not args.json:
        sys.stdout.write(f"compare interrupted ({intr['reason']}) after {len(per_run)} of {len(algs) * len(seeds)} "
                         f"runs\nrun folder: {out}\n")
        sys.stdout.flush()
    return result


def _write_histories(out: Path, algs: list[str], seeds: list[int],
                     curves: dict[str, list[list[tuple[int, float]]]]) -> None:
    """Every run's convergence: the best fitness so far after each generation."""
    with open(out / "compare_histories.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["algorithm", "seed", "generation", "evaluations", "best_fitness"])
        for a in algs:
            for s, curve in zip(seeds, curves[a]):
                for g, (n, fit) in enumerate(curve):
                    w.writerow([a, s, g, n, repr(float(fit))])


def _write_runs(out: Path, per_run: list[dict[str, Any]]) -> None:
    from feedrig.tuning_outputs import write_json

    with open(out / "compare_runs.csv", "w", newline="") as f:
        cols = ["algorithm", "seed", "best_fitness", "evaluations", "generations", "stop_reason",
                "ki", "ti_s", "kv", "tv_s", "kp"]
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for r in per_run:
            row = {k: r[k] for k in cols[:6]}
            row["best_fitness"] = repr(float(r["best_fitness"]))
            row.update(r["best_gains"] or {})
            w.writerow(row)
    write_json(out / "compare_runs.json", per_run)
