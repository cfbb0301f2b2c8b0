"""feedrig demo: the main job of `make demo`.

1. The paper's three Table 3 gain sets as 0.1 m steps on paper-flexible, beside
   the paper's Fig. 16 figures.
2. A tune of paper-flexible with the paper's AGA on a modest budget, with the
   before-and-after metrics against the non-optimised gains and a run folder.
3. A commissioning tune (issue 17) on `realistic`: steps at 1, 10 and 100 mm and an
   S-curve move under the drive's limits and the margin constraints, on the
   linked rig (a commissioning trial runs about 1 s of moves: over the split LCM
   rig's lockstep that is minutes per generation), with the before/after
   frequency response (the model's) and move traces.

Both run over the split LCM rig by default: firmware and plant as separate
processes in lockstep, the host talking to the firmware as to a drive; they
start with the demo and stop when it ends. With --attach the Table 3 steps run on
the pair `feedrig rig up` started (its rig and payload); the tune still starts its
own pairs, one per worker.
"""

from __future__ import annotations

import argparse
from typing import Any

from feedrig.cli import add_common, emit, float_option, int_option

#: the paper's reported settling time [s] and overshoot [%] on its ADAMS model (Fig. 16)
PAPER_FIG16 = {
    "non_optimized": (0.035, 27.0),
    "ga_control_model": (0.027, 69.0),
    "aga_rigid_flexible": (0.020, 13.0),
}


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("demo", help="the main job: the paper's gain sets, then an AGA tune, on the split LCM rig; "
                                    "then a commissioning tune on realistic")
    p.add_argument("--amplitude", type=float_option("--amplitude", -10.0, 10.0, nonzero=True, unit="m"), default=0.1, metavar="M", help="step height [m] (default 0.1)")
    p.add_argument("--duration", type=float_option("--duration", 0.0, 100.0, lo_open=True, unit="s"), default=0.1, metavar="S",
                   help="recorded length [s] (default 0.1); a test longer than the drive's trace buffer holds at "
                        "20 kHz (0.468 s with the default channels) is recorded whole, sampled every N ticks "
                        "(the smallest N that fits; said in the output, `decimation` in the JSON)")
    p.add_argument("--population", type=int_option("--population", 4, 100_000), default=20, help="AGA population (default 20)")
    p.add_argument("--generations", type=int_option("--generations", 0, 1_000_000), default=10, help="AGA generations (default 10)")
    p.add_argument("--no-tune", action="store_true", help="only the Table 3 steps")
    p.add_argument("--no-commissioning", action="store_true", help="leave out part 3, the commissioning tune")
    p.add_argument("--commissioning-rig", default="realistic", metavar="RIG",
                   help="the rig of part 3 (default realistic)")
    add_common(p)
    p.set_defaults(func=run, link="lcm", out="runs/demo", attach_ok=True)


def table3(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    from feedrig.analysis import step_report
    from feedrig.cli import rig_from_args
    from feedrig.commands._common import write_run_files
    from feedrig.optim.space import PAPER_TABLE3
    from feedrig.rig import StepTest

    test = StepTest(amplitude_m=args.amplitude, duration_s=args.duration)
    rows = {}
    traces = {}
    with rig_from_args(args) as rig:
        for name, gains in PAPER_TABLE3.items():
            rig.set_gains(gains)
            traces[name] = rig.run(test)
            rows[name] = step_report(traces[name], amplitude_m=args.amplitude)
    first = next(iter(rows.values()))
    lines = [f"feedrig demo 1/3: the paper's Table 3 gain sets, {args.amplitude:g} m step, {args.duration:g} s, "
             f"rig {first['rig']}, link {first['link']}, payload {first['payload_kg']:g} kg\n",
             f"{'gain set (Table 3)':<20} {'settling_s':>10} {'overshoot_%':>11} {'rise_s':>8} {'IAE_m_s':>10} "
             f"{'fitness':>8} {'peak_A':>9}   {'paper: settling_s overshoot_%':>29}\n"]
    for name, r in rows.items():
        ps, po = PAPER_FIG16[name]
        lines.append(f"{name:<20} {r['settling_time_s']:>10.4f} {r['overshoot_pct']:>11.2f} {r['rise_time_s']:>8.4f} "
                     f"{r['iae']:>10.3e} {r['fitness']:>8.2f} {r['peak_current_a']:>9.1f}   "
                     f"{ps:>16.3f} {po:>12.0f}" + (f"  FAULT {r['faults']}" if r["faults"] else "") + "\n")
    if first.get("decimation", 1) > 1:
        lines.append(f"trace decimated: one sample every {first['decimation']} ticks ({first['sample_period_s']:.6g} s), "
                     "the whole test in the drive's trace buffer\n")
    lines.append("Paper figures come from its unpublished ADAMS model; this model is not tuned to them "
                 "(docs/reproduction.md).\n")
    if args.out:
        args_t3 = argparse.Namespace(**{**vars(args), "out": f"{args.out}/table3"})
        write_run_files(args_t3, traces, {"results": rows}, "table3", plot_title=f"Table 3 gain sets on {first['rig']}")
    return rows, "".join(lines)


def run(args: argparse.Namespace) -> int:
    import contextlib
    import io

    from feedrig.cli import build_parser

    rows, text = table3(args)
    result: dict[str, Any] = {"table3": rows, "paper_fig16": {k: {"settling_time_s": v[0], "overshoot_pct": v[1]}
                                                             for k, v in PAPER_FIG16.items()}}
    if args.no_tune:
        emit(args, result, text)
        return 0
    if not args.json:
        print(text, flush=True)
        print(f"feedrig demo 2/3: tune {args.rig} with the AGA over {args.link} "
              f"(population {args.population}, {args.generations} generations)", flush=True)
    argv = ["tune", "--algorithm", "aga", "--rig", args.rig, "--link", args.link, "--seed", str(args.seed),
            "--population", str(args.population), "--generations", str(args.generations),
            "--amplitude", repr(args.amplitude), "--duration", repr(args.duration), "--json"]
    if args.load_kg is not None:
        argv += ["--load-kg", repr(args.load_kg)]
    if args.out:
        argv += ["--out", f"{args.out}/tune"]
    tune_args = build_parser().parse_args(argv)
    tune_args._argv = argv  # its run.json's command line (`feedrig tune --resume` of its folder)
    # the tune's own JSON goes into ours; its text form is printed below
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = int(tune_args.func(tune_args))
    import json

    tuned = json.loads(buf.getvalue())
    result["tune"] = tuned
    if not args.json:
        from feedrig.commands.tune_run import tune_text

        print(tune_text(tuned), flush=True)
    if rc == 0 and not args.no_commissioning:
        rc = commissioning(args, result)
    if args.json:
        emit(args, result)
    return rc


#: part 3's budget: population x (generations + 1) evaluations (about 15 s on the linked rig)
COMMISSIONING_POPULATION = 20
COMMISSIONING_GENERATIONS = 12


def commissioning(args: argparse.Namespace, result: dict[str, Any]) -> int:
    """Part 3: a commissioning tune on the linked rig, its summary, and the model's frequency response of
    the speed and position loops before and after (frf_before_after.png in its folder)."""
    import contextlib
    import io
    import json

    from feedrig.cli import RunFailed, build_parser
    from feedrig.commands.tune_commissioning import summary_text

    if not args.json:
        print(f"\nfeedrig demo 3/3: a commissioning tune on {args.commissioning_rig} (linked rig; population "
              f"{COMMISSIONING_POPULATION}, {COMMISSIONING_GENERATIONS} generations)", flush=True)
    argv = ["tune", "--objective", "commissioning", "--rig", args.commissioning_rig, "--link", "linked",
            "--seed", str(args.seed), "--population", str(COMMISSIONING_POPULATION),
            "--generations", str(COMMISSIONING_GENERATIONS), "--json"]
    if args.out:
        argv += ["--out", f"{args.out}/commissioning"]
    targs = build_parser().parse_args(argv)
    targs._argv = argv
    buf = io.StringIO()
    rc = 0
    with contextlib.redirect_stdout(buf):
        try:
            rc = int(targs.func(targs))
        except RunFailed:
            rc = 1
    tuned = json.loads(buf.getvalue().splitlines()[-1]) if buf.getvalue().strip() else {}
    result["commissioning"] = tuned
    if tuned.get("feasible"):
        from feedrig.optim import Gains, gains_from_dict

        after = gains_from_dict(tuned["best_gains"])
        fr = frequency_before_after(args.commissioning_rig, Gains.from_dict(tuned["before"]["gains"]), after,
                                    None if not args.out else f"{args.out}/commissioning/frf_before_after.png",
                                    tuned["commissioning"].get("filters", []))
        tuned["frequency_response"] = fr
    if not args.json:
        print(summary_text(tuned) if tuned else "commissioning tune: no result", flush=True)
        fr = tuned.get("frequency_response")
        if fr:
            print("frequency response (model): " + "; ".join(
                f"{loop} bandwidth {fr['before'][loop]['bandwidth_hz'] or float('nan'):.4g} -> "
                f"{fr['after'][loop]['bandwidth_hz'] or float('nan'):.4g} Hz, PM {fr['before'][loop]['phase_margin_deg']:.3g} -> "
                f"{fr['after'][loop]['phase_margin_deg']:.3g} deg" for loop in ("speed", "position"))
                + (f"; figure {fr['figure']}" if fr.get("figure") else ""), flush=True)
    return rc


def frequency_before_after(rig: str, before: Any, after: Any, path: str | None,
                           filters: list[dict[str, Any]]) -> dict[str, Any]:
    """The model's margins before and after, and a Bode magnitude of the speed open loop and the
    position closed loop for both (the placed filters in the after model)."""
    import numpy as np

    from feedrig import frf
    from feedrig.rig import resolve_rig

    p = resolve_rig(rig)
    out: dict[str, Any] = {"before": {}, "after": {}}
    curves = {}
    for label, g in (("before", before), ("after", after)):
        from feedrig.commissioning import filter_params

        m = frf.LinearModel(p, g, None, filter_params(filters) if label == "after" and filters else None)
        for loop in ("current", "speed", "position"):
            out[label][loop] = m.margins(loop)
        f = np.geomspace(1.0, 0.45 / m.tick_s, 800)
        r = m.responses(f)
        curves[label] = (f, r["speed.open"], r["position.closed"])
    if path is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
        for label, (f, lv, tp) in curves.items():
            a1.semilogx(f, 20 * np.log10(np.abs(lv)), label=f"{label}: speed open loop")
            a2.semilogx(f, 20 * np.log10(np.abs(tp)), label=f"{label}: position closed loop")
        for a in (a1, a2):
            a.axhline(0.0, color="k", lw=0.6)
            a.set_xlabel("frequency [Hz]")
            a.set_ylabel("magnitude [dB]")
            a.grid(True, which="both", alpha=0.3)
            a.legend(fontsize=8)
        a2.axhline(-3.0, color="r", lw=0.6, ls="--")
        fig.suptitle(f"{rig}: the model's frequency response before and after the commissioning tune", fontsize=10)
        fig.tight_layout()
        fig.savefig(path, dpi=100)
        plt.close(fig)
        out["figure"] = path
    return out
