"""feedrig rig up|down|status --link can: a supervised CANopen pair on vcan0
(marked can: inside scripts/can-vm.sh, see test_can_vm.py), inspected (NMT and
CiA 402 state), attached to, stopped without leftover processes; and on a machine
without the interface, a clear refusal."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from feedrig.links.can_link import can_available
from feedrig.links.procs import pid_alive
from feedrig.optim.space import PAPER_TABLE3
from feedrig.rig import StepTest, open_rig

from can_env import require_vcan

GAINS = PAPER_TABLE3["aga_rigid_flexible"]


def feedrig_cli(env: dict[str, str], *argv: str) -> tuple[int, Any, str]:
    r = subprocess.run([sys.executable, "-m", "feedrig", *argv], capture_output=True, text=True, env=env,
                       timeout=90)
    try:
        out = json.loads(r.stdout) if "--json" in argv else r.stdout
    except ValueError:
        out = r.stdout
    return r.returncode, out, r.stderr


def test_rig_up_can_without_the_interface(tmp_path: Path) -> None:
    env = {**os.environ, "FEEDRIG_RUN_DIR": str(tmp_path)}
    rc, _, err = feedrig_cli(env, "rig", "up", "--link", "can", "--can-if", "nocan7", "--rig", "paper-rigid")
    assert rc in (1, 2), err
    assert "can: no interface nocan7 (" in err and "scripts/can-vm.sh" in err and "docs/can-vm.md" in err
    assert not list(tmp_path.glob("can-rig-*"))  # nothing started, no state
    if not Path("/sys/class/net/vcan0").exists():  # the default interface, on a kernel like this one
        rc, out, err = feedrig_cli(env, "rig", "up", "--link", "can", "--json")
        assert rc in (1, 2)
        assert out["error"].startswith("can: no interface vcan0 (")
        import socket

        try:
            socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
        except (OSError, AttributeError):
            assert out["error"] == ("can: no interface vcan0 (this kernel has no CAN: run it inside "
                                    "scripts/can-vm.sh, docs/can-vm.md)")
    # LCM options are refused with --link can (exit 2)
    rc, _, err = feedrig_cli(env, "rig", "up", "--link", "can", "--prefix", "X_")
    assert rc == 2 and "--prefix is an LCM option" in err
    rc, _, err = feedrig_cli(env, "rig", "up", "--link", "lcm", "--can-mode", "classic")
    assert rc == 2 and "--can-mode is a CAN option" in err
    rc, _, err = feedrig_cli(env, "rig", "up", "--link", "can", "--can-mode", "half")
    assert rc == 2 and "--can-mode" in err


@pytest.mark.can
def test_rig_up_status_attach_down_can(tmp_path: Path) -> None:
    require_vcan()
    env = {**os.environ, "FEEDRIG_RUN_DIR": str(tmp_path)}
    common = ["--link", "can", "--can-if", "vcan0"]
    pids: dict[str, int] = {}
    try:
        rc, up, err = feedrig_cli(env, "rig", "up", "--rig", "paper-rigid", *common, "--json")
        assert rc == 0, err
        assert up["can_if"] == "vcan0" and up["rig"] == "paper-rigid" and up["nmt"] == "OPERATIONAL"
        state_file = Path(up["state_file"])
        assert state_file.parent == tmp_path and state_file.name == "can-rig-vcan0.json"
        state = json.loads(state_file.read_text())
        assert state["state"] == "running" and state["link"] == "can" and state["can_if"] == "vcan0"
        pids = up["processes"]
        assert set(pids) == {"feedrig-fw", "feedrig-plant"} and all(pid_alive(p) for p in pids.values())
        for p in state["processes"]:  # the unified programs, as CAN nodes
            assert p["argv"][1:3] == ["--link", "can"] and Path(p["argv"][0]).name == p["name"]

        rc, st, err = feedrig_cli(env, "rig", "status", *common, "--json")
        assert rc == 0, err
        (r,) = st["rigs"]
        assert [p["status"] for p in r["processes"]] == ["running", "running"]
        assert {p["name"] for p in r["processes"]} == {"feedrig-fw", "feedrig-plant"}
        assert r["drive"]["nmt"] == "OPERATIONAL" and r["drive"]["state"] == "disabled"
        assert r["drive"]["cia402"] in ("SWITCH ON DISABLED", "READY TO SWITCH ON")
        assert r["plant"]["running"] == 0
        rc, text, err = feedrig_cli(env, "rig", "status", *common)
        assert rc == 0 and "NMT OPERATIONAL, CiA 402" in text and "feedrig-plant" in text

        rc, _, err = feedrig_cli(env, "rig", "up", "--rig", "paper-rigid", *common)
        assert rc == 2 and "already up on vcan0" in err
        assert "--attach" in err and "feedrig rig down --link can --can-if vcan0" in err
        # one drive per bus address: a one-shot command that would start its own pair on vcan0
        # (a second drive node 1) is refused up front, before any process starts
        rc, _, err = feedrig_cli(env, "step", "--link", "can", "--rig", "paper-rigid", "--gains", "non_optimized")
        assert rc == 2 and "already up on vcan0" in err and "--attach" in err, err
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1

        test = StepTest(amplitude_m=0.1, duration_s=0.02)
        with open_rig("paper-rigid", link="can", attach=True, can_if="vcan0") as rig:
            rig.set_gains(GAINS)
            got = rig.run(test)
        with open_rig("paper-rigid", link="linked") as rig:
            rig.set_gains(GAINS)
            assert got.equal(rig.run(test))
    finally:
        rc, down, err = feedrig_cli(env, "rig", "down", *common, "--json")
    assert rc == 0, err
    (d,) = down["rigs"]
    assert d["can_if"] == "vcan0" and d["state"] == "stopped"
    deadline = time.monotonic() + 5
    while any(pid_alive(p) for p in pids.values()) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert pids and not any(pid_alive(p) for p in pids.values())
    sup = state["supervisor"]["pid"]
    assert not pid_alive(sup)
    assert not (tmp_path / "can-rig-vcan0.json").exists()
    rc, text, _ = feedrig_cli(env, "rig", "status", *common)
    assert rc == 0 and "no rig is up" in text  # nothing up: exit 0, as `rig down`
    assert can_available("vcan0")


@pytest.mark.can
def test_rig_up_classic_can(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """rig up --can-mode classic on a classic-only interface (vcan1, MTU 16): the pair runs with
    --can-mode classic, status reads the plant's SIM_STATUS from its segments, an attached rig
    (the mode taken from the state file) gives the linked rig's trace bit for bit."""
    from can_env import classic_interface

    monkeypatch.setenv("FEEDRIG_RUN_DIR", str(tmp_path))  # the attached CanLink reads the state file there
    with classic_interface() as ifname:
        env = {**os.environ, "FEEDRIG_RUN_DIR": str(tmp_path)}
        common = ["--link", "can", "--can-if", ifname]
        pids: dict[str, int] = {}
        try:
            rc, up, err = feedrig_cli(env, "rig", "up", "--rig", "paper-rigid", *common, "--can-mode", "classic",
                                      "--json")
            assert rc == 0, err
            assert up["can_mode"] == "classic" and up["nmt"] == "OPERATIONAL"
            pids = up["processes"]
            state = json.loads(Path(up["state_file"]).read_text())
            assert state["can_mode"] == "classic"
            assert all(p["argv"][-2:] == ["--can-mode", "classic"] for p in state["processes"])
            rc, st, err = feedrig_cli(env, "rig", "status", *common, "--json")
            assert rc == 0, err
            (r,) = st["rigs"]
            assert r["can_mode"] == "classic" and r["plant"]["running"] == 0 and r["plant"]["frames_malformed"] == 0
            test = StepTest(amplitude_m=0.1, duration_s=0.02)
            with open_rig("paper-rigid", link="can", attach=True, can_if=ifname) as rig:
                assert rig.link.can_mode == "classic"  # type: ignore[attr-defined]
                rig.set_gains(GAINS)
                got = rig.run(test)
            with open_rig("paper-rigid", link="linked") as rig:
                rig.set_gains(GAINS)
                assert got.equal(rig.run(test))
        finally:
            rc, down, err = feedrig_cli(env, "rig", "down", *common, "--json")
        assert rc == 0, err
        deadline = time.monotonic() + 5
        while any(pid_alive(p) for p in pids.values()) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert pids and not any(pid_alive(p) for p in pids.values())
