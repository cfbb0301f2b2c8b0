"""feedrig rig up|down|status --link lcm: a supervised pair, inspected, attached
to, a crashed process reported with its exit status, stopped without zombies."""

from __future__ import annotations

import json
import os
import secrets
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from feedrig.links.procs import pid_alive
from feedrig.optim.space import PAPER_TABLE3
from feedrig.rig import StepTest, open_rig

from lcm_env import require_multicast

pytestmark = pytest.mark.lcm

GAINS = PAPER_TABLE3["aga_rigid_flexible"]


def feedrig_cli(env: dict[str, str], *argv: str) -> tuple[int, Any, str]:
    r = subprocess.run([sys.executable, "-m", "feedrig", *argv], capture_output=True, text=True, env=env,
                       timeout=60)
    try:
        out = json.loads(r.stdout) if "--json" in argv else r.stdout
    except ValueError:
        out = r.stdout
    return r.returncode, out, r.stderr


def test_rig_up_status_attach_crash_down(tmp_path: Path) -> None:
    require_multicast()
    env = {**os.environ, "FEEDRIG_RUN_DIR": str(tmp_path)}
    prefix = f"T{secrets.token_hex(3)}_"
    common = ["--link", "lcm", "--prefix", prefix]
    try:
        rc, up, err = feedrig_cli(env, "rig", "up", "--rig", "paper-rigid", *common, "--json")
        assert rc == 0, err
        assert up["prefix"] == prefix and up["rig"] == "paper-rigid"
        state_file = Path(up["state_file"])
        assert state_file.parent == tmp_path and state_file.is_file()
        state = json.loads(state_file.read_text())
        assert state["state"] == "running" and state["url"] == up["url"] and state["prefix"] == prefix
        pids = up["processes"]
        assert set(pids) == {"feedrig-fw", "feedrig-plant"} and all(pid_alive(p) for p in pids.values())

        rc, st, err = feedrig_cli(env, "rig", "status", *common, "--json")
        assert rc == 0, err
        (r,) = st["rigs"]
        assert r["drive"]["state_name"] == "disabled" and r["plant"]["running"] is False

        # a second `up` on the same prefix is refused (exit 2)
        rc, _, err = feedrig_cli(env, "rig", "up", "--rig", "paper-rigid", *common)
        assert rc == 2 and "already up" in err
        assert "--attach" in err and f"feedrig rig down --link lcm --prefix {prefix}" in err
        # one drive per bus address: a one-shot command that would start a pair of its own on
        # that prefix is refused up front (exit 2), with the same ways out
        rc, _, err = feedrig_cli(env, "step", *common, "--rig", "paper-rigid", "--gains", "non_optimized")
        assert rc == 2 and f"already up on prefix {prefix}" in err and "--attach" in err, err
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1

        # attach and run: the same trace as the linked rig
        test = StepTest(amplitude_m=0.1, duration_s=0.02)
        with open_rig("paper-rigid", link="lcm", attach=True, prefix=prefix) as rig:
            rig.set_gains(GAINS)
            got = rig.run(test)
        with open_rig("paper-rigid", link="linked") as rig:
            rig.set_gains(GAINS)
            assert got.equal(rig.run(test))

        # the plant crashes: status reports it with its exit status, the firmware still answers
        os.kill(pids["feedrig-plant"], signal.SIGKILL)
        deadline = time.monotonic() + 5
        while json.loads(state_file.read_text())["state"] != "degraded" and time.monotonic() < deadline:
            time.sleep(0.05)
        rc, st, err = feedrig_cli(env, "rig", "status", *common, "--json")
        assert rc == 1
        assert "feedrig-plant (pid %d) killed by signal 9 (SIGKILL)" % pids["feedrig-plant"] in st["error"]
        (r,) = st["rigs"]
        assert {p["name"]: p["status"] for p in r["processes"]}["feedrig-plant"] == "killed by signal 9 (SIGKILL)"
        assert r["drive"]["state_name"] == "disabled"  # the survivor answers
        rc, text, err = feedrig_cli(env, "rig", "status", *common)
        assert rc == 1 and "killed by signal 9 (SIGKILL)" in text
    finally:
        rc, down, err = feedrig_cli(env, "rig", "down", *common, "--json")
    assert rc == 0, err
    (d,) = down["rigs"]
    assert d["processes"]["feedrig-fw"].startswith("stopped: ")
    assert d["processes"]["feedrig-plant"] == "killed by signal 9 (SIGKILL)"
    time.sleep(0.2)
    for pid in [*pids.values(), state["supervisor"]["pid"]]:
        assert not pid_alive(pid)  # gone, and not a zombie either
    assert not state_file.exists()
    # nothing up is a state, not a failure: exit 0 as `rig down` (README "Exit status")
    rc, text, err = feedrig_cli(env, "rig", "status", *common)
    assert rc == 0 and "no rig is up" in text, err


def test_rig_needs_lcm_link(tmp_path: Path) -> None:
    env = {**os.environ, "FEEDRIG_RUN_DIR": str(tmp_path)}
    rc, _, err = feedrig_cli(env, "rig", "up")
    assert rc == 2 and "no --link given" in err and "--link linked" not in err, err
    rc, _, err = feedrig_cli(env, "rig", "up", "--link", "linked")
    assert rc == 2 and "got --link linked" in err, err
    rc, _, err = feedrig_cli(env, "rig", "down", "--link", "lcm")
    assert rc == 0
