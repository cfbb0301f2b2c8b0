"""feedrig reproduce: the paper's studies (Fig. 15, 16, 18, 20/21) on this
project's model, each beside the paper's own figures, as a report folder
(report.md with PNG figures, results.json, CSV). docs/reproduction.md."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from feedrig.cli import RunFailed, UsageError, add_common, emit, float_option, int_option

__all__ = ["add_parser", "run"]


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "reproduce", help="the paper's studies on this model, beside the paper's figures (report.md)",
        description="Runs the paper's studies -- Table 3 steps (Fig. 16), the 25 Hz sine (Fig. 18), payloads "
                    "(Figs. 20/21), AGA vs GA with CMA-ES and DE over N seeds (Fig. 15), and a current-limit "
                    "sensitivity -- and writes report.md, PNG figures, results.json and CSV into --out DIR. "
                    "Defaults take about two minutes on a 2-core machine; --quick takes seconds.")
    from feedrig.reproduce import QUICK, ReproduceConfig
    from feedrig.tuning import DEFAULT_POPULATION

    # the defaults shown are the configuration's own (no second copy of them here)
    d, q = ReproduceConfig(), ReproduceConfig(**QUICK)
    p.add_argument("--quick", action="store_true",
                   help=f"tiny optimiser study ({q.seeds} seeds, population {q.population}, {q.generations} "
                        f"generations) and {len(q.current_limits_a)} current limits: for tests and a first look")
    p.add_argument("--seeds", type=int_option("--seeds", 2, 10_000), default=None, metavar="N",
                   help=f"optimiser runs per algorithm (default {d.seeds}; the paper: 100)")
    p.add_argument("--population", type=int_option("--population", 4, 100_000), default=None, metavar="N",
                   help=f"population of the GA, both AGAs and DE (default {d.population}); CMA-ES keeps its "
                        f"default {DEFAULT_POPULATION['cmaes']}")
    p.add_argument("--generations", type=int_option("--generations", 1, 1_000_000), default=None, metavar="G",
                   help=f"sets the budget of every optimiser run: population x (G + 1) evaluations (default "
                        f"{d.generations}: {d.budget} evaluations)")
    p.add_argument("--algorithms", default=None, metavar="A,B,...",
                   help="optimisers of study 4, the first is the rank tests' reference (default "
                        f"{','.join(d.algorithms)}); MODULE:NAME adds your own optimiser")
    p.add_argument("--reach", type=float_option("--reach"), default=None, metavar="F",
                   help="count the runs reaching fitness F (default: the median best fitness of all runs)")
    p.add_argument("--workers", type=int_option("--workers", 1, 1024), default=None, metavar="N",
                   help="worker processes for the optimiser runs (default: one per core; --quick and --link can: 1)")
    p.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="run study 4's optimiser runs on a Dask cluster: the scheduler's tcp://HOST:PORT or its "
                        "scheduler file (.json); the same report as a local run (docs/tuning.md)")
    p.add_argument("--no-progress", action="store_true", help="no progress line on stderr even on a terminal")
    add_common(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from feedrig.commands._common import run_record
    from feedrig.reproduce import QUICK, ReproduceConfig, check_optimisers, default_out_dir, reproduce, stderr_progress
    from feedrig.rig import resolve_rig
    from feedrig.tuning import ALGORITHMS as KNOWN
    from feedrig.tuning import check_link_pairs, default_workers

    if args.load_kg is not None:
        raise UsageError("--load-kg: not used by reproduce (study 3 sets the payloads, the others use the rig's)")
    resolve_rig(args.rig)  # a bad rig name or path: exit 2 before anything runs
    cfg = ReproduceConfig(rig=args.rig, link=args.link, seed=args.seed, quick=bool(args.quick))
    if args.quick:
        cfg = ReproduceConfig(**{**cfg.__dict__, **QUICK})
    kw: dict[str, Any] = {}
    for k in ("seeds", "population", "generations", "reach"):
        if getattr(args, k) is not None:
            kw[k] = getattr(args, k)
    if args.algorithms is not None:
        algs = tuple(a.strip() for a in args.algorithms.split(",") if a.strip())
        bad = [a for a in algs if a not in KNOWN and ":" not in a]
        if not algs or bad:
            raise UsageError(f"--algorithms: unknown {', '.join(bad) or '(none given)'} (known: {', '.join(KNOWN)}, "
                             "or MODULE:NAME of your own optimiser)")
        from feedrig.commands.tune import plugin_algorithm

        for a in algs:
            if ":" in a:
                plugin_algorithm("--algorithms", a)  # imported now: a bad one exits 2 naming it
        if len(set(algs)) != len(algs):
            raise UsageError(f"--algorithms: an algorithm is given twice ({args.algorithms})")
        kw["algorithms"] = algs
    # over CAN one firmware/plant pair at a time: one optimiser worker
    kw["workers"] = (args.workers if args.workers is not None
                     else 1 if args.quick or args.link == "can" else default_workers())
    try:
        check_link_pairs(args.link, kw["workers"])
    except ValueError as e:
        raise UsageError(str(e)) from None
    if args.dask is not None:
        from feedrig.commands.tune import check_dask

        kw["dask"] = check_dask(args)  # reachable now, and not over CAN: exit 2 otherwise
    cfg = ReproduceConfig(**{**cfg.__dict__, **kw})
    try:
        check_optimisers(cfg)
    except (ValueError, TypeError) as e:
        raise UsageError(f"optimiser settings: {e} (budget {cfg.budget})") from None
    out = Path(args.out) if args.out else default_out_dir()
    show = (not args.json) and (not args.no_progress) and sys.stderr.isatty()
    log = (lambda m: (sys.stderr.write(f"feedrig reproduce: {m}\n"), sys.stderr.flush())) if show else None
    record = run_record(args, {"kind": "reproduce", "out": str(out)})
    t0 = time.perf_counter()
    res = reproduce(cfg, out, record=record, progress=stderr_progress() if show else None, log=log)
    wall = time.perf_counter() - t0
    summary = res["summary"]
    lines = [f"feedrig reproduce: {summary['hold']} of {summary['claims']} checked statements of the paper hold "
             f"in this model, {summary['disagree']} do not ({wall:.0f} s)"]
    for c in res["claims"]:
        mark = "yes" if c["holds"] else "NO "
        where = f"{c['rig']}, {c['sensor']}" if c["rig"] else c["sensor"]
        lines.append(f"  [{mark}] {c['study']:<10} {where}: {c['claim']} -- {c['model']}")
    lines.append("No parameter of any rig is tuned to the paper's figures (its unpublished ADAMS model).")
    lines.append(f"report: {out / 'report.md'}")
    obj = dict(res)
    obj["report"] = str(out / "report.md")
    obj["wall_s"] = wall
    opt = res["studies"].get("optimisers", {})
    if opt and all(max(v["max"], 0.0) <= 0.0 for v in opt["stats"].values()):
        if not args.json:
            emit(args, obj, "\n".join(lines))
        raise RunFailed("no feasible gain set in any optimiser run", obj)
    emit(args, obj, "\n".join(lines))
    return 0
