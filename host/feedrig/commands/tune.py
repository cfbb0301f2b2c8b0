"""feedrig tune: tune the five gains on a rig (the paper's AGA or a baseline),
inside a safety envelope, on one or several payloads, on several worker rigs."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any, Callable

from feedrig.cli import (RunFailed, UsageError, add_common, emit, float_option,
                         parse_float_list)
from feedrig.commands._common import EvalLog, run_record
from feedrig.commands.tune_run import (float_arg, int_arg, interrupted_tune, progress_bar, show_progress, tune_text,
                                      write_run_state)

__all__ = ["add_parser", "run", "add_tuning_options", "evaluator_from_args", "space_from_args",
           "check_tuning_args", "progress_bar", "plugin_algorithm", "user_objective"]


def plugin_algorithm(flag: str, spec: str) -> Any:
    """``--algorithm``/``--algorithms``' ``module:name``: the optimiser's class or factory,
    imported now; UsageError (exit 2) naming the flag and what failed."""
    from feedrig.optimisers import resolve_algorithm

    try:
        return resolve_algorithm(spec)
    except ValueError as e:
        raise UsageError(f"{flag}: {e}") from None


def user_objective(flag: str, spec: str) -> Any:
    """``--objective module:name``: the objective callable, imported now; UsageError naming the flag."""
    from feedrig.plugins import resolve_objective

    try:
        return resolve_objective(spec)
    except ValueError as e:
        raise UsageError(f"{flag}: {e}") from None


def add_tuning_options(p: argparse.ArgumentParser) -> None:
    """The options tune and compare share: the search, the test, the rigs, the envelope."""
    from feedrig.tuning import ALGORITHMS

    g = p.add_argument_group("search")
    g.add_argument("--population", type=int_arg("--population", 4, 100_000), default=None, metavar="N",
                   help="population (AGA/GA/DE: default 50; CMA-ES lambda: default 8); at least 4")
    g.add_argument("--generations", type=int_arg("--generations", 0, 1_000_000), default=100, metavar="G",
                   help="generations (default 100); also sets the evaluation budget, the same for every "
                        "algorithm: population x (G + 1) with the AGA's population (50 unless --population), "
                        "5050 for the defaults; CMA-ES (lambda 8) runs the generations that use that budget")
    g.add_argument("--range", action="append", default=[], metavar="GENE=LOW:HIGH", dest="ranges",
                   help="search range of one gene (ki, ti_s, kv, tv_s, kp); repeatable; defaults: docs/tuning.md")
    t = p.add_argument_group("test and rigs")
    t.add_argument("--amplitude", type=float_option("--amplitude", -10.0, 10.0, nonzero=True, unit="m"), default=None,
                   metavar="M", help="step height [m] (default 0.1; the paper objective's one step)")
    t.add_argument("--duration", type=float_arg("--duration", positive=True, hi=100.0), default=None, metavar="S",
                   help="recorded length [s] (default 0.1; commissioning: every test's, default per move)")
    t.add_argument("--loads", default=None, metavar="KG,KG,...",
                   help="score every candidate on each payload [kg] (one rig each) and combine")
    t.add_argument("--combine", default="worst", metavar="worst|mean",
                   help="how payloads combine: worst (min fitness, default) or mean")
    t.add_argument("--workers", type=int_arg("--workers", 1, 1024), default=None, metavar="N",
                   help="evaluating processes: this one and N - 1 workers, each with its own rig(s) over the chosen link "
                        "(default: one per core; --link can allows only 1, with a single load)")
    e = p.add_argument_group("safety envelope (pushed to the drive before the trials)")
    e.add_argument("--travel-m", default=None, metavar="MIN,MAX",
                   help="travel window [m] (default: the rig's, else [-0.05, amplitude + 0.05])")
    e.add_argument("--current-limit-a", type=float_arg("--current-limit-a", positive=True, allow_inf=True),
                   default=None, metavar="A",
                   help="over-current trip [A] ('off' for none; default: the rig's, else 1.5 x its current limit, else off)")
    e.add_argument("--following-error-m", type=float_arg("--following-error-m", positive=True), default=None,
                   metavar="M", help="following-error trip [m] (default: the rig's, else |amplitude| + 0.05)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar even on a terminal")
    p.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="score the evaluations on a Dask cluster: the scheduler's tcp://HOST:PORT or its scheduler "
                        "file (.json); the same result as a local run for the same seed (docs/tuning.md)")
    p.add_argument("--no-plots", action="store_true",
                   help="draw no figures (the run folder's data files and result.json only; matplotlib is not imported)")
    _ = ALGORITHMS


def space_from_args(args: argparse.Namespace) -> Any:
    from feedrig.tuning import parse_range, space_with_ranges

    try:
        ranges = [parse_range(r) for r in args.ranges]
    except ValueError as e:
        raise UsageError(str(e)) from None
    names = [r[0] for r in ranges]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise UsageError(f"--range: gene given twice: {', '.join(dup)}")
    try:
        base = None
        if getattr(args, "objective_resolved", "paper") == "commissioning" and not getattr(args, "no_feedforward", None):
            from feedrig.optim import FFGainSpace

            base = FFGainSpace()  # the commissioning objective tunes the feedforward too
        return space_with_ranges(ranges, base)
    except ValueError as e:
        raise UsageError(f"--range: {e}") from None


def _loads(args: argparse.Namespace) -> list[float | None]:
    if args.loads is None:
        return [args.load_kg]
    if args.load_kg is not None:
        raise UsageError("give --load-kg or --loads, not both")
    vals = parse_float_list(args.loads, "--loads")
    for v in vals:
        if not 0.0 <= v <= 1000.0:
            raise UsageError(f"--loads: each payload must be in [0, 1000] kg (got {v:g})")
    if len(set(vals)) != len(vals):
        raise UsageError(f"--loads: a payload is given twice ({args.loads})")
    return list(vals)


def check_tuning_args(args: argparse.Namespace) -> None:
    from feedrig.tuning import COMBINES

    # the paper objective's step: 0.1 m for 0.1 s unless given (None tells "not given" apart for
    # the commissioning objective, which has its own moves)
    args.amplitude_given = args.amplitude is not None
    if args.amplitude is None:
        args.amplitude = 0.1
    if args.duration is None and getattr(args, "objective_resolved", "paper") != "commissioning":
        args.duration = 0.1

    if args.combine not in COMBINES:
        raise UsageError(f"--combine: must be worst or mean (got {args.combine!r})")
    if args.amplitude == 0.0 or abs(args.amplitude) > 10.0:
        raise UsageError(f"--amplitude: must be non-zero and at most 10 m (got {args.amplitude:g})")
    if args.travel_m is not None:
        lo, hi = parse_float_list(args.travel_m, "--travel-m", 2)
        if not lo < hi:
            raise UsageError(f"--travel-m: MIN must be below MAX (got {lo:g} >= {hi:g})")
        args.travel_window = (lo, hi)
    else:
        args.travel_window = None
    args.payloads = _loads(args)
    args.space = space_from_args(args)
    from feedrig.tuning import check_link_pairs, default_workers

    workers = args.workers if args.workers is not None else (1 if args.link == "can" else default_workers())
    try:
        check_link_pairs(args.link, workers, len(args.payloads))
    except ValueError as e:
        raise UsageError(str(e)) from None
    check_dask(args)


def evaluator_from_args(args: argparse.Namespace) -> Any:
    from feedrig.tuning import RigEvaluator

    try:
        return RigEvaluator(args.rig, args.link, loads=args.payloads, combine=args.combine,
                            amplitude_m=args.amplitude, duration_s=args.duration, seed=args.seed,
                            workers=args.workers, travel_m=args.travel_window,
                            current_limit_a=args.current_limit_a, following_error_m=args.following_error_m,
                            dask=getattr(args, "dask", None), objective=getattr(args, "_user_objective", None))
    except ValueError as e:
        raise UsageError(str(e)) from None


def check_dask(args: argparse.Namespace) -> Any:
    """--dask ADDRESS, checked by connecting now: an unreachable scheduler is bad input (exit 2)."""
    address = getattr(args, "dask", None)
    if address is None:
        return None
    if args.link != "linked" and args.link != "lcm":
        raise UsageError(f"--dask: the linked or LCM link only (got --link {args.link}: a CAN rig is one drive "
                         "on one interface)")
    from feedrig.distributed import connect

    try:
        connect(address).close()  # reachable now (the evaluator connects again when it starts)
    except ValueError as e:
        raise UsageError(str(e)) from None
    return address


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("tune", help="tune the five servo gains on a rig (AGA, GA, CMA-ES, DE)")
    p.add_argument("--algorithm", default="aga", metavar="aga|aga-prose|ga|cmaes|de|MODULE:NAME",
                   help="aga (the paper's printed AGA, default), aga-prose, ga, cmaes, de, or MODULE:NAME: your own "
                        "optimiser's class or factory, imported from PYTHONPATH (docs/research.md, 'Your own "
                        "optimiser')")
    p.add_argument("--target-fitness", type=float_arg("--target-fitness"), default=None, metavar="F",
                   help="stop once the best fitness reaches F")
    p.add_argument("--max-evaluations", type=int_arg("--max-evaluations", 1, 10**9), default=None, metavar="N",
                   help="the evaluation budget: never evaluate more than N gain sets, whatever the algorithm "
                        "(default population x (generations + 1), as feedrig compare)")
    p.add_argument("--resume", default=None, metavar="DIR",
                   help="continue the interrupted tune in run folder DIR (its settings from DIR/run.json; only "
                        "--json, --no-progress and --workers may be given with it): the same result as an "
                        "uninterrupted run")
    add_tuning_options(p)
    from feedrig.commands.tune_commissioning import add_commissioning_options

    add_commissioning_options(p)
    add_common(p)
    p.set_defaults(func=run)


#: the options that may come with --resume (they do not change the result)
RESUME_OPTIONS = ("--resume", "--json", "--no-progress", "--workers")


def _resume_args(args: argparse.Namespace) -> argparse.Namespace:
    """The arguments of the interrupted tune in --resume DIR (its run.json), with this call's
    --json / --no-progress / --workers; UsageError (exit 2) when DIR holds no interrupted tune."""
    import json

    from feedrig.cli import build_parser

    d = Path(args.resume)
    given = [t.split("=", 1)[0] for t in getattr(args, "_argv", []) if t.startswith("--")]
    extra = [t for t in given if t not in RESUME_OPTIONS]
    if extra:
        raise UsageError(f"--resume: the settings come from {d / 'run.json'}; only {', '.join(RESUME_OPTIONS[1:])} "
                         f"may be given with it (got {extra[0]})")
    try:
        rec = json.loads((d / "run.json").read_text())
    except FileNotFoundError:
        raise UsageError(f"--resume: {d} holds no run.json (not a tune's run folder)") from None
    except (OSError, ValueError) as e:
        raise UsageError(f"--resume: {d / 'run.json'}: {e}") from None
    if rec.get("kind") != "tune" or not isinstance(rec.get("argv"), list):
        raise UsageError(f"--resume: {d} is not the run folder of a feedrig tune")
    if rec.get("state") not in ("interrupted", "running"):
        raise UsageError(f"--resume: the tune in {d} has finished (state {rec.get('state', 'complete')}); "
                         "nothing to resume")
    old: list[str] = []
    it = iter(rec["argv"])
    for t in it:
        key = t.split("=", 1)[0]
        if key in ("--json", "--no-progress"):
            continue
        if key in ("--out", "--resume", "--workers"):
            if "=" not in t:
                next(it, None)
            continue
        old.append(t)
    new = list(old) + ["--out", str(d)]
    if args.json:
        new.append("--json")
    if args.no_progress:
        new.append("--no-progress")
    if args.workers is not None:
        new += ["--workers", str(args.workers)]
    try:
        res = build_parser().parse_args(new)
    except UsageError as e:
        raise UsageError(f"--resume: the recorded arguments of {d} no longer parse: {e}") from None
    res._argv = new
    res.resumed_from = {"run_dir": str(d), "interrupted": rec.get("interrupted"), "previous_argv": rec["argv"]}
    return res


def _objective(args: argparse.Namespace) -> str:
    """--objective, else paper on the paper's rigs and commissioning elsewhere; the commissioning
    options refused with the paper objective."""
    from feedrig import _native
    from feedrig.commands.tune_commissioning import given_commissioning_options
    from feedrig.commissioning import OBJECTIVES, default_objective
    from feedrig.rig import resolve_rig

    from feedrig.plugins import is_plugin_name

    if is_plugin_name(args.objective):
        args._user_objective = user_objective("--objective", args.objective)
        obj = "user"
    elif args.objective is not None and args.objective not in OBJECTIVES:
        raise UsageError(f"--objective: must be paper, commissioning or MODULE:NAME of your own objective "
                         f"(got {args.objective!r})")
    else:
        obj = args.objective
    if obj is None:
        try:
            name = str(_native.rig_info(str(resolve_rig(args.rig)), None)["name"])
        except Exception as e:  # a rig file that does not load: the usual refusal names it
            raise UsageError(f"--rig: {e}") from None
        obj = default_objective(name)
    if obj in ("paper", "user"):
        extra = given_commissioning_options(args)
        if extra:
            what = "the paper's fitness" if obj == "paper" else "your objective"
            raise UsageError(f"{extra[0]}: an option of the commissioning objective (--objective commissioning; "
                             f"the {obj} objective is {what} of one step)")
    return obj


def _report(gains: Any, score: Any, loads: list[Any]) -> dict[str, Any]:
    return {"gains": gains.as_dict(), "fitness": score.fitness, "reason": score.reason,
            "loads": [dict(lt.report) for lt in loads]}


def run(args: argparse.Namespace) -> int:
    from feedrig.optim import PAPER_TABLE3
    from feedrig.plugins import is_plugin_name
    from feedrig.tuning import ALGORITHMS, DEFAULT_POPULATION, budget_limits, default_budget, make_optimiser, space_dict
    from feedrig.tuning_outputs import default_run_dir

    if args.resume is not None:
        args = _resume_args(args)

    if is_plugin_name(args.algorithm):
        algorithm: Any = plugin_algorithm("--algorithm", args.algorithm)
    elif args.algorithm not in ALGORITHMS:
        raise UsageError(f"--algorithm: must be one of {', '.join(ALGORITHMS)} or MODULE:NAME of your own "
                         f"optimiser (got {args.algorithm!r})")
    else:
        algorithm = args.algorithm
    args.objective_resolved = _objective(args)
    check_tuning_args(args)
    if args.objective_resolved == "commissioning" and args.amplitude_given:
        raise UsageError("--amplitude: the paper objective's one step; the commissioning objective's steps are "
                         "--amplitudes-mm (and --profile)")
    import numpy as np

    # every algorithm gets the same evaluation budget (as feedrig compare and
    # reproduce): --max-evaluations, else population x (generations + 1) with
    # the AGA's population. --generations stays the generation count where the
    # algorithm's population is that population (the paper's 50 x 100); an
    # algorithm with a smaller one (CMA-ES, lambda 8) gets the generations
    # that use the same budget
    budget = (args.max_evaluations if args.max_evaluations is not None
              else default_budget(args.population, args.generations))
    pop = args.population if args.population is not None else DEFAULT_POPULATION.get(args.algorithm, 50)
    budget_pop = args.population if args.population is not None else DEFAULT_POPULATION["aga"]
    limits = ({"generations": args.generations, "max_evaluations": budget} if pop >= budget_pop
              else {**budget_limits(budget), "generations": max(args.generations, -(-budget // pop) - 1)})
    # validate the optimiser settings before opening any rig
    try:
        make_optimiser(algorithm, args.space, np.random.default_rng(args.seed), population=args.population,
                       target_fitness=args.target_fitness, **limits)
    except (ValueError, TypeError) as e:
        where = "" if isinstance(algorithm, str) else f"--algorithm {args.algorithm}: "
        raise UsageError(f"{where}{e} (budget {budget})") from None
    if args.objective_resolved == "commissioning":
        from feedrig.commands.tune_commissioning import run_commissioning

        return run_commissioning(args, limits, budget)
    out = Path(args.out) if args.out else default_run_dir(args.algorithm.replace(":", "-"), args.seed)
    resumed = getattr(args, "resumed_from", None)
    replay = EvalLog.read(out / EvalLog.NAME) if resumed else []
    t_start = time.perf_counter()
    with evaluator_from_args(args) as ev:
        # the run folder from the start: run.json says "running" until it says how the run ended
        out.mkdir(parents=True, exist_ok=True)
        write_run_state(out, args, "running", resumed=resumed)
        for g, r in replay:  # --resume: the recorded evaluations answer without a rig run
            ev.cache.put(g, r)
        log = EvalLog(out / EvalLog.NAME, ev.evaluate, replay)
        res: Any = None
        try:
            ev.start()
            baseline = PAPER_TABLE3["non_optimized"]
            before_score = ev.score(baseline)
            before_traces = ev.traces(baseline)
            t0 = time.perf_counter()
            from feedrig.tuning import tune

            # the generation count at the budget is not known in advance (unchanged individuals are not re-run)
            with progress_bar(show_progress(args), None, f"tune {args.algorithm}") as bar:
                res = tune(log, algorithm, seed=args.seed, space=args.space, population=args.population,
                           target_fitness=args.target_fitness, progress=bar, **limits)
            tune_s = time.perf_counter() - t0
            # a tune whose best set is infeasible (fitness 0: every trial faulted, diverged or was
            # refused) has no result: no best gains, no gain files (write_tune_folder)
            feasible = res.best_gains is not None and res.best_fitness > 0.0
            best = res.best_gains if feasible else None
            after_score = ev.score(best) if best is not None else None
            after_traces = ev.traces(best) if best is not None else []
        except KeyboardInterrupt as e:
            raise interrupted_tune(e, res, ev, log, out, args, resumed) from None
        log.close()
        info = ev.describe()
        rig_runs = ev.rig_runs
        payloads = list(ev.payloads_kg)
    wall_s = time.perf_counter() - t_start
    result: dict[str, Any] = {
        "algorithm": args.algorithm, "objective": info.get("objective", "paper"), "rig": info["rig"],
        "link": args.link, "seed": args.seed,
        "payloads_kg": payloads, "combine": args.combine,
        "best_gains": best.as_dict() if best is not None else None,
        "best_fitness": res.best_fitness if best is not None else 0.0,
        "budget": budget, "evaluations": res.evaluations, "rig_runs": rig_runs, "generations": len(res.history),
        "stop_reason": res.stop_reason,
        "infeasible": sum(1 for r in res.records if r.reason),
        "history": [{"generation": h.generation, "best_fitness": h.best_fitness, "mean_fitness": h.mean_fitness,
                     "evaluations": h.evaluations} for h in res.history],
        "before": _report(baseline, before_score, before_traces),
        "after": _report(best, after_score, after_traces) if best is not None else None,
        "improvement": (after_score.fitness / before_score.fitness
                        if after_score is not None and before_score.fitness > 0 else None),
        "envelope": info["envelope"], "space": space_dict(args.space),
        "test": {"kind": "step", "amplitude_m": args.amplitude, "duration_s": args.duration},
        "workers": info["workers"], "tune_wall_s": tune_s, "wall_s": wall_s,
        "evaluations_per_s": res.evaluations / tune_s if tune_s > 0 else None,
        "run_dir": str(out),
        "feasible": feasible,
    }
    if resumed:
        result["resumed"] = {**resumed, "replayed_evaluations": len(replay)}
    if not feasible:
        from collections import Counter

        reasons = Counter(r.reason for r in res.records if r.reason)
        result["infeasible_reasons"] = dict(reasons.most_common())
        top = ", ".join(f"{n} x {why}" for why, n in reasons.most_common(3))
        result["failure"] = (f"no feasible gain set: all {res.evaluations} trials were infeasible ({top}); "
                             "no gain files written")
    draw: list[Callable[[], Any]] = []
    write_tune_folder(out, args, result, res, payloads, before_traces, after_traces, draw)
    if not feasible:
        for f in draw:
            f()
        if not args.json:
            emit(args, result, tune_text(result))
        raise RunFailed(result["failure"], result)
    emit(args, result, tune_text(result))
    sys.stdout.flush()
    for f in draw:  # the figures once the result is out
        f()
    return 0


def write_tune_folder(out: Path, args: argparse.Namespace, result: dict[str, Any], res: Any,
                      payloads: list[float], before: list[Any], after: list[Any],
                      draw: list[Callable[[], Any]] | None = None) -> list[str]:
    """The run folder: run.json, result.json, history (CSV + JSON), generations.csv,
    best gains (JSON, C header, DCF), the before/after traces and, last, the figures
    (none with ``args.no_plots``; with ``draw`` a list, their drawing functions are appended
    to it instead, for the caller to run once it has printed the result)."""
    from feedrig.tuning_outputs import (
        c_header,
        dcf_full,
        history_json,
        plot_fitness_history,
        plot_step_traces,
        write_generations_csv,
        write_history_csv,
        write_json,
        write_json_compact,
    )

    out.mkdir(parents=True, exist_ok=True)
    files: list[str] = []

    def put(name: str) -> Path:
        files.append(name)
        return out / name

    rec = run_record(args, {"kind": "tune", "budget": result["budget"], "envelope": result["envelope"],
                            "space": result["space"],
                            "payloads_kg": payloads, "test": result["test"], "workers": result["workers"]})
    for k in ("space", "travel_window", "payloads"):
        rec["arguments"].pop(k, None)
    rec["state"] = "complete"
    if "resumed" in result:
        rec["resumed"] = result["resumed"]
    write_json(put("run.json"), rec)
    files.append(EvalLog.NAME)
    write_history_csv(put("history.csv"), res, payloads)
    write_json_compact(put("history.json"), history_json(res))
    write_generations_csv(put("generations.csv"), res.history)
    comment = (f"rig {result['rig']}, payloads {', '.join(f'{p:g}' for p in payloads)} kg ({result['combine']}), "
               f"{args.algorithm} seed {args.seed}, fitness {result['best_fitness']:.6g}")
    if result["best_gains"] is not None:  # a feasible best set only (run() sets it to None otherwise)
        write_json(put("best_gains.json"), {"gains": res.best_gains.as_dict(), "fitness": result["best_fitness"],
                                            "algorithm": args.algorithm, "seed": args.seed, "rig": result["rig"],
                                            "payloads_kg": payloads, "combine": result["combine"]})
        put("best_gains.h").write_text(c_header(res.best_gains, comment=comment))
        put("best_gains.dcf").write_text(dcf_full(res.best_gains, comment=comment))
    if after:
        for label, lts in (("before", before), ("after", after)):
            for lt in lts:
                if lt.trace is not None:
                    name = f"step_{label}.csv" if len(lts) == 1 else f"step_{label}_{lt.payload_kg:g}kg.csv"
                    lt.trace.to_csv(put(name))
    # the figures last, once the result is written (matplotlib is imported only to draw them;
    # --no-plots: none): result.json names the figures to come and is rewritten if one is not drawn
    plots = not getattr(args, "no_plots", False)
    figures: list[tuple[str, Callable[[], bool]]] = []
    if plots:
        def fitness_png() -> bool:
            plot_fitness_history(res.history, out / "fitness.png",
                                 title=f"{args.algorithm} on {result['rig']}: fitness per generation")
            return True

        figures.append(("fitness.png", fitness_png))
    if plots and after and (before[0].trace is not None or after[0].trace is not None):
        b0, a0 = before[0], after[0]
        bf, af = result["before"]["fitness"], result["best_fitness"]
        figures.append(("step_before_after.png", lambda: plot_step_traces(
            {f"non-optimised (F={bf:.4g})": b0.trace, f"tuned (F={af:.4g})": a0.trace},
            out / "step_before_after.png", title=f"step {args.amplitude:g} m on {result['rig']}, {a0.payload_kg:g} kg")))
    if plots and after and len(payloads) > 1 and any(lt.trace is not None for lt in after):
        figures.append(("step_loads.png", lambda: plot_step_traces(
            {f"{lt.payload_kg:g} kg (F={lt.report['fitness']:.4g})": lt.trace for lt in after},
            out / "step_loads.png", title=f"tuned gains at each payload on {result['rig']}")))
    files += [name for name, _ in figures]
    path = put("result.json")
    result["files"] = files
    write_json(path, result)
    if draw is not None:  # the caller draws them once it has printed the result
        draw.extend(f for _, f in figures)
    else:
        for _, f in figures:
            f()
    return files


