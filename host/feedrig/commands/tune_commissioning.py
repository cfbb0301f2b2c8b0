"""feedrig tune --objective commissioning: the options, the run, the summary and the run folder.

The paper objective (feedrig/commands/tune.py) is left exactly as it is; this module only runs
when the commissioning objective is chosen (the default on every rig but the paper's two)."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

from feedrig.cli import RunFailed, UsageError, emit, float_option, parse_float_list

__all__ = ["add_commissioning_options", "COMMISSIONING_DESTS", "config_from_args", "run_commissioning"]

#: the options of the commissioning objective (refused with --objective paper)
COMMISSIONING_DESTS: dict[str, str] = {
    "amplitudes_mm": "--amplitudes-mm", "profiles": "--profile", "peak_current_a": "--peak-current-a",
    "voltage_saturation_max": "--voltage-saturation-max", "phase_margin_deg": "--phase-margin-deg",
    "gain_margin_db": "--gain-margin-db", "peak_sensitivity_db": "--peak-sensitivity-db",
    "in_position_um": "--in-position-um", "hold_s": "--hold-s", "limit_cycle_um": "--limit-cycle-um",
    "plant_frf": "--plant-frf", "margin_loops": "--margin-loops", "no_feedforward": "--no-feedforward",
    "notches": "--notches", "plant_frf_current_gains": "--plant-frf-current-gains",
}


def add_commissioning_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("commissioning objective (docs/tuning.md, 'The commissioning objective')")
    g.add_argument("--objective", default=None, metavar="paper|commissioning|MODULE:NAME",
                   help="paper: the paper's fitness of one step (the default on paper-rigid and paper-flexible); "
                        "commissioning: steps at several amplitudes and profiled moves on every payload under hard "
                        "constraints (the default on every other rig); MODULE:NAME: your own objective, a function "
                        "of the step metrics dict returning the fitness (docs/research.md, 'Your own objective')")
    g.add_argument("--amplitudes-mm", default=None, metavar="MM,MM,...",
                   help="step amplitudes [mm] (default 1,10,100)")
    g.add_argument("--profile", action="append", default=None, dest="profiles",
                   metavar="DIST_M,V_MAX_M_S,A_MAX_M_S2[,J_MAX_M_S3]",
                   help="a profiled move: a trapezoid, or with the jerk limit an S-curve; repeatable; 'none' for "
                        "steps only (default the S-curve 0.05,0.2,2,100)")
    g.add_argument("--peak-current-a", type=float_option("--peak-current-a", 0.0, None, lo_open=True, off=True, unit="A"),
                   default=None, metavar="A",
                   help="peak measured current allowed (default the rig's i_limit_a x 1.05; 'off' for none)")
    g.add_argument("--voltage-saturation-max", type=float_option("--voltage-saturation-max", 0.0, 1.0),
                   default=None, metavar="FRACTION",
                   help="largest fraction of each test at the voltage limit (default 0.35)")
    g.add_argument("--phase-margin-deg", type=float_option("--phase-margin-deg", 0.0, 90.0, unit="deg"), default=None,
                   metavar="DEG", help="smallest phase margin of each loop (default 45)")
    g.add_argument("--gain-margin-db", type=float_option("--gain-margin-db", 0.0, 60.0, unit="dB"), default=None,
                   metavar="DB", help="smallest gain margin (default 8)")
    g.add_argument("--peak-sensitivity-db", type=float_option("--peak-sensitivity-db", 0.0, 60.0, unit="dB"),
                   default=None, metavar="DB", help="largest peak of |S| (default 6)")
    g.add_argument("--margin-loops", default=None, metavar="LOOP,LOOP",
                   help="the loops whose margins are constrained: current, speed, position (default all three)")
    g.add_argument("--in-position-um", type=float_option("--in-position-um", 0.0, 1e5, lo_open=True, unit="um"),
                   default=None, metavar="UM", help="the in-position window |x - target| [um] (default 10)")
    g.add_argument("--hold-s", type=float_option("--hold-s", 0.0, 10.0, lo_open=True, unit="s"), default=None,
                   metavar="S", help="in position for at least this long at the end of each test (default 0.05)")
    g.add_argument("--limit-cycle-um", type=float_option("--limit-cycle-um", 0.0, 1e5, lo_open=True, unit="um"),
                   default=None, metavar="UM",
                   help="largest peak-to-peak motion over the hold (default the in-position window)")
    g.add_argument("--plant-frf-current-gains", default=None, metavar="KI,TI_S",
                   help="with --plant-frf: the current-loop gains the plant was measured with (its current loop is "
                        "inside the measurement, so K_i and T_i are held at them; default the drive's defaults)")
    g.add_argument("--no-feedforward", action="store_const", const=True, default=None,
                   help="tune the five gains only (by default the velocity and acceleration feedforward kvff, "
                        "kaff_a_per_m_s2 are genes too)")
    g.add_argument("--notches", default=None, metavar="auto|none",
                   help="auto: place notches on the current setpoint at the resonances of the plant response "
                        "(--plant-frf, else the model's) above the speed loop's reach, then tune with them in "
                        "(needs a drive with current-setpoint biquads); none (default): no filters")
    g.add_argument("--plant-frf", default=None, metavar="FILE.csv",
                   help="judge the margins on a measured plant response (current command -> encoder position; "
                        "CSV frequency_hz, magnitude_db, phase_deg) instead of the model's")


def given_commissioning_options(args: argparse.Namespace) -> list[str]:
    return [opt for dest, opt in COMMISSIONING_DESTS.items() if getattr(args, dest, None) is not None]


def config_from_args(args: argparse.Namespace, drive: dict[str, float]) -> Any:
    """The CommissioningConfig of the command line; UsageError naming the option."""
    from feedrig import commissioning as cm
    from feedrig import frf

    amps = cm.DEFAULT_AMPLITUDES_M
    if args.amplitudes_mm is not None:
        vals = parse_float_list(args.amplitudes_mm, "--amplitudes-mm")
        for v in vals:
            if v == 0.0 or abs(v) > 1000.0:
                raise UsageError(f"--amplitudes-mm: each amplitude must be non-zero and at most 1000 mm (got {v:g})")
        if len(set(vals)) != len(vals):
            raise UsageError(f"--amplitudes-mm: an amplitude is given twice ({args.amplitudes_mm})")
        amps = tuple(v * 1e-3 for v in vals)
    profiles: list[tuple[float, ...]] = [cm.DEFAULT_PROFILE]
    if args.profiles is not None:
        profiles = []
        for text in args.profiles:
            if text.strip().lower() == "none":
                continue
            try:
                profiles.append(cm.parse_profile(text))
            except ValueError as e:
                raise UsageError(f"--profile: {e}") from None
    loops = ("current", "speed", "position")
    if args.margin_loops is not None:
        loops = tuple(x.strip() for x in args.margin_loops.split(",") if x.strip())
        bad = [x for x in loops if x not in ("current", "speed", "position")]
        if bad or not loops:
            raise UsageError(f"--margin-loops: a list of current, speed, position (got {args.margin_loops!r})")
    given = {"peak_current_a": args.peak_current_a, "voltage_saturation_max": args.voltage_saturation_max,
             "phase_margin_min_deg": args.phase_margin_deg, "gain_margin_min_db": args.gain_margin_db,
             "peak_sensitivity_max_db": args.peak_sensitivity_db,
             "in_position_m": None if args.in_position_um is None else args.in_position_um * 1e-6,
             "hold_s": args.hold_s,
             "limit_cycle_pp_m": None if args.limit_cycle_um is None else args.limit_cycle_um * 1e-6,
             "margin_loops": loops}
    try:
        cons = cm.Constraints.for_rig(drive, **given)
    except ValueError as e:
        raise UsageError(f"commissioning constraints: {e}") from None
    moves = cm.default_moves(amps, profiles, args.duration)
    for m in moves:
        if m.duration_s < cons.hold_s * 2:
            raise UsageError(f"--duration: {m.duration_s:g} s is too short for a hold of {cons.hold_s:g} s "
                             f"({m.label}); give at least {2 * cons.hold_s:g} s")
        if m.kind != "step" and m.profile_time_s() + cons.hold_s > m.duration_s:
            raise UsageError(f"--duration: {m.duration_s:g} s ends before the {m.label} ends and holds "
                             f"({m.profile_time_s() + cons.hold_s:.4g} s)")
    plant = None
    if args.plant_frf_current_gains is not None and args.plant_frf is None:
        raise UsageError("--plant-frf-current-gains: only with --plant-frf")
    if args.plant_frf is not None:
        try:
            plant = frf.read_plant_csv(args.plant_frf)
        except frf.FrfError as e:
            raise UsageError(str(e)) from None
        if args.plant_frf_current_gains is not None:
            ki, ti = parse_float_list(args.plant_frf_current_gains, "--plant-frf-current-gains", 2)
            if not (0.0 < ki <= 1e4 and 0.0 < ti <= 100.0):
                raise UsageError(f"--plant-frf-current-gains: K_i in (0, 10000], T_i in (0, 100] s (got {ki:g}, {ti:g})")
            args.plant_current_gains = (ki, ti)
        else:
            args.plant_current_gains = None  # the drive's start gains (below)
    from feedrig.optim import FF_GENE_NAMES, FFGainSpace, GeneRange
    from feedrig.rig import resolve_rig

    genes = FF_GENE_NAMES if isinstance(args.space, FFGainSpace) else ()
    notes: list[tuple[str, Any]] = []
    # the search space: around the gains the drive starts with on this rig (its [drive] section,
    # else the firmware defaults), the feedforward up to twice the inertia's; a --range wins
    given = {r.split("=")[0].strip() for r in args.ranges}
    start, m_kf = cm.start_gains(resolve_rig(args.rig), max(args.payloads, key=lambda p: -1.0 if p is None else p))
    around = cm.space_around(start, m_kf, bool(genes))
    args.space = type(args.space)(**{n: (getattr(args.space, n) if n in given or n not in around else around[n])
                                      for n in args.space.names})
    args.start_gains = start
    if plant is not None:
        from feedrig.optim import GeneRange

        ki, ti = args.plant_current_gains or (start.ki, start.ti_s)
        # the measured plant holds the current loop it was measured with: K_i and T_i stay there
        # (a range of one double's width: GeneRange needs low < high)
        args.space = type(args.space)(**{**{n: getattr(args.space, n) for n in args.space.names},
                                         "ki": GeneRange(ki, ki * (1 + 1e-15)),
                                         "ti_s": GeneRange(ti, ti * (1 + 1e-15), log=True)})
    notes.append(("start_gains", {"gains": start.as_dict(), "m_per_kf_a_per_m_s2": m_kf,
                                  "reason": "the search spans a factor 10 around the drive's start gains (integration "
                                            "times 1/10 to 100 x), kaff up to 2 m / K_F"}))
    if "current" in cons.margin_loops and not any(r.split("=")[0].strip() == "ki" for r in args.ranges):
        # the current loop depends on K_i and T_i only: search K_i up to 1.5 x the largest that
        # meets the margins on the model (the rest of the range only fails the constraint)
        mm = cm.MarginModel(resolve_rig(args.rig), args.payloads[0], plant)
        ki_max = cm.current_loop_ki_max(mm, cons, args.space.ki.high, args.space.ki.low) if not mm.measured else None
        if ki_max is not None and 1.5 * ki_max < args.space.ki.high:
            hi = max(1.5 * ki_max, 2.0 * args.space.ki.low)
            args.space = type(args.space)(**{**{n: getattr(args.space, n) for n in args.space.names},
                                             "ki": GeneRange(args.space.ki.low, hi, log=args.space.ki.log)})
            notes.append(("ki_range", {"high": hi, "reason": f"the current loop (a P loop) meets the margin "
                                       f"constraints on the model up to K_i = {ki_max:.4g}; searched up to 1.5 x"}))
    filters: tuple[Any, ...] = ()
    fixed: dict[str, float] = {}
    if args.notches not in (None, "auto", "none"):
        raise UsageError(f"--notches: auto or none (got {args.notches!r})")
    if args.notches == "auto":
        from feedrig import _native

        table = {str(r["name"]): r for r in _native.param_table()}
        ki_max = next((v["high"] / 1.5 for k, v in notes if k == "ki_range"), None)
        if ki_max is None:  # no scan (a measured plant: K_i held; or --range ki): the K_i searched or held
            ki_max = args.space.ki.high
        placed = cm.auto_notches(resolve_rig(args.rig), args.payloads[0], cons, ki_max, plant)
        try:
            fixed = cm.filter_params(placed["filters"], table)
        except ValueError as e:
            raise UsageError(f"--notches: {e}") from None
        filters = tuple(x for x in placed["filters"] if x["kind"] == "notch")
        notes.append(("notch_placement", placed))
    return cm.CommissioningConfig(moves=moves, constraints=cons, plant_frf=plant, plant_frf_path=args.plant_frf,
                                  gene_params=genes, notes=tuple(notes), filters=filters,
                                  fixed_params=tuple(sorted(fixed.items())))


# ---- the run ----------------------------------------------------------------------------------------


def _verify(args: argparse.Namespace, cfg: Any, gains: Any) -> dict[str, Any]:
    """A fresh run of every test of ``gains`` on new rigs (no cache), and the margins from the exact
    model (root-refined crossovers, as ``feedrig margins``): the check before a gain file is written."""
    from feedrig import commissioning as cm
    from feedrig import frf
    from feedrig.rig import resolve_rig
    from feedrig.tuning import RigEvaluator

    with RigEvaluator(args.rig, args.link, loads=args.payloads, combine=args.combine, seed=args.seed, workers=1,
                      travel_m=args.travel_window, current_limit_a=args.current_limit_a,
                      following_error_m=args.following_error_m, commissioning=cfg) as fresh:
        r = fresh.score(gains)
        payloads = list(fresh.payloads_kg)
    exact: dict[str, Any] = {}
    failed = [r.reason] if r.reason else []
    if cfg.plant_frf is None:
        path = resolve_rig(args.rig)
        for p_in, p in zip(args.payloads, payloads):
            model = frf.LinearModel(path, gains, p_in, {**cfg.params_of(gains), **dict(cfg.fixed_params)})
            m = {loop: model.margins(loop) for loop in ("current", "speed", "position")}
            v, _ = cm.check_margins(m, cfg.constraints)
            failed += [cm.describe_violation(x, f"{x['loop']} loop, {p:g} kg, exact model") for x in v]
            exact[f"{p:g}"] = m
    return {"fitness": r.fitness, "reason": r.reason, "ok": not failed, "failed": failed,
            "exact_margins": exact, "metrics": dict(r.metrics)}


def run_commissioning(args: argparse.Namespace, limits: dict[str, Any], budget: int) -> int:
    from feedrig import _native
    from feedrig.commands._common import EvalLog
    from feedrig.commands.tune_run import interrupted_tune, progress_bar, show_progress, write_run_state
    from feedrig.rig import resolve_rig
    from feedrig.tuning import RigEvaluator, space_dict, tune
    from feedrig.tuning_outputs import default_run_dir

    drive = dict(_native.rig_info(str(resolve_rig(args.rig)), None)["drive"])
    cfg = config_from_args(args, drive)
    out = Path(args.out) if args.out else default_run_dir(f"{args.algorithm.replace(':', '-')}-commissioning", args.seed)
    resumed = getattr(args, "resumed_from", None)
    replay = EvalLog.read(out / EvalLog.NAME) if resumed else []
    t_start = time.perf_counter()
    try:
        ev = RigEvaluator(args.rig, args.link, loads=args.payloads, combine=args.combine, seed=args.seed,
                          workers=args.workers, travel_m=args.travel_window, current_limit_a=args.current_limit_a,
                          following_error_m=args.following_error_m, commissioning=cfg)
    except ValueError as e:
        raise UsageError(str(e)) from None
    with ev:
        out.mkdir(parents=True, exist_ok=True)
        write_run_state(out, args, "running", resumed=resumed)
        for g, r in replay:
            ev.cache.put(g, r)
        log = EvalLog(out / EvalLog.NAME, ev.evaluate, replay)
        res: Any = None
        try:
            ev.start()
            baseline = args.start_gains  # what the drive starts with on this rig (its [drive] gains)
            before_score = ev.score(baseline)
            before_traces = ev.traces(baseline)
            before_full = ev._local.last_full  # every move and margin of the baseline, for the summary
            t0 = time.perf_counter()
            with progress_bar(show_progress(args), None, f"tune {args.algorithm} (commissioning)") as bar:
                res = tune(log, args.algorithm, seed=args.seed, space=args.space, population=args.population,
                           target_fitness=args.target_fitness, progress=bar, **limits)
            tune_s = time.perf_counter() - t0
            best_res = ev.cache.get(res.best_gains) if res.best_gains is not None else None
            feasible = best_res is not None and best_res.ok
            best = res.best_gains if feasible else None
            after_traces = ev.traces(best) if best is not None else []
        except KeyboardInterrupt as e:
            raise interrupted_tune(e, res, ev, log, out, args, resumed) from None
        log.close()
        info = ev.describe()
        rig_runs = ev.rig_runs
        payloads = list(ev.payloads_kg)
    verification = _verify(args, cfg, best) if best is not None else None
    if verification is not None and not verification["ok"]:
        feasible = False
    wall_s = time.perf_counter() - t_start
    from collections import Counter

    reasons = Counter(r.reason.split(":")[0].split(" (")[0] for r in res.records if r.reason)
    result: dict[str, Any] = {
        "objective": "commissioning", "algorithm": args.algorithm, "rig": info["rig"], "link": args.link,
        "seed": args.seed, "payloads_kg": payloads, "combine": args.combine,
        "best_gains": best.as_dict() if best is not None and feasible else None,
        "best_fitness": best_res.fitness if feasible and best_res is not None else 0.0,
        "budget": budget, "evaluations": res.evaluations, "rig_runs": rig_runs, "generations": len(res.history),
        "stop_reason": res.stop_reason, "infeasible": sum(1 for r in res.records if r.reason),
        "infeasible_by_constraint": dict(reasons.most_common()),
        "history": [{"generation": h.generation, "best_fitness": h.best_fitness, "mean_fitness": h.mean_fitness,
                     "evaluations": h.evaluations} for h in res.history],
        "before": {"gains": baseline.as_dict(), "fitness": before_score.fitness, "reason": before_score.reason,
                   "metrics": dict(before_full.metrics)},
        "after": ({"gains": best.as_dict(), "fitness": best_res.fitness, "metrics": dict(best_res.metrics)}
                  if best is not None and best_res is not None else None),
        "binding": best_res.metrics.get("binding") if feasible and best_res is not None else None,
        "slack": best_res.metrics.get("slack") if feasible and best_res is not None else None,
        "verification": verification,
        "commissioning": cfg.as_dict(), "envelope": info["envelope"], "space": space_dict(args.space),
        "workers": info["workers"], "tune_wall_s": tune_s, "wall_s": wall_s, "run_dir": str(out),
        "feasible": feasible,
    }
    if resumed:
        result["resumed"] = {**resumed, "replayed_evaluations": len(replay)}
    if not feasible:
        if verification is not None and not verification["ok"]:
            result["failure"] = ("the best set failed its verification run (" + "; ".join(verification["failed"])
                                 + "); no gain files written")
        else:
            top = ", ".join(f"{n} x {why}" for why, n in reasons.most_common(3))
            result["failure"] = (f"no feasible gain set: all {res.evaluations} trials violated a constraint ({top}); "
                                 "no gain files written")
    _write_folder(out, args, result, res, payloads, cfg, before_traces, after_traces if feasible else [])
    text = summary_text(result)
    if not feasible:
        if not args.json:
            emit(args, result, text)
        raise RunFailed(result["failure"], result)
    emit(args, result, text)
    return 0


# ---- what an engineer reads ---------------------------------------------------------------------------


def _fmt(v: Any, scale: float = 1.0, digits: int = 4) -> str:
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return f"{v * scale:.{digits}g}"


def load_table(metrics: dict[str, Any]) -> list[str]:
    """One line per payload and move: in position, peak current and voltage, saturation, hunting."""
    lines = [f"{'payload':>8}  {'move':<34} {'in position':>12} {'peak I':>8} {'peak U':>8} {'U sat':>6} "
             f"{'p-p hold':>9} {'final err':>9}",
             f"{'kg':>8}  {'':<34} {'s':>12} {'A':>8} {'V':>8} {'%':>6} {'um':>9} {'um':>9}"]
    for lr in metrics.get("loads", []):
        for m in lr.get("moves", []):
            if "faults" in m:
                lines.append(f"{lr['payload_kg']:>8g}  {m['move']:<34} fault: {', '.join(m['faults'])}")
                continue
            if not m.get("finite", True):
                lines.append(f"{lr['payload_kg']:>8g}  {m['move']:<34} diverged")
                continue
            inpos = _fmt(m["in_position_s"]) if m["in_position_reached"] else "not held"
            lines.append(f"{lr['payload_kg']:>8g}  {m['move']:<34} {inpos:>12} {_fmt(m['peak_current_a']):>8} "
                         f"{_fmt(m['peak_voltage_v']):>8} {_fmt(m['voltage_saturation'], 100, 3):>6} "
                         f"{_fmt(m['limit_cycle_pp_m'], 1e6, 3):>9} {_fmt(m['final_error_m'], 1e6, 3):>9}")
    return lines


def margin_table(metrics: dict[str, Any]) -> list[str]:
    lines = [f"{'payload':>8}  {'loop':<9} {'GM dB':>7} {'PM deg':>7} {'|S| dB':>7} {'crossover Hz':>12} "
             f"{'BW Hz':>8}"]
    for lr in metrics.get("loads", []):
        for loop, m in (lr.get("margins") or {}).items():
            lines.append(f"{lr['payload_kg']:>8g}  {loop:<9} {_fmt(m.get('gain_margin_db')):>7} "
                         f"{_fmt(m.get('phase_margin_deg')):>7} {_fmt(m.get('peak_sensitivity_db')):>7} "
                         f"{_fmt(m.get('gain_crossover_hz')):>12} {_fmt(m.get('bandwidth_hz')):>8}")
    return lines


def summary_text(r: dict[str, Any]) -> str:
    c = r["commissioning"]["constraints"]
    lines = [f"commissioning tune on {r['rig']} ({r['algorithm']}, seed {r['seed']}): payloads "
             f"{', '.join(f'{p:g}' for p in r['payloads_kg'])} kg ({r['combine']}), "
             f"{len(r['commissioning']['moves'])} moves each",
             f"constraints: peak current <= {_fmt(c['peak_current_a'])} A, voltage saturation <= "
             f"{100 * c['voltage_saturation_max']:.3g} %, PM >= {c['phase_margin_min_deg']:g} deg, GM >= "
             f"{c['gain_margin_min_db']:g} dB, |S| <= {c['peak_sensitivity_max_db']:g} dB "
             f"({', '.join(c['margin_loops'])} loops), in position within {c['in_position_um']:g} um for the last "
             f"{c['hold_s']:g} s, hold p-p <= {c['limit_cycle_pp_um']:g} um",
             f"evaluations {r['evaluations']} of {r['budget']} ({r['infeasible']} infeasible: "
             + (", ".join(f"{k} {n}" for k, n in r["infeasible_by_constraint"].items()) or "none") + ")"]
    b = r["before"]
    lines += ["", "the drive's start gains (" + ", ".join(f"{k} {v:.6g}" for k, v in b["gains"].items()) + "): "
              + (b["reason"] or f"feasible, fitness {b['fitness']:.4g}")]
    lines += load_table(b["metrics"])
    lines += [""] + margin_table(b["metrics"])
    if r.get("after"):
        a = r["after"]
        g = a["gains"]
        lines += ["", "tuned gains: " + ", ".join(f"{k} {v:.6g}" for k, v in g.items())
                  + f" (fitness {a['fitness']:.4g})"]
        lines += load_table(a["metrics"])
        lines += [""] + margin_table(a["metrics"])
        bd = r.get("binding")
        if bd:
            lines.append(f"binding constraint: {bd['constraint']} ({bd['where']}, {bd['payload_kg']:g} kg): "
                         f"{100 * bd['slack']:.3g} % of its limit to spare")
        if r.get("slack"):
            lines.append("slack per constraint (least over payloads, moves, loops): " + ", ".join(
                f"{k} {100 * v['slack']:.3g} %" for k, v in sorted(r["slack"].items(), key=lambda kv: kv[1]["slack"])))
        for flt in (r["commissioning"].get("notch_placement") or {}).get("filters", []):
            lines.append(("notch: " if flt["kind"] == "notch" else "no notch: ") + flt["reason"])
        v = r.get("verification")
        if v:
            lines.append("verification (fresh run of every test, exact-model margins): "
                         + ("passed" if v["ok"] else "FAILED: " + "; ".join(v["failed"])))
    if r.get("failure"):
        lines.append(f"\n{r['failure']}")
    lines.append(f"run folder: {r['run_dir']}")
    return "\n".join(lines)


def _write_folder(out: Path, args: argparse.Namespace, result: dict[str, Any], res: Any, payloads: list[float],
                  cfg: Any, before: list[Any], after: list[Any]) -> None:
    from feedrig.commands._common import EvalLog, run_record
    from feedrig.tuning_outputs import (c_header, dcf_fragment, history_json, plot_fitness_history,
                                        write_generations_csv, write_history_csv, write_json)

    files: list[str] = []

    def put(name: str) -> Path:
        files.append(name)
        return out / name

    rec = run_record(args, {"kind": "tune", "objective": "commissioning", "budget": result["budget"],
                            "envelope": result["envelope"], "space": result["space"], "payloads_kg": payloads,
                            "commissioning": result["commissioning"], "workers": result["workers"]})
    for k in ("space", "travel_window", "payloads"):
        rec["arguments"].pop(k, None)
    rec["state"] = "complete"
    write_json(put("run.json"), rec)
    files.append(EvalLog.NAME)
    write_history_csv(put("history.csv"), res, payloads)
    write_json(put("history.json"), history_json(res))
    write_generations_csv(put("generations.csv"), res.history)
    best = res.best_gains
    if result["best_gains"] is not None:  # feasible and verified only
        comment = (f"rig {result['rig']}, payloads {', '.join(f'{p:g}' for p in payloads)} kg ({result['combine']}), "
                   f"commissioning objective, {args.algorithm} seed {args.seed}, verified")
        gains5 = best.base() if hasattr(best, "base") else best  # the five gains of the fr_gains_t / CiA 402 objects
        write_json(put("best_gains.json"), {"gains": gains5.as_dict(), "drive_params": {**cfg.params_of(best), **dict(cfg.fixed_params)},
                                            "fitness": result["best_fitness"], "objective": "commissioning",
                                            "algorithm": args.algorithm, "seed": args.seed, "rig": result["rig"],
                                            "payloads_kg": payloads, "binding": result["binding"]})
        put("best_gains.h").write_text(c_header(gains5, comment=comment))
        put("best_gains.dcf").write_text(dcf_fragment(gains5, comment=comment))
    plot_fitness_history(res.history, put("fitness.png"),
                         title=f"{args.algorithm} on {result['rig']} (commissioning): fitness per generation")
    if after and _plot_moves(before, after, out / "moves_before_after.png", result):
        files.append("moves_before_after.png")
    for label, lts in (("before", before), ("after", after)):
        for lt in lts:
            if lt.trace is not None:
                kind = lt.report.get("kind", "move")
                mm = lt.report.get("distance_m", 0.0) * 1e3
                lt.trace.to_csv(put(f"{label}_{lt.payload_kg:g}kg_{kind}_{mm:g}mm.csv"))
    result["files"] = files + ["result.json"]
    write_json(out / "result.json", result)


def _plot_moves(before: list[Any], after: list[Any], path: Path, result: dict[str, Any]) -> bool:
    """One panel per move (first payload): the reference, the non-optimised and the tuned response."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p0 = after[0].payload_kg
    pairs = [(b, a) for b, a in zip(before, after) if a.payload_kg == p0 and a.trace is not None]
    if not pairs:
        return False
    fig, axes = plt.subplots(len(pairs), 1, figsize=(8, 2.4 * len(pairs)), squeeze=False)
    for ax, (b, a) in zip(axes[:, 0], pairs):
        ta = a.trace
        ax.plot(ta.t_s, ta["ref_m"] * 1e3, "k--", lw=1.0, label="reference")
        if b.trace is not None:
            ax.plot(b.trace.t_s, b.trace["encoder_m"] * 1e3, lw=1.0, label="start gains")
        ax.plot(ta.t_s, ta["encoder_m"] * 1e3, lw=1.3, label="tuned")
        ax.set_ylabel("mm")
        ax.set_title(f"{a.report.get('move')} ({p0:g} kg)", fontsize=9)
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="lower right", fontsize=8)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(f"commissioning tune on {result['rig']}: moves before and after", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True


_ = sys
