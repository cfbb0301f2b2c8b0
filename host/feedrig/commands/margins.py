"""feedrig margins: the stability margins of a gain set, from the rig's linear model or from a
measured plant response (a CSV, e.g. exported from a real drive's tool) closed by the
firmware's controller."""

from __future__ import annotations

import argparse
from typing import Any

from feedrig.cli import UsageError, add_common, emit, parse_gains
from feedrig.commands._common import table


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "margins", help="gain and phase margins, bandwidth and peak sensitivity of each loop of a gain set",
        description="Margins of every loop of a gain set: from the rig's linear model and the firmware's discrete "
                    "controller, or (--plant-frf) from a measured plant response, current command to encoder "
                    "position (CSV columns frequency_hz, magnitude_db re 1 m/A, phase_deg; e.g. from `feedrig frf "
                    "--response plant --csv-out` or a real drive's tool), closed by the firmware's speed and "
                    "position loops with the rig's tick, filters and dividers (docs/frf.md).")
    p.add_argument("--gains", required=True, type=parse_gains, metavar="KI,TI,KV,TV,KP|NAME|FILE.json",
                   help="the five gains, a Table 3 name (non_optimized, ga_control_model, aga_rigid_flexible), "
                        "or a gains JSON file (a tune's best_gains.json)")
    p.add_argument("--plant-frf", metavar="FILE.csv", default=None,
                   help="a measured plant response instead of the model's plant")
    add_common(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from feedrig import _native, frf
    from feedrig.rig import resolve_rig

    if args.link != "linked":
        raise UsageError(f"margins: --link {args.link}: margins are computed on the host (measure a plant with "
                         "`feedrig frf --response plant --link ...` and pass it as --plant-frf)")
    path = resolve_rig(args.rig)
    model = frf.LinearModel(path, args.gains, args.load_kg)
    result: dict[str, Any] = {"rig": _native.rig_info(str(path), args.load_kg)["name"],
                              "gains": args.gains.as_dict()}
    if args.plant_frf is None:
        result["source"] = "model"
        result["loops"] = {loop: model.margins(loop) for loop in ("current", "speed", "position")}
        if model.nonlinear:
            result["nonlinear_parts_left_out"] = model.nonlinear
    else:
        f, h = frf.read_plant_csv(args.plant_frf)
        result["source"] = "plant-frf"
        result["plant_frf"] = str(args.plant_frf)
        pm = frf.plant_margins(model, f, h)
        # the current loop is inside the measured plant: its margins need the current response
        result["loops"] = {"current": None, **{k: v["margins"] for k, v in pm.items()}}
    rows = []
    for loop, m in result["loops"].items():
        if m is None:
            rows.append((f"{loop}: inside the measured plant", None, ""))
            continue
        rows += [(f"{loop}: gain margin", m["gain_margin_db"], "dB"),
                 (f"{loop}: phase margin", m["phase_margin_deg"], "deg"),
                 (f"{loop}: gain crossover", m["gain_crossover_hz"], "Hz"),
                 (f"{loop}: phase crossover", m["phase_crossover_hz"], "Hz"),
                 (f"{loop}: bandwidth (-3 dB)", m["bandwidth_hz"], "Hz"),
                 (f"{loop}: peak sensitivity", m["peak_sensitivity_db"], "dB")]
    emit(args, result, table(rows))
    return 0
