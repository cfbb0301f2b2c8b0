"""The paper-scale tune as a user runs it, whole process, beside what the machine can do, in
one run (issue 18):

    feedrig tune --rig paper-flexible --population 50 --generations 100 --seed 1 --json

* ``tune_cli_wall_s``: the whole process (interpreter start, imports, rigs, the search, the
  run folder, the figures), wall clock, best of ``--repeat``; with ``--no-plots`` beside it.
* ``native_loop_evals_per_s``: one evaluation's native loop alone -- ``LinkedRig.run_test``
  of the tuner's step (paper-flexible, 2000 ticks, the fitness channels) in a tight loop on
  one core -- and two cores' worth of it (x2): the ceiling of a search on this machine.
* ``tune_search_evals_per_s``: the search's own rate from the tune's ``evaluations_per_s``,
  as a percentage of that ceiling (goal >= 80 %).

The load average is printed beside the figures: the machine is shared, and a figure measured
under load says so. Not a test: nothing fails on a slow machine.

    .venv/bin/python bench/tune_cli_bench.py [--repeat R]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TOP = Path(__file__).resolve().parents[1]


def load() -> str:
    return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def native_loop_evals_per_s(reps: int = 400) -> float:
    from feedrig.optim.space import PAPER_TABLE3
    from feedrig.rig import open_rig
    from feedrig.tuning import FITNESS_CHANNELS

    with open_rig("paper-flexible", channels=FITNESS_CHANNELS) as rig:
        rig.set_gains(PAPER_TABLE3["non_optimized"])
        lk = rig.link
        args = (list(FITNESS_CHANNELS), 1, 0, 2000, 0, "step", 0.1, 0.1, 0.0, 0.0, 0.0, 2000, True)
        for _ in range(20):
            lk.run_test(*args)
        ts = []
        for _ in range(reps):
            t0 = time.perf_counter()
            lk.run_test(*args)
            ts.append(time.perf_counter() - t0)
    return 1.0 / statistics.median(ts)


def _children_cpu_s() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def cli_tune(extra: list[str]) -> tuple[float, dict]:
    """(wall [s], the JSON result with "cpu_s" added: the process's user + system CPU [s])."""
    c0 = _children_cpu_s()
    with tempfile.TemporaryDirectory() as d:
        cmd = [sys.executable, "-m", "feedrig", "tune", "--rig", "paper-flexible", "--population", "50",
               "--generations", "100", "--seed", "1", "--json", "--out", str(Path(d) / "run"), *extra]
        t0 = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True, cwd=TOP)
        wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"feedrig tune failed ({p.returncode}): {p.stderr.strip()[-400:]}")
    res = json.loads(p.stdout)
    res["cpu_s"] = _children_cpu_s() - c0
    return wall, res


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    runs = [cli_tune([]) for _ in range(max(1, a.repeat))]
    wall, res = min(runs, key=lambda r: r[0])
    runs_np = [cli_tune(["--no-plots"]) for _ in range(max(1, a.repeat))]
    wall_np, res_np = min(runs_np, key=lambda r: r[0])
    one = native_loop_evals_per_s()
    ceiling = 2.0 * one
    search = float(res["evaluations_per_s"])
    search_np = float(res_np["evaluations_per_s"])
    print(f"tune_cli_wall_s paper-flexible pop 50 gen 100 seed 1 evals={res['evaluations']} "
          f"workers={res['workers']} {wall:.2f} (goal <= 1.0; CPU {res['cpu_s']:.2f} s; --no-plots {wall_np:.2f}, "
          f"CPU {res_np['cpu_s']:.2f} s; tune_wall_s {res['tune_wall_s']:.2f}; best of {len(runs)}; {load()})")
    print(f"native_loop_evals_per_s paper-flexible one core {one:.0f}, two cores {ceiling:.0f} "
          f"(LinkedRig.run_test, 2000 ticks, the tuner's 3 channels; {load()})")
    print(f"tune_search_evals_per_s {search:.0f} = {100.0 * search / ceiling:.0f} % of two cores' native loop "
          f"(goal >= 80 %; --no-plots run {search_np:.0f} = {100.0 * search_np / ceiling:.0f} %; "
          f"best fitness {res['best_fitness']:.6g}; {load()})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
