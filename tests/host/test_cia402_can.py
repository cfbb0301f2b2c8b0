"""The acceptance of CiA 402 (issue 19), over SocketCAN (inside the VM of scripts/can-vm.sh):
a CANopen master written for real drives, canopen's ``BaseNode402`` used the way its
documentation shows, drives the rehearsal drive unchanged.

NMT, ``setup_402_state_machine`` (the PDO configuration read by SDO), ``state = 'OPERATION
ENABLED'``, ``op_mode = 'PROFILED POSITION'`` and a set-point through the handshake (bit 4,
acknowledge bit 12, target reached bit 10), then ``'CYCLIC SYNCHRONOUS POSITION'`` with a target
from the master taken over at every SYNC; the simulated axis goes to the commanded positions in
user units (1 um) and the master reads them back from the position TPDO; quick stop, fault and
fault reset behave as the profile draws them; canopen logs no warning. A ``candump -L`` capture
of the CSP run decodes with the project's DBC (``cantools``). The simulator (its SYNC, one per
tick, and its ticks) is run by the rig's own CAN link beside the master.
"""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import time
from pathlib import Path
from typing import Iterator

import pytest

from feedrig import open_rig
from feedrig.links.can_link import DBC_PATH, EDS_PATH, CanLink
from feedrig.rig import Rig

from can_env import require_vcan


class _Warnings(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)


@pytest.fixture
def rig_and_master() -> Iterator[tuple[CanLink, object, _Warnings]]:
    require_vcan()
    import canopen

    r: Rig = open_rig("paper-rigid", link="can", seed=1, fw_tick_timeout_ms=2000, plant_tick_timeout_ms=3000)
    warn = _Warnings()
    log = logging.getLogger("canopen")
    log.addHandler(warn)
    net = canopen.Network()
    try:
        lk = r.link
        assert isinstance(lk, CanLink)
        lk.disable()
        lk.reset_plant(1)
        net.connect(interface="socketcan", channel=lk.can_if)
        node = canopen.BaseNode402(lk.node_id, str(EDS_PATH))
        net.add_node(node)
        node.sdo.RESPONSE_TIMEOUT = lk.timeout_s  # python under emulation answers slowly (as CanLink)
        # a master retries an SDO request it saw no answer to: one read of 0x2500 went unanswered
        # within the time-out in one of three VM runs at the merge of issues 19 and 22 (not understood
        # yet; see the issue notes); reads only here, so a repeated request is harmless
        node.sdo.MAX_RETRIES = 3
        yield lk, node, warn
    finally:
        log.removeHandler(warn)
        net.disconnect()
        r.close()


def _until(cond, timeout_s: float = 5.0) -> bool:  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.005)
    return bool(cond())


@pytest.mark.can
def test_base_node_402_drives_the_rehearsal_drive(rig_and_master, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    lk, node, warn = rig_and_master
    caught_up = _caught_up(node.network, lk.node_id)
    # --- as canopen's documentation shows: NMT, the PDO configuration, the state machine
    node.nmt.state = "PRE-OPERATIONAL"
    node.setup_402_state_machine()  # reads every PDO's configuration by SDO
    assert 0x6040 in node.rpdo_pointers and 0x6060 in node.rpdo_pointers
    assert 0x6041 in node.tpdo_values and 0x6061 in node.tpdo_values
    node.nmt.state = "OPERATIONAL"
    assert _until(lambda: node.state == "SWITCH ON DISABLED")
    node.state = "OPERATION ENABLED"
    assert node.state == "OPERATION ENABLED"
    lk.run_ticks(20)  # the power stage switches at the next tick

    # --- profile position: a set-point through the handshake
    node.op_mode = "PROFILED POSITION"
    assert node.op_mode == "PROFILED POSITION"
    node.sdo["Target position"].raw = 5000  # 5 mm in user units (1 um)
    node.controlword = 0x001F  # new set-point (bit 4)
    assert _until(lambda: node.statusword & 0x1000), f"no set-point acknowledge: 0x{node.statusword:04X}"
    node.controlword = 0x000F
    assert _until(lambda: not node.statusword & 0x1000)
    lk.run_ticks(5000)  # 0.25 s: 5 mm at 0.1 m/s, 1 m/s^2
    # the master's receive thread is behind by the run's synchronous TPDOs (two per SYNC): an SDO
    # request sent now has its answer queued behind them, which under emulation can take longer
    # than the SDO time-out to reach the client (the unanswered read of 0x2500 seen once)
    drained_s = caught_up()
    position = node.tpdo[3]["Position actual value"]
    assert _until(lambda: node.statusword & 0x0400), f"target not reached: 0x{node.statusword:04X}"
    assert abs(position.raw - 5000) <= 10, position.raw
    assert abs(node.sdo[0x2500][1].raw - 0.005) < 1e-5  # the SI value beside it, metres

    # --- cyclic synchronous position: a target from the master for every SYNC
    node.op_mode = "CYCLIC SYNCHRONOUS POSITION"
    assert node.op_mode == "CYCLIC SYNCHRONOUS POSITION"
    assert node.sdo[0x60C2][1].raw * 10.0 ** node.sdo[0x60C2][2].raw == pytest.approx(1.0 / 20000.0)
    target = node.rpdo[3]["Target position"]
    candump = None
    log_path = tmp_path / "csp.log"
    if os.environ.get("FEEDRIG_CAN_VM_GUEST"):  # the VM has can-utils (scripts/can-vm.sh): the capture must run
        assert shutil.which("candump"), "no candump in the CAN VM: scripts/can-vm.sh installs can-utils"
    if shutil.which("candump"):
        log_file = open(log_path, "w")  # noqa: SIM115
        candump = subprocess.Popen(["candump", "-L", f"{lk.can_if},401:7FF,381:7FF,281:7FF,301:7FF"],
                                   stdout=log_file, stderr=subprocess.DEVNULL)
        time.sleep(0.3)
    try:
        for k in range(1, 301):  # 5 mm -> 8 mm in 300 ticks (0.2 m/s), one target per SYNC
            target.raw = 5000 + 10 * k
            node.rpdo[3].transmit()
            lk.run_ticks(1)  # SYNC: the target is taken over, the tick runs with it
        assert _until(lambda: node.statusword & 0x1000)  # the drive follows the target
        lk.run_ticks(4000)
        assert _until(lambda: abs(position.raw - 8000) <= 5), position.raw
    finally:
        if candump is not None:
            time.sleep(0.3)
            candump.terminate()
            candump.wait(5)
            log_file.close()
    if candump is not None:  # the capture decodes with the project's DBC
        import cantools

        db = cantools.database.load_file(str(DBC_PATH))
        targets, positions = [], []
        with open(log_path) as f:
            for frame in cantools.logreader.Parser(f):
                if frame.frame_id == 0x401:
                    targets.append(db.decode_message(frame.frame_id, frame.data)["target_position"])
                elif frame.frame_id == 0x381:
                    positions.append(db.decode_message(frame.frame_id, frame.data)["position_actual"])
        assert targets[:3] == [5010, 5020, 5030] and targets[-1] == 8000, targets[:5]
        assert len(positions) >= 1000 and abs(positions[-1] - 8000) <= 5
        print(f"candump -L capture of the CSP run decoded with {DBC_PATH.name}: {len(targets)} TARGET_POSITION, "
              f"{len(positions)} position TPDOs, last {positions[-1]} user units")

    # --- quick stop: 11, then 12 once the quick stop ramp (option 2) has stopped the axis
    node.state = "QUICK STOP ACTIVE"
    assert node.state == "QUICK STOP ACTIVE"
    lk.run_ticks(50)
    assert _until(lambda: node.state == "SWITCH ON DISABLED")

    # --- a fault (a lost sensor PDO while enabled): 13, 14; fault reset: 15
    node.state = "OPERATION ENABLED"
    lk.run_ticks(10)
    lk.inject("drop_sensor", lk.plant_status()["tick"] + 5)
    lk.run_ticks(20)
    lk.inject("clear")
    assert _until(lambda: node.state == "FAULT"), f"0x{node.statusword:04X}"
    node.state = "SWITCH ON DISABLED"  # canopen's transition table: fault reset (0x80)
    assert node.state == "SWITCH ON DISABLED"
    node.state = "OPERATION ENABLED"
    assert node.state == "OPERATION ENABLED"
    node.state = "SWITCH ON DISABLED"

    print(f"the master caught up with the bus {drained_s:.2f} s after the 5000-tick profile move")
    assert not warn.records, [r.getMessage() for r in warn.records]


def _caught_up(net, node_id: int):  # type: ignore[no-untyped-def]
    """A wait until the master's receive thread has handled every frame the kernel queued for it
    before now: the drive's statusword TPDO (event timer 20 ms) comes with a kernel time stamp,
    and the socket's queue is FIFO, so one stamped later than now means the backlog is gone (a
    lockstep run of thousands of ticks leaves the master one synchronous TPDO per SYNC behind)."""
    last = [0.0]

    def seen(_can_id: int, _data: bytearray, timestamp: float) -> None:
        last[0] = max(last[0], timestamp)

    net.subscribe(0x280 + node_id, seen)

    def wait(timeout_s: float = 30.0) -> float:
        t0 = time.time()
        assert _until(lambda: last[0] > t0, timeout_s), "the master did not catch up with the bus"
        return time.time() - t0
    return wait


@pytest.mark.can
def test_base_node_402_cyclic_synchronous_velocity_and_torque(rig_and_master) -> None:  # type: ignore[no-untyped-def]
    """CSV (9) and CST (10) with canopen's BaseNode402: the master configures its PDOs in
    PRE-OPERATIONAL as CiA 301 says (RPDO4 synchronous with target velocity + target torque,
    TPDO4 statusword + velocity actual + torque actual), switches the modes by op_mode and sends a
    target before every SYNC; the axis runs at the commanded speed (read back through TPDO4),
    the torque actual follows the target torque; no canopen warning."""
    lk, node, warn = rig_and_master
    net = node.network
    caught_up = _caught_up(net, lk.node_id)
    node.nmt.state = "PRE-OPERATIONAL"
    node.tpdo.read()
    node.rpdo.read()
    rp, tp = node.rpdo[4], node.tpdo[4]
    rp.clear()
    rp.add_variable(0x60FF)  # target velocity, INTEGER32 user units/s
    rp.add_variable(0x6071)  # target torque, INTEGER16 per mille of the rated torque
    rp.trans_type = 1  # synchronous: taken over at the next SYNC
    rp.enabled = True
    rp.save()
    tp.clear()
    tp.add_variable(0x6041)
    tp.add_variable(0x606C)
    tp.add_variable(0x6077)  # torque actual value
    tp.trans_type = 1
    tp.enabled = True
    tp.save()
    node.setup_402_state_machine()
    assert node.sdo[0x1603][0].raw == 2 and node.sdo[0x1A03][3].raw == 0x60770010
    node.nmt.state = "OPERATIONAL"
    assert _until(lambda: node.state == "SWITCH ON DISABLED")
    node.state = "OPERATION ENABLED"
    lk.run_ticks(20)
    velocity = node.tpdo[4]["Velocity actual value"]
    torque = node.tpdo[4]["Torque actual value"]
    position = node.tpdo[3]["Position actual value"]
    target_v, target_t = rp["Target velocity"], rp["Target torque"]

    # --- cyclic synchronous velocity: 0 -> 20 mm/s over 100 SYNCs, then 2000 ticks at it
    node.op_mode = "CYCLIC SYNCHRONOUS VELOCITY"
    assert node.op_mode == "CYCLIC SYNCHRONOUS VELOCITY"
    assert node.sdo[0x6061].raw == 9
    target_t.raw = 0
    caught_up()
    x0 = position.raw
    for k in range(1, 101):
        target_v.raw = 200 * k
        rp.transmit()
        lk.run_ticks(1)  # SYNC: the target is taken over, the tick runs with it
    lk.run_ticks(2000)
    drained_s = caught_up()
    assert node.statusword & 0x1000, f"0x{node.statusword:04X}"  # the drive follows the target velocity
    assert abs(velocity.raw - 20000) <= 400, velocity.raw
    # 100 ticks of the ramp (mean 10 mm/s, 5 ms: 50 um) + 2000 ticks at 20 mm/s (0.1 s: 2 mm)
    assert abs(position.raw - x0 - 2050) <= 60, (position.raw, x0)
    target_v.raw = 0
    rp.transmit()
    lk.run_ticks(2000)
    caught_up()
    assert abs(velocity.raw) <= 400, velocity.raw
    x1 = position.raw

    # --- cyclic synchronous torque: +100 per mille (1 A of the 10 A rated) for 10 ms, then -100
    node.op_mode = "CYCLIC SYNCHRONOUS TORQUE"
    assert node.op_mode == "CYCLIC SYNCHRONOUS TORQUE"
    assert node.sdo[0x6061].raw == 10
    target_t.raw = 100
    rp.transmit()
    lk.run_ticks(200)
    caught_up()
    assert abs(torque.raw - 100) <= 15, torque.raw
    assert node.sdo[0x6074].raw == 100  # torque demand
    peak = velocity.raw
    assert peak > 20000, peak  # 94.9 N on 14.9 kg for 10 ms, less the friction
    target_t.raw = -100
    rp.transmit()
    lk.run_ticks(200)
    caught_up()
    assert abs(torque.raw + 100) <= 15, torque.raw
    assert abs(velocity.raw) < 0.5 * peak, (velocity.raw, peak)
    assert position.raw > x1
    # back to velocity 0 in CSV, then off
    node.op_mode = "CYCLIC SYNCHRONOUS VELOCITY"
    target_v.raw, target_t.raw = 0, 0
    rp.transmit()
    lk.run_ticks(500)
    caught_up()
    assert abs(velocity.raw) <= 400, velocity.raw
    node.state = "SWITCH ON DISABLED"
    assert node.state == "SWITCH ON DISABLED"
    print(f"the master caught up with the bus {drained_s:.2f} s after a 2000-tick run")
    assert not warn.records, [r.getMessage() for r in warn.records]


@pytest.mark.can
def test_tuned_dcf_writes_the_gains_to_the_drive(tmp_path: Path) -> None:
    """The tuner's DCF (feedrig tune's best_gains.dcf) loads with canopen and
    RemoteNode.load_configuration writes its gains (and its PDO configuration) to the drive."""
    require_vcan()
    import canopen

    from feedrig.optim import Gains
    from feedrig.tuning_outputs import DCF_OBJECTS, dcf_full

    g = Gains(ki=13.0 + 1e-12, ti_s=0.0051, kv=250.5, tv_s=0.0013, kp=199.75)
    r = open_rig("paper-rigid", link="can", seed=1)
    net = canopen.Network()
    try:
        lk = r.link
        assert isinstance(lk, CanLink)
        dcf = tmp_path / "best_gains.dcf"
        dcf.write_text(dcf_full(g, node_id=lk.node_id))
        node = canopen.RemoteNode(lk.node_id, canopen.import_od(str(dcf)))
        node.sdo.RESPONSE_TIMEOUT = lk.timeout_s
        net.connect(interface="socketcan", channel=lk.can_if)
        net.add_node(node)
        node.load_configuration()
        for gene, (idx, sub, _n, _u) in DCF_OBJECTS.items():
            assert node.sdo[idx][sub].raw == getattr(g, gene)
        assert node.sdo[0x1801][1].raw & 0x7FF == 0x280 + lk.node_id  # the PDOs as the DCF has them
        net.disconnect()  # one SDO client at a time on the drive's SDO channel
        params = lk.read_params()
        for gene in DCF_OBJECTS:
            assert params[gene] == getattr(g, gene), gene  # exact
    finally:
        if net.bus is not None:
            net.disconnect()
        r.close()
