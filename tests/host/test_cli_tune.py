"""feedrig tune and feedrig compare end to end on small budgets, and their bad options."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from feedrig.cli import main

TUNE_KEYS = {"best_gains", "best_fitness", "budget", "evaluations", "history", "before", "after", "run_dir",
             "algorithm", "seed", "stop_reason", "envelope", "payloads_kg", "rig_runs"}
RUN_FILES = {"run.json", "result.json", "history.csv", "history.json", "generations.csv", "best_gains.json",
             "best_gains.h", "best_gains.dcf", "fitness.png", "step_before_after.png", "step_before.csv",
             "step_after.csv"}


def _run_json(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, dict[str, Any], str]:
    code = main(argv)
    cap = capsys.readouterr()
    lines = cap.out.splitlines()
    assert len(lines) == 1, cap.out  # exactly one JSON object, nothing else
    return code, json.loads(lines[0]), cap.err


@pytest.mark.rig
def test_tune_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    code, r, err = _run_json(["tune", "--population", "8", "--generations", "3", "--workers", "1", "--json",
                              "--out", str(out)], capsys)
    assert code == 0, r
    assert err == ""  # no progress bar: --json (and stderr is not a terminal)
    assert TUNE_KEYS <= set(r)
    assert set(r["best_gains"]) == {"ki", "ti_s", "kv", "tv_s", "kp"}
    hist = r["history"]
    assert isinstance(hist, list) and len(hist) == 4
    assert {"generation", "best_fitness", "mean_fitness"} <= set(hist[0])
    assert hist[-1]["best_fitness"] == r["best_fitness"]
    assert r["best_fitness"] >= r["before"]["fitness"] or r["before"]["reason"]
    assert r["run_dir"] == str(out)
    assert RUN_FILES <= {p.name for p in out.iterdir()}
    assert set(r["files"]) <= {p.name for p in out.iterdir()}
    # the run folder agrees with the JSON
    best = json.loads((out / "best_gains.json").read_text())
    assert best["gains"] == r["best_gains"] and best["fitness"] == r["best_fitness"]
    with open(out / "history.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == r["evaluations"]
    assert max(float(x["fitness"]) for x in rows) == r["best_fitness"]
    assert "static const fr_gains_t" in (out / "best_gains.h").read_text()
    assert "[60FBsub1]" in (out / "best_gains.dcf").read_text()
    run = json.loads((out / "run.json").read_text())
    assert run["seed"] == 0 and "versions" in run and run["envelope"]["travel_max_m"] == pytest.approx(0.15)
    assert r["budget"] == run["budget"] == 8 * (3 + 1) and r["evaluations"] <= r["budget"]
    full = json.loads((out / "history.json").read_text())
    assert len(full["evaluations"]) == r["evaluations"] and len(full["generations"]) == 4


@pytest.mark.rig
def test_tune_gives_every_algorithm_the_same_budget(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """CMA-ES (lambda 8) gets the AGA's 50 x (G + 1) evaluations, not 8 x (G + 1)."""
    budgets = {}
    for alg in ("aga", "cmaes", "de"):
        code, r, _ = _run_json(["tune", "--algorithm", alg, "--generations", "2", "--workers", "1", "--json",
                                "--out", str(tmp_path / alg)], capsys)
        assert code == 0, r
        run = json.loads((tmp_path / alg / "run.json").read_text())
        budgets[alg] = (r["budget"], run["budget"])
        assert r["evaluations"] <= r["budget"]
        if alg == "cmaes":
            # far more than the 8 x 3 = 24 a 2-generation limit would allow
            assert r["evaluations"] > 100 and r["generations"] > 3
        else:  # --generations stays the generation count where the population is the budget's
            assert r["generations"] == 2 + 1  # generation 0 and two more
    assert set(budgets.values()) == {(150, 150)}
    # the text form says it
    assert main(["tune", "--algorithm", "cmaes", "--generations", "2", "--workers", "1",
                 "--out", str(tmp_path / "text")]) == 0
    assert "of a budget of 150" in capsys.readouterr().out


@pytest.mark.rig
def test_tune_same_seed_same_result(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    res = []
    for i, seed in enumerate(("4", "4")):
        _, r, _ = _run_json(["tune", "--algorithm", "cmaes", "--population", "6", "--generations", "3",
                             "--workers", "1", "--seed", seed, "--json", "--out", str(tmp_path / f"r{i}")], capsys)
        res.append(r)
    for k in ("best_gains", "best_fitness", "evaluations", "history"):
        assert res[0][k] == res[1][k]
    assert (tmp_path / "r0" / "history.csv").read_bytes() == (tmp_path / "r1" / "history.csv").read_bytes()


@pytest.mark.rig
@pytest.mark.slow
def test_tune_robust_parallel_subprocess(tmp_path: Path) -> None:
    """Through the installed entry point, on two worker processes, two payloads."""
    out = tmp_path / "robust"
    env = dict(os.environ)
    p = subprocess.run([sys.executable, "-m", "feedrig", "tune", "--population", "8", "--generations", "2",
                        "--loads", "0,10", "--combine", "mean", "--workers", "2", "--json", "--out", str(out)],
                       capture_output=True, text=True, timeout=300, env=env)
    assert p.returncode == 0, p.stderr
    assert p.stderr == ""
    r = json.loads(p.stdout)
    assert p.stdout.count("\n") == 1
    assert r["payloads_kg"] == [0.0, 10.0] and r["combine"] == "mean" and r["workers"] == 2
    assert len(r["after"]["loads"]) == 2
    assert (out / "step_loads.png").is_file()
    with open(out / "history.csv") as f:
        head = next(csv.reader(f))
    assert "fitness@10kg" in head


@pytest.mark.rig
def test_compare_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, r, _ = _run_json(["compare", "--runs", "2", "--algorithms", "aga,ga,de", "--population", "6",
                            "--generations", "2", "--workers", "1", "--json", "--out", str(tmp_path / "c")], capsys)
    assert code == 0, r
    assert r["budget"] == 18 and r["seeds"] == [0, 1]
    stats = r["stats"]
    assert isinstance(stats, dict) and list(stats) == ["aga", "ga", "de"]
    for a, st in stats.items():
        assert {"mean", "std", "median", "min", "max", "reached", "p_value_vs_first"} <= set(st)
        assert len(r["best_fitness"][a]) == 2
        assert all(e <= 18 for e in r["evaluations"][a])
    assert stats["aga"]["p_value_vs_first"] is None
    assert 0.0 <= stats["ga"]["p_value_vs_first"] <= 1.0
    assert (tmp_path / "c" / "compare_runs.csv").is_file() and (tmp_path / "c" / "compare.png").is_file()
    # issue 24: the runs share seeds, so the test is the paired one, with intervals and effect sizes
    vs = stats["ga"]["vs_first"]
    assert stats["aga"]["vs_first"] is None and vs["design"] == "paired" and vs["test"].startswith("wilcoxon")
    assert stats["ga"]["p_value_vs_first"] == vs["p_two_sided"]
    assert {"p_greater", "p_less", "mean_difference_ci", "median_difference_ci", "a12", "cliffs_delta"} <= set(vs)
    assert vs["cliffs_delta"] == pytest.approx(2 * vs["a12"] - 1)
    assert r["reach_rule"].startswith("median") and "reached_paper_aga" in stats["ga"]
    # per-run histories, the rig file copied and hashed, the versions and the source commit
    with open(tmp_path / "c" / "compare_histories.csv") as f:
        hist = list(csv.DictReader(f))
    assert {(h["algorithm"], h["seed"]) for h in hist} == {(a, str(s)) for a in ("aga", "ga", "de") for s in (0, 1)}
    import hashlib
    assert r["rig_file"]["sha256"] == hashlib.sha256((tmp_path / "c" / "rig.toml").read_bytes()).hexdigest()
    run = json.loads((tmp_path / "c" / "run.json").read_text())
    assert {"scipy", "cma", "numpy"} <= set(run["versions"]) and "source_commit" in run


@pytest.mark.unit
@pytest.mark.parametrize("argv, reason", [
    (["tune", "--algorithm", "pso"], "--algorithm"),
    (["tune", "--population", "3"], "--population: must be in [4, 100000]"),
    (["tune", "--population", "x"], "--population: expected an integer"),
    (["tune", "--range", "kp=500:50"], "LOW must be below HIGH"),
    (["tune", "--range", "kq=1:2"], "GENE"),
    (["tune", "--range", "kp=1:2", "--range", "kp=3:4"], "given twice"),
    (["tune", "--loads", "0,abc"], "--loads"),
    (["tune", "--loads", "0,2000"], "--loads"),
    (["tune", "--loads", "0,10", "--load-kg", "5"], "not both"),
    (["tune", "--combine", "median"], "--combine"),
    (["tune", "--travel-m", "0.2,0.1"], "--travel-m"),
    (["tune", "--travel-m", "0.01,0.2"], "contain the start"),
    (["tune", "--following-error-m", "0.05"], "exceed the step amplitude"),
    (["tune", "--workers", "0"], "--workers"),
    (["tune", "--population", "10", "--max-evaluations", "5"], "max_evaluations"),
    (["tune", "--amplitude", "0"], "--amplitude"),
    (["tune", "--link", "can", "--workers", "2"], "--link can: one drive per CAN interface"),
    (["tune", "--link", "can", "--loads", "0,10"], "use --workers 1 and a single load"),
    (["compare", "--link", "can", "--workers", "2"], "--link lcm for parallel or robust tuning"),
    (["compare", "--algorithms", "aga,pso"], "unknown pso"),
    (["compare", "--runs", "0"], "--runs"),
])
def test_bad_options_exit_2(argv: list[str], reason: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*argv, "--out", os.devnull + "-unused"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("feedrig: ") and reason in err, err


@pytest.mark.unit
def test_bad_options_json_reason(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["tune", "--algorithm", "pso", "--json"]) == 2
    cap = capsys.readouterr()
    assert json.loads(cap.out)["exit_status"] == 2 and "--algorithm" in cap.err


@pytest.mark.rig
@pytest.mark.slow
def test_progress_bar_on_a_terminal_only(tmp_path: Path) -> None:
    import pty
    import threading

    import fcntl
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 120, 0, 0))  # a 120-column terminal
    chunks: list[bytes] = []

    def reader() -> None:
        while True:
            try:
                b = os.read(master, 65536)
            except OSError:
                return
            if not b:
                return
            chunks.append(b)

    th = threading.Thread(target=reader, daemon=True)
    th.start()
    try:
        p = subprocess.run([sys.executable, "-m", "feedrig", "tune", "--population", "6", "--generations", "2",
                            "--workers", "1", "--out", str(tmp_path / "t")],
                           stdout=subprocess.PIPE, stderr=slave, timeout=300)
    finally:
        os.close(slave)
        th.join(timeout=10)
        os.close(master)
    err = b"".join(chunks).decode(errors="replace")
    assert p.returncode == 0
    assert "tune aga" in err and "gen/s" in err  # the bar (its updates are throttled to 10 per second)
    assert b"run folder" in p.stdout
