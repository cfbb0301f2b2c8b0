"""The drive keeps its parameters as a real one does: it starts from its parameter
file, takes gains over its link, stores them on request, and a restarted drive
runs with what it stored; restoring the defaults gives the firmware defaults at
the next start. Over LCM (STORE_PARAMS / RESTORE_DEFAULTS) and over CAN (CiA 301
0x1010 "save" / 0x1011 "load", and NMT reset node), the CAN part in the VM suite."""

from __future__ import annotations

import signal
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import pytest

from feedrig import _native
from feedrig.links import procs
from feedrig.optim.space import PAPER_TABLE3
from feedrig.rig import DriveError, Rig, StepTest, open_rig

from can_env import require_vcan
from lcm_env import require_multicast

LINKS = [pytest.param("lcm", marks=pytest.mark.lcm), pytest.param("can", marks=pytest.mark.can)]
TUNED = PAPER_TABLE3["aga_rigid_flexible"]
DEFAULTS = {d["name"]: d["default"] for d in _native.param_table()}


def _open(link: str, params: Path) -> Rig:
    kw: dict[str, Any] = {"drive_params": params}
    if link == "lcm":
        require_multicast()
    else:
        require_vcan()
        kw["fw_tick_timeout_ms"] = 2000.0  # a loaded emulated VM (as test_links.py)
    return open_rig("paper-rigid", link=link, seed=3, **kw)


def _restart_drive(rig: Rig, argv: list[str] | None = None) -> None:
    """Kill the drive process (SIGKILL: nothing is saved on the way out) and start it again."""
    lk: Any = rig.link
    pair = lk.pair
    since = lk.boot_count if rig.link.name == "can" else 0
    old = pair.children["feedrig-fw"]
    old.proc.send_signal(signal.SIGKILL)
    old.proc.wait(10)
    old.log.close()
    argv = argv or old.argv
    log = tempfile.TemporaryFile()
    proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=log, stderr=log, close_fds=True)
    pair.children["feedrig-fw"] = procs.Child("feedrig-fw", argv, proc, log, None)
    if rig.link.name == "can":
        lk.await_boot(since, 20.0, "the drive's restart")
    else:
        deadline = time.monotonic() + 20
        while True:
            try:
                lk.status()
                return
            except Exception:
                pair.check("restarting the drive")
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)


@pytest.mark.parametrize("link", LINKS)
def test_stored_gains_survive_a_drive_restart_and_defaults_restore(link: str, tmp_path: Path) -> None:
    params = tmp_path / "drive.params"
    test = StepTest(amplitude_m=0.1, duration_s=0.02)
    with open_rig("paper-rigid", link="linked", seed=3) as ref:
        ref.set_gains(TUNED)
        want = ref.run(test)
        rig_params = ref.params()  # the rig's [drive] section over the defaults, the tuned gains
    with _open(link, params) as rig:
        # it started from the file derived from the rig: the rig's [drive] values
        derived = _native.read_drive_params(str(params))
        assert rig.params() == derived
        assert derived["kp"] != TUNED.kp
        rig.set_gains(TUNED)
        rig.store_params()
        stored = _native.read_drive_params(str(params))
        assert stored == rig_params  # the set the drive runs with, bit for bit
        assert not list(tmp_path.glob("*.tmp.*"))

        _restart_drive(rig)
        assert rig.params() == rig_params  # the tuned gains are back
        assert rig.run(test).equal(want)   # and run as before, bit for bit

        rig.restore_defaults()
        assert rig.params() == rig_params  # the running set stays until the next start
        on_file = _native.read_drive_params(str(params))
        assert on_file == {**DEFAULTS, "tick_s": rig_params["tick_s"]}
        _restart_drive(rig)
        assert rig.params() == {**DEFAULTS, "tick_s": rig_params["tick_s"]}

        # a drive without storage refuses to store, naming why
        argv = [a for a in rig.link.pair.children["feedrig-fw"].argv]  # type: ignore[attr-defined]
        i = argv.index("--params")
        del argv[i:i + 2]
        _restart_drive(rig, argv)
        with pytest.raises(DriveError, match="no parameter storage" if link == "lcm" else "SDO abort 0x08000020"):
            rig.store_params()
        assert _native.read_drive_params(str(params)) == on_file  # untouched


@pytest.mark.can
def test_can_reset_node_boots_with_the_stored_set(tmp_path: Path) -> None:
    """CiA 301: "save" then NMT reset node runs the stored set; "load" then reset node the
    defaults; a wrong signature is refused (0x08000020) and stores nothing."""
    params = tmp_path / "drive.params"
    with _open("can", params) as rig:
        lk: Any = rig.link
        first = rig.params()
        assert lk._sdo_download_raw(0x1010, 1, b"evas", "store") == 0x08000020
        assert _native.read_drive_params(str(params)) == first
        rig.set_gains(TUNED)
        tuned = rig.params()
        rig.store_params()
        rig.set_params({"kp": 99.0})  # after the store: not stored
        lk.reset_node()
        assert rig.params() == tuned
        rig.restore_defaults()
        lk.reset_node()
        assert rig.params() == {**DEFAULTS, "tick_s": tuned["tick_s"]}


@pytest.mark.rig
def test_the_linked_rig_has_no_storage() -> None:
    with open_rig("paper-rigid", link="linked") as rig:
        with pytest.raises(DriveError, match="store_params: the linked rig's drive has no parameter storage"):
            rig.store_params()
