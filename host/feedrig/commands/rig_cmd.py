"""feedrig rig up|down|status: start, stop and inspect a split rig (firmware and
plant as two processes, --link lcm or --link can).

    feedrig rig up --link lcm [--rig NAME] [--load-kg KG] [--seed N] [--prefix P]
                   [--lcm-url URL] [--tick-url URL] [--feedback-timeout-ms MS] [--realtime-hz HZ]
                   [--realtime [--rate-hz HZ] [--deadline-us US] [--miss-policy count|fault]
                    [--rt-priority N] [--cpus FW,PLANT]]
                   [--firmware CMD]   (a foreign firmware instead of feedrig-fw: docs/firmware-api.md)
    feedrig rig status --link lcm [--prefix P] [--json]
    feedrig rig down --link lcm [--prefix P]
    feedrig rig up --link can [--can-if IF] [--can-mode fd|classic] [--rig NAME] [--load-kg KG] [--seed N]
                   [--feedback-timeout-ms MS] [--realtime ...] [--sync external [--sync-period-us US]]
    feedrig rig status --link can [--can-if IF] [--json]
    feedrig rig down --link can [--can-if IF]

`up` starts a supervisor (python -m feedrig.links.supervisor) that starts and
reaps feedrig-fw and feedrig-plant and keeps a state file
(<run dir>/lcm-rig-<prefix>.json: pids, URL, prefix, logs, exit statuses; the run
dir is $FEEDRIG_RUN_DIR or <repo>/runs). Then ``open_rig(..., link="lcm",
attach=True, prefix=P)`` talks to it, and so does every command that runs tests
with ``--link lcm --attach [--prefix P]`` (step, sine, demo; the pair's rig and
payload, found by its state file; --prefix may be left out when only one pair is
up; exit 2 when none is). `status` reports each process (a crashed one
with its exit status) and, when they answer, the drive and plant status with the
LCM counters and percentiles; exit status 1 when something is wrong (a
process crashed, the pair does not answer), 0 when all is well or no rig is up.
`down` stops the pair and removes the state file (exit 0, also with no rig up).

With --link can the pair is drive node 1 and plant node 2 on the SocketCAN
interface --can-if (default vcan0; one rig per interface, state file
<run dir>/can-rig-<IF>.json), ``open_rig(..., link="can", attach=True,
can_if=IF)`` or a command with ``--link can --attach [--can-if IF]`` talks to it, and `status` adds the NMT and CiA 402 states and the
drive's link counters. No interface (a kernel without CAN): exit 1, run it inside
scripts/can-vm.sh (docs/can-vm.md).
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable, Sequence, TypeVar

from feedrig.cli import RunFailed, UsageError, add_common, emit, float_option, int_option
from feedrig.errors import LinkError
from feedrig.links import procs
from feedrig.links.procs import DEFAULT_PREFIX, DEFAULT_URL

__all__ = ["add_parser", "run"]


def _start_supervisor(argv: list[str], log_dir: Path, state_file: Path,
                      wait_s: float) -> tuple[dict[str, Any], float]:
    """Start the supervisor (it forks away with --daemonize: this child returns at once and is
    reaped here) and wait until its state file says the pair is running. Returns the state and
    the deadline (monotonic) that the rest of `rig up` keeps to."""
    with open(log_dir / "supervisor.log", "ab") as log:
        try:
            rc = subprocess.run(argv, stdin=subprocess.DEVNULL, stdout=log, stderr=log, start_new_session=True,
                                timeout=wait_s, env={**os.environ, "PYTHONPATH": _pythonpath()}).returncode
        except subprocess.TimeoutExpired:  # subprocess.run has killed it
            raise RunFailed(f"rig up: the supervisor did not return within {wait_s:g} s (--wait); see "
                            f"{log_dir / 'supervisor.log'}") from None
    if rc != 0:
        raise RunFailed(f"rig up: the supervisor did not start (status {rc}); see {log_dir / 'supervisor.log'}")
    deadline = time.monotonic() + wait_s
    state = None
    while time.monotonic() < deadline:
        state = procs.read_state(state_file)
        if state and state.get("state") in ("running", "degraded", "exited", "failed"):
            break
        time.sleep(0.05)
    if not state or state.get("state") != "running":
        raise RunFailed(f"rig up: the pair did not start: {_why(state, state_file)}", {"state": state})
    return state, deadline


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("rig", help="start, stop and inspect a split rig (--link lcm or can)",
                       description="Start (up), stop (down) and inspect (status) the firmware and plant "
                                   "processes of a split rig. Exit status: 0 done (also status and down with "
                                   "no rig up); 1 status found a process crashed or not answering, or up "
                                   "could not start the pair; 2 bad usage, or up where a rig is already up "
                                   "on that prefix / interface (use it with --attach, or rig down first).")
    p.add_argument("action", choices=["up", "down", "status"])
    p.add_argument("--prefix", default=None, metavar="P",
                   help=f"LCM channel prefix (up: default {DEFAULT_PREFIX}; down/status: default every rig that is up)")
    p.add_argument("--can-if", default=None, metavar="IF",
                   help="--link can: SocketCAN interface (up: default vcan0; down/status: default every CAN rig that is up)")
    p.add_argument("--can-mode", choices=["fd", "classic"], default=None,
                   help="--link can, up: fd (default: each plant-link PDO one CAN FD frame) or classic (numbered "
                        "8-byte segments, a classic bus; docs/can.md)")
    p.add_argument("--lcm-url", default=None, metavar="URL", help=f"LCM URL of the drive link (default {DEFAULT_URL})")
    p.add_argument("--tick-url", default=None, metavar="URL",
                   help="LCM URL of the plant link, sensors and actuation (default: a random port of the same group)")
    p.add_argument("--realtime-hz", type=float_option("--realtime-hz", 0.0, 1.0e6, lo_open=True, unit="Hz"), default=None, metavar="HZ",
                   help="real-time mode: ticks paced at HZ by the monotonic clock (default: lockstep)")
    p.add_argument("--fw-tick-timeout-ms", type=float_option("--fw-tick-timeout-ms", 0.0, 3.6e6, lo_open=True, unit="ms"), default=None, metavar="MS",
                   help="firmware: a tick of a run without its sample after MS is missing (default 500)")
    p.add_argument("--plant-tick-timeout-ms", type=float_option("--plant-tick-timeout-ms", 0.0, 3.6e6, lo_open=True, unit="ms"), default=None, metavar="MS",
                   help="plant: a run waits MS for each actuation before aborting (default 2000)")
    p.add_argument("--rt-priority", type=int_option("--rt-priority", 0, 99), default=None, metavar="N",
                   help="SCHED_FIFO priority of both processes, 1..99 (root or CAP_SYS_NICE; refused: normal "
                        "scheduling, said in the logs and `rig status`); 0 normal (default: 50 with --realtime, else 0)")
    # feedback watch and real-time mode (docs/realtime.md)
    p.add_argument("--feedback-timeout-ms", type=float_option("--feedback-timeout-ms", 1.0, 600000.0, unit="ms"),
                   default=None, metavar="MS",
                   help="the drive faults (feedback_lost) when no sensor sample comes for MS while a run is in "
                        "progress, in lockstep and real time alike (default 2000)")
    p.add_argument("--realtime", action="store_true",
                   help="real-time mode: the plant releases ticks at --rate-hz on the monotonic clock, both "
                        "processes SCHED_FIFO (--rt-priority), memory locked, timer slack 1 ns")
    p.add_argument("--rate-hz", type=float_option("--rate-hz", 1.0, 1.0e5, unit="Hz"), default=None, metavar="HZ",
                   help="--realtime: the tick rate on the wall clock (default 1000)")
    p.add_argument("--deadline-us", type=float_option("--deadline-us", 1.0, 1.0e7, unit="us"), default=None,
                   metavar="US", help="--realtime: a tick's actuation is due US after its release (default: one period)")
    p.add_argument("--miss-policy", choices=["count", "fault"], default=None,
                   help="--realtime: what a missed deadline does: count (default; counted, the run goes on) or "
                        "fault (the run ends, the drive takes an external fault)")
    p.add_argument("--sync", choices=["own", "external"], default=None,
                   help="--link can: own (default: the plant produces a SYNC per tick) or external (a foreign "
                        "master's SYNC paces the pair, one tick per SYNC)")
    p.add_argument("--sync-period-us", type=float_option("--sync-period-us", 1.0, 1.0e7, unit="us"), default=None,
                   metavar="US", help="--sync external: the master's SYNC period, to judge a late SYNC (a miss, "
                                      "handled by --miss-policy)")
    p.add_argument("--cpus", default=None, metavar="FW,PLANT",
                   help="--realtime: pin feedrig-fw and feedrig-plant to these CPUs (default: not pinned)")
    p.add_argument("--wait", type=float_option("--wait", 0.0, 3600.0, lo_open=True, unit="s"), default=20.0, metavar="S", help="how long up/down wait [s] (default 20)")
    p.add_argument("--firmware", default=None, metavar="CMD",
                   help="up --link lcm: run CMD (shell words, no shell) as the drive instead of feedrig-fw: a "
                        "foreign firmware speaking the plant link alone, the minimal drive of docs/firmware-api.md "
                        "(it gets FEEDRIG_PREFIX, FEEDRIG_TICK_URL, FEEDRIG_LCM_URL, FEEDRIG_RIG, FEEDRIG_SEED)")
    add_common(p, pair=False)  # --prefix / --can-if above; --attach makes no sense here
    p.set_defaults(func=run, link=None)  # no default link here: the message says what was typed


def run(args: argparse.Namespace) -> int:
    link = getattr(args, "link", None)
    if link is None:
        raise UsageError(f"rig {args.action}: give --link lcm or --link can (no --link given; the commands' default, "
                         "linked, runs the rig inside each command, not as processes)")
    if link not in ("lcm", "can"):
        raise UsageError(f"rig {args.action}: only --link lcm and --link can run as processes (got --link {link}; "
                         "the linked rig lives inside each command)")
    _check_realtime(args, link)
    if args.wait is not None and not (0 < args.wait <= 3600):
        raise UsageError(f"--wait: must be in (0, 3600] s (got {args.wait:g})")
    if args.firmware is not None and args.action != "up":
        raise UsageError(f"rig {args.action}: --firmware is an option of `rig up`")
    if link == "can":
        if args.firmware is not None:
            raise UsageError("rig up --link can: --firmware runs a foreign firmware over --link lcm only (the plant "
                             "link over LCM, docs/firmware-api.md); over CAN the rig runs feedrig's own drive: "
                             "rig up --link can without --firmware")
        for opt in ("prefix", "lcm_url", "tick_url", "realtime_hz"):
            if getattr(args, opt) is not None:
                raise UsageError(f"rig {args.action} --link can: --{opt.replace('_', '-')} is an LCM option")
        if args.rt_priority and not (args.realtime or args.sync == "external"):
            raise UsageError(f"rig {args.action} --link can: --rt-priority goes with --realtime or --sync external "
                             "on the CAN link")
        return {"up": _up_can, "down": _down, "status": _status_can}[args.action](args)
    if args.can_if is not None:
        raise UsageError(f"rig {args.action} --link lcm: --can-if is a CAN option (--link can)")
    if args.can_mode is not None:
        raise UsageError(f"rig {args.action} --link lcm: --can-mode is a CAN option (--link can)")
    if args.sync is not None or args.sync_period_us is not None:
        raise UsageError(f"rig {args.action} --link lcm: --sync / --sync-period-us are CAN options (--link can)")
    return {"up": _up, "down": _down, "status": _status}[args.action](args)


# ---- up -------------------------------------------------------------------------------------


T = TypeVar("T")


def _launch_pair(args: argparse.Namespace, link: str, key: str, rig_path: Path, bus_argv: Sequence[str],
                 timeouts: Sequence[str], probe: Callable[[float], T], where: str) -> tuple[T, Path, Path, dict[str, Any]]:
    """`rig up` on either bus: one pair per bus address ``key`` (an LCM prefix, a CAN interface),
    the supervisor started with the options both buses share and ``bus_argv``, then ``probe``
    (given the deadline) reaches the pair over its link; a pair that does not answer is stopped
    again (RunFailed naming why). Returns what the probe returned, the state file, the log
    folder and the state."""
    state_file = procs.state_path(key, link)
    why = procs.bus_conflict(link, key, starting="`feedrig rig up`")
    if why:
        raise UsageError(why)
    state_file.unlink(missing_ok=True)
    log_dir = state_file.with_suffix(".logs")
    log_dir.mkdir(parents=True, exist_ok=True)
    argv = [sys.executable, "-m", "feedrig.links.supervisor", "--daemonize", "--link", link, "--state",
            str(state_file), "--rig", str(rig_path), "--seed", str(int(getattr(args, "seed", 0) or 0)),
            "--log-dir", str(log_dir), *bus_argv]
    if getattr(args, "load_kg", None) is not None:
        argv += ["--payload-kg", repr(float(args.load_kg))]
    argv += _realtime_argv(args, log_dir)
    for opt in timeouts:
        v = getattr(args, opt)
        if v is not None:
            argv += ["--" + opt.replace("_", "-"), repr(float(v))]
    _, deadline = _start_supervisor(argv, log_dir, state_file, args.wait)
    try:
        got = probe(deadline)
    except LinkError as e:
        state = procs.read_state(state_file)
        _stop_supervisor(state, args.wait)
        raise RunFailed(f"rig up: the pair does not answer {where} ({e}); {_why(state, state_file)}",
                        {"state": state}) from None
    return got, state_file, log_dir, procs.read_state(state_file) or {}


def _up(args: argparse.Namespace) -> int:
    from feedrig.links.lcm_link import LcmLink
    from feedrig.rig import resolve_rig

    rig_path = resolve_rig(getattr(args, "rig", "paper-flexible"))
    prefix = args.prefix or DEFAULT_PREFIX
    url = args.lcm_url or DEFAULT_URL
    tick_url = args.tick_url or procs.unique_tick_url(url)
    if args.firmware is not None:
        _check_firmware(args.firmware)
    for name in ("feedrig-plant",) if args.firmware is not None else ("feedrig-fw", "feedrig-plant"):
        procs.program(name)  # LinkError (exit 1) with "run make setup" when not built

    def probe(deadline: float) -> dict[str, Any]:  # both answer over LCM (or report why not)
        if args.firmware is not None:  # a minimal drive: the plant answers, the drive answers one tick
            lk = LcmLink(rig_path, attach=True, prefix=prefix, lcm_url=url, tick_url=tick_url,
                         timeout_s=max(0.5, deadline - time.monotonic()), check=False)
            try:
                return lk.wait_foreign_ready(int(getattr(args, "seed", 0) or 0), deadline)
            finally:
                lk.close()
        lk = LcmLink(rig_path, attach=True, prefix=prefix, lcm_url=url, tick_url=tick_url,
                     timeout_s=max(0.5, deadline - time.monotonic()))
        info = lk.rig_info()
        lk.close()
        return info

    bus = ["--prefix", prefix, "--url", url, "--tick-url", tick_url]
    if args.firmware is not None:
        bus += ["--firmware", args.firmware]
    info, state_file, log_dir, state = _launch_pair(
        args, "lcm", prefix, rig_path, bus,
        ("realtime_hz", "fw_tick_timeout_ms", "plant_tick_timeout_ms", "feedback_timeout_ms"), probe, "over LCM")
    out = {"action": "up", "prefix": prefix, "url": url, "tick_url": tick_url, "rig": info["name"],
           "rig_path": str(rig_path), "state_file": str(state_file), "log_dir": str(log_dir),
           "supervisor_pid": state.get("supervisor", {}).get("pid"),
           "processes": {p["name"]: p["pid"] for p in state.get("processes", [])}}
    if args.firmware is not None:
        out["firmware"] = args.firmware
    use = (f"  use: feedrig step --link lcm --attach --prefix {prefix} ... or "
           f"open_rig({info['name']!r}, link='lcm', attach=True, prefix={prefix!r})" if args.firmware is None else
           f"  drive: the foreign firmware, plant link only (minimal drive, docs/firmware-api.md); run ticks with "
           f"LcmLink({info['name']!r}, attach=True, prefix={prefix!r}, check=False).run_ticks(n)")
    text = (f"rig {info['name']} up on prefix {prefix} ({url}; ticks on {tick_url})\n"
            + "".join(f"  {n:<14} pid {pid}\n" for n, pid in out["processes"].items())
            + f"  supervisor     pid {out['supervisor_pid']}\n  state file     {state_file}\n" + use)
    emit(args, out, text)
    return 0


def _check_firmware(cmd: str) -> None:
    """UsageError (exit 2, one line) unless CMD is shell words naming a program that runs."""
    import shutil

    try:
        argv = procs.foreign_firmware_argv(cmd)
    except ValueError as e:
        raise UsageError(str(e)) from None
    prog = argv[0]
    found = shutil.which(prog) if os.sep not in prog else (prog if os.access(prog, os.X_OK) else None)
    if found is None:
        raise UsageError(f"--firmware: no executable program {prog!r} (give a path or a program on PATH)")


_RT_ONLY = ("rate_hz", "deadline_us", "miss_policy", "cpus")


def _check_realtime(args: argparse.Namespace, link: str) -> None:
    """The real-time options belong to `rig up --realtime` (UsageError, exit 2, otherwise)."""
    given = [o for o in _RT_ONLY if getattr(args, o, None) is not None]
    external = getattr(args, "sync", None) == "external"
    if args.sync_period_us is not None and not external:
        raise UsageError(f"rig {args.action}: --sync-period-us is an option of --sync external")
    if external and args.realtime:
        raise UsageError(f"rig {args.action}: --sync external and --realtime: the master's SYNC paces the ticks, give one")
    if external:
        given = [o for o in given if o not in ("deadline_us", "miss_policy", "cpus")]
    if given and not args.realtime:
        raise UsageError(f"rig {args.action}: --{given[0].replace('_', '-')} is a real-time option: give --realtime too")
    if args.realtime and args.action != "up":
        raise UsageError(f"rig {args.action}: --realtime is an option of rig up")
    if args.realtime and args.realtime_hz is not None:
        raise UsageError("rig up: --realtime-hz and --realtime: give one (--realtime --rate-hz HZ is the same as "
                         "--realtime-hz HZ with SCHED_FIFO)")
    if args.cpus is not None:
        parts = args.cpus.split(",")
        ncpu = os.cpu_count() or 1
        try:
            cpus = [int(x) for x in parts]
        except ValueError:
            cpus = []
        if len(parts) != 2 or len(cpus) != 2 or not all(0 <= c < ncpu for c in cpus):
            raise UsageError(f"--cpus: two CPU numbers FW,PLANT, each in [0, {ncpu - 1}] (got {args.cpus!r})")
        args.cpus = cpus


def _realtime_argv(args: argparse.Namespace, log_dir: Path) -> list[str]:
    """The supervisor's real-time options of `rig up` (LCM)."""
    external = getattr(args, "sync", None) == "external"
    prio = args.rt_priority if args.rt_priority is not None else (50 if args.realtime or external else 0)
    a = ["--rt-priority", str(prio)] if prio else []
    if not args.realtime and not external:
        return a
    if external:
        a += ["--sync", "external"] + (["--sync-period-us", repr(float(args.sync_period_us))]
                                       if args.sync_period_us is not None else [])
    else:
        a += ["--realtime-hz", repr(float(args.rate_hz or 1000.0))]
    a += ["--stats-file", str(log_dir / "realtime-runs.jsonl")]
    if args.deadline_us is not None:
        a += ["--deadline-us", repr(float(args.deadline_us))]
    if args.miss_policy is not None:
        a += ["--miss-policy", args.miss_policy]
    if args.cpus is not None:
        a += ["--cpus", f"{args.cpus[0]},{args.cpus[1]}"]
    return a


def _pythonpath() -> str:
    here = str(Path(__file__).resolve().parents[2])  # host/, so `python -m feedrig...` works anywhere
    old = os.environ.get("PYTHONPATH")
    return here + (os.pathsep + old if old else "")


def _why(state: dict[str, Any] | None, state_file: Path) -> str:
    if not state:
        return f"no state file {state_file}"
    if state.get("error"):
        return str(state["error"])
    parts = []
    for p in state.get("processes", []):
        if p.get("returncode") is not None:
            tail = _log_tail(p.get("log"))
            parts.append(f"{p['name']} (pid {p['pid']}) {p['status']}" + (f": {tail}" if tail else ""))
    return "; ".join(parts) or f"state {state.get('state')}"


def _log_tail(path: str | None, n: int = 3) -> str:
    if not path:
        return ""
    try:
        return " | ".join(Path(path).read_text(errors="replace").splitlines()[-n:])
    except OSError:
        return ""


# ---- down -----------------------------------------------------------------------------------


def _selected(args: argparse.Namespace) -> list[tuple[Path, dict[str, Any]]]:
    link = getattr(args, "link", "lcm")
    key = args.can_if if link == "can" else args.prefix
    if key:
        p = procs.state_path(key, link)
        s = procs.read_state(p)
        return [(p, s)] if s else []
    return procs.all_states(link)


def _where(args: argparse.Namespace) -> str:
    if getattr(args, "link", "lcm") == "can":
        return f" on {args.can_if}" if args.can_if else ""
    return f" on prefix {args.prefix}" if args.prefix else ""


def _ours(pid: int) -> bool:
    try:
        return b"feedrig-" in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False


def _stop_supervisor(state: dict[str, Any] | None, wait_s: float) -> None:
    if not state:
        return
    sup = int(state.get("supervisor", {}).get("pid", 0) or 0)
    if sup and procs.pid_alive(sup):
        try:
            os.kill(sup, signal.SIGTERM)
        except ProcessLookupError:
            pass
        deadline = time.monotonic() + wait_s
        while procs.pid_alive(sup) and time.monotonic() < deadline:
            time.sleep(0.05)
        if procs.pid_alive(sup):
            os.kill(sup, signal.SIGKILL)
    # a process the supervisor could not stop (it was killed itself): by pid, if still ours
    for p in state.get("processes", []):
        pid = int(p.get("pid", 0) or 0)
        if pid and procs.pid_alive(pid) and _ours(pid):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def _down(args: argparse.Namespace) -> int:
    sel = _selected(args)
    if not sel:
        emit(args, {"action": "down", "link": getattr(args, "link", "lcm"), "rigs": []}, "no rig is up" + _where(args))
        return 0
    rigs = []
    for path, state in sel:
        _stop_supervisor(state, args.wait)
        final = procs.read_state(path) or state
        r = {"prefix": final.get("prefix"), "state": final.get("state"),
             "processes": {p["name"]: p.get("status") for p in final.get("processes", [])}}
        if final.get("link") == "can":
            r = {"can_if": final.get("can_if"), **r}
            del r["prefix"]
        rigs.append(r)
        path.unlink(missing_ok=True)
    text = "\n".join((f"rig on {r['can_if']} down: " if "can_if" in r else f"rig on prefix {r['prefix']} down: ")
                     + ", ".join(f"{n} {s}" for n, s in r["processes"].items()) for r in rigs)
    emit(args, {"action": "down", "rigs": rigs}, text)
    return 0


# ---- status ---------------------------------------------------------------------------------


def _status(args: argparse.Namespace) -> int:
    from feedrig.links.lcm_link import LcmLink

    sel = _selected(args)
    if not sel:  # nothing up is a state, not a failure: exit 0, as `rig down` with nothing up
        emit(args, {"action": "status", "link": "lcm", "up": 0, "rigs": [], "ok": True, "problems": []},
             "no rig is up" + _where(args) + " (start one with `feedrig rig up --link lcm`)")
        return 0
    rigs: list[dict[str, Any]] = []
    problems: list[str] = []
    lines: list[str] = []
    for path, state in sel:
        prefix = state.get("prefix", "?")
        sup = int(state.get("supervisor", {}).get("pid", 0) or 0)
        sup_alive = bool(sup) and procs.pid_alive(sup)
        r: dict[str, Any] = {"prefix": prefix, "url": state.get("url"), "tick_url": state.get("tick_url"),
                             "rig": state.get("rig"), "state_file": str(path), "state": state.get("state"),
                             "supervisor": {"pid": sup, "alive": sup_alive}, "processes": []}
        lines.append(f"rig on prefix {prefix} ({state.get('url')}): {state.get('state')}, supervisor pid {sup}"
                     + ("" if sup_alive else " (gone)"))
        _process_rows(state, prefix, sup, sup_alive, r, lines, problems)
        foreign = state.get("firmware")
        if foreign:
            r["firmware"] = foreign
            lines.append(f"  drive: a foreign firmware ({foreign}), plant link only (minimal drive)")
        try:
            lk = LcmLink(Path(state["rig"]), attach=True, prefix=prefix, lcm_url=state.get("url"),
                         tick_url=state.get("tick_url"), timeout_s=1.0, check=False)
        except LinkError as e:
            r["error"] = str(e)
            problems.append(f"{prefix}: {e}")
            lines.append(f"  not answering: {e}")
        else:
            try:
                r["drive"] = None if foreign else _safe(lk, "drive_port_status", problems, prefix, lines)
                r["plant"] = _safe(lk, "plant_status", problems, prefix, lines)
            finally:
                lk.close()
            d, pl = r.get("drive"), r.get("plant")
            if d:
                lines.append(f"  drive: {d['state_name']}, faults {', '.join(d['fault_names']) or 'none'}, tick "
                             f"{d['tick']}, samples {d['sensors_received']} (missing {d['missing_samples']}, dup "
                             f"{d['sensor_duplicates']}, out of order {d['sensor_out_of_order']}), decode errors "
                             f"{d['decode_errors']}, deadline misses {d['deadline_misses']}, jitter p50/p99/max "
                             f"{d['jitter_p50_us']:.1f}/{d['jitter_p99_us']:.1f}/{d['jitter_max_us']:.1f} us")
            if pl and pl.get("realtime_hz"):
                r["realtime"] = realtime_summary(d, pl, state)
                rt = r["realtime"]
                lines.append(f"  real time: {rt['rate_hz']:g} Hz, deadline {rt['deadline_us']:g} us, miss policy "
                             f"{rt['miss_policy']}; plant {rt['plant_sched']}, drive {rt['drive_sched']}; last run "
                             f"{rt['ticks']} ticks, misses {rt['misses']}, lateness p50/p99/max "
                             f"{rt['lateness_p50_us']:.1f}/{rt['lateness_p99_us']:.1f}/{rt['lateness_max_us']:.1f} us, "
                             f"jitter p99/max {rt['jitter_p99_us']:.1f}/{rt['jitter_max_us']:.1f} us, round trip "
                             f"p50/p99/max {rt['rtt_p50_us']:.1f}/{rt['rtt_p99_us']:.1f}/{rt['rtt_max_us']:.1f} us"
                             + (f"; runs in {rt['stats_file']}" if rt.get("stats_file") else ""))
            if d and d.get("feedback_losses"):
                lines.append(f"  feedback: lost {d['feedback_losses']} time(s), the last after "
                             f"{d['feedback_lost_after_ms']:.0f} ms (time-out {d['feedback_timeout_ms']:g} ms)")
            if pl:
                lines.append(f"  plant: tick {pl['tick']}, {'running' if pl['running'] else 'paused'}, last run "
                             f"{pl['ticks_run']} ticks at {pl['ticks_per_s']:.0f}/s, rtt p50/p99/max "
                             f"{pl['rtt_p50_us']:.1f}/{pl['rtt_p99_us']:.1f}/{pl['rtt_max_us']:.1f} us, deadline misses "
                             f"{pl['deadline_misses']}, jitter p50/p99/max {pl['jitter_p50_us']:.1f}/"
                             f"{pl['jitter_p99_us']:.1f}/{pl['jitter_max_us']:.1f} us, actuation timeouts "
                             f"{pl['actuation_timeouts']}")
        rigs.append(r)
    out = {"action": "status", "link": "lcm", "up": len(rigs), "rigs": rigs, "ok": not problems, "problems": problems}
    if problems:
        if not getattr(args, "json", False):  # with --json the error's JSON object is the one output
            emit(args, out, "\n".join(lines))
        raise RunFailed("; ".join(problems), out)
    emit(args, out, "\n".join(lines))
    return 0


def realtime_summary(d: dict[str, Any] | None, pl: dict[str, Any], state: dict[str, Any]) -> dict[str, Any]:
    """The last real-time run's statistics of a pair, from the plant's (and the drive's) status."""
    stats = state.get("realtime_stats_file")
    return {"rate_hz": pl["realtime_hz"], "deadline_us": pl.get("deadline_us"), "miss_policy": pl.get("miss_policy"),
            "plant_sched": pl.get("sched"), "plant_cpu": pl.get("cpu"), "plant_memory_locked": pl.get("memory_locked"),
            "drive_sched": (d or {}).get("sched"), "drive_cpu": (d or {}).get("cpu"),
            "ticks": pl.get("ticks_run"), "misses": pl.get("run_deadline_misses"),
            "misses_total": pl.get("deadline_misses"), "first_miss_tick": pl.get("first_miss_tick"),
            "worst_miss_us": pl.get("worst_miss_us"),
            "drive_misses": (d or {}).get("run_deadline_misses"),
            "lateness_p50_us": pl["jitter_p50_us"], "lateness_p99_us": pl["jitter_p99_us"],
            "lateness_max_us": pl["jitter_max_us"], "jitter_p50_us": pl.get("period_jitter_p50_us"),
            "jitter_p99_us": pl.get("period_jitter_p99_us"), "jitter_max_us": pl.get("period_jitter_max_us"),
            "rtt_p50_us": pl["rtt_p50_us"], "rtt_p99_us": pl["rtt_p99_us"], "rtt_max_us": pl["rtt_max_us"],
            "ticks_per_s": pl.get("ticks_per_s"), "stats_file": stats}


def _last_stats(state: dict[str, Any]) -> dict[str, Any] | None:
    """The last real-time run's statistics line of a pair's run folder (None: none yet)."""
    import json

    path = state.get("realtime_stats_file")
    if not path:
        return None
    try:
        lines = Path(path).read_text().splitlines()
        return dict(json.loads(lines[-1])) if lines else None
    except (OSError, ValueError):
        return None


def _safe(lk: Any, what: str, problems: list[str], prefix: str, lines: list[str]) -> dict[str, Any] | None:
    try:
        return dict(getattr(lk, what)())
    except LinkError as e:
        problems.append(f"{prefix}: {e}")
        lines.append(f"  {e}")
        return None


# ---- --link can ------------------------------------------------------------------------------


def check_can_if(ifname: str) -> None:
    """RunFailed (exit 1) naming what is missing when IF is not a SocketCAN interface that is up."""
    import socket

    if not Path(f"/sys/class/net/{ifname}").exists():
        try:
            socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
        except (OSError, AttributeError):
            raise RunFailed(f"can: no interface {ifname} (this kernel has no CAN: run it inside "
                            "scripts/can-vm.sh, docs/can-vm.md)", {"can_if": ifname}) from None
        raise RunFailed(f"can: no interface {ifname} (as root: `ip link add dev {ifname} type vcan && "
                        f"ip link set {ifname} mtu 72 up`; or run it inside scripts/can-vm.sh, docs/can-vm.md)",
                        {"can_if": ifname})
    from feedrig.links.can_link import can_available

    if not can_available(ifname):
        raise RunFailed(f"can: interface {ifname} is down (as root: `ip link set {ifname} up`)", {"can_if": ifname})


def _up_can(args: argparse.Namespace) -> int:
    from feedrig.links import can_link
    from feedrig.rig import resolve_rig

    can_if = args.can_if or "vcan0"
    rig_path = resolve_rig(getattr(args, "rig", "paper-flexible"))
    check_can_if(can_if)
    for name in ("feedrig-fw", "feedrig-plant"):
        can_link.program(name)  # LinkError (exit 1) with "run make setup" when not built
    payload = getattr(args, "load_kg", None)
    can_mode = args.can_mode or "fd"

    def probe(deadline: float) -> tuple[dict[str, Any], dict[str, Any]]:
        # both nodes send heartbeats and the drive answers SDO (or: why not)
        lk = can_link.CanLink(rig_path, payload_kg=payload, attach=True, can_if=can_if, can_mode=can_mode,
                              timeout_s=max(0.5, deadline - time.monotonic()))
        got = lk.rig_info(), lk.can_status()
        lk.close()
        return got

    bus = ["--can-if", can_if] + (["--can-mode", can_mode] if can_mode != "fd" else [])
    (info, st), state_file, log_dir, state = _launch_pair(
        args, "can", can_if, rig_path, bus, ("fw_tick_timeout_ms", "plant_tick_timeout_ms", "feedback_timeout_ms"),
        probe, f"on {can_if}")
    out = {"action": "up", "link": "can", "can_if": can_if, "rig": info["name"], "rig_path": str(rig_path),
           "state_file": str(state_file), "log_dir": str(log_dir),
           "supervisor_pid": state.get("supervisor", {}).get("pid"),
           "processes": {p["name"]: p["pid"] for p in state.get("processes", [])},
           "nmt": st["nmt"], "cia402": st["cia402"], "can_mode": can_mode}
    text = (f"rig {info['name']} up on {can_if} (drive node {state.get('node_id')}, plant node "
            f"{state.get('plant_node')}; NMT {st['nmt']}, CiA 402 {st['cia402']}"
            + (", classic CAN" if can_mode == "classic" else "") + ")\n"
            + "".join(f"  {n:<14} pid {pid}\n" for n, pid in out["processes"].items())
            + f"  supervisor     pid {out['supervisor_pid']}\n  state file     {state_file}\n"
            f"  use: feedrig step --link can --attach --can-if {can_if} ... or "
            f"open_rig({info['name']!r}, link='can', attach=True, can_if={can_if!r})")
    emit(args, out, text)
    return 0


def _status_can(args: argparse.Namespace) -> int:
    from feedrig.links.can_link import CanLink

    sel = _selected(args)
    if not sel:  # nothing up: exit 0, as `rig down` with nothing up
        emit(args, {"action": "status", "link": "can", "up": 0, "rigs": [], "ok": True, "problems": []},
             "no rig is up" + _where(args) + " (start one with `feedrig rig up --link can`)")
        return 0
    rigs: list[dict[str, Any]] = []
    problems: list[str] = []
    lines: list[str] = []
    for path, state in sel:
        can_if = state.get("can_if", "?")
        sup = int(state.get("supervisor", {}).get("pid", 0) or 0)
        sup_alive = bool(sup) and procs.pid_alive(sup)
        r: dict[str, Any] = {"link": "can", "can_if": can_if, "node_id": state.get("node_id"),
                             "plant_node": state.get("plant_node"), "rig": state.get("rig"),
                             "can_mode": state.get("can_mode") or "fd",
                             "state_file": str(path), "state": state.get("state"),
                             "supervisor": {"pid": sup, "alive": sup_alive}, "processes": []}
        lines.append(f"rig on {can_if} (drive node {state.get('node_id')}, plant node {state.get('plant_node')}): "
                     f"{state.get('state')}, supervisor pid {sup}" + ("" if sup_alive else " (gone)"))
        _process_rows(state, can_if, sup, sup_alive, r, lines, problems)
        try:
            check_can_if(can_if)
            lk = CanLink(Path(state["rig"]), payload_kg=state.get("payload_kg"), attach=True, can_if=can_if,
                         node_id=int(state.get("node_id") or 1), plant_node=int(state.get("plant_node") or 2),
                         timeout_s=1.0, can_mode=str(state.get("can_mode") or "fd"))
        except (LinkError, RunFailed) as e:
            r["error"] = str(e)
            problems.append(f"{can_if}: {e}")
            lines.append(f"  not answering: {e}")
        else:
            try:
                d = lk.can_status(plant=True)
            except LinkError as e:
                d = None
                problems.append(f"{can_if}: {e}")
                lines.append(f"  {e}")
            finally:
                lk.close()
            if d:
                r["drive"] = {k: v for k, v in d.items() if k != "plant"}
                r["plant"] = d["plant"]
                lk_ = d["link"]
                lines.append(f"  drive: NMT {d['nmt']}, CiA 402 {d['cia402']} (statusword 0x{d['statusword']:04x}), "
                             f"{d['state']}, faults {', '.join(d['faults']) or 'none'}, tick {d['tick']}, "
                             f"missing samples {d['missing_samples']}, error code 0x{d['error_code']:04x}")
                lines.append(f"  link: sensor PDOs {lk_['sensor_pdos']} (lost {lk_['sensor_lost']}, stale "
                             f"{lk_['sensor_stale']}, malformed {lk_['malformed']}), SYNC {lk_['sync']}, tick timeouts "
                             f"{lk_['tick_timeouts']}, heartbeat timeouts {lk_['heartbeat_timeouts']}, bus-off "
                             f"{lk_['bus_off']}, SDO aborts {lk_['sdo_aborts']}, EMCY {lk_['emcy_sent']}")
                rt_last = _last_stats(state)
                if rt_last is not None:
                    r["realtime"] = rt_last
                    lines.append(f"  real time: {rt_last['rate_hz']:g} Hz, deadline {rt_last['deadline_us']:g} us, miss "
                                 f"policy {rt_last['miss_policy']}, plant {rt_last['sched']}; last run {rt_last['ticks']} "
                                 f"ticks, misses {rt_last['misses']}, lateness p50/p99/max {rt_last['lateness_p50_us']:.1f}/"
                                 f"{rt_last['lateness_p99_us']:.1f}/{rt_last['lateness_max_us']:.1f} us, round trip "
                                 f"p50/p99/max {rt_last['rtt_p50_us']:.1f}/{rt_last['rtt_p99_us']:.1f}/"
                                 f"{rt_last['rtt_max_us']:.1f} us")
                lines.append("  plant: " + ", ".join(f"{k} {v:.0f}" if isinstance(v, float) else f"{k} {v}"
                                                     for k, v in d["plant"].items()))
        rigs.append(r)
    out = {"action": "status", "link": "can", "up": len(rigs), "rigs": rigs, "ok": not problems,
           "problems": problems}
    if problems:
        if not getattr(args, "json", False):
            emit(args, out, "\n".join(lines))
        raise RunFailed("; ".join(problems), out)
    emit(args, out, "\n".join(lines))
    return 0


def _process_rows(state: dict[str, Any], where: str, sup: Any, sup_alive: bool, r: dict[str, Any],
                  lines: list[str], problems: list[str]) -> None:
    """The pair's processes from its state file into the status record, the text lines and the
    problems (a process not running, the supervisor gone), for LCM and CAN alike."""
    for p in state.get("processes", []):
        alive = p.get("returncode") is None and procs.pid_alive(int(p["pid"]))
        status = p.get("status") if p.get("returncode") is not None else ("running" if alive else "gone")
        r["processes"].append({"name": p["name"], "pid": p["pid"], "status": status,
                               "returncode": p.get("returncode"), "log": p.get("log")})
        lines.append(f"  {p['name']:<14} pid {p['pid']:<8} {status}")
        if status != "running":
            problems.append(f"{where}: {p['name']} (pid {p['pid']}) {status}")
    if not sup_alive:
        problems.append(f"{where}: the supervisor (pid {sup}) is gone")
