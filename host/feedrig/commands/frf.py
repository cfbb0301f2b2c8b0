"""feedrig frf: the frequency response of the plant or of a loop, measured on the rig as a
drive measures it (the firmware's excitation, the trace, H1 on the host), or from the model."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from feedrig.cli import UsageError, add_common, emit, float_option, int_option, parse_float_list, parse_gains, rig_from_args
from feedrig.commands._common import run_record, table


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "frf", help="measure a frequency response (plant, open/closed loop, sensitivity) and the margins",
        description="Measure the frequency response of the plant or of a loop on the rig: the drive adds its "
                    "excitation at the loop's setpoint (the current setpoint for the plant), the trace records the "
                    "loop signals, H1 estimates with coherence (rectangular window of one excitation period, "
                    "averaged over periods and moves). --model computes the same response from the rig's linear "
                    "model and the firmware's discrete controller instead (docs/frf.md).")
    p.add_argument("--gains", required=True, type=parse_gains, metavar="KI,TI,KV,TV,KP|NAME|FILE.json",
                   help="the five gains, a Table 3 name (non_optimized, ga_control_model, aga_rigid_flexible), "
                        "or a gains JSON file (a tune's best_gains.json)")
    p.add_argument("--loop", choices=["position", "speed", "current"], default="position",
                   help="the loop (default position)")
    p.add_argument("--response", choices=["plant", "open", "closed", "sensitivity"], default="closed",
                   help="plant (current command to encoder position, velocity, interferometer), or the loop's "
                        "open loop, closed loop or sensitivity (default closed)")
    p.add_argument("--signal", choices=["chirp", "prbs", "multisine"], default="multisine",
                   help="excitation (default multisine, Schroeder phases)")
    p.add_argument("--band-hz", metavar="LO,HI", default=None,
                   help="excitation band [Hz] (default: twice the resolution to 0.45 of the loop's sample rate, "
                        "at most 5 kHz)")
    p.add_argument("--amplitude", type=float_option("--amplitude", 0.0, None, lo_open=True), default=None, metavar="A",
                   help="excitation amplitude in the injection point's unit: A (plant, current loop), m/s (speed "
                        "loop), m (position loop); default 1 A, 0.002 m/s, 1e-5 m")
    p.add_argument("--resolution-hz", type=float_option("--resolution-hz", 0.0, 1.0e4, lo_open=True, unit="Hz"), default=5.0,
                   metavar="HZ",
                   help="frequency resolution: one excitation period is 1/HZ s (default 5)")
    p.add_argument("--averages", type=int_option("--averages", 2, 1000), default=3, metavar="N", help="periods averaged (default 3, at least 2)")
    p.add_argument("--settle-periods", type=int_option("--settle-periods", 1, 100), default=None, metavar="N",
                   help="periods dropped at the start of each move while the loops settle (default: those of "
                        "the first 0.2 s, at least 1)")
    p.add_argument("--open-loops", choices=["none", "position", "speed"], default="none",
                   help="--response plant: loops opened while exciting (default none: measured in closed loop)")
    p.add_argument("--model", action="store_true", help="compute the response from the model, no measurement")
    p.add_argument("--plot", metavar="FILE.png", help="Bode plot (magnitude, phase, coherence; margins marked)")
    p.add_argument("--nyquist", metavar="FILE.png", help="Nyquist plot of the loop's open loop with the "
                                                         "sensitivity circle")
    p.add_argument("--csv-out", metavar="FILE.csv", help="write frequency_hz,magnitude_db,phase_deg[,coherence]")
    add_common(p)
    p.set_defaults(func=run, attach_ok=True)


def _settings(args: argparse.Namespace) -> Any:
    from feedrig.frf import FrfSettings

    band = None
    if args.band_hz is not None:
        lo, hi = parse_float_list(args.band_hz, "--band-hz", 2)
        band = (lo, hi)
    try:
        return FrfSettings(loop=args.loop, response=args.response, signal=args.signal, band_hz=band,
                           amplitude=args.amplitude, resolution_hz=args.resolution_hz, averages=args.averages,
                           settle_periods=args.settle_periods, open_loops=args.open_loops)
    except ValueError as e:  # FrfError names the settings field: say the option the user typed
        field, sep, rest = str(e).partition(": ")
        if sep and field.isidentifier():
            raise UsageError(f"--{field.replace('_', '-')}: {rest}") from None
        raise UsageError(str(e)) from None


def _db(h: np.ndarray) -> np.ndarray:
    return 20.0 * np.log10(np.abs(h))


def _deg(h: np.ndarray) -> np.ndarray:
    return np.angle(h, deg=True)


def _unit(settings: Any) -> str:
    if settings.response == "plant":
        return "m/A"
    return {"current": "A/A", "speed": "(m/s)/(m/s)", "position": "m/m"}[settings.loop]


def run(args: argparse.Namespace) -> int:
    from feedrig import frf
    from feedrig.rig import resolve_rig

    settings = _settings(args)  # a bad setting is a FrfError (a ValueError): exit 2
    path = resolve_rig(args.rig)
    model = frf.LinearModel(path, args.gains, args.load_kg)
    result: dict[str, Any] = {"rig": None, "link": None if args.model else args.link, "gains": args.gains.as_dict(),
                              "loop": settings.loop, "response": settings.response, "unit": _unit(settings),
                              "model": bool(args.model)}
    curves: list[dict[str, Any]] = []
    traces: list[Any] = []
    nyq_open = None
    if args.model:
        plan = frf.plan_measurement(settings, model.params)
        f = np.geomspace(plan.band_hz[0], plan.band_hz[1], 600)
        r = model.responses(f)
        key = "plant.encoder_m_per_a" if settings.response == "plant" else f"{settings.loop}.{settings.response}"
        h = r[key]
        from feedrig import _native

        result["rig"] = _native.rig_info(str(path), args.load_kg)["name"]
        result["settings"] = {"band_hz": list(plan.band_hz), "points": len(f), "grid": "log",
                              "model": "plant zero-order hold at the tick + the firmware's discrete blocks",
                              "nonlinear_parts_left_out": model.nonlinear}
        result["margins"] = model.margins(settings.loop)
        coh = None
        if settings.response == "plant":
            result["plant_responses"] = {k.split(".", 1)[1]: {"magnitude_db": _db(v), "phase_deg": _deg(v)}
                                         for k, v in r.items() if k.startswith("plant.")}
        curves.append({"label": "model", "frequency_hz": f, "h": h})
        nyq_open = r[f"{settings.loop}.open"]
    else:
        with rig_from_args(args) as rig:
            rig.set_gains(args.gains)
            params = rig.params()
            plan = frf.plan_measurement(settings, params)
            traces = frf.measure(rig, plan, progress=frf.progress_to_stderr)
            result["rig"] = rig.info["name"]
        est = frf.estimate(traces, plan, kpf=float(params["kpf"]))
        f = est.frequency_hz
        result["settings"] = plan.describe()
        if settings.response == "plant":
            h = est.responses["encoder_m_per_a"]
            coh = est.coherence["encoder_m_per_a"]
            pm = frf.plant_margins(model, f, h, est.responses["current_a_per_a"])
            result["margins"] = pm[settings.loop]["margins"]
            result["plant_responses"] = {k: {"magnitude_db": _db(v), "phase_deg": _deg(v),
                                             "coherence": est.coherence[k]} for k, v in est.responses.items()}
            nyq_open = pm[settings.loop]["open"]
        else:
            h = est.responses[settings.response]
            coh = est.coherence[settings.response]
            result["margins"] = frf.margins_of(est.responses["open"], est.responses["closed"],
                                               est.responses["sensitivity"], f)
            nyq_open = est.responses["open"]
        curves.append({"label": "measured", "frequency_hz": f, "h": h, "coherence": coh})
        curves.append({"label": "model", "frequency_hz": f,
                       "h": model.response(settings.loop, settings.response, f), "style": "--"})
    result["frequency_hz"] = f
    result["magnitude_db"] = _db(h)
    result["phase_deg"] = _deg(h)
    if coh is not None:
        result["coherence"] = coh
    if settings.response == "plant":  # of the mechanics: accelerance per measured current
        pr = result["plant_responses"]
        cur = pr["current_a_per_a"]
        enc = pr["encoder_m_per_a"]
        to_c = lambda d: 10 ** (np.asarray(d["magnitude_db"]) / 20) * np.exp(1j * np.deg2rad(d["phase_deg"]))  # noqa: E731
        result.update(frf.mechanics_features(f, to_c(enc), to_c(cur)))
        result["features_of"] = "accelerance per measured current, (j 2 pi f)^2 x / i"
    else:
        result.update(frf.resonances(f, h))
        result["features_of"] = f"the {settings.response} response"
    title = (f"{result['rig']}: {settings.response}" + ("" if settings.response == "plant" else f" ({settings.loop} loop)")
             + (" model" if args.model else f", {settings.signal}"))
    _write_outputs(args, result, curves, nyq_open, traces, title)
    m = result["margins"]
    rows = [("gain margin", m["gain_margin_db"], "dB"), ("phase margin", m["phase_margin_deg"], "deg"),
            ("gain crossover", m["gain_crossover_hz"], "Hz"), ("phase crossover", m["phase_crossover_hz"], "Hz"),
            ("bandwidth (-3 dB)", m["bandwidth_hz"], "Hz"), ("peak sensitivity", m["peak_sensitivity_db"], "dB")]
    for kind in ("resonances", "antiresonances"):
        for x in result[kind]:
            z = x["damping_ratio"]
            rows.append((kind[:-1], x["frequency_hz"], "Hz" + ("" if z is None else f"  damping {z:.4f}")))
    emit(args, result, f"{title}: {settings.loop} loop margins\n" + table(rows))
    return 0


def _write_outputs(args: argparse.Namespace, result: dict[str, Any], curves: list[dict[str, Any]],
                   nyq_open: Any, traces: list[Any], title: str) -> None:
    from feedrig.jsonout import finite_json, json_default

    def csv(p: Path | str) -> None:
        cols = [result["frequency_hz"], result["magnitude_db"], result["phase_deg"]]
        head = "frequency_hz,magnitude_db,phase_deg"
        if "coherence" in result:
            cols.append(result["coherence"])
            head += ",coherence"
        np.savetxt(p, np.column_stack(cols), delimiter=",", header=head, comments="", fmt="%.17g")

    def bode(p: Path | str) -> None:
        from feedrig.frf_plots import plot_bode

        plot_bode(p, curves, title=title, unit=result["unit"],
                  margins=result["margins"] if result["response"] == "open" else None,
                  marks=[{"frequency_hz": x["frequency_hz"]} for x in result["resonances"]])

    def nyquist(p: Path | str) -> None:
        from feedrig.frf_plots import plot_nyquist

        plot_nyquist(p, [{"label": f"L ({result['loop']} loop)", "h": nyq_open}], title=title,
                     peak_sensitivity_db=result["margins"]["peak_sensitivity_db"])

    if args.csv_out:
        csv(args.csv_out)
    if args.plot:
        bode(args.plot)
    if args.nyquist:
        nyquist(args.nyquist)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        csv(out / "frf.csv")
        bode(out / "bode.png")
        nyquist(out / "nyquist.png")
        for k, tr in enumerate(traces):
            tr.to_csv(out / f"trace-{k + 1}.csv")
        (out / "frf.json").write_text(json.dumps(finite_json(result), default=json_default, indent=1) + "\n")
        rec = run_record(args, {"frf_settings": result.get("settings"),
                                "rig_metadata": traces[0].metadata if traces else None})
        (out / "run.json").write_text(json.dumps(finite_json(rec), default=json_default, indent=2) + "\n")
