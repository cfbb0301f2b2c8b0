"""The `feedrig` command line.

Every sub-command lives in a module of ``feedrig.commands`` that defines
``add_parser(subparsers)`` and ``run(args) -> int``; this module adds the common
options to each and maps errors to exit codes:

- 0: success;
- 2: bad usage or bad input (a one-line reason on stderr);
- 1: a run that failed (fault, timeout, lost link), with the reason in the JSON
  object on stdout when ``--json``.

With ``--json`` exactly one JSON object is written to stdout and nothing else.

``--attach`` (with ``--prefix P`` for ``--link lcm`` or ``--can-if IF`` for
``--link can``) makes a command use the firmware and plant pair that ``feedrig
rig up`` started instead of starting its own; the rig file and payload are then
the pair's (an explicit ``--rig`` or ``--load-kg`` must match them). Commands that
run tests through :func:`rig_from_args` take it (step, sine, demo); the others
refuse it (exit 2).
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import pkgutil
import sys
from pathlib import Path
from typing import Any, Sequence

from feedrig.rig import FeedrigError, LinkError, ParamRefused, Rig, RigFileError, TraceError, DriveError

__all__ = ["main", "UsageError", "RunFailed", "emit", "add_common", "parse_gains", "parse_float_list",
           "rig_from_args"]


class UsageError(Exception):
    """Bad usage or bad input: exit status 2."""


class RunFailed(Exception):
    """A run that failed: exit status 1. ``payload`` goes into the JSON output."""

    def __init__(self, reason: str, payload: dict[str, Any] | None = None) -> None:
        super().__init__(reason)
        self.payload = payload or {}


def _json_default(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _finite(o: Any) -> Any:
    """JSON has no NaN or infinity (see tuning_outputs.finite_json)."""
    from feedrig.tuning_outputs import finite_json

    return finite_json(o)


def emit(args: argparse.Namespace, obj: dict[str, Any], text: str | None = None) -> None:
    """The command's result: one JSON object with --json, else the text."""
    if getattr(args, "json", False):
        sys.stdout.write(json.dumps(_finite(obj), default=_json_default, sort_keys=False) + "\n")
    elif text is not None:
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
    sys.stdout.flush()


def parse_float_list(s: str, name: str, n: int | None = None) -> list[float]:
    try:
        vals = [float(x) for x in s.split(",") if x.strip() != ""]
    except ValueError:
        raise UsageError(f"{name}: expected comma-separated numbers (got {s!r})") from None
    if n is not None and len(vals) != n:
        raise UsageError(f"{name}: expected {n} comma-separated numbers (got {len(vals)}: {s!r})")
    if not vals:
        raise UsageError(f"{name}: expected at least one number (got {s!r})")
    for v in vals:
        if not math.isfinite(v):
            raise UsageError(f"{name}: values must be finite (got {s!r})")
    return vals


def parse_gains(s: str) -> Any:
    """KI,TI,KV,TV,KP, a Table 3 name (non_optimized, ga_control_model, aga_rigid_flexible), or a
    gains JSON file: a tune's ``best_gains.json`` (``{"gains": {"ki": ..., ...}, ...}``) or an
    object with the five keys itself."""
    from feedrig.optim.space import PAPER_TABLE3, Gains

    if s in PAPER_TABLE3:
        return PAPER_TABLE3[s]
    if s.lower().endswith(".json") or ("," not in s and Path(s).is_file()):
        return _gains_file(s)
    parts = [x.strip() for x in s.split(",") if x.strip() != ""]
    if len(parts) == 1 and not _is_number(parts[0]):
        raise UsageError(f"--gains: unknown gain set {s!r} (known: {', '.join(PAPER_TABLE3)}; or five numbers "
                         "KI,TI,KV,TV,KP, or a gains JSON file such as a tune's best_gains.json)")
    vals = parse_float_list(s, "--gains", 5)
    try:
        return Gains(*vals)
    except ValueError as e:
        raise UsageError(f"--gains: {e}") from None


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _gains_file(path: str) -> Any:
    """The gains of a JSON file (see :func:`parse_gains`); any problem is a UsageError naming the file."""
    from feedrig.optim.space import GENE_NAMES, Gains

    try:
        doc = json.loads(Path(path).read_text())
    except OSError as e:
        raise UsageError(f"--gains: cannot read {path}: {e.strerror or e}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise UsageError(f"--gains: {path} is not JSON ({e})") from None
    d = doc.get("gains", doc) if isinstance(doc, dict) else None
    if not isinstance(d, dict):
        raise UsageError(f"--gains: {path}: expected an object with the keys {', '.join(GENE_NAMES)} "
                         "(or a tune's best_gains.json, which holds them under \"gains\")")
    missing = [k for k in GENE_NAMES if k not in d]
    extra = sorted(k for k in d if k not in GENE_NAMES)
    if missing or extra:
        raise UsageError(f"--gains: {path}: needs exactly the keys {', '.join(GENE_NAMES)}"
                         + (f" (missing {', '.join(missing)})" if missing else "")
                         + (f" (unknown {', '.join(extra)})" if extra else ""))
    vals: list[float] = []
    for k in GENE_NAMES:
        v = d[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise UsageError(f"--gains: {path}: {k} must be a number (got {v!r})")
        vals.append(float(v))
    try:
        return Gains(*vals)
    except ValueError as e:
        raise UsageError(f"--gains: {path}: {e}") from None


class _DefaultRig(str):
    """The --rig default, told apart from the same name given explicitly (--attach uses the pair's)."""


def add_common(p: argparse.ArgumentParser, *, pair: bool = True) -> None:
    """The common options; ``pair=False`` leaves out --attach / --prefix / --can-if (for
    `feedrig rig`, which has its own). A command that honours them (through
    :func:`rig_from_args`) sets ``attach_ok=True`` in its defaults; the others refuse them."""
    g = p.add_argument_group("common options")
    g.add_argument("--rig", default=_DefaultRig("paper-flexible"),
                   help="rig name (paper-rigid, paper-flexible, realistic) or path to a rig file "
                        "(default paper-flexible; with --attach the pair's)")
    g.add_argument("--link", default="linked", choices=["linked", "lcm", "can"], help="how to reach firmware and plant")
    g.add_argument("--load-kg", type=float, default=None, metavar="KG", help="payload on the workbench [kg] (default: the rig's)")
    g.add_argument("--seed", type=int, default=0, help="seed for noise and optimisers")
    g.add_argument("--json", action="store_true", help="print one JSON object on stdout, nothing else")
    g.add_argument("--out", default=None, metavar="DIR", help="write results into DIR")
    if pair:
        g.add_argument("--attach", action="store_true",
                       help="--link lcm or can: use the pair `feedrig rig up` started instead of starting one "
                            "(its rig and payload)")
        g.add_argument("--prefix", default=None, metavar="P",
                       help="--link lcm: LCM channel prefix of the pair (with --attach default: the only one up)")
        g.add_argument("--can-if", default=None, metavar="IF",
                       help="--link can: SocketCAN interface (default vcan0; with --attach: the only CAN pair up)")
        p.set_defaults(attach_ok=False)


def _check_pair_options(args: argparse.Namespace) -> None:
    """--attach / --prefix / --can-if: refused where they cannot apply (exit 2); with --attach,
    find the running pair (exit 2 when none is) and take its rig and payload."""
    if not hasattr(args, "attach"):
        return  # `feedrig rig`: options of its own
    given = [o for o, v in (("--attach", args.attach), ("--prefix", args.prefix), ("--can-if", args.can_if))
             if v not in (None, False)]
    if not given:
        return
    if not getattr(args, "attach_ok", False):
        raise UsageError(f"{given[0]}: `feedrig {args.command}` does not use a running pair "
                         "(step, sine and demo do)")
    if args.link == "linked":
        raise UsageError(f"{given[0]}: needs --link lcm or --link can (the linked rig runs inside the command; "
                         "a pair is started with `feedrig rig up --link lcm`)")
    if args.prefix is not None and args.link != "lcm":
        raise UsageError("--prefix: an LCM option (--link lcm); a CAN pair is chosen with --can-if")
    if args.can_if is not None and args.link != "can":
        raise UsageError("--can-if: a CAN option (--link can); an LCM pair is chosen with --prefix")
    if args.attach:
        _take_pair(args)


def _take_pair(args: argparse.Namespace) -> None:
    from feedrig import _native
    from feedrig.links import procs
    from feedrig.rig import resolve_rig

    link = args.link
    key = args.prefix if link == "lcm" else args.can_if
    opt = "--prefix" if link == "lcm" else "--can-if"
    where = "" if key is None else (f" on prefix {key}" if link == "lcm" else f" on {key}")
    up = f"`feedrig rig up --link {link}" + ("" if key is None else f" {opt} {key}") + "`"
    if key is not None:
        path = procs.state_path(key, link)
        st = procs.read_state(path)
        found = [(path, st)] if st else []
    else:
        found = procs.all_states(link)

    def running(s: dict[str, Any]) -> bool:
        sup = int(s.get("supervisor", {}).get("pid", 0) or 0)
        return s.get("state") == "running" and bool(sup) and procs.pid_alive(sup)

    live = [(p, s) for p, s in found if running(s)]
    if not live:
        if found:
            s = found[0][1]
            on = f"prefix {s.get('prefix')}" if link == "lcm" else str(s.get("can_if"))
            raise UsageError(f"--attach: the {link} rig on {on} is not running (state {s.get('state')}; "
                             f"`feedrig rig status --link {link}`)")
        raise UsageError(f"--attach: no {link} rig is up{where} (start one with {up})")
    if len(live) > 1:
        names = ", ".join(str(s.get("prefix") if link == "lcm" else s.get("can_if")) for _, s in live)
        raise UsageError(f"--attach: several {link} rigs are up ({names}); choose one with {opt}")
    state = live[0][1]
    pair_rig = Path(state["rig"]).resolve()
    name = f"prefix {state.get('prefix')}" if link == "lcm" else str(state.get("can_if"))
    if not isinstance(args.rig, _DefaultRig) and resolve_rig(args.rig) != pair_rig:
        raise UsageError(f"--rig: the {link} rig on {name} runs {pair_rig}, not {resolve_rig(args.rig)} "
                         "(leave --rig out to use the pair's)")
    pair_kg = state.get("payload_kg")
    if args.load_kg is not None:
        try:
            have = _native.rig_info(str(pair_rig), pair_kg)["payload_kg"]
        except (_native.RigFileError, RuntimeError) as e:
            raise RigFileError(f"rig: {pair_rig}: {e}") from None
        if have != args.load_kg:
            raise UsageError(f"--load-kg: the {link} rig on {name} carries {have:g} kg, set when it was started "
                             f"(leave --load-kg out, or start a pair with `feedrig rig up --load-kg {args.load_kg:g}`)")
    args.rig = str(pair_rig)
    args.load_kg = pair_kg if args.load_kg is None else args.load_kg
    args.attached = {"link": link, **({"prefix": state.get("prefix"), "url": state.get("url"),
                                       "tick_url": state.get("tick_url")} if link == "lcm" else
                                      {"can_if": state.get("can_if"), "node_id": state.get("node_id"),
                                       "plant_node": state.get("plant_node")})}


def rig_from_args(args: argparse.Namespace) -> Rig:
    """Open the rig the common options name: --rig, --link, --seed, --load-kg, and with --attach
    the running pair (found by main(); --prefix / --can-if without --attach go to the pair that
    the link starts)."""
    from feedrig.rig import open_rig

    opts: dict[str, Any] = {}
    att = getattr(args, "attached", None)
    if getattr(args, "attach", False) and att is None:
        _take_pair(args)  # called without main()
        att = args.attached
    if att is not None:
        if args.link == "lcm":
            opts = {"attach": True, "prefix": att["prefix"], "lcm_url": att["url"], "tick_url": att["tick_url"]}
        else:
            opts = {"attach": True, "can_if": att["can_if"], "node_id": int(att["node_id"] or 1),
                    "plant_node": int(att["plant_node"] or 2)}
    elif getattr(args, "prefix", None) is not None:
        opts = {"prefix": args.prefix}
    elif getattr(args, "can_if", None) is not None:
        opts = {"can_if": args.can_if}
    return open_rig(args.rig, link=args.link, seed=args.seed, payload_kg=args.load_kg, **opts)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> Any:  # exit 2 with a one-line reason
        raise UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    import feedrig.commands as cmds

    parser = _Parser(prog="feedrig", description="Rehearsal rig and tuner for linear-motor feed axes.")
    from feedrig import __version__

    parser.add_argument("--version", action="version", version=f"feedrig {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for info in sorted(pkgutil.iter_modules(cmds.__path__), key=lambda m: m.name):
        mod = importlib.import_module(f"feedrig.commands.{info.name}")
        if hasattr(mod, "add_parser"):
            mod.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    want_json = "--json" in argv
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if getattr(args, "load_kg", None) is not None and not (0.0 <= args.load_kg <= 1000.0):
            raise UsageError(f"--load-kg: must be in [0, 1000] kg (got {args.load_kg:g})")
        _check_pair_options(args)
        return int(args.func(args))
    except (UsageError, RigFileError, ParamRefused, ValueError) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        if want_json:
            sys.stdout.write(json.dumps({"error": msg, "exit_status": 2}) + "\n")
        sys.stderr.write(f"feedrig: {msg}\n")
        return 2
    except (RunFailed, DriveError, LinkError, TraceError, FeedrigError) as e:
        payload = dict(getattr(e, "payload", {}) or {})
        payload.update({"error": str(e), "exit_status": 1})
        if want_json:
            sys.stdout.write(json.dumps(_finite(payload), default=_json_default) + "\n")
        sys.stderr.write(f"feedrig: {e}\n")
        return 1
    except KeyboardInterrupt:
        sys.stderr.write("feedrig: interrupted\n")
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
