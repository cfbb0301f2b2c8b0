"""Trace read-back when a transfer fails, without a bus: Rig._read_chunk re-requests a chunk
whose transfer failed ("transient" refusals) and gives up on real refusals at once; the CAN
link's read_trace tells an SDO timeout (0x05040000) or a lost answer (transient, the drive's
SDO server put back to idle first) from an abort that means the window is not in the capture.
Over the bus: test_can.py::test_slow_client_sdo_timeout_is_retried. Also the drive's
--sdo-timeout-ms option (it exits before opening the bus on bad values)."""

from __future__ import annotations

import queue
import struct
import subprocess
import zlib
from pathlib import Path
from typing import Any, Callable

import canopen
import numpy as np
import pytest

from feedrig.links import can_link
from feedrig.links.can_link import FR_E_RANGE, FR_E_STATE, RESYNC_PAUSE_S, CanLink, CanProcessPair
from feedrig.rig import Rig, TraceError, resolve_rig

pytestmark = pytest.mark.unit

SAMPLES = np.linspace(-1.0, 1.0, 40) ** 3


def _crc(x: np.ndarray) -> int:
    return zlib.crc32(np.ascontiguousarray(x, dtype="<f8").tobytes()) & 0xFFFFFFFF


class ScriptedLink:
    """A Link whose read_trace answers from a script (one entry per call; the last repeats)."""

    name = "fake"

    def __init__(self, script: list[Any]) -> None:
        self.script = script
        self.calls: list[tuple[int, int, int]] = []

    def rig_info(self) -> dict[str, Any]:
        return {"tick_hz": 20000.0, "name": "fake", "version": "0", "payload_kg": 0.0}

    def read_trace(self, channel: int, first: int, count: int) -> Any:
        self.calls.append((channel, first, count))
        r = self.script[min(len(self.calls), len(self.script)) - 1]
        return r() if callable(r) else r

    def close(self) -> None:
        pass


def _rig(link: Any) -> Rig:
    return Rig(link, rig_path=Path("fake.toml"))


TIMEOUT = {"code": FR_E_STATE, "param": "trace", "transient": True,
           "reason": "trace: channel 6, samples [0, 40): transfer failed: SDO abort 0x05040000 (SDO protocol timed out)"}


def test_transient_failure_is_rerequested() -> None:
    lk = ScriptedLink([TIMEOUT, (SAMPLES.copy(), _crc(SAMPLES))])
    got = _rig(lk)._read_chunk(6, 0, 40)
    assert np.array_equal(got.view(np.uint64), SAMPLES.view(np.uint64))
    assert lk.calls == [(6, 0, 40), (6, 0, 40)]


def test_transient_then_corrupt_then_good() -> None:
    bad = SAMPLES.copy()
    bad.view(np.uint64)[3] ^= 1
    lk = ScriptedLink([TIMEOUT, (bad, _crc(SAMPLES)), (SAMPLES.copy(), _crc(SAMPLES))])
    assert np.array_equal(_rig(lk)._read_chunk(6, 0, 40), SAMPLES)
    assert len(lk.calls) == 3


def test_persistent_transient_failure_names_the_last_reason() -> None:
    lk = ScriptedLink([TIMEOUT])
    r = _rig(lk)
    with pytest.raises(TraceError) as ei:
        r._read_chunk(6, 0, 40)
    msg = str(ei.value)
    assert msg == ("trace: channel 6, samples [0, 40): transfer failed: SDO abort 0x05040000 (SDO protocol "
                   f"timed out) after {Rig.RETRIES} re-requests")
    assert "capture must hold" not in msg
    assert len(lk.calls) == Rig.RETRIES + 1


def test_refusal_is_not_retried() -> None:
    refused = {"code": FR_E_RANGE, "param": "trace",
               "reason": "trace: channel 0, samples [0, 40): out of range (the capture must hold the window); "
                         "SDO abort 0x06090030 (value range of parameter exceeded)"}
    lk = ScriptedLink([refused, (SAMPLES.copy(), _crc(SAMPLES))])
    with pytest.raises(TraceError, match=r"the capture must hold the window\); SDO abort 0x06090030"):
        _rig(lk)._read_chunk(0, 0, 40)
    assert len(lk.calls) == 1


# ---- CanLink.read_trace over a fake canopen node ---------------------------------------------------

DEVICE_TYPE = bytes([0x92, 0x01, 0x02, 0x00])  # 0x1000 = 0x00020192 (CiA 402)


class FakeSdo:
    """canopen's SdoClient as CanLink uses it: block upload of the trace, abort, upload."""

    rx_cobid = 0x601

    def __init__(self, uploads: list[Callable[[], bytes]], stray_answers: int = 1) -> None:
        self.responses: queue.Queue[bytes] = queue.Queue()
        self.uploads = uploads
        self.opened = 0
        self.calls: list[tuple[Any, ...]] = []
        # frames the drive sent before it saw the abort (the abort answering the client's late
        # acknowledgement) that come in after an upload cleared the queue: taken for its answer
        self.stray_answers = stray_answers
        self.late: list[tuple[int, int]] = []  # (index, sub) answers due before the next answer
        self.in_flight: list[tuple[int, int]] = []  # answers still on their way

    def abort(self, code: int) -> None:
        self.calls.append(("abort", code))

    def upload(self, index: int, sub: int) -> bytes:
        self.calls.append(("upload", index, sub))
        if not self.responses.empty():  # canopen drops what is queued before it sends
            self.responses = queue.Queue()
        if self.stray_answers:
            self.stray_answers -= 1
            raise canopen.SdoAbortedError(0x05040000)
        # a slow drive: answers to earlier requests that had not come in when this one was
        # sent arrive before its own, which then comes in late itself
        self.late += self.in_flight
        self.in_flight = []
        if self.late:
            got = self.late.pop(0)
            self.in_flight.append((index, sub))
            if got != (index, sub):  # canopen checks an upload answer's index and sub
                raise canopen.SdoCommunicationError(f"Node returned a value for {got} instead")
        return DEVICE_TYPE

    def pause(self, s: float) -> None:
        """CanLink's pause: what is on its way comes in, to be dropped by the next request."""
        self.calls.append(("pause", s))
        for a in self.late + self.in_flight:
            self.responses.put(bytes([0x43, a[0] & 0xFF, a[0] >> 8, a[1], 0, 0, 0, 0]))
        self.late, self.in_flight = [], []

    def open(self, index: int, sub: int, mode: str, block_transfer: bool = False) -> Any:
        assert (index, sub, mode, block_transfer) == (0x2302, 4, "rb", True)
        read = self.uploads[min(self.opened, len(self.uploads) - 1)]
        self.opened += 1
        sdo = self

        class Stream:
            def __enter__(self) -> Any:
                return self

            def __exit__(self, *a: Any) -> None:
                pass

            def read(self) -> bytes:
                # what the drive sent of this transfer and what answers a late acknowledgement
                # are still in the queue when the client gives up
                sdo.responses.put(bytes([0x05, 1, 2, 3, 4, 5, 6, 7]))
                return read()

        return Stream()


class FakeNetwork:
    def __init__(self, sdo: FakeSdo) -> None:
        self.sdo = sdo
        self.sent: list[tuple[int, bytes]] = []

    def send_message(self, cob_id: int, data: bytes) -> None:
        self.sent.append((cob_id, bytes(data)))


def _fake_can_link(uploads: list[Callable[[], bytes]]) -> CanLink:
    lk = CanLink.__new__(CanLink)
    sdo = FakeSdo(uploads)
    lk.node = type("Node", (), {"sdo": sdo})()
    lk.network = FakeNetwork(sdo)  # type: ignore[assignment]
    lk.node_id, lk.can_if, lk.timeout_s = 1, "vcan-fake", 2.0
    lk._closed, lk.pair, lk.last_abort, lk._probe = False, None, 0, 0
    lk._pause = sdo.pause  # the fake's time passes at once
    lk.writes = []  # type: ignore[attr-defined]
    lk._sdo_write = lambda index, sub, value, what: lk.writes.append((index, sub, value)) or 0  # type: ignore
    return lk


def _abort(code: int) -> Callable[[], bytes]:
    def f() -> bytes:
        import canopen

        raise canopen.SdoAbortedError(code)
    return f


def _no_answer() -> bytes:
    import canopen

    raise canopen.SdoCommunicationError("No SDO response received")


def _end_timeout_canopen_2_4() -> bytes:
    """canopen 2.4's _end_upload on a timeout: self.abort() is missing, AttributeError while
    handling the SdoCommunicationError."""
    import canopen

    try:
        raise canopen.SdoCommunicationError("No SDO response received")
    except canopen.SdoCommunicationError:
        raise AttributeError("'BlockUploadStream' object has no attribute 'abort'")  # noqa: B904


def _window(x: np.ndarray) -> Callable[[], bytes]:
    return lambda: x.astype("<f8").tobytes() + struct.pack("<L", _crc(x))


@pytest.mark.parametrize("upload, text", [
    (_abort(0x05040000), "transfer failed: SDO abort 0x05040000 (Timeout of transfer communication detected)"),
    (_abort(0x05040003), "transfer failed: SDO abort 0x05040003 (Invalid sequence number)"),
    (_no_answer, "transfer failed: block upload: No SDO response received"),
    (_end_timeout_canopen_2_4, "transfer failed: block upload: No SDO response received"),
])
def test_can_read_trace_transient(upload: Callable[[], bytes], text: str) -> None:
    lk = _fake_can_link([upload])
    r = lk.read_trace(6, 0, 40)
    assert isinstance(r, dict) and r["transient"] is True and r["param"] == "trace"
    assert r["reason"] == f"trace: channel 6, samples [0, 40): {text}"
    assert "capture must hold" not in r["reason"]
    # the drive's SDO server was put back to idle (client abort), then resynchronised through
    # canopen's client: the first upload took a stray frame for its answer, the second (of
    # another object, after a pause) was answered; nothing the drive sent before is left in the
    # queue, no frame went out by hand
    assert lk.node.sdo.calls == [("abort", 0x05040000), ("upload", 0x1000, 0), ("pause", RESYNC_PAUSE_S),
                                 ("upload", 0x1018, 1)]
    assert lk.node.sdo.responses.empty()
    assert lk.network.sent == []  # type: ignore[attr-defined]


def test_resync_is_not_fooled_by_a_late_answer() -> None:
    """A slow drive: the first resynchronising upload takes a frame of the abandoned block for
    its answer, and its own answer comes in late. Asking for the same object again would take
    that late answer for its own and leave its own answer on the way, to be taken for the
    answer to the next request (CI saw exactly that: "Unexpected response 0x43" writing
    0x2302). The next attempt asks for another object after a pause: nothing is left in flight."""
    lk = _fake_can_link([_no_answer])
    sdo = lk.node.sdo
    sdo.stray_answers = 0
    sdo.late = [(0x2302, 4)]  # a segment of the abandoned block upload
    r = lk.read_trace(0, 0, 40)
    assert isinstance(r, dict) and r["transient"] is True
    uploads = [c[1:] for c in sdo.calls if c[0] == "upload"]
    assert uploads == [(0x1000, 0), (0x1018, 1)]
    assert sdo.late == [] and sdo.in_flight == []
    # the next resynchronisation goes on with the next object: a late answer to this one's
    # last request could not pass for its first
    sdo.late = [(0x2302, 4)]
    lk.read_trace(0, 0, 40)
    assert [c[1:] for c in sdo.calls if c[0] == "upload"][2:] == [(0x1018, 2), (0x1018, 3)]
    assert sdo.late == [] and sdo.in_flight == []


@pytest.mark.parametrize("code, fr, hint", [
    (0x06090030, FR_E_RANGE, "out of range (the capture must hold the window); "
                             "SDO abort 0x06090030 (Value range of parameter exceeded)"),
    (0x08000022, FR_E_STATE, "not allowed in this axis state (the capture must hold the window); "
                             "SDO abort 0x08000022 (Data can not be transferred or stored to the application because of the present device state)"),
    (0x06020000, FR_E_RANGE, "SDO abort 0x06020000 (Object does not exist)"),
])
def test_can_read_trace_refusal(code: int, fr: int, hint: str) -> None:
    lk = _fake_can_link([_abort(code)])
    r = lk.read_trace(0, 0, 40)
    assert isinstance(r, dict) and not r.get("transient")
    assert r["code"] == fr and r["reason"] == f"trace: channel 0, samples [0, 40): {hint}"
    assert lk.network.sent == [] and lk.last_abort == code  # type: ignore[attr-defined]


def test_rig_over_can_link_recovers_from_one_timeout() -> None:
    """The whole path: the first block upload times out on the drive, the Rig asks again, and
    the chunk comes back bit for bit."""
    x = SAMPLES.copy()
    x.view(np.uint64)[5] = 0x7FF8000000000001  # a NaN payload: compared as bits
    lk = _fake_can_link([_abort(0x05040000), _window(x)])
    lk.rig_info = lambda: {"tick_hz": 20000.0}  # type: ignore[method-assign]
    got = _rig(lk)._read_chunk(6, 0, 40)
    assert np.array_equal(got.view(np.uint64), x.view(np.uint64))
    assert lk.node.sdo.opened == 2
    assert lk.writes == [(0x2302, 1, 6), (0x2302, 2, 0), (0x2302, 3, 40)] * 2  # type: ignore[attr-defined]


# ---- the drive's server timeout follows the client's ---------------------------------------------

def test_pair_passes_the_sdo_timeout_to_the_drive_only() -> None:
    pair = CanProcessPair(resolve_rig("paper-rigid"), fw_sdo_timeout_ms=5000.0)
    fw, plant = pair.argv("feedrig-fw"), pair.argv("feedrig-plant")
    assert fw[fw.index("--sdo-timeout-ms") + 1] == "5000.0"
    assert "--sdo-timeout-ms" not in plant
    assert "--sdo-timeout-ms" not in CanProcessPair(resolve_rig("paper-rigid")).argv("feedrig-fw")


def test_can_link_sdo_timeout_defaults_to_timeout_s(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: dict[str, Any] = {}

    class Stop(Exception):
        pass

    def fake_start(self: CanProcessPair, **kw: Any) -> None:
        seen["argv"] = self.argv("feedrig-fw")
        raise Stop

    monkeypatch.setattr(can_link, "can_available", lambda ifname="vcan0": True)
    monkeypatch.setattr(CanProcessPair, "start", fake_start)
    for kw, want in (({}, "5000.0"), ({"timeout_s": 12.5}, "12500.0"), ({"fw_sdo_timeout_ms": 250}, "250.0")):
        with pytest.raises(Stop):
            CanLink(resolve_rig("paper-rigid"), **kw)
        assert seen["argv"][seen["argv"].index("--sdo-timeout-ms") + 1] == want, kw
    with pytest.raises(ValueError, match=r"fw_sdo_timeout_ms must be in \[1, 600000\] ms"):
        CanLink(resolve_rig("paper-rigid"), fw_sdo_timeout_ms=0)


@pytest.mark.parametrize("value", ["0", "600001", "-5", "nan", "5s"])
def test_fw_sdo_timeout_option_range(value: str) -> None:
    fw = can_link.program("feedrig-fw")
    p = subprocess.run([str(fw), "--link", "can", "--can-if", "nonexistent0",  # the drive takes no rig file
                        "--sdo-timeout-ms", value], capture_output=True, text=True, timeout=30)
    assert p.returncode == 2
    assert p.stderr.strip() == f"feedrig-fw: --sdo-timeout-ms: must be a number in [1, 600000] (got '{value}')"


def test_fw_sdo_timeout_option_documented_and_plant_refuses_it() -> None:
    fw = can_link.program("feedrig-fw")
    h = subprocess.run([str(fw), "--link", "can", "--help"], capture_output=True, text=True, timeout=30)
    assert h.returncode == 0 and "--sdo-timeout-ms MS" in h.stdout and "default 5000" in h.stdout
    # a good value is accepted: the program goes on to the (missing) interface
    ok = subprocess.run([str(fw), "--link", "can", "--can-if", "nonexistent0",
                         "--sdo-timeout-ms", "250"], capture_output=True, text=True, timeout=30)
    assert ok.returncode == 3 and "--sdo-timeout-ms" not in ok.stderr
    plant = can_link.program("feedrig-plant")
    p = subprocess.run([str(plant), "--link", "can", "--rig", str(resolve_rig("paper-rigid")),
                        "--sdo-timeout-ms", "250"], capture_output=True, text=True, timeout=30)
    assert p.returncode == 2 and "--sdo-timeout-ms: only the drive" in p.stderr
