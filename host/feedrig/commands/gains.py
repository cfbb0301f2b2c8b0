"""feedrig gains push|pull: a tuned set to a running drive and back, the way it goes to a real one.

``push`` writes the five gains and the drive parameters of a gain file (a tune's best_gains.json:
the feedforward and the placed filters under ``drive_params``) to the drive as one atomic
parameter set over the link (LCM PARAM_WRITE, CAN 0x2100 transactions; linked: in process), reads
every parameter back and compares them bit for bit, and with ``--store`` makes the drive store
them (docs/drive-params.md: it boots with them from then on). ``pull`` reads the drive's gains
and drive parameters and writes them as a gain file and, with ``--dcf``, as the CANopen DCF
fragment the tuner writes (for a CANopen tool)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from feedrig.cli import RunFailed, UsageError, add_common, emit, rig_from_args
from feedrig.commands._common import table

#: the drive parameters a gain file may carry besides the five gains (pull reads these back);
#: the filters' are those of the firmware's table whose names start with these prefixes
DRIVE_PARAM_NAMES: tuple[str, ...] = ("kvff", "kaff_a_per_m_s2")
FILTER_PREFIXES: tuple[str, ...] = ("i_filt", "v_filt")


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("gains", help="push a gain set to a running drive and read it back, or pull the drive's",
                       description="push: write a gain set (five numbers, a Table 3 name or a gain file such as a "
                                   "tune's best_gains.json with its drive_params) to the drive, read it back and "
                                   "compare bit for bit (--store: the drive stores it). pull: read the drive's gains "
                                   "and drive parameters into a gain file (--dcf: also a CANopen DCF fragment).")
    p.add_argument("action", choices=["push", "pull"], metavar="push|pull")
    p.add_argument("--gains", default=None, metavar="KI,TI,KV,TV,KP|NAME|FILE.json",
                   help="push: the gain set (required)")
    p.add_argument("--store", action="store_true",
                   help="push: the drive stores the parameter set it then runs with (CiA 301 0x1010 on CAN)")
    p.add_argument("--to", default=None, metavar="FILE.json", help="pull: write the gain file here")
    p.add_argument("--dcf", default=None, metavar="FILE.dcf", help="pull: also write the DCF fragment here")
    add_common(p)
    p.set_defaults(func=run, attach_ok=True)


def _gain_file(path: str) -> tuple[Any, dict[str, float]]:
    """The gains and the drive_params of a gain file."""
    from feedrig.cli import gains_file

    gains = gains_file(path)
    doc = json.loads(Path(path).read_text())
    dp = doc.get("drive_params", {}) if isinstance(doc, dict) else {}
    if not isinstance(dp, dict):
        raise UsageError(f"--gains: {path}: drive_params must be an object of parameter names and numbers")
    params: dict[str, float] = {}
    for k, v in dp.items():
        if v in ("inf", "-inf"):  # JSON's stand-in for an infinity (finite_json)
            v = float(v)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(float(v)):
            raise UsageError(f"--gains: {path}: drive_params.{k} must be a number (got {v!r})")
        params[str(k)] = float(v)
    return gains, params


def _check_paths(args: argparse.Namespace) -> None:
    for opt, v in (("--to", args.to), ("--dcf", args.dcf)):
        if v is None:
            continue
        d = Path(v).parent if str(Path(v).parent) else Path(".")
        if not d.is_dir():
            raise UsageError(f"{opt}: {d} is not a directory")
        if Path(v).is_dir():
            raise UsageError(f"{opt}: {v} is a directory")


def run(args: argparse.Namespace) -> int:
    from feedrig import _native
    from feedrig.cli import parse_gains
    from feedrig.rig import ParamRefused

    if args.action == "push":
        if args.gains is None:
            raise UsageError("--gains: push needs the gain set to push")
        if args.to is not None or args.dcf is not None:
            raise UsageError(f"{'--to' if args.to is not None else '--dcf'}: an option of pull")
        if args.gains.lower().endswith(".json"):
            gains, params = _gain_file(args.gains)
        else:
            gains, params = parse_gains(args.gains), {}
        known = {str(r["name"]) for r in _native.param_table()}
        unknown = sorted(k for k in params if k not in known)
        if unknown:
            raise UsageError(f"--gains: drive_params.{unknown[0]}: not a parameter of the drive's table")
    else:
        if args.gains is not None or args.store:
            raise UsageError(f"{'--gains' if args.gains is not None else '--store'}: an option of push")
        _check_paths(args)
    with rig_from_args(args) as rig:
        if args.action == "push":
            want = {**gains.as_dict(), **params}
            try:
                rig.set_params(want)
            except ParamRefused as e:
                raise UsageError(f"--gains: the drive refused {e.param}: {e.reason} (its previous set stays active)") \
                    from None
            back = rig.params()
            diff = {k: {"pushed": v, "read_back": back.get(k)} for k, v in want.items() if back.get(k) != v}
            stored = False
            if args.store and not diff:
                rig.store_params()
                stored = True
            result = {"action": "push", "link": args.link, "rig": rig.info["name"], "pushed": want,
                      "read_back": {k: back.get(k) for k in want}, "match": not diff, "mismatch": diff,
                      "stored": stored}
            rows = [(k, v, "read back equal" if k not in diff else f"read back {back.get(k)!r}") for k, v in want.items()]
            text = table(rows) + f"\n{'all read back bit for bit' if not diff else 'MISMATCH'}" + \
                (", stored by the drive" if stored else "")
            if diff:
                if not args.json:
                    emit(args, result, text)
                raise RunFailed(f"gains push: {len(diff)} parameters read back different ({', '.join(diff)})", result)
            emit(args, result, text)
            return 0
        back = rig.params()
        info = rig.info
    from feedrig.optim import Gains
    from feedrig.optim.space import GENE_NAMES
    from feedrig.tuning_outputs import dcf_fragment, write_json

    g = Gains(**{k: back[k] for k in GENE_NAMES})
    dp = {k: v for k, v in back.items() if k in DRIVE_PARAM_NAMES or k.startswith(FILTER_PREFIXES)}
    doc = {"gains": g.as_dict(), "drive_params": dp, "source": f"pulled from the drive over {args.link}",
           "rig": info["name"]}
    result = {"action": "pull", "link": args.link, **doc}
    if args.to is not None:
        write_json(Path(args.to), doc)
        result["file"] = args.to
    if args.dcf is not None:
        Path(args.dcf).write_text(dcf_fragment(g, comment=f"pulled from the drive over {args.link} (rig {info['name']})"))
        result["dcf"] = args.dcf
    emit(args, result, table([(k, v, "") for k, v in {**g.as_dict(), **dp}.items()]))
    return 0
