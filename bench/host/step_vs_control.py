"""One 0.1 s step at 20 kHz (2000 ticks) on paper-rigid through the Python API,
measured side by side with python-control's forced_response on the same linear
model (the Fig. 8 cascade with Table 2 values, closed loop) and time grid.

    .venv/bin/python bench/host/step_vs_control.py [--rounds N]

The two are timed in alternating rounds (20 steps, then 3 forced_response
calls), and the speedup is the median over rounds of each round's ratio of
medians: on a machine whose speed changes within seconds (a shared VM), each
ratio then compares calls made under the same conditions.
"""

from __future__ import annotations

import os

# One BLAS thread, set before numpy loads: OpenBLAS's idle threads spin after
# each call, and on a 2-core machine they slowed both sides of the comparison
# (python-control 23.4 -> 20.3 ms, the linked step 0.200 -> 0.181 ms with it).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import statistics
import time

import control
import numpy as np

import feedrig
from feedrig.optim.space import PAPER_TABLE3

R, L, KF, M, KE = 7.5, 0.0385, 94.9, 14.9, 0.2
TIF, TPWM, KPF, KVF, TVF, KPWM, KA = 0.05e-3, 0.1e-3, 1.0, 1.0, 0.1e-3, 14.3, 1.0


def closed_loop(g: feedrig.Gains) -> control.StateSpace:
    # states x, v, i, u, i_fb, v_fb, I_v, I_i; input r; output x
    kp, kv, tv, ki, ti = g.kp, g.kv, g.tv_s, g.ki, g.ti_s
    a = np.zeros((8, 8))
    b = np.zeros((8, 1))
    a[0, 1] = 1.0
    a[1, 2] = KF / M
    a[2, 1], a[2, 2], a[2, 3] = -KE / L, -R / L, 1.0 / L
    # u' = (KPWM * uc - u)/TPWM, uc = ki*(i_cmd - i_fb + I_i/ti), i_cmd = kv*(kp*(r - KPF x) - v_fb + I_v/tv)
    c_icmd = np.zeros(8)
    c_icmd[0], c_icmd[5], c_icmd[6] = -kv * kp * KPF, -kv, kv / tv
    d_icmd = kv * kp
    c_uc = ki * c_icmd
    c_uc[4] -= ki
    c_uc[7] += ki / ti
    d_uc = ki * d_icmd
    a[3] = KPWM * c_uc / TPWM
    a[3, 3] -= 1.0 / TPWM
    b[3, 0] = KPWM * d_uc / TPWM
    a[4, 2], a[4, 4] = KA / TIF, -1.0 / TIF
    a[5, 1], a[5, 5] = KVF / TVF, -1.0 / TVF
    a[6, 0], a[6, 5] = -kp * KPF, -1.0  # I_v' = e_v = kp (r - KPF x) - v_fb
    b[6, 0] = kp
    a[7] = c_icmd
    a[7, 4] -= 1.0  # I_i' = e_i = i_cmd - i_fb
    b[7, 0] = d_icmd
    c = np.zeros((1, 8))
    c[0, 0] = 1.0
    return control.ss(a, b, c, np.zeros((1, 1)))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=30, help="alternating rounds, at least 2 (default 30)")
    args = ap.parse_args()
    if args.rounds < 2:  # a median and quartiles of the rounds' ratios need two
        ap.error(f"--rounds must be at least 2 (got {args.rounds})")
    g = PAPER_TABLE3["non_optimized"]
    sys_cl = closed_loop(g)
    t = np.arange(2000) * 50e-6
    r = np.full_like(t, 0.1)
    with feedrig.open_rig("paper-rigid") as rig:
        rig.set_gains(g)
        test = feedrig.StepTest(0.1, 0.1)
        for _ in range(20):  # warm
            tr = rig.run(test)
        ours, theirs, ratios = [], [], []
        # in one run, in alternating blocks (interleaving single calls would let
        # each evict the other's caches)
        for _ in range(args.rounds):
            block = []
            for _ in range(20):
                t0 = time.perf_counter()
                tr = rig.run(test)
                block.append(time.perf_counter() - t0)
            block_c = []
            for _ in range(3):
                t0 = time.perf_counter()
                resp = control.forced_response(sys_cl, T=t, U=r)
                block_c.append(time.perf_counter() - t0)
            ours += block
            theirs += block_c
            ratios.append(statistics.median(block_c) / statistics.median(block))
        # the native lockstep loop alone (with the same trace armed), for the breakdown
        native = []
        lk = rig.link
        for _ in range(200):
            lk.disable()
            lk.clear_faults()
            lk.reset_plant(0)
            lk.arm_trace(list(rig.channels), 1, 0, 2000)  # the same capture as rig.run's
            lk.enable()
            lk.start_move("step", 0.1, 0.1)
            t0 = time.perf_counter()
            lk.run_ticks(2000, True)
            native.append(time.perf_counter() - t0)
        # the one native call Rig.run makes in process: the steps, the loop, the read-back
        call = []
        run_args = (list(rig.channels), 1, 0, 2000, rig.seed, "step", 0.1, 0.1, 0.0, 0.0, 0.0, 2000, True)
        for _ in range(200):
            t0 = time.perf_counter()
            lk.run_test(*run_args)
            call.append(time.perf_counter() - t0)
    x_ctrl = np.asarray(resp.outputs).ravel()
    diff = float(np.max(np.abs(tr["encoder_m"] - x_ctrl)))
    o, c = statistics.median(ours), statistics.median(theirs)
    print(f"step_python_api_ms paper-rigid 2000 ticks {o * 1e3:.3f}")
    print(f"python_control_forced_response_ms 2000 points {c * 1e3:.3f}")
    print(f"native_run_test_ms 2000 ticks {statistics.median(call) * 1e3:.3f} (the in-process call: steps, loop, "
          f"outcome, capture copy)")
    print(f"native_lockstep_loop_ms 2000 ticks {statistics.median(native) * 1e3:.3f}")
    q = statistics.quantiles(ratios, n=4)
    print(f"speedup {statistics.median(ratios):.1f}x (goal >= 150x; median of {len(ratios)} rounds' ratios, "
          f"quartiles {q[0]:.1f}-{q[2]:.1f}x; ratio of the overall medians {c / o:.1f}x); "
          f"max |x_rig - x_control| = {diff:.3e} m; OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}")


if __name__ == "__main__":
    main()
