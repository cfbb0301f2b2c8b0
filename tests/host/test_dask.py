"""Evaluations on a Dask cluster (feedrig.distributed, ``--dask ADDRESS``) give the local run's
result bit for bit for the same seed: with a ``LocalCluster`` (two worker processes), and with
``dask scheduler`` plus two ``dask worker`` processes on localhost started here, through the CLI."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("distributed")

from feedrig.cli import main  # noqa: E402
from feedrig.tuning import RigEvaluator, tune  # noqa: E402

pytestmark = pytest.mark.dask


def _run(ev: RigEvaluator, seed: int = 3) -> Any:
    return tune(ev, "aga", seed=seed, population=10, generations=3)


def _same(a: Any, b: Any) -> None:
    assert [(r.gains, r.reason, r.generation) for r in a.records] == [(r.gains, r.reason, r.generation) for r in b.records]
    for x, y in zip(a.records, b.records):
        assert json.dumps(x.metrics, sort_keys=True) == json.dumps(y.metrics, sort_keys=True)
        assert x.fitness == y.fitness
    assert a.history == b.history and a.best_gains == b.best_gains


def test_local_cluster_equals_local_run() -> None:
    from distributed import Client, LocalCluster

    with RigEvaluator("paper-flexible", workers=1) as ev:
        ref = _run(ev)
        ref_runs = ev.rig_runs
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
            Client(cl) as client:
        with RigEvaluator("paper-flexible", workers=1, dask=client, loads=None) as ev:
            got = _run(ev)
            assert ev.rig_runs == ref_runs
            assert ev._dask is not None and ev._dask.chunks > 0
            # both workers scored some of it
            seen = client.run(lambda dask_worker: bool(getattr(dask_worker, "_feedrig_rigsets", None)))
        assert sum(seen.values()) == 2, seen
    _same(ref, got)


def test_compare_on_a_local_cluster_equals_local(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from distributed import LocalCluster

    base = ["compare", "--rig", "paper-rigid", "--population", "4", "--generations", "1", "--runs", "2",
            "--algorithms", "aga,de", "--json", "--no-plots", "--no-progress"]
    assert main([*base, "--out", str(tmp_path / "local")]) == 0
    local = json.loads(capsys.readouterr().out)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        assert main([*base, "--out", str(tmp_path / "dask"), "--dask", cl.scheduler_address]) == 0
    remote = json.loads(capsys.readouterr().out)
    for k in ("stats", "best_fitness", "evaluations", "rig_runs", "seeds"):
        assert local[k] == remote[k], k
    assert "compare.png" not in remote["files"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_dask_scheduler_and_two_workers_through_the_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    dask_bin = Path(sys.executable).with_name("dask")
    if not dask_bin.exists() and shutil.which("dask") is None:
        pytest.fail("the dask command (dask.distributed) is not installed")
    exe = str(dask_bin) if dask_bin.exists() else "dask"
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    procs = [subprocess.Popen([exe, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--dashboard-address", ":0", "--no-show"], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen([exe, "worker", addr, "--nworkers", "1", "--nthreads", "1",
                                           "--no-dashboard"], env=env, stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(addr, timeout="60s") as c:
            c.wait_for_workers(2, timeout=120)
        base = ["tune", "--rig", "paper-rigid", "--population", "8", "--generations", "2", "--seed", "5",
                "--json", "--no-plots", "--no-progress"]
        assert main([*base, "--out", str(tmp_path / "local")]) == 0
        local = json.loads(capsys.readouterr().out)
        assert main([*base, "--out", str(tmp_path / "dask"), "--dask", addr]) == 0
        remote = json.loads(capsys.readouterr().out)
        for k in ("best_gains", "best_fitness", "evaluations", "rig_runs", "history", "infeasible", "before", "after"):
            assert local[k] == remote[k], k
        hist = [(tmp_path / d / "history.csv").read_text() for d in ("local", "dask")]
        assert hist[0] == hist[1]
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_unreachable_scheduler_is_bad_input(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    t0 = time.monotonic()
    rc = main(["tune", "--population", "4", "--generations", "1", "--out", str(tmp_path / "x"),
               "--dask", f"tcp://127.0.0.1:{_free_port()}"])
    err = capsys.readouterr().err
    assert rc == 2 and "--dask" in err and len(err.strip().splitlines()) == 1, err
    assert time.monotonic() - t0 < 60
    rc = main(["reproduce", "--quick", "--out", str(tmp_path / "r"), "--dask", str(tmp_path / "no-such-scheduler.json")])
    err = capsys.readouterr().err
    assert rc == 2 and "--dask" in err and "scheduler file" in err, err
    assert not (tmp_path / "r").exists()


def test_reproduce_optimiser_study_on_a_local_cluster_equals_local() -> None:
    """Study 4's runs as Dask tasks (one per algorithm and seed) give the local study's runs and
    statistics; both workers ran some."""
    from dataclasses import replace

    from distributed import Client, LocalCluster

    from feedrig.reproduce import QUICK, ReproduceConfig
    from feedrig.reproduce.studies import study_optimisers

    cfg = replace(ReproduceConfig(**QUICK), rig="paper-rigid", algorithms=("aga", "de"), seeds=3)

    def strip(res: dict[str, Any]) -> dict[str, Any]:
        runs = [{k: v for k, v in r.items() if k != "wall_s"} for r in res["runs"]]
        return {"runs": runs, "stats": res["stats"], "rank_tests": res["rank_tests"],
                "table3": res["table3_fitness"], "reach": res["reach_fitness"]}

    local = strip(study_optimisers(cfg))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
            Client(cl) as client:
        remote_res = study_optimisers(replace(cfg, dask=client))
        from feedrig.reproduce import studies

        seen = client.run(lambda: bool(studies._DASK_EVALS))
    assert json.dumps(strip(remote_res), sort_keys=True) == json.dumps(local, sort_keys=True)
    assert remote_res["evaluator"]["dask"] == "a distributed.Client"
    assert sum(seen.values()) == 2, seen
