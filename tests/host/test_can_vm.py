"""Runs the CAN-marked tests (test_links 'can', test_can, test_rig_cmd_can, test_drive_storage, test_realtime_can, test_cia402_can) over a real SocketCAN
bus: natively when this machine has vcan0 up (they then run in this session
already, so this test is skipped), otherwise inside the qemu VM of
scripts/can-vm.sh (vcan0 with the CAN FD MTU; the classic-mode tests set vcan1 to
MTU 16, a classic-only bus, and back), asserting they passed. Inside
the VM (FEEDRIG_CAN_VM_GUEST) it is skipped, so it never recurses."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys

import pytest

from feedrig.links.can_link import can_available

VM_TIMEOUT_S = 1500


@pytest.mark.slow
def test_can_suite_in_vm(repo_root) -> None:  # type: ignore[no-untyped-def]
    if os.environ.get("FEEDRIG_CAN_VM_GUEST"):
        pytest.skip("inside the CAN VM already")
    if can_available("vcan0"):
        pytest.skip("vcan0 is up here: the can-marked tests run natively in this session")
    script = repo_root / "scripts" / "can-vm.sh"
    if not script.is_file():
        pytest.skip("scripts/can-vm.sh not present")
    # one VM boot, two pytest processes (the CiA 402 master tests in a process of their own), and the guest's temporary files on its tmpfs (TMPDIR=/dev/shm): on the
    # 9p share of the host's /tmp pytest's capture file went missing in the CiA 402 test (ftruncate:
    # ENOENT); with TMPDIR on the tmpfs that file passes
    py = shlex.quote(sys.executable)
    groups = [["tests/host/test_links.py", "tests/host/test_can.py", "tests/host/test_rig_cmd_can.py",
               "tests/host/test_drive_storage.py", "tests/host/test_realtime_can.py"],
              ["tests/host/test_cia402_can.py"]]
    runs = "; ".join(f"{py} -m pytest -q -m can -p no:cacheprovider {' '.join(g)} || st=1" for g in groups)
    cmd = [str(script), "--timeout", str(VM_TIMEOUT_S - 60), "--env", "TMPDIR=/dev/shm", "--", "/bin/sh", "-c", f"st=0; {runs}; exit $st"]
    p = subprocess.run(cmd, cwd=repo_root, capture_output=True, text=True, timeout=VM_TIMEOUT_S)
    out = p.stdout + p.stderr
    tail = "\n".join(out.splitlines()[-60:])
    assert p.returncode == 0, f"the CAN tests in the VM failed (status {p.returncode}):\n{tail}"
    summaries = re.findall(r"^.*\d+ passed.*$", out, re.M)
    assert len(summaries) == len(groups), f"not every group of CAN tests ran in the VM:\n{tail}"
    assert sum(int(re.search(r"(\d+) passed", x).group(1)) for x in summaries) >= 20, tail  # type: ignore[union-attr]
    assert not any(" failed" in x or " error" in x for x in summaries), tail
