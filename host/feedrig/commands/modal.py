"""feedrig modal: the rig's modes -- the damped (complex) modes and, labelled as
such, the undamped normal modes with their modal mass and participation.

The damping of the built-in mechanics is far from proportional (guide and joint
dampers), so the diagonal D_ii / (2 omega_i) of the undamped modes is not a
damping ratio the system has. The damping ratios listed come only from the
eigenvalues of the damped state matrix [0 I; -K -D] the plant integrates
(sim/include/feedrig/sim/modal_analysis.hpp): oscillatory pairs with their
damped and natural frequency and damping ratio, real (over-damped) poles with a
time constant and no frequency, the rigid body as such. For a rig with LuGre
guide friction a second table gives the pre-rolling (stuck) linearisation.

The table is a property of the rig file: the host assembles the mechanics and
solves for the modes itself, no firmware or plant takes part. So ``--link`` other
than ``linked`` (and ``--attach``) is refused (exit 2) rather than silently
ignored. ``--out DIR`` writes ``modes.json`` (the --json object), ``modes.csv``
(the undamped modes), ``complex_modes.csv`` (the damped ones; units in the
headers) and ``run.json`` (the run record) into DIR.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from feedrig.cli import UsageError, add_common, emit

#: the undamped modes' CSV columns: (header with its unit, key of the mode dict). No damping
#: ratio: the undamped modes have none (see the module docstring).
CSV_COLUMNS = (("mode", None), ("undamped_frequency_hz", "frequency_hz"), ("modal_mass_kg", "modal_mass_kg"),
               ("participation_encoder", "participation_encoder"), ("participation_mirror", "participation_mirror"))
#: the damped modes' CSV columns (kind: 0 rigid, 1 oscillatory, 2 real)
COMPLEX_CSV_COLUMNS = (("mode", None), ("kind", "kind"), ("real_1_s", "real_1_s"), ("imag_rad_s", "imag_rad_s"),
                       ("damped_frequency_hz", "damped_frequency_hz"),
                       ("natural_frequency_hz", "natural_frequency_hz"), ("damping_ratio", "damping_ratio"),
                       ("time_constant_s", "time_constant_s"), ("multiplicity", "multiplicity"))
KIND_CODES = {"rigid": 0, "oscillatory": 1, "real": 2}
#: what the undamped table's modal mass is
MODAL_MASS_NOTE = ("modal_mass_kg: the mode's generalised mass with the mode scaled to a largest X displacement "
                   "of 1 over motor, encoder, mirror, payload and guide (1 / max_p phi_p^2; mode 0: the moving "
                   "mass); large for a mode that barely shows at those points")


def undamped_modes(modes: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The normal modes of (K, M) without the diagonal damping term (not a damping ratio of the system)."""
    return [{k: v for k, v in m.items() if k != "damping_ratio"} for m in modes]


def complex_lines(title: str, cmodes: list[dict[str, Any]]) -> list[str]:
    """The damped modes as text: one line per oscillatory pair / real pole / the rigid body."""
    lines = [title, f"{'mode':>4}  {'kind':<12}  {'damped_hz':>10}  {'natural_hz':>10}  {'damping_ratio':>13}  "
                    f"{'time_constant_s':>15}  {'eigenvalue_1_s':>28}"]
    for i, c in enumerate(cmodes):
        lam = f"{c['real_1_s']:.6g} {'+-' if c['imag_rad_s'] > 0 else '  '} {c['imag_rad_s']:.6g}j"
        if c["kind"] == "oscillatory":
            lines.append(f"{i:>4}  {'oscillatory':<12}  {c['damped_frequency_hz']:>10.3f}  "
                         f"{c['natural_frequency_hz']:>10.3f}  {c['damping_ratio']:>13.4f}  {'':>15}  {lam:>28}")
        elif c["kind"] == "real":
            lines.append(f"{i:>4}  {'real':<12}  {'-':>10}  {'-':>10}  {'over-damped':>13}  "
                         f"{c['time_constant_s']:>15.6g}  {lam:>28}")
        else:
            held = "free" if c["multiplicity"] >= 2 else "velocity damped"
            lines.append(f"{i:>4}  {'rigid':<12}  {'-':>10}  {'-':>10}  {'-':>13}  {'':>15}  "
                         f"{'0 (x' + str(c['multiplicity']) + ', ' + held + ')':>28}")
    return lines


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("modal", help="print the mode table of the rig's mechanics",
                       description="Print the mode table of the rig's mechanics. The table is computed on the "
                                   "host from the rig file (no firmware or plant takes part): --link lcm / can "
                                   "and --attach are refused. --out DIR writes modes.json, modes.csv (units in "
                                   "the header) and run.json into DIR.")
    p.add_argument("--export", metavar="FILE.toml", help="write the reduced model as a modal data file")
    add_common(p)
    p.set_defaults(func=run)


def write_mode_files(args: argparse.Namespace, result: dict[str, Any], info: dict[str, Any]) -> None:
    """modes.json, modes.csv and run.json under --out DIR (as step/sine write their results)."""
    import json

    import numpy as np

    from feedrig.jsonout import finite_json
    from feedrig.commands._common import run_record

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = [[float(i), *(float(m[k]) for _, k in CSV_COLUMNS[1:])] for i, m in enumerate(result["modes"])]
    np.savetxt(out / "modes.csv", np.array(rows, dtype=np.float64).reshape(-1, len(CSV_COLUMNS)), delimiter=",",
               header=",".join(h for h, _ in CSV_COLUMNS), comments="", fmt="%.17g")
    crows = [[float(i), *(float(KIND_CODES[c[k]]) if k == "kind" else float(c[k]) for _, k in COMPLEX_CSV_COLUMNS[1:])]
             for i, c in enumerate(result["complex_modes"])]
    np.savetxt(out / "complex_modes.csv", np.array(crows, dtype=np.float64).reshape(-1, len(COMPLEX_CSV_COLUMNS)),
               delimiter=",", header=",".join(h for h, _ in COMPLEX_CSV_COLUMNS), comments="", fmt="%.17g")
    (out / "modes.json").write_text(json.dumps(finite_json(result), indent=2, default=str) + "\n")
    (out / "run.json").write_text(json.dumps(finite_json(run_record(args, {"rig_metadata": info})), indent=2,
                                             default=str) + "\n")


def run(args: argparse.Namespace) -> int:
    from feedrig import _native
    from feedrig.errors import rig_file_error
    from feedrig.rig import RigFileError, resolve_rig

    if args.link != "linked":
        raise UsageError(f"modal: --link {args.link}: the mode table is computed on the host from the rig file, "
                         "no firmware or plant takes part (leave --link out)")
    path = resolve_rig(args.rig)
    if args.out:  # before --export, which may name a file in it
        Path(args.out).mkdir(parents=True, exist_ok=True)
    try:
        info = _native.rig_info(str(path), args.load_kg)
        modes = undamped_modes(_native.rig_modes(str(path), args.load_kg))
        cmodes = _native.rig_complex_modes(str(path), args.load_kg, "sliding")
        try:
            pre = _native.rig_complex_modes(str(path), args.load_kg, "pre-rolling")
        except _native.RigFileError:  # not a LuGre guide: no pre-rolling state
            pre = None
        if args.export:
            _native.export_modal(str(path), args.load_kg, args.export)
    except _native.RigFileError as e:  # e.g. a mode count the mechanics do not have: name the file
        raise rig_file_error(path, e) from None
    except RuntimeError as e:  # a value that only fails once the mechanics are assembled
        raise RigFileError(f"rig: {path}: {e}") from None
    lines = [f"rig {info['name']} ({info['mechanics']}), payload {info['payload_kg']:g} kg", ""]
    lines += complex_lines("damped modes: eigenvalues of the damped state matrix [0 I; -K -D]"
                           + (" (guides sliding: viscous part only)" if pre is not None else ""), cmodes)
    if pre is not None:
        lines += [""] + complex_lines("damped modes, guides in pre-rolling (LuGre linearised: sigma0 and "
                                      "sigma1 + sigma2 at the guide)", pre)
    lines += ["", "undamped normal modes of (K, M) -- no damping ratio: the damping is not proportional",
              f"{'mode':>4}  {'undamped_hz':>12}  {'modal_mass_kg':>13}  {'particip_encoder':>16}  {'particip_mirror':>15}"]
    for i, m in enumerate(modes):
        mm = m["modal_mass_kg"]
        lines.append(f"{i:>4}  {m['frequency_hz']:>12.3f}  {mm if math.isfinite(mm) else float('inf'):>13.4f}  "
                     f"{m['participation_encoder']:>16.4f}  {m['participation_mirror']:>15.4f}")
    lines.append(MODAL_MASS_NOTE)
    result = {"rig": info["name"], "payload_kg": info["payload_kg"], "mechanics": info["mechanics"],
              "complex_modes": cmodes, "complex_modes_pre_rolling": pre,
              "modes": modes, "modal_mass_note": MODAL_MASS_NOTE, "exported": args.export}
    if args.out:
        write_mode_files(args, result, {**info, "rig_path": str(path)})
        lines.append(f"written: {Path(args.out) / 'modes.csv'}, modes.json, run.json")
    emit(args, result, "\n".join(lines))
    return 0
