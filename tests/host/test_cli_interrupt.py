"""Interrupts lose nothing: SIGINT / SIGTERM during tune, compare and reproduce leave a
consistent run folder (run.json state "interrupted" with the signal and reason, every
evaluation or run so far, the best so far), the worker processes ended, exit status 130 / 143,
and with --json one JSON object on stdout; `feedrig tune --resume DIR` ends with the result of
an uninterrupted run, bit for bit.

The signal is a real one, sent by the command to itself at a point that does not depend on
timing (FEEDRIG_SIGNAL_AFTER_EVALUATIONS=N[:SIGTERM], RigEvaluator._signal_hook); one test
sends it from outside, as a user would."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

pytestmark = pytest.mark.rig

TUNE = ["tune", "--rig", "paper-rigid", "--population", "6", "--generations", "5", "--seed", "3",
        "--duration", "0.03", "--no-progress"]


def _cli(argv: list[str], cwd: Path, env_extra: dict[str, str] | None = None,
         timeout: float = 300) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "FEEDRIG_RUN_DIR": str(cwd / "rundir"), **(env_extra or {})}
    return subprocess.run([sys.executable, "-m", "feedrig", *argv], capture_output=True, text=True, cwd=cwd,
                          env=env, timeout=timeout)


def _one_json(stdout: str) -> dict[str, Any]:
    lines = [ln for ln in stdout.splitlines() if ln.strip()]
    assert len(lines) == 1, stdout
    obj = json.loads(lines[0])
    assert isinstance(obj, dict)
    return obj


def _descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (from /proc)."""
    kids: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        kids.setdefault(ppid, []).append(int(d.name))
    out: set[int] = set()
    todo = [pid]
    while todo:
        for c in kids.get(todo.pop(), []):
            if c not in out:
                out.add(c)
                todo.append(c)
    return out


def _alive(pid: int) -> bool:
    try:
        st = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return st != "Z"


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """The tune run to its end, with no interrupt: its folder and JSON object."""
    base = tmp_path_factory.mktemp("whole")
    r = _cli([*TUNE, "--workers", "1", "--out", str(base / "full"), "--json"], base)
    assert r.returncode == 0, r.stderr
    whole = _one_json(r.stdout)
    assert whole["evaluations"] > 14
    return base / "full", whole


@pytest.mark.parametrize(("sig", "status", "workers"), [("SIGINT", 130, "1"), ("SIGTERM", 143, "2")])
def test_interrupted_tune_resumes_to_the_uninterrupted_result(tmp_path: Path, sig: str, status: int, workers: str,
                                                              uninterrupted: tuple[Path, dict[str, Any]],
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    from feedrig.cli import main

    full, whole = uninterrupted
    cut = tmp_path / "cut"

    # interrupted after the second generation's batch (6 + 6 gain sets and the baseline)
    r = _cli([*TUNE, "--workers", workers, "--out", str(cut), "--json"], tmp_path,
             {"FEEDRIG_SIGNAL_AFTER_EVALUATIONS": f"13:{sig}"})
    assert r.returncode == status, r.stderr
    assert "Traceback" not in r.stderr and f"interrupted by {sig}" in r.stderr
    obj = _one_json(r.stdout)
    assert obj["exit_status"] == status and obj["state"] == "interrupted"
    assert obj["interrupted"]["signal"] == sig and obj["run_dir"] == str(cut)
    run = json.loads((cut / "run.json").read_text())
    assert run["state"] == "interrupted" and run["interrupted"]["reason"] == f"interrupted by {sig}"
    logged = (cut / "evaluations.jsonl").read_text().splitlines()
    assert len(logged) == obj["evaluations"] == run["interrupted"]["evaluations"] >= 12
    assert len(logged) < whole["evaluations"]
    so_far = json.loads((cut / "best_so_far.json").read_text())
    assert so_far["fitness"] == max(json.loads(ln)["fitness"] for ln in logged if not json.loads(ln)["reason"])
    assert (cut / "history.csv").is_file() and (cut / "generations.csv").is_file()
    for name in ("best_gains.h", "best_gains.dcf", "best_gains.json"):  # no result yet: no gain files
        assert not (cut / name).exists()

    # a settings option with --resume is refused: they come from the folder
    capsys.readouterr()
    assert main(["tune", "--resume", str(cut), "--seed", "4"]) == 2
    err = capsys.readouterr().err
    assert "--resume" in err and "--seed" in err

    r = _cli(["tune", "--resume", str(cut), "--json", "--workers", "1"], tmp_path)
    assert r.returncode == 0, r.stderr
    resumed = _one_json(r.stdout)
    assert resumed["resumed"]["replayed_evaluations"] == len(logged)
    for k in ("best_gains", "best_fitness", "evaluations", "generations", "history", "stop_reason", "budget"):
        assert resumed[k] == whole[k], k
    for name in ("history.csv", "generations.csv", "best_gains.h", "best_gains.dcf"):
        assert (cut / name).read_bytes() == (full / name).read_bytes(), name
    hj_cut, hj_full = (json.loads((d / "history.json").read_text()) for d in (cut, full))
    assert hj_cut == hj_full
    assert len((cut / "evaluations.jsonl").read_text().splitlines()) == whole["evaluations"]
    assert json.loads((cut / "run.json").read_text())["state"] == "complete"
    # a finished tune is not resumed again
    assert main(["tune", "--resume", str(cut)]) == 2
    assert "nothing to resume" in capsys.readouterr().err


@pytest.mark.parametrize("link", ["linked", pytest.param("lcm", marks=pytest.mark.lcm)])
def test_sigint_from_outside_ends_the_workers_and_keeps_the_run(tmp_path: Path, link: str) -> None:
    """A user's Ctrl-C (SIGINT to the process) in the middle of a tune with two worker
    processes: exit 130, the folder consistent, no worker left -- over LCM, no firmware or
    plant process of the workers' or this process's pairs left either."""
    if link == "lcm":
        from lcm_env import require_multicast

        require_multicast()
    out = tmp_path / "run"
    env = {**os.environ, "FEEDRIG_RUN_DIR": str(tmp_path / "rundir")}
    p = subprocess.Popen([sys.executable, "-m", "feedrig", "tune", "--rig", "paper-rigid", "--population", "20",
                          "--generations", "400", "--duration", "0.05", "--workers", "2", "--no-progress",
                          "--link", link, "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, cwd=tmp_path, env=env)
    try:
        log = out / "evaluations.jsonl"
        deadline = time.monotonic() + 120
        while (time.monotonic() < deadline and p.poll() is None
               and (not log.exists() or len(log.read_text().splitlines()) < 40)):
            time.sleep(0.05)
        assert p.poll() is None, f"the tune ended before the signal (status {p.returncode}): {p.stderr.read()}"
        assert log.exists() and len(log.read_text().splitlines()) >= 40
        kids = _descendants(p.pid)
        # over LCM the worker and the pairs; the linked rig's batch path evaluates on threads of this
        # process (feedrig.batch): no process to end there, the rest holds the same
        assert len(kids) >= (3 if link == "lcm" else 0)
        p.send_signal(signal.SIGINT)
        stdout, stderr = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert "tune interrupted (interrupted by SIGINT)" in stdout and f"--resume {out}" in stdout
    deadline = time.monotonic() + 10  # the workers are ended before the exit; give the kernel a moment
    while [k for k in kids if _alive(k)] and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not [k for k in kids if _alive(k)]
    run = json.loads((out / "run.json").read_text())
    assert run["state"] == "interrupted" and run["interrupted"]["signal"] == "SIGINT"
    n = len((out / "evaluations.jsonl").read_text().splitlines())
    assert n >= 40 and json.loads((out / "result.json").read_text())["evaluations"] == n


def test_interrupted_compare_keeps_the_finished_runs(tmp_path: Path) -> None:
    out = tmp_path / "cmp"
    argv = ["compare", "--rig", "paper-rigid", "--population", "4", "--generations", "2", "--runs", "3",
            "--algorithms", "aga,ga", "--duration", "0.03", "--workers", "1", "--no-progress", "--out", str(out),
            "--json"]
    # 1 (the reach's Table 3 score) + 2 runs of at most 12: the third run is cut short
    r = _cli(argv, tmp_path, {"FEEDRIG_SIGNAL_AFTER_EVALUATIONS": "26:SIGTERM"})
    assert r.returncode == 143, r.stderr
    assert "Traceback" not in r.stderr
    obj = _one_json(r.stdout)
    assert obj["exit_status"] == 143 and obj["interrupted"]["signal"] == "SIGTERM"
    run = json.loads((out / "run.json").read_text())
    assert run["state"] == "interrupted" and run["interrupted"]["reason"] == "interrupted by SIGTERM"
    runs = json.loads((out / "compare_runs.json").read_text())
    finished = [x for x in runs if not x.get("interrupted")]
    assert len(finished) == run["interrupted"]["finished_runs"] >= 1
    assert len(finished) < 6 and runs[-1].get("interrupted") is True
    assert obj["best_so_far"]["best_fitness"] == max(x["best_fitness"] for x in runs)
    assert (out / "compare_runs.csv").read_text().count("\n") == len(runs) + 1


@pytest.mark.slow  # studies 1-3 run whole first (about 40 s here)
def test_interrupted_reproduce_keeps_the_finished_studies(tmp_path: Path) -> None:
    out = tmp_path / "rep"
    r = _cli(["reproduce", "--quick", "--no-progress", "--out", str(out), "--json"], tmp_path,
             {"FEEDRIG_SIGNAL_AFTER_EVALUATIONS": "30"})
    assert r.returncode == 130, r.stderr
    assert "Traceback" not in r.stderr
    obj = _one_json(r.stdout)
    assert obj["exit_status"] == 130 and obj["state"] == "interrupted"
    run = json.loads((out / "run.json").read_text())
    assert run["state"] == "interrupted" and run["interrupted"]["signal"] == "SIGINT"
    assert run["interrupted"]["studies_finished"] == ["step", "sine", "payload"]
    res = json.loads((out / "results.json").read_text())
    assert set(res["studies"]) == {"step", "sine", "payload"} and res["state"] == "interrupted"
    opt = json.loads((out / "optimiser_runs.json").read_text())
    assert len(opt) == run["interrupted"]["optimiser_runs_finished"]
    assert (out / "fig16_step.png").is_file()
    assert not (out / "report.md").exists()  # no report of a study that did not end


@pytest.mark.slow  # studies 1-3 run whole first
def test_ctrl_c_ends_the_reproduce_worker_pool(tmp_path: Path) -> None:
    """SIGINT from outside while study 4 runs on a pool of two worker processes: the pool is
    ended at once (not after its queued runs), exit 130, the finished runs kept."""
    out = tmp_path / "rep"
    env = {**os.environ, "FEEDRIG_RUN_DIR": str(tmp_path / "rundir")}
    p = subprocess.Popen([sys.executable, "-m", "feedrig", "reproduce", "--quick", "--seeds", "40", "--workers", "2",
                          "--no-progress", "--out", str(out), "--json"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, cwd=tmp_path, env=env)
    try:
        deadline = time.monotonic() + 240
        kids: set[int] = set()
        while time.monotonic() < deadline and p.poll() is None:
            kids = _descendants(p.pid)
            if len(kids) >= 2:  # the pool's workers are up: study 4 runs
                break
            time.sleep(0.1)
        assert p.poll() is None and len(kids) >= 2, "study 4 did not start"
        time.sleep(1.0)
        kids = _descendants(p.pid)
        p.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        stdout, stderr = p.communicate(timeout=60)
        took = time.monotonic() - t0
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, stderr
    assert took < 30  # not the 200 queued runs
    assert "Traceback" not in stderr
    obj = _one_json(stdout)
    assert obj["state"] == "interrupted" and obj["interrupted"]["studies_finished"] == ["step", "sine", "payload"]
    deadline = time.monotonic() + 10
    while [k for k in kids if _alive(k)] and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not [k for k in kids if _alive(k)]
    runs = json.loads((out / "optimiser_runs.json").read_text())
    assert len(runs) == obj["interrupted"]["optimiser_runs_finished"] < 200
