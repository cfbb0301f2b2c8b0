#!/usr/bin/env python3
"""Benchmark of the LCM link (issue 4), in one run:

1. lockstep ticks per second of feedrig-plant + feedrig-fw over LCM, and the
   plant's round-trip percentiles (sensors published -> actuation received);
2. a raw LCM ping-pong between two processes (build/bench/lcm/lcm_pingpong) with
   messages of exactly the same sizes and channel names, over the same wait;
   lockstep rate / ping-pong rate is the figure of merit (goal >= 80 %);
   1 and 2 alternate --reps times and the medians are reported, so that both see
   the same machine load;
3. real-time mode (issue 22, docs/realtime.md): the highest tick rate held for
   --rt-seconds (default 60) with no deadline miss (deadline: one period; neither the
   plant's nor the drive's), trying --rt-rates in order, the pair set up as `feedrig rig
   up --realtime` sets it up (SCHED_FIFO --rt-priority, default 50, where permitted;
   mlockall; timer slack 1 ns; absolute clock_nanosleep); beside it, at each rate and for
   as long, the plain C timer loop (build/bench/realtime/rt_timer: the same setup, no
   link), the floor the machine itself sets (a VM whose vCPUs are descheduled misses
   there too), and under it the same thread spinning on the clock for the same time
   (`rt_timer --spin 1`): the times it was off the CPU longer than a period, which no
   wait strategy can hide, with the steal time the kernel counted.

    .venv/bin/python bench/lcm/lcm_bench.py [--rig paper-rigid] [--ticks 200000] [--reps 3]
        [--rt-seconds 60] [--rt-rates 1000,2000,5000,10000] [--rt-priority 50] [--no-rt] [--rt-only] [--json]

Needs the build (make setup) and UDP multicast that loops back (docs/lcm.md).
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "host"))

from feedrig.links import procs  # noqa: E402
from feedrig.links.lcm_link import LcmLink, multicast_problem, NO_MULTICAST_HINT  # noqa: E402
from feedrig.optim.space import PAPER_TABLE3  # noqa: E402
from feedrig.rig import resolve_rig  # noqa: E402

GAINS = PAPER_TABLE3["aga_rigid_flexible"]


def pingpong(n: int, url: str) -> dict[str, Any]:
    exe = procs.build_dir() / "bench" / "lcm" / "lcm_pingpong"
    if not os.access(exe, os.X_OK):
        raise SystemExit(f"lcm_bench: {exe} is not built; run `make setup`")
    prefix = f"PP{os.getpid()}x{secrets.token_hex(3)}_"
    pong = subprocess.Popen([str(exe), "pong", "--url", url, "--prefix", prefix], stdin=subprocess.DEVNULL)
    try:
        r = subprocess.run([str(exe), "ping", "--url", url, "--prefix", prefix, "--n", str(n)],
                           capture_output=True, text=True, timeout=600)
        if r.returncode != 0:
            raise SystemExit(f"lcm_bench: ping-pong failed: {r.stderr.strip()}")
        return json.loads(r.stdout)
    finally:
        pong.terminate()
        pong.wait(5)


def c_timer(hz: float, seconds: float, fifo: int, spin: bool = False) -> dict[str, Any]:
    """The plain C timer loop (bench/realtime/rt_timer.c) with the pair's real-time setup; with
    `spin`, the same thread spinning on the clock instead (the stalls the machine itself imposes)."""
    exe = procs.build_dir() / "bench" / "realtime" / "rt_timer"
    if not os.access(exe, os.X_OK):
        raise SystemExit(f"lcm_bench: {exe} is not built; run `make setup`")
    r = subprocess.run([str(exe), "--hz", repr(hz), "--seconds", repr(seconds), "--fifo", str(fifo),
                        "--spin", "1" if spin else "0"],
                       capture_output=True, text=True, timeout=seconds * 3 + 30)
    if r.returncode != 0:
        raise SystemExit(f"lcm_bench: rt_timer failed: {r.stderr.strip()}")
    return json.loads(r.stdout)


def start_move(lk: LcmLink, n: int) -> None:
    assert lk.write_params(list(GAINS.as_dict().items())) is None
    lk.disable()
    lk.clear_faults()
    lk.reset_plant(0)
    assert lk.enable() is None
    assert lk.start_move("step", 0.1, n / 20000.0) is None


def lockstep(rig: str, n: int) -> dict[str, Any]:
    with LcmLink(resolve_rig(rig)) as lk:
        start_move(lk, n)
        t0 = time.perf_counter()
        ran = lk.run_ticks(n, True)
        wall = time.perf_counter() - t0
        p = lk.plant_status()
        d = lk.drive_port_status()
    if ran != n or d["fault_names"]:
        raise SystemExit(f"lcm_bench: lockstep run ended early ({ran} of {n}, faults {d['fault_names']})")
    return {"ticks": n, "ticks_per_s": p["ticks_per_s"], "host_ticks_per_s": n / wall,
            "rtt_p50_us": p["rtt_p50_us"], "rtt_p99_us": p["rtt_p99_us"], "rtt_max_us": p["rtt_max_us"],
            "tick_url": lk.tick_url}


def realtime(rig: str, hz: float, seconds: float, rt_priority: int) -> dict[str, Any]:
    n = int(round(hz * seconds))
    with LcmLink(resolve_rig(rig), realtime_hz=hz, rt_priority=rt_priority,
                 timeout_s=max(2.0, seconds + 10.0)) as lk:
        start_move(lk, n)
        ran = lk.run_ticks(n, True)
        p = lk.plant_status()
        d = lk.drive_port_status()
    return {"hz": hz, "seconds": seconds, "ticks": ran, "plant_deadline_misses": p["deadline_misses"],
            "sched": [p["sched"], d["sched"]], "memory_locked": [p["memory_locked"], d["memory_locked"]],
            "period_jitter_us": [p["period_jitter_p50_us"], p["period_jitter_p99_us"], p["period_jitter_max_us"]],
            "worst_miss_us": p["worst_miss_us"],
            "drive_deadline_misses": d["deadline_misses"], "ticks_per_s": p["ticks_per_s"],
            "plant_wakeup_jitter_us": [p["jitter_p50_us"], p["jitter_p99_us"], p["jitter_max_us"]],
            "drive_latency_us": [d["jitter_p50_us"], d["jitter_p99_us"], d["jitter_max_us"]],
            "rtt_us": [p["rtt_p50_us"], p["rtt_p99_us"], p["rtt_max_us"]],
            "ok": ran == n and p["deadline_misses"] == 0 and d["deadline_misses"] == 0}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rig", default="paper-rigid")
    ap.add_argument("--ticks", type=int, default=200000, help="lockstep ticks and ping-pong round trips per rep")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--rt-seconds", type=float, default=60.0)
    ap.add_argument("--rt-rates", default="1000,2000,5000,10000")
    ap.add_argument("--no-rt", action="store_true", help="skip the real-time part")
    ap.add_argument("--rt-only", action="store_true", help="the real-time part alone")
    ap.add_argument("--rt-priority", type=int, default=50,
                    help="real-time part: SCHED_FIFO priority of both processes and the C timer (where permitted; "
                         "default 50, as `rig up --realtime`; 0: normal scheduling)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    problem = multicast_problem()
    if problem:
        raise SystemExit(f"lcm_bench: {problem}; {NO_MULTICAST_HINT}")

    pp_runs, ls_runs = [], []
    for _ in range(0 if a.rt_only else a.reps):
        ls = lockstep(a.rig, a.ticks)
        ls_runs.append(ls)
        pp_runs.append(pingpong(a.ticks, ls["tick_url"]))  # the same kind of URL (a fresh port)
    med = statistics.median
    res: dict[str, Any] = {} if a.rt_only else {
        "rig": a.rig, "ticks": a.ticks, "reps": a.reps, "load_avg": os.getloadavg(),
        "lockstep_ticks_per_s": med(r["ticks_per_s"] for r in ls_runs),
        "lockstep_rtt_p50_us": med(r["rtt_p50_us"] for r in ls_runs),
        "lockstep_rtt_p99_us": med(r["rtt_p99_us"] for r in ls_runs),
        "pingpong_round_trips_per_s": med(r["round_trips_per_s"] for r in pp_runs),
        "pingpong_rtt_p50_us": med(r["rtt_p50_us"] for r in pp_runs),
        "pingpong_rtt_p99_us": med(r["rtt_p99_us"] for r in pp_runs),
        "message_bytes": [pp_runs[0]["ping_bytes"], pp_runs[0]["pong_bytes"]],
        "runs": {"lockstep": ls_runs, "pingpong": pp_runs},
    }
    if not a.rt_only:
        res["lockstep_over_pingpong"] = res["lockstep_ticks_per_s"] / res["pingpong_round_trips_per_s"]
    res["load_avg"] = os.getloadavg()
    if not a.no_rt:
        rt, timers, spins = [], [], []
        best = best_c = None
        c_ok = True
        for hz in (float(x) for x in a.rt_rates.split(",")):
            r = realtime(a.rig, hz, a.rt_seconds, a.rt_priority)
            c = c_timer(hz, a.rt_seconds, a.rt_priority)  # the same rate, as long: the machine's own floor
            spins.append(c_timer(hz, a.rt_seconds, a.rt_priority, spin=True))  # the floor under the timer
            rt.append(r)
            timers.append(c)
            if c["late"] == 0 and c_ok:
                best_c = hz
            else:
                c_ok = False
            if not r["ok"]:
                break
            best = hz
        res["realtime"] = rt
        res["c_timer"] = timers
        res["c_spin"] = spins
        res["realtime_max_hz_without_miss"] = best
        res["c_timer_max_hz_without_miss"] = best_c
    if a.json:
        print(json.dumps(res, indent=2))
    else:
        print(f"rig {a.rig}, {a.ticks} ticks x {a.reps} reps, load average {res['load_avg'][0]:.2f}, "
              f"{os.cpu_count()} CPUs")
    if not a.json and not a.rt_only:
        print(f"lockstep over LCM   {res['lockstep_ticks_per_s']:10.0f} ticks/s   rtt p50 "
              f"{res['lockstep_rtt_p50_us']:.1f} us  p99 {res['lockstep_rtt_p99_us']:.1f} us")
        print(f"raw LCM ping-pong   {res['pingpong_round_trips_per_s']:10.0f} round trips/s   rtt p50 "
              f"{res['pingpong_rtt_p50_us']:.1f} us  p99 {res['pingpong_rtt_p99_us']:.1f} us   "
              f"({res['message_bytes'][0]} / {res['message_bytes'][1]} byte messages)")
        print(f"lockstep / ping-pong  {100 * res['lockstep_over_pingpong']:.1f} %  (goal >= 80 %)")
    if not a.json and "realtime" in res:
        for r, c, sp in zip(res["realtime"], res["c_timer"], res["c_spin"]):
            print(f"lcm_realtime {r['hz']:.0f} Hz for {a.rt_seconds:g} s ({r['sched'][0]}, memory "
                  f"{'locked' if all(r['memory_locked']) else 'not locked'}): misses plant {r['plant_deadline_misses']}"
                  f" drive {r['drive_deadline_misses']}, lateness p50/p99/max "
                  f"{'/'.join(f'{x:.1f}' for x in r['plant_wakeup_jitter_us'])} us, jitter p50/p99/max "
                  f"{'/'.join(f'{x:.1f}' for x in r['period_jitter_us'])} us, round trip "
                  f"{'/'.join(f'{x:.1f}' for x in r['rtt_us'])} us -> {'ok' if r['ok'] else 'MISSED'}")
            print(f"c_timer {c['hz']:.0f} Hz for {c['seconds']:g} s ({c['sched']}, plain C loop, no link): late "
                  f"{c['late']} of {c['ticks']}, lateness p50/p99/max {c['lateness_p50_us']:.1f}/"
                  f"{c['lateness_p99_us']:.1f}/{c['lateness_max_us']:.1f} us")
            print(f"c_spin {sp['spin_seconds']:g} s ({sp['sched']}, a thread that never sleeps): off the CPU "
                  f"longer than {sp['deadline_us']:.0f} us {sp['stalls']} times ({sp['stalled_ms']:.1f} ms in all, "
                  f"longest {sp['stall_max_us']:.0f} us); steal time the kernel counted over it {sp['steal_ms']:.0f} ms")
        print(f"lcm_realtime_max_hz_without_miss {res['realtime_max_hz_without_miss']} (held {a.rt_seconds:g} s; "
              f"c_timer beside it: {res['c_timer_max_hz_without_miss']}; load average "
              f"{res['load_avg'][0]:.2f}, {os.cpu_count()} CPUs)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
