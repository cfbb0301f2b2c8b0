"""The `feedrig` command line.

Every sub-command lives in a module of ``feedrig.commands`` that defines
``add_parser(subparsers)`` and ``run(args) -> int``; this module adds the common
options to each and maps errors to exit codes:

- 0: success;
- 2: bad usage or bad input, refused before anything runs (a one-line reason on
  stderr naming the option): numbers are checked by :func:`int_option` /
  :func:`float_option`, output paths by :func:`check_output_paths`, the rig name,
  and the bus address (:func:`_check_bus_free`), all here;
- 1: a run that failed (fault, timeout, lost link), with the reason in the JSON
  object on stdout when ``--json``;
- 130 / 143: interrupted by SIGINT / SIGTERM (:class:`Interrupted`; tune, compare
  and reproduce save their run folder first, marked interrupted).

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
import contextlib
import importlib
import json
import math
import os
import pkgutil
import sys
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

from feedrig.jsonout import finite_json, json_default
from feedrig.rig import FeedrigError, LinkError, ParamRefused, Rig, RigFileError, TraceError, DriveError

__all__ = ["main", "UsageError", "RunFailed", "Interrupted", "emit", "add_common", "parse_gains",
           "parse_float_list", "rig_from_args", "int_option", "float_option", "check_output_paths",
           "SEED_MAX", "OUTPUT_DIR_OPTIONS", "OUTPUT_FILE_OPTIONS", "EXIT_OK", "EXIT_FAILED", "EXIT_USAGE",
           "EXIT_SIGINT", "EXIT_SIGTERM"]

#: exit statuses of every command (README "Exit status")
EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
EXIT_SIGINT, EXIT_SIGTERM = 128 + 2, 128 + 15

#: the largest --seed (the plant's noise generator takes a 64-bit seed; compare and
#: reproduce count seeds up from it)
SEED_MAX = 2**32 - 1


class UsageError(Exception):
    """Bad usage or bad input: exit status 2."""


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM while a command runs (main() turns SIGTERM into this too): exit status
    128 + ``signum`` (130, 143). A command that saved its work raises it again with ``payload``
    (the run folder, what it holds), which goes into the JSON output."""

    def __init__(self, signum: int = 2, payload: dict[str, Any] | None = None) -> None:
        super().__init__(signal_name(signum))
        self.signum = int(signum)
        self.payload = payload or {}


def signal_name(signum: int) -> str:
    import signal

    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


class RunFailed(Exception):
    """A run that failed: exit status 1. ``payload`` goes into the JSON output."""

    def __init__(self, reason: str, payload: dict[str, Any] | None = None) -> None:
        super().__init__(reason)
        self.payload = payload or {}


def emit(args: argparse.Namespace, obj: dict[str, Any], text: str | None = None) -> None:
    """The command's result: one JSON object with --json, else the text."""
    if getattr(args, "json", False):
        sys.stdout.write(json.dumps(finite_json(obj), default=json_default, sort_keys=False) + "\n")
    elif text is not None:
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
    sys.stdout.flush()


def int_option(name: str, lo: int | None = None, hi: int | None = None) -> Callable[[str], int]:
    """An argparse ``type`` for an integer option in [lo, hi]: UsageError naming the option
    and the range otherwise (exit 2)."""
    rng = _range_text(lo, hi, False, False)

    def conv(s: str) -> int:
        try:
            v = int(s.strip(), 10)
        except ValueError:
            raise UsageError(f"{name}: expected an integer {rng} (got {s!r})") from None
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise UsageError(f"{name}: must be {rng} (got {v})")
        return v

    return conv


def _range_text(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    def f(v: float) -> str:  # integers in full (a seed bound is 4294967295, not 4.29497e+09)
        return str(v) if isinstance(v, int) else f"{v:g}"

    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{f(lo)}, {f(hi)}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {f(lo)}"
    if hi is not None:
        return f"{'<' if hi_open else '<='} {f(hi)}"
    return "(any finite number)"


def float_option(name: str, lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
                 hi_open: bool = False, nonzero: bool = False, off: bool = False,
                 unit: str = "") -> Callable[[str], float]:
    """An argparse ``type`` for a finite number in the range (``lo_open``/``hi_open``: the bound
    itself excluded; ``nonzero``: 0 refused; ``off``: 'off'/'inf'/'none' give infinity). NaN,
    infinity (unless ``off``), a non-number or a value out of range: UsageError naming the
    option and the range (exit 2)."""
    rng = _range_text(lo, hi, lo_open, hi_open) + (f" {unit}" if unit else "") + (", not 0" if nonzero else "")

    def conv(s: str) -> float:
        if off and s.strip().lower() in ("off", "inf", "none"):
            return math.inf
        try:
            v = float(s)
        except ValueError:
            raise UsageError(f"{name}: expected a number {rng} (got {s!r})") from None
        bad = (not math.isfinite(v) or (lo is not None and (v <= lo if lo_open else v < lo))
               or (hi is not None and (v >= hi if hi_open else v > hi)) or (nonzero and v == 0.0))
        if bad:
            raise UsageError(f"{name}: must be a finite number {rng}" + (" or 'off'" if off else "") + f" (got {s!r})")
        return v

    return conv


#: options that name an output directory / file (checked by main() before anything runs)
OUTPUT_DIR_OPTIONS = ("out", "run_dir")
OUTPUT_FILE_OPTIONS = ("trace_out", "plot", "export", "nyquist", "csv_out", "record", "write_rig")


def _probe_dir(d: Path) -> str | None:
    """Why a file cannot be made in the existing directory ``d`` (None: it can)."""
    import tempfile

    if not d.is_dir():
        return f"{d} is not a directory"
    try:
        fd, tmp = tempfile.mkstemp(dir=d, prefix=".feedrig-probe-")
    except OSError as e:
        return f"cannot write in {d} ({e.strerror or e})"
    os.close(fd)
    os.unlink(tmp)
    return None


def _nearest_existing(p: Path) -> Path:
    q = p
    while not q.exists() and q != q.parent:
        q = q.parent
    return q


def check_output_paths(args: argparse.Namespace) -> None:
    """Every output path the command was given (--out DIR, --trace-out, --plot, --export) can be
    written, checked before anything runs: UsageError (exit 2) naming the option otherwise. Leaves
    nothing behind (a probe file is made and removed; no directory is created)."""
    for dest in OUTPUT_DIR_OPTIONS:
        v = getattr(args, dest, None)
        if v is None:
            continue
        opt = "--" + dest.replace("_", "-")
        p = Path(v)
        if p.exists() and not p.is_dir():
            raise UsageError(f"{opt}: {v} exists and is not a directory")
        base = _nearest_existing(p.absolute())
        if not base.is_dir():
            raise UsageError(f"{opt}: cannot make {v}: {base} is not a directory")
        why = _probe_dir(base)
        if why:
            raise UsageError(f"{opt}: cannot make {v}: {why}" if base != p.absolute() else f"{opt}: {why}")
    for dest in OUTPUT_FILE_OPTIONS:
        v = getattr(args, dest, None)
        if v is None or not isinstance(v, str):
            continue
        opt = "--" + dest.replace("_", "-")
        p = Path(v)
        if p.is_dir():
            raise UsageError(f"{opt}: {v} is a directory (give a file name)")
        parent = p.absolute().parent
        if not parent.exists():
            # inside --out DIR (made by the run) is fine when DIR itself can be made
            out = getattr(args, "out", None)
            if out is not None and _inside(parent, Path(out).absolute()):
                continue
            raise UsageError(f"{opt}: cannot write {v}: no directory {parent}")
        why = _probe_dir(parent)
        if why:
            raise UsageError(f"{opt}: cannot write {v}: {why}")
        if p.exists() and not os.access(p, os.W_OK):
            raise UsageError(f"{opt}: cannot write {v}: not writable")


def _inside(p: Path, d: Path) -> bool:
    try:
        p.relative_to(d)
        return True
    except ValueError:
        return False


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
        return gains_file(s)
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


def gains_file(path: str) -> Any:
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
    dp = doc.get("drive_params") if isinstance(doc, dict) else None
    if dp is not None and not isinstance(dp, dict):
        raise UsageError(f"--gains: {path}: drive_params must be an object of parameter names and numbers")
    for k, v in list((dp or {}).items()):
        if v in ("inf", "-inf"):  # JSON has no infinity: written as "inf" (a full notch's depth, a limit off)
            dp[k] = v = float(v)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(float(v)):
            raise UsageError(f"--gains: {path}: drive_params.{k} must be a number (got {v!r})")
    try:
        if dp:  # a commissioning tune's gains: the feedforward and the filters it placed go with them
            from feedrig.optim.space import DriveGainSet

            ff = {k: float(dp[k]) for k in ("kvff", "kaff_a_per_m_s2") if k in dp}
            rest = tuple(sorted((str(k), float(v)) for k, v in dp.items() if k not in ff))
            return DriveGainSet(*vals, **ff, params=rest)
        return Gains(*vals)
    except (ValueError, TypeError) as e:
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
    g.add_argument("--load-kg", type=float_option("--load-kg", 0.0, 1000.0, unit="kg"), default=None, metavar="KG",
                   help="payload on the workbench [kg], 0..1000 (default: the rig's)")
    g.add_argument("--seed", type=int_option("--seed", 0, SEED_MAX), default=0, metavar="N",
                   help=f"seed for noise and optimisers, 0..{SEED_MAX} (default 0)")
    g.add_argument("--json", action="store_true", help="print one JSON object on stdout, nothing else")
    g.add_argument("--out", default=None, metavar="DIR", help="write results into DIR")
    g.add_argument("--run-dir", default=None, metavar="DIR",
                   help="where `feedrig rig up` keeps its state files and the pair's logs (default "
                        "$FEEDRIG_RUN_DIR, else $XDG_STATE_HOME/feedrig, i.e. ~/.local/state/feedrig)")
    g.add_argument("--set", action="append", type=_set_option, default=[], metavar="KEY=VALUE", dest="rig_set",
                   help="change a rig-file key for this run without editing the file (repeatable), a dotted key "
                        "and a TOML value: --set mechanics.mass_kg=20 --set friction.coulomb_n=35 (docs/research.md)")
    if pair:
        g.add_argument("--record", default=None, metavar="FILE",
                       help="--link lcm: record the drive link's messages into FILE, an LCM event log "
                            "(lcm-logger's format; read back with `feedrig replay FILE`)")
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
    if getattr(args, "record", None) is not None:
        if args.command not in ("step", "sine"):
            raise UsageError(f"--record: `feedrig {args.command}` does not record (step and sine do, "
                             "on --link lcm)")
        if args.link != "lcm":
            raise UsageError(f"--record: records the LCM drive link (--link lcm), not --link {args.link} "
                             "(a CAN bus: candump -L, docs/field-tools.md)")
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
    if state.get("firmware"):  # a minimal drive: the plant link alone (docs/firmware-api.md)
        raise UsageError(f"--attach: the {link} rig on {name} runs a foreign firmware ({state['firmware']}) that "
                         f"speaks the plant link alone; `feedrig {args.command}` needs feedrig's drive link "
                         "(gains, trace: the minimal drive profile, docs/firmware-api.md)")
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


def _set_option(s: str) -> tuple[str, Any]:
    from feedrig.rig_overrides import OverrideError, parse_set

    try:
        return parse_set(s)
    except OverrideError as e:
        raise UsageError(str(e)) from None


def _apply_rig_set(args: argparse.Namespace) -> None:
    """--set KEY=VALUE: the run's rig becomes the --rig file with those keys changed, checked by
    the plant's loader before anything runs (exit 2 naming the key)."""
    sets = getattr(args, "rig_set", None)
    if not sets:
        return
    if getattr(args, "attach", False):
        raise UsageError("--set: not with --attach: the running pair's rig is fixed (`feedrig rig up --rig` a rig "
                         "with the keys changed)")
    from feedrig.rig import check_rig, resolve_rig
    from feedrig.rig_overrides import OverrideError, derived_rig

    keys = [k for k, _ in sets]
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise UsageError(f"--set: {', '.join(dup)} given twice")
    path: Path | None = None
    try:
        path = derived_rig(resolve_rig(args.rig), dict(sets))
        check_rig(path, getattr(args, "load_kg", None))
    except (OverrideError, RigFileError) as e:  # the derived file is the --rig file with --set: name the keys
        msg = str(e).removeprefix("rig: ")
        raise UsageError(f"--set: {msg.replace(f'{path}: ', '') if path else msg}") from None
    args.rig = str(path)


def _check_rig_name(args: argparse.Namespace) -> None:
    """--rig names a shipped rig or a rig file (exit 2 before anything runs otherwise)."""
    from feedrig.rig import resolve_rig

    from feedrig.rig import check_rig_keys

    rig = getattr(args, "rig", None)
    if isinstance(rig, str):
        try:
            check_rig_keys(resolve_rig(rig))
        except RigFileError as e:
            raise UsageError(f"--rig: {str(e).removeprefix('rig: ')}") from None


def _check_bus_free(args: argparse.Namespace) -> None:
    """One drive per bus address: a command that would start its own firmware/plant pair on a
    CAN interface (--can-if, default vcan0) or an LCM prefix (--prefix) where `feedrig rig up`
    has one up is refused before anything starts (exit 2). `feedrig rig up` makes the same check
    (commands/rig_cmd.py); a pair spawned without --prefix gets a prefix of its own."""
    from feedrig.links import procs

    link = getattr(args, "link", None)
    if args.command == "rig" or link not in ("lcm", "can") or getattr(args, "attach", False):
        return
    key = (getattr(args, "can_if", None) or "vcan0") if link == "can" else getattr(args, "prefix", None)
    if key is None:
        return
    why = procs.bus_conflict(link, key, starting=f"`feedrig {args.command}`")
    if why:
        raise UsageError(why)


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
    if getattr(args, "record", None) is not None:
        opts["record"] = args.record
    elif getattr(args, "can_if", None) is not None:
        opts = {"can_if": args.can_if}
    return open_rig(args.rig, link=args.link, seed=args.seed, payload_kg=args.load_kg, **opts)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> Any:  # exit 2 with a one-line reason
        raise UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    import feedrig.commands as cmds

    parser = _Parser(prog="feedrig", description="Rehearsal rig and tuner for linear-motor feed axes.",
                     epilog="exit status: 0 done; 1 a run that failed; 2 bad usage or input (one line on stderr, "
                            "nothing run); 130/143 interrupted by SIGINT/SIGTERM (run folder saved, marked "
                            "interrupted). With --json one JSON object on stdout.")
    from feedrig.version import __version__

    parser.add_argument("--version", action="version", version=f"feedrig {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for info in sorted(pkgutil.iter_modules(cmds.__path__), key=lambda m: m.name):
        mod = importlib.import_module(f"feedrig.commands.{info.name}")
        if hasattr(mod, "add_parser"):
            mod.add_parser(sub)
    return parser


@contextlib.contextmanager
def _run_dir_env(run_dir: str | None) -> Iterator[None]:
    """--run-dir DIR: $FEEDRIG_RUN_DIR for the command and the processes it starts (put back after)."""
    if run_dir is None:
        yield
        return
    old = os.environ.get("FEEDRIG_RUN_DIR")
    os.environ["FEEDRIG_RUN_DIR"] = str(Path(run_dir).absolute())
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("FEEDRIG_RUN_DIR", None)
        else:
            os.environ["FEEDRIG_RUN_DIR"] = old


def _raise_interrupted(signum: int, frame: Any) -> None:
    raise Interrupted(signum)


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; returns the exit status (0 ok, 1 a run that failed, 2 bad usage or
    input, 130 / 143 interrupted by SIGINT / SIGTERM). SIGINT and SIGTERM raise
    :class:`Interrupted` in the command while it runs (a command with a run folder saves what
    it has first); the previous handlers are put back on return."""
    import signal

    argv = list(sys.argv[1:] if argv is None else argv)
    want_json = "--json" in argv
    old: dict[int, Any] = {}
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):
            old[sig] = signal.signal(sig, _raise_interrupted)
    except ValueError:  # not the main thread: leave the handlers alone
        old = {}
    try:
        return _main(argv, want_json)
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


def _main(argv: list[str], want_json: bool) -> int:
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        args._argv = list(argv)  # the run record's command line (and `tune --resume`)
        _check_rig_name(args)
        check_output_paths(args)
        with _run_dir_env(getattr(args, "run_dir", None)):
            _check_pair_options(args)
            _apply_rig_set(args)
            _check_bus_free(args)
            return int(args.func(args))
    except (UsageError, RigFileError, ParamRefused, ValueError) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        if want_json:
            sys.stdout.write(json.dumps({"error": msg, "exit_status": EXIT_USAGE}) + "\n")
        sys.stderr.write(f"feedrig: {msg}\n")
        return EXIT_USAGE
    except (RunFailed, DriveError, LinkError, TraceError, FeedrigError) as e:
        payload = dict(getattr(e, "payload", {}) or {})
        payload.update({"error": str(e), "exit_status": EXIT_FAILED})
        if want_json:
            sys.stdout.write(json.dumps(finite_json(payload), default=json_default) + "\n")
        sys.stderr.write(f"feedrig: {e}\n")
        return EXIT_FAILED
    except KeyboardInterrupt as e:
        import signal

        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C does not cut the report short
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        signum = int(getattr(e, "signum", signal.SIGINT))
        status = 128 + signum
        payload = dict(getattr(e, "payload", {}) or {})
        where = f"; run folder {payload['run_dir']}" if payload.get("run_dir") else ""
        payload.update({"error": f"interrupted by {signal_name(signum)}", "exit_status": status})
        if want_json:
            sys.stdout.write(json.dumps(finite_json(payload), default=json_default) + "\n")
            sys.stdout.flush()
        sys.stderr.write(f"feedrig: interrupted by {signal_name(signum)}{where}\n")
        return status


if __name__ == "__main__":
    raise SystemExit(main())
