"""One drive per bus address: a command that would start its own firmware/plant pair on an LCM
prefix or a CAN interface where `feedrig rig up` has a pair up is refused up front (exit 2) with
the ways out (--attach, `feedrig rig down`), before any process starts. The pair is a state file
whose supervisor is alive (this test process stands in for the supervisor), so the check runs
without multicast or CAN; test_rig_cmd.py and test_rig_cmd_can.py (in the VM) do it with real
pairs."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from feedrig.cli import main
from feedrig.links import procs

pytestmark = pytest.mark.unit


@pytest.fixture()
def run_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("FEEDRIG_RUN_DIR", str(tmp_path))
    import feedrig.rig
    import feedrig.rigset

    def refuse(*a: object, **k: object) -> None:
        raise AssertionError("a pair was started on an address in use")

    monkeypatch.setattr(feedrig.rig, "open_rig", refuse)
    monkeypatch.setattr(feedrig.rigset, "open_rig", refuse)  # the tuner's rigs
    return tmp_path


def _pair_up(link: str, key: str, pid: int) -> Path:
    path = procs.state_path(key, link)
    st = {"state": "running", "link": link, "supervisor": {"pid": pid}, "rig": "paper-rigid", "processes": []}
    st.update({"can_if": key, "node_id": 1, "plant_node": 2} if link == "can" else {"prefix": key})
    path.write_text(json.dumps(st))
    return path


@pytest.mark.parametrize(("argv", "needle"), [
    (["step", "--link", "lcm", "--prefix", "P1_", "--gains", "non_optimized"], "already up on prefix P1_"),
    (["sine", "--link", "lcm", "--prefix", "P1_", "--gains", "non_optimized"], "already up on prefix P1_"),
    (["step", "--link", "can", "--gains", "non_optimized"], "already up on vcan0 (drive node 1)"),
    (["step", "--link", "can", "--can-if", "vcan0", "--gains", "non_optimized"], "already up on vcan0"),
    (["tune", "--link", "can", "--workers", "1"], "already up on vcan0"),
    (["compare", "--link", "can", "--workers", "1"], "already up on vcan0"),
    (["reproduce", "--link", "can", "--quick"], "already up on vcan0"),
    (["demo", "--link", "can", "--no-tune"], "already up on vcan0"),
])
def test_a_second_pair_on_an_address_in_use_is_refused(argv: list[str], needle: str, run_dir: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    _pair_up("lcm", "P1_", os.getpid())
    _pair_up("can", "vcan0", os.getpid())
    rc = main(argv)
    out, err = capsys.readouterr()
    assert rc == 2, err
    (line,) = err.strip().splitlines()
    link = argv[argv.index("--link") + 1]
    assert needle in line and "--attach" in line
    assert f"feedrig rig down --link {link}" in line


def test_a_free_address_or_a_dead_pair_does_not_block(run_dir: Path) -> None:
    _pair_up("lcm", "P1_", os.getpid())
    assert procs.bus_conflict("lcm", "P2_") is None  # another prefix
    assert procs.bus_conflict("can", "vcan1") is None
    dead = os.fork()
    if dead == 0:
        os._exit(0)
    os.waitpid(dead, 0)
    _pair_up("can", "vcan0", dead)  # its supervisor is gone: a stale state file
    assert procs.bus_conflict("can", "vcan0") is None
    msg = procs.bus_conflict("lcm", "P1_", starting="`feedrig rig up`")
    assert msg is not None and "`feedrig rig up` would start a second drive" in msg


def test_attach_is_the_way_out(run_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--attach to the pair on the address is not refused by the check (it uses that drive)."""
    import feedrig.cli

    _pair_up("lcm", "P1_", os.getpid())
    seen = {}

    def fake_rig(args: object) -> None:
        seen["attached"] = getattr(args, "attached", None)
        raise feedrig.cli.RunFailed("stop here")

    import feedrig.commands.step as step

    orig = step.rig_from_args
    step.rig_from_args = fake_rig  # type: ignore[assignment]
    try:
        rc = main(["step", "--link", "lcm", "--attach", "--prefix", "P1_", "--gains", "non_optimized"])
    finally:
        step.rig_from_args = orig  # type: ignore[assignment]
    capsys.readouterr()
    assert rc == 1 and seen["attached"]["prefix"] == "P1_"
