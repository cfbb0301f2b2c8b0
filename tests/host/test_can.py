"""The CAN link: EDS and DBC load with canopen / cantools (here), and faults and
bad input over a real SocketCAN bus (marked can: inside scripts/can-vm.sh, see
test_can_vm.py): lost, stale and malformed sensor PDOs, a lost actuation, a dead
plant node (heartbeat timeout), an SDO to a missing object, bus-off and error
passive. Each: the drive faults with PWM off where it must, sends EMCY, and the
host says so."""

from __future__ import annotations

import math
import signal
import time
from pathlib import Path
from typing import Any, Iterator

import pytest

from feedrig.links.can_link import DBC_PATH, EDS_PATH, CanLink, emcy_text
from feedrig.rig import LinkError, Rig, StepTest, open_rig

from can_env import classic_interface, require_vcan


def test_eds_loads_with_canopen() -> None:
    import canopen

    net = canopen.Network()
    node = net.add_node(1, str(EDS_PATH))
    od = node.object_dictionary
    assert od[0x1000].default == 0x00020192
    assert od[0x60F6][1].name.startswith("Current regulator gain")
    assert od[0x60F9][2].data_type == canopen.objectdictionary.REAL64
    assert od[0x2005].name == "kp" and od[0x2005].max == 1e5
    assert od[0x1014].default == 0x81  # $NODEID + 0x80
    p402 = canopen.BaseNode402(1, str(EDS_PATH))
    net.add_node(p402)
    p402.tpdo.read(from_od=True)
    cobs = {m.cob_id for m in p402.tpdo.values() if m.enabled}
    assert cobs == {0x281, 0x381, 0x481}  # the CiA 402 defaults (TPDO1 is not valid by default)
    assert 0x6041 in {v.index for m in p402.tpdo.values() for v in m}
    p402.rpdo.read(from_od=True)
    assert {m.cob_id for m in p402.rpdo.values() if m.enabled} == {0x301, 0x401, 0x501}
    p402.setup_402_state_machine(read_pdos=False)
    assert {0x6040, 0x6060, 0x607A, 0x60FF} <= set(p402.rpdo_pointers)
    assert od[0x6064].data_type == canopen.objectdictionary.INTEGER32
    assert od[0x6078].data_type == canopen.objectdictionary.INTEGER16


def test_dbc_decodes_the_plant_link() -> None:
    import cantools

    db = cantools.database.load_file(str(DBC_PATH))
    sensors = db.get_message_by_name("SENSORS")
    assert sensors.frame_id == 0x182 and sensors.is_fd and sensors.length == 48
    v = 0.1 + 1e-17
    data = sensors.encode({"tick": 5, "ticks_left": 9, "epoch": 2, "stop_on_fault": 1, "sync_counter": 6,
                           "run_id": 1, "encoder_pos_m": v, "current_a": -1.5, "interferometer_m": 0.0,
                           "bus_voltage_v": math.inf})
    out = sensors.decode(data)
    assert out["encoder_pos_m"] == v and out["bus_voltage_v"] == math.inf and out["tick"] == 5
    act = db.get_message_by_frame_id(0x181)
    assert act.is_fd and act.length == 32
    assert db.get_message_by_frame_id(0x6D0).name == "SIM_CONTROL"


# CiA 301 (7.3.5) restricted CAN-IDs: not for SYNC, TIME, EMCY, PDO, SDO or anything of one's own
CIA301_RESTRICTED = ((0x000, 0x07F), (0x101, 0x180), (0x581, 0x5FF), (0x601, 0x67F), (0x6E0, 0x6FF),
                     (0x701, 0x7FF))


def test_no_frame_of_the_dbc_on_a_restricted_can_id() -> None:
    """Every frame of both DBCs sits outside the CAN-IDs CiA 301 restricts, but for the services
    the standard gives them to (NMT 0x000, heartbeat / boot-up 0x700 + node id); the simulator's
    own frames (SIM_CONTROL, SIM_REPLY, SIM_STATUS) in 0x6D0-0x6D2."""
    import cantools

    for path in (DBC_PATH, DBC_PATH.with_name("feedrig-classic.dbc")):
        db = cantools.database.load_file(str(path))
        for m in db.messages:
            if m.name == "NMT" or m.name.startswith("HEARTBEAT_"):
                continue
            hits = [r for r in CIA301_RESTRICTED if r[0] <= m.frame_id <= r[1]]
            assert not hits, f"{path.name}: {m.name} on 0x{m.frame_id:03X}, restricted by CiA 301 ({hits})"
    db = cantools.database.load_file(str(DBC_PATH))
    assert [db.get_message_by_name(n).frame_id for n in ("SIM_CONTROL", "SIM_REPLY", "SIM_STATUS")] == \
        [0x6D0, 0x6D1, 0x6D2]


# ---- over the bus ----------------------------------------------------------------------------------

GAINS = {"ki": 13.453, "ti_s": 0.005133, "kv": 261.67, "tv_s": 0.0012, "kp": 208.333}


@pytest.fixture
def can_rig() -> Iterator[Rig]:
    require_vcan()
    r = open_rig("paper-rigid", link="can", seed=1, fw_tick_timeout_ms=200, plant_tick_timeout_ms=1500,
                 plant_heartbeat_ms=400)
    try:
        yield r
    finally:
        r.close()


def _prepare(r: Rig, ticks: int = 600) -> CanLink:
    lk = r.link
    assert isinstance(lk, CanLink)
    lk.disable()
    lk.clear_faults()
    lk.reset_plant(1)
    assert lk.arm_trace(["ref_m", "encoder_m"], 1, 0, ticks) is None
    assert lk.enable() is None
    assert lk.start_move("step", 0.01, ticks / 20000.0) is None
    return lk


def _emcy_codes(lk: CanLink, want: str, timeout_s: float = 3.0) -> list[str]:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        codes = [e["code"] for e in lk.emcy]
        if want in codes:
            return codes
        time.sleep(0.02)
    return [e["code"] for e in lk.emcy]


@pytest.mark.can
@pytest.mark.parametrize("kind, code, counter", [("drop_sensor", "0x8200", "sensor_lost"),
                                                  ("stale_sensor", "0x8200", "sensor_stale"),
                                                  ("duplicate", "0x8200", "sensor_stale"),
                                                  ("malformed", "0x8210", "malformed"),
                                                  ("classic", "0x8210", "malformed")])
def test_bad_sensor_pdo_faults_the_drive(can_rig: Rig, kind: str, code: str, counter: str) -> None:
    lk = _prepare(can_rig)
    lk.inject(kind, 100)
    ran = lk.run_ticks(600, True)
    lk.inject("clear")
    s = lk.can_status()
    assert s["state"] == "fault" and s["faults"] == ["tick_sequence"], s
    assert 100 <= ran <= 102  # stopped on the fault
    assert s["link"][counter] >= 1
    assert code in _emcy_codes(lk, code)
    assert s["cia402"] == "FAULT" and s["statusword"] & 0x10 == 0  # PWM off
    text = next(e["text"] for e in lk.emcy if e["code"] == code)
    assert text == emcy_text(int(code, 16), {"drop_sensor": 1, "stale_sensor": 2, "duplicate": 2}.get(kind, 3))
    # the next test starts clean
    lk.disable()
    assert lk.clear_faults() is None
    assert lk.status()["state"] == "disabled"


@pytest.mark.can
def test_lost_actuation_aborts_the_run(can_rig: Rig) -> None:
    lk = _prepare(can_rig)
    lk.inject("drop_actuation", 50)
    with pytest.raises(LinkError, match="no actuation PDO from the drive in time"):
        lk.run_ticks(600, True)
    lk.inject("clear")
    time.sleep(0.4)  # the drive's tick timeout: a run in progress and no next SYNC
    s = lk.can_status()
    assert s["faults"] == ["tick_sequence"] and s["link"]["cause"] == "plant stalled in a run"


@pytest.mark.can
def test_dead_plant_node(can_rig: Rig) -> None:
    lk = can_rig.link
    assert isinstance(lk, CanLink) and lk.pair is not None
    _prepare(can_rig)
    assert lk.run_ticks(10, True) == 10
    plant = lk.pair.children["feedrig-plant"]
    plant.proc.send_signal(signal.SIGKILL)
    plant.proc.wait(5)
    lk.pair.children.pop("feedrig-plant")  # ours to report below, not a lost-process error
    assert "0x8130" in _emcy_codes(lk, "0x8130", 5.0)
    s = lk.can_status()
    assert s["state"] == "fault" and s["faults"] == ["external"]
    assert s["link"]["heartbeat_timeouts"] == 1
    with pytest.raises(LinkError, match="silent"):
        lk.timeout_s = 1.0
        lk.run_ticks(5, True)


@pytest.mark.can
def test_silent_drive_is_an_error_not_a_hang(can_rig: Rig) -> None:
    """A drive that stops answering (alive but stopped) gives a LinkError within the request
    timeout; once it answers again the link goes on."""
    lk = can_rig.link
    assert isinstance(lk, CanLink) and lk.pair is not None
    fw = lk.pair.children["feedrig-fw"]
    old_timeout = lk.node.sdo.RESPONSE_TIMEOUT
    lk.node.sdo.RESPONSE_TIMEOUT = 1.0
    fw.proc.send_signal(signal.SIGSTOP)
    try:
        t0 = time.monotonic()
        with pytest.raises(LinkError, match="did not answer"):
            lk.read_params()
        assert time.monotonic() - t0 < 5.0
    finally:
        fw.proc.send_signal(signal.SIGCONT)
        lk.node.sdo.RESPONSE_TIMEOUT = old_timeout
    time.sleep(0.2)
    assert lk.read_params()["kp"] > 0


@pytest.mark.can
def test_sdo_to_missing_object(can_rig: Rig) -> None:
    import canopen

    lk = can_rig.link
    assert isinstance(lk, CanLink)
    with pytest.raises(canopen.SdoAbortedError) as ei:
        lk.node.sdo.upload(0x5555, 0)
    assert ei.value.code == 0x06020000
    with pytest.raises(canopen.SdoAbortedError) as ei:
        lk.node.sdo.download(0x6041, 0, b"\x00\x00")
    assert ei.value.code == 0x06010002
    assert lk.can_status()["link"]["sdo_aborts"] == 2
    assert lk.status()["state"] == "disabled"  # the drive goes on


@pytest.mark.can
def test_bus_off_and_error_passive(can_rig: Rig) -> None:
    import can

    lk = _prepare(can_rig)
    assert lk.run_ticks(10, True) == 10
    with can.Bus(interface="socketcan", channel=lk.can_if, fd=True) as bus:
        # controller error frames as a CAN driver reports them (vcan passes them on)
        bus.send(can.Message(arbitration_id=0x004, is_error_frame=True, is_extended_id=False,
                             data=[0, 0x30, 0, 0, 0, 0, 0, 0]))  # CAN_ERR_CRTL: rx/tx error passive
        assert "0x8120" in _emcy_codes(lk, "0x8120")
        assert lk.status()["state"] in ("enabled", "running")  # a warning, not a fault
        bus.send(can.Message(arbitration_id=0x040, is_error_frame=True, is_extended_id=False,
                             data=[0] * 8))  # CAN_ERR_BUSOFF
        time.sleep(0.3)
        bus.send(can.Message(arbitration_id=0x100, is_error_frame=True, is_extended_id=False,
                             data=[0] * 8))  # CAN_ERR_RESTARTED
    assert "0x8140" in _emcy_codes(lk, "0x8140")
    s = lk.can_status()
    assert s["state"] == "fault" and s["faults"] == ["external"] and s["link"]["bus_off"] == 1
    assert s["link"]["error_passive"] == 1


@pytest.mark.can
def test_slow_client_sdo_timeout_is_retried(monkeypatch: pytest.MonkeyPatch) -> None:
    """A client slower to acknowledge a trace block than the drive's SDO timeout
    (--sdo-timeout-ms, here shortened) gets the drive's abort 0x05040000: a failed transfer, not
    a range error. The Rig asks for the chunk again, the drive's SDO server is idle by then, and
    the trace comes back bit for bit as the linked rig records it."""
    import canopen.sdo.client as sdo_client

    require_vcan()
    sdo_timeout_ms = 2500.0  # still well above what a block takes a slow client here
    stall_s = sdo_timeout_ms / 1000.0 + 1.0
    real_ack = sdo_client.BlockUploadStream._ack_block
    stalled: list[float] = []

    def slow_ack(self: Any) -> None:
        if not stalled:  # the first block of the first read-back only
            stalled.append(stall_s)
            time.sleep(stall_s)
        real_ack(self)

    test = StepTest(amplitude_m=0.05, duration_s=0.02)
    with open_rig("paper-rigid", link="linked", seed=3) as ref_rig:
        ref_rig.set_gains(GAINS)
        ref = ref_rig.run(test)
    r = open_rig("paper-rigid", link="can", seed=3, fw_sdo_timeout_ms=sdo_timeout_ms)
    try:
        lk = r.link
        assert isinstance(lk, CanLink)
        real_read = lk.read_trace
        got: list[tuple[tuple[int, int, int], Any]] = []

        def recording_read(channel: int, first: int, count: int) -> Any:
            out = real_read(channel, first, count)
            got.append(((channel, first, count), out))
            return out

        lk.read_trace = recording_read  # type: ignore[method-assign]
        monkeypatch.setattr(sdo_client.BlockUploadStream, "_ack_block", slow_ack)
        r.set_gains(GAINS)
        tr = r.run(test)
        monkeypatch.undo()
        assert stalled, "the block acknowledgement was never delayed"
        (args0, first), (args1, second) = got[0], got[1]
        assert isinstance(first, dict) and first.get("transient") is True, first
        assert "SDO abort 0x05040000 (Timeout of transfer communication detected)" in first["reason"]
        assert "capture must hold" not in first["reason"]
        assert args1 == args0 and isinstance(second, tuple)  # the same chunk again, and it came
        assert tr.equal(ref), "the trace read back after the retry differs from the linked rig's"
        assert lk.can_status()["link"]["sdo_aborts"] >= 1  # the drive's timeout abort
        assert r.run(test).equal(ref)  # and the drive goes on
    finally:
        r.close()


# ---- classic CAN (--can-mode classic): the plant-link PDOs as 8-byte segments ----------------------

CLASSIC_CASES = {
    "rigid-step": ("paper-rigid", StepTest(amplitude_m=0.1, duration_s=0.05)),
    "flexible-step": ("paper-flexible", StepTest(amplitude_m=0.1, duration_s=0.05)),
}


@pytest.fixture(scope="module")
def classic_if() -> Iterator[str]:
    """vcan1 with MTU 16 (can_env.classic_interface), back to 72 after the module."""
    with classic_interface() as ifname:
        yield ifname


def test_classic_dbc_describes_the_segments() -> None:
    import cantools

    from feedrig.links.can_link import DBC_CLASSIC_PATH

    db = cantools.database.load_file(str(DBC_CLASSIC_PATH))
    full = cantools.database.load_file(str(DBC_PATH))
    for name, fid, n in (("SIM_STATUS_SEG", 0x6D2, 7), ("ACTUATION_SEG", 0x181, 5), ("SENSORS_SEG", 0x182, 7)):
        m = db.get_message_by_name(name)
        assert m.frame_id == fid and not m.is_fd and m.length == 8 and m.is_multiplexed()
        # split an FD payload by hand as the C core does (co_seg_split) and take it back through the DBC
        fd = full.get_message_by_frame_id(fid)
        payload = bytes(range(1, fd.length + 1))
        payload = (37).to_bytes(4, "little") + payload[4:]  # tick 37: tick bits 5
        chunks = []
        for i in range(n):
            seg = m.decode(bytes([i | (5 << 3)]) + payload[7 * i: 7 * i + 7].ljust(7, b"\0"))
            assert seg["seg_index"] == i and seg["seg_tick"] == 5
            chunks.append(int(seg[f"bytes_{i}"]).to_bytes(7, "little"))
        assert b"".join(chunks)[: fd.length] == payload


@pytest.mark.parametrize("name", ["feedrig-fw", "feedrig-plant"])
def test_can_mode_option_is_checked(name: str) -> None:
    import subprocess

    from feedrig.links.can_link import program
    from feedrig.rig import resolve_rig

    config = [] if name == "feedrig-fw" else ["--rig", str(resolve_rig("paper-rigid"))]  # the drive: no rig file
    p = subprocess.run([str(program(name)), "--link", "can", *config,
                        "--can-mode", "half"], capture_output=True, text=True, timeout=30)
    assert p.returncode == 2 and f"{name}: --can-mode: must be fd or classic (got 'half')" in p.stderr
    h = subprocess.run([str(program(name)), "--link", "can", "--help"], capture_output=True, text=True, timeout=30)
    assert "--can-mode fd|classic" in h.stdout


def test_can_link_refuses_an_unknown_mode() -> None:
    with pytest.raises(ValueError, match="can_mode must be one of fd, classic"):
        CanLink(Path("x.toml"), can_mode="half")


@pytest.mark.can
def test_fd_programs_refuse_a_classic_interface(classic_if: str) -> None:
    """The FD default needs MTU 72: on the classic-only interface the drive exits naming --can-mode."""
    import subprocess

    from feedrig.links.can_link import program

    p = subprocess.run([str(program("feedrig-fw")), "--link", "can",
                        "--can-if", classic_if, "--quiet"], capture_output=True, text=True, timeout=30)
    assert p.returncode == 3 and "MTU 16" in p.stderr and "--can-mode classic" in p.stderr, p.stderr


@pytest.mark.can
def test_classic_mode_traces_equal_linked(classic_if: str, tmp_path: Path) -> None:
    """paper-rigid and paper-flexible steps over a classic-only bus (MTU 16, segments) equal the
    linked rig bit for bit; SIM_STATUS comes back from its segments."""
    from feedrig.optim.space import PAPER_TABLE3

    gains = PAPER_TABLE3["aga_rigid_flexible"]
    for case, (rig_name, test) in CLASSIC_CASES.items():
        with open_rig(rig_name, link="linked", seed=3) as r:
            r.set_gains(gains)
            ref = r.run(test)
            ref_status = r.status()
        logs = tmp_path / case
        with open_rig(rig_name, link="can", seed=3, can_if=classic_if, can_mode="classic", log_dir=logs) as r:
            r.set_gains(gains)
            lk = r.link
            assert isinstance(lk, CanLink)
            try:
                tr = r.run(test)
            except LinkError as e:  # say what the plant and the processes saw
                try:
                    ps: Any = lk.plant_status()
                except LinkError as e2:
                    ps = e2
                out = "".join(f"\n{f.name}: {f.read_text()[-800:]}" for f in sorted(logs.glob("*.log")))
                raise AssertionError(f"{case}: {e}\nplant: {ps}{out}") from None
            status = r.status()
            plant = lk.plant_status()
            link = lk.can_status()["link"]
        assert tr.equal(ref), f"classic CAN: trace differs from the linked rig's for {case}"
        assert status == ref_status
        assert tr.faults == ref.faults == []
        assert plant["actuation_received"] >= 900 and plant["actuation_bad"] == 0 and plant["frames_malformed"] == 0
        assert link["malformed"] == 0 and link["sensor_lost"] == 0 and link["sensor_pdos"] >= 900


@pytest.mark.can
def test_classic_dropped_segment_faults_like_a_lost_pdo(classic_if: str) -> None:
    """A sensor PDO missing one segment faults the drive as a lost FD PDO does: tick_sequence,
    PWM off, EMCY 0x8200 (lost sensor PDO), the run stopped on the fault."""
    # a 1 s tick timeout: a gap in the segments is refused at once, and a shorter timeout lets a
    # loaded emulated VM stall a process into a tick_sequence fault before the injection
    r = open_rig("paper-rigid", link="can", seed=1, can_if=classic_if, can_mode="classic", fw_tick_timeout_ms=1000,
                 plant_tick_timeout_ms=1500, plant_heartbeat_ms=400)
    try:
        lk = _prepare(r)
        lk.inject("drop_segment", 100)
        ran = lk.run_ticks(600, True)
        lk.inject("clear")
        s = lk.can_status()
        assert s["state"] == "fault" and s["faults"] == ["tick_sequence"], s
        assert 100 <= ran <= 102
        assert s["link"]["sensor_lost"] == 1 and s["link"]["malformed"] == 0
        assert s["link"]["cause"] == "lost sensor PDO"
        assert "0x8200" in _emcy_codes(lk, "0x8200")
        assert s["cia402"] == "FAULT" and s["statusword"] & 0x10 == 0
        text = next(e["text"] for e in lk.emcy if e["code"] == "0x8200")
        assert text == emcy_text(0x8200, 1)
        lk.disable()
        assert lk.clear_faults() is None
        # a malformed segment is a malformed PDO (0x8210), as on the FD bus
        _prepare(r)
        lk.emcy.clear()
        lk.inject("malformed", 50)
        ran = lk.run_ticks(600, True)
        lk.inject("clear")
        s = lk.can_status()
        assert s["faults"] == ["tick_sequence"] and s["link"]["malformed"] == 1 and 50 <= ran <= 52
        assert "0x8210" in _emcy_codes(lk, "0x8210")
    finally:
        r.close()


@pytest.mark.can
def test_drop_segment_is_refused_on_an_fd_bus(can_rig: Rig) -> None:
    lk = can_rig.link
    assert isinstance(lk, CanLink)
    with pytest.raises(LinkError, match="refused inject"):
        lk.inject("drop_segment", 10)


@pytest.mark.can
def test_diverged_loop_is_a_fault_over_can(can_rig: Rig) -> None:
    """The divergence guard over CAN (issue 13): the host reads fault bit 7 as "diverged",
    the drive sends EMCY 0x8500, and the capture up to the fault equals the linked rig's."""
    gains = {"ki": 13.4, "ti_s": 0.005, "kv": 261.0, "tv_s": 0.001, "kp": 20000.0}
    can_rig.set_gains(gains)
    tr = can_rig.run(StepTest(0.1, 0.1))
    assert tr.faults == ["diverged"] and tr.metadata["first_fault"] == "diverged"
    assert tr.n_samples < 2000  # stopped at the fault
    lk = can_rig.link
    assert isinstance(lk, CanLink)
    assert "0x8500" in _emcy_codes(lk, "0x8500")
    with open_rig("paper-rigid", link="linked", seed=1) as ref:
        ref.set_gains(gains)
        assert tr.equal(ref.run(StepTest(0.1, 0.1)))
    lk.disable()
    assert lk.clear_faults() is None
