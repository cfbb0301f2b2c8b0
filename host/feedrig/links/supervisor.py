"""The supervisor of a pair started by ``feedrig rig up``.

    python -m feedrig.links.supervisor --state FILE --rig RIG.toml --prefix P --url URL
        [--tick-url URL] [--payload-kg KG] [--seed N] [--realtime-hz HZ]
        [--fw-tick-timeout-ms MS] [--plant-tick-timeout-ms MS] [--log-dir DIR] [--rt-priority N]
        [--feedback-timeout-ms MS] [--cpus FW,PLANT] [--deadline-us US] [--miss-policy count|fault]
        [--stats-file FILE] [--daemonize]
    python -m feedrig.links.supervisor --link can --can-if IF --state FILE --rig RIG.toml
        [--can-mode fd|classic] [--payload-kg KG] [--seed N] [--fw-tick-timeout-ms MS] [--plant-tick-timeout-ms MS]
        [--log-dir DIR] [--daemonize]

It starts feedrig-fw and feedrig-plant (with --link can: as CANopen nodes 1 and 2
on IF, see feedrig.links.can_pair.CanProcessPair), keeps the state file (JSON: its pid, the
URL and prefix, each process's pid, log and status) up to date, reaps a process
that exits at once and records its exit status there (the other keeps running, so
that it can report the fault), and on SIGTERM (``feedrig rig down``) stops both
and records how they ended. With ``--daemonize`` it forks and the parent returns
at once, so that it is nobody's child but init's.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any

from feedrig.links.procs import ProcessPair, RealtimeOptions, describe_exit, write_state
from feedrig.errors import LinkError


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="feedrig-supervisor")
    ap.add_argument("--state", required=True)
    ap.add_argument("--rig", required=True)
    ap.add_argument("--link", choices=["lcm", "can"], default="lcm")
    ap.add_argument("--can-if", default="vcan0")
    ap.add_argument("--can-mode", choices=["fd", "classic"], default="fd")
    ap.add_argument("--prefix", default=None)
    ap.add_argument("--url", default=None)
    ap.add_argument("--tick-url", default=None)
    ap.add_argument("--payload-kg", type=float, default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--realtime-hz", type=float, default=None)
    ap.add_argument("--fw-tick-timeout-ms", type=float, default=None)
    ap.add_argument("--plant-tick-timeout-ms", type=float, default=None)
    ap.add_argument("--log-dir", default=None)
    ap.add_argument("--rt-priority", type=int, default=0)
    ap.add_argument("--firmware", default=None)  # a foreign firmware's command line (minimal drive)
    ap.add_argument("--feedback-timeout-ms", type=float, default=None)
    ap.add_argument("--cpus", default=None)
    ap.add_argument("--deadline-us", type=float, default=None)
    ap.add_argument("--miss-policy", choices=["count", "fault"], default="count")
    ap.add_argument("--stats-file", default=None)
    ap.add_argument("--sync", choices=["own", "external"], default="own")
    ap.add_argument("--sync-period-us", type=float, default=None)
    ap.add_argument("--daemonize", action="store_true")
    a = ap.parse_args(argv)
    # a program of its own: the feedrig loggers' diagnostics (its pair's starts and stops) go to
    # its stderr, which `feedrig rig up` keeps as supervisor.log
    logging.basicConfig(stream=sys.stderr, level=logging.INFO,
                        format="%(asctime)s %(name)s %(levelname)s: %(message)s")
    if a.link == "lcm" and (a.prefix is None or a.url is None):
        ap.error("--link lcm needs --prefix and --url")

    if a.daemonize:
        if os.fork() > 0:
            os._exit(0)
        try:
            os.setsid()
        except OSError:
            pass

    state_file = Path(a.state)
    stop = {"signal": 0}

    def on_signal(signum: int, _frame: Any) -> None:
        stop["signal"] = signum

    for s in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        signal.signal(s, on_signal)

    pair: Any
    if a.link == "can":
        from feedrig.links.can_pair import CanProcessPair

        cpus = [int(c) for c in a.cpus.split(",")] if a.cpus else [None, None]
        rt = RealtimeOptions(cpu_fw=cpus[0], cpu_plant=cpus[1], deadline_us=a.deadline_us, miss_policy=a.miss_policy,
                             stats_file=Path(a.stats_file) if a.stats_file else None) \
            if a.realtime_hz or a.sync == "external" else None
        pair = CanProcessPair(Path(a.rig), can_if=a.can_if, payload_kg=a.payload_kg, seed=a.seed,
                              fw_tick_timeout_ms=a.fw_tick_timeout_ms, plant_tick_timeout_ms=a.plant_tick_timeout_ms,
                              log_dir=Path(a.log_dir) if a.log_dir else None, can_mode=a.can_mode,
                              feedback_timeout_ms=a.feedback_timeout_ms, realtime_hz=a.realtime_hz,
                              rt_priority=a.rt_priority, rt=rt, sync=a.sync, sync_period_us=a.sync_period_us)
        where: dict[str, Any] = {"can_if": a.can_if, "node_id": pair.node_id, "plant_node": pair.plant_node,
                                 "can_mode": a.can_mode, "realtime_hz": a.realtime_hz, "sync": a.sync,
                                 "realtime_stats_file": a.stats_file}
    else:
        cpus = [int(c) for c in a.cpus.split(",")] if a.cpus else [None, None]
        rt = RealtimeOptions(cpu_fw=cpus[0], cpu_plant=cpus[1], deadline_us=a.deadline_us, miss_policy=a.miss_policy,
                             stats_file=Path(a.stats_file) if a.stats_file else None) if a.realtime_hz else None
        pair = ProcessPair(Path(a.rig), a.prefix, a.url, a.tick_url, a.payload_kg, a.seed, a.realtime_hz,
                           a.fw_tick_timeout_ms, a.plant_tick_timeout_ms,
                           Path(a.log_dir) if a.log_dir else None, a.rt_priority, firmware=a.firmware,
                           feedback_timeout_ms=a.feedback_timeout_ms, rt=rt)
        where = {"prefix": a.prefix, "url": a.url, "tick_url": pair.tick_url, "realtime_hz": a.realtime_hz,
                 "rt_priority": a.rt_priority, "realtime_stats_file": a.stats_file, "firmware": a.firmware}
    state: dict[str, Any] = {
        "version": 1, "state": "starting", "link": a.link, **where, "rig": a.rig, "payload_kg": a.payload_kg,
        "seed": a.seed, "log_dir": a.log_dir,
        "supervisor": {"pid": os.getpid(), "started": _now()}, "processes": [],
    }
    write_state(state_file, state)
    try:
        pair.start()
    except LinkError as e:
        state.update(state="failed", error=str(e))
        write_state(state_file, state)
        return 1

    procs = {c.name: {"name": c.name, "pid": c.pid, "argv": c.argv, "log": c.log_path, "status": "running",
                      "returncode": None, "exited": None} for c in pair.children.values()}
    state.update(state="running", processes=list(procs.values()))
    write_state(state_file, state)

    while not stop["signal"]:
        time.sleep(0.1)
        changed = False
        for c in pair.children.values():
            rec = procs[c.name]
            if rec["returncode"] is None and c.poll() is not None:  # reaped now: no zombie
                rec.update(returncode=c.returncode, status=describe_exit(c.returncode), exited=_now())
                changed = True
        if changed:
            alive = [c for c in pair.children.values() if c.returncode is None]
            state["state"] = "degraded" if alive else "exited"
            write_state(state_file, state)
            if not alive:
                return 1

    ends = pair.stop()
    for name, how in ends.items():
        rec = procs[name]
        if rec["returncode"] is None:
            rec.update(returncode=pair.children[name].returncode, status=f"stopped: {how}", exited=_now())
    state.update(state="stopped", stopped_by=signal.Signals(stop["signal"]).name)
    write_state(state_file, state)
    return 0


if __name__ == "__main__":
    sys.exit(main())
