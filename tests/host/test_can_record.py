"""Recording and replay of a CAN run (issue 20): `--record FILE` on --link can writes a
`candump -L` log (python-can's CanutilsLogWriter on a second socket) that `feedrig replay FILE`
reads back into the live run's trace bit for bit, and that `cantools decode` reads with the
project's DBC. The can-marked test needs vcan0 (inside scripts/can-vm.sh, test_can_vm.py); the
unit tests read logs made here, frame by frame as CiA 301 gives the SDO transfers."""

from __future__ import annotations

import functools
import json
import shutil
import signal
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from feedrig.can_replay import SdoSniffer, read_candump_log
from feedrig.cli import main
from feedrig.replay import ReplayError, read_recording, recording_format

from can_env import require_vcan

NODE = 1


@pytest.mark.can
def test_record_on_can_replays_the_live_trace(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`feedrig step --link can --record run.log` then `feedrig replay run.log`: the same trace CSV
    byte for byte, the same metrics; cantools decodes the log's PDO frames with the DBC."""
    require_vcan()
    rec, live_csv, rep_csv = tmp_path / "run.log", tmp_path / "live.csv", tmp_path / "replay.csv"
    dump = tmp_path / "candump.log"  # the field's own capture of the same run, beside ours
    candump = shutil.which("candump")
    cd = None
    if candump is not None:
        cd = subprocess.Popen([candump, "-L", "vcan0"], stdout=dump.open("w"), stderr=subprocess.DEVNULL)
        time.sleep(0.5)
    rc = main(["step", "--gains", "aga_rigid_flexible", "--rig", "paper-flexible", "--duration", "0.02",
               "--link", "can", "--record", str(rec), "--trace-out", str(live_csv), "--json"])
    out, err = capsys.readouterr()
    if cd is not None:
        time.sleep(0.3)
        cd.send_signal(signal.SIGINT)
        cd.wait(10)
    assert rc == 0, err
    live = json.loads(out)
    assert recording_format(rec) == "candump"
    head = rec.read_text().splitlines()[0]
    assert head.startswith("(") and " vcan0 " in head, head  # candump -L: (time) interface id#data
    rc = main(["replay", str(rec), "--trace-out", str(rep_csv), "--json"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    got = json.loads(out)
    assert got["format"] == "candump" and got["n_runs"] == 1
    assert rep_csv.read_bytes() == live_csv.read_bytes()
    m = got["runs"][0]["metrics"]
    for k in ("fitness", "settling_time_s", "overshoot_pct", "iae", "iso", "peak_current_a"):
        assert m[k] == live[k], k
    assert got["runs"][0]["test"]["kind"] == "step" and got["runs"][0]["test"]["duration_s"] == 0.02
    assert got["runs"][0]["gains"] is not None and got["runs"][0]["faults"] == []
    rc = main(["replay", str(rec)])  # the text table
    out, err = capsys.readouterr()
    assert rc == 0 and "1 run(s)" in out and "fitness" in out, out + err

    # the DBC decodes the recording's PDO frames: python cantools and `cantools decode`
    import can
    import cantools

    from feedrig import resources

    db = cantools.database.load_file(str(resources.dbc_path()))
    names: set[str] = set()
    for msg in can.io.CanutilsLogReader(str(rec)):
        try:
            fr = db.get_message_by_frame_id(msg.arbitration_id)
        except KeyError:
            continue  # SDO, NMT, heartbeats: the EDS describes them, not the DBC
        fr.decode(bytes(msg.data))
        names.add(fr.name)
    assert {"SENSORS", "ACTUATION"} <= names, names
    r = subprocess.run([sys.executable, "-m", "cantools", "decode", str(resources.dbc_path())],
                       input=rec.read_text(), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "SENSORS(" in r.stdout and "encoder_pos_m:" in r.stdout and "ACTUATION(" in r.stdout

    if candump is not None:  # candump -L's own log of the run replays to the same trace
        by_hand = tmp_path / "candump.csv"
        rc = main(["replay", str(dump), "--trace-out", str(by_hand), "--json"])
        out, err = capsys.readouterr()
        assert rc == 0, err
        assert by_hand.read_bytes() == live_csv.read_bytes()


# ---- a small log made here: the SDO transfers of one run, frame by frame (CiA 301) ----------------

def _down(index: int, sub: int, raw: bytes) -> list[tuple[int, bytes]]:
    """A download the server confirms: expedited up to 4 bytes, else segmented."""
    head = struct.pack("<HB", index, sub)
    if len(raw) <= 4:
        n = 4 - len(raw)
        return [(0x600 + NODE, bytes([0x23 | n << 2]) + head + raw.ljust(4, b"\0")),
                (0x580 + NODE, b"\x60" + head + b"\0" * 4)]
    out = [(0x600 + NODE, b"\x21" + head + struct.pack("<I", len(raw))), (0x580 + NODE, b"\x60" + head + b"\0" * 4)]
    t = 0
    for i in range(0, len(raw), 7):
        seg = raw[i:i + 7]
        last = i + 7 >= len(raw)
        out.append((0x600 + NODE, bytes([t << 4 | (7 - len(seg)) << 1 | last]) + seg.ljust(7, b"\0")))
        out.append((0x580 + NODE, bytes([0x20 | t << 4]) + b"\0" * 7))
        t ^= 1
    return out


def _up(index: int, sub: int, raw: bytes) -> list[tuple[int, bytes]]:
    """An upload: expedited up to 4 bytes, else segmented."""
    head = struct.pack("<HB", index, sub)
    out = [(0x600 + NODE, b"\x40" + head + b"\0" * 4)]
    if len(raw) <= 4:
        return out + [(0x580 + NODE, bytes([0x43 | (4 - len(raw)) << 2]) + head + raw.ljust(4, b"\0"))]
    out.append((0x580 + NODE, b"\x41" + head + struct.pack("<I", len(raw))))
    t = 0
    for i in range(0, len(raw), 7):
        seg = raw[i:i + 7]
        last = i + 7 >= len(raw)
        out.append((0x600 + NODE, bytes([0x60 | t << 4]) + b"\0" * 7))
        out.append((0x580 + NODE, bytes([t << 4 | (7 - len(seg)) << 1 | last]) + seg.ljust(7, b"\0")))
        t ^= 1
    return out


def _block_up(index: int, sub: int, raw: bytes, blksize: int = 5, lose: int | None = None) -> list[tuple[int, bytes]]:
    """A block upload; ``lose``: a segment number of the first block that is lost once (the client
    acknowledges the segments before it and the server sends the rest again)."""
    head = struct.pack("<HB", index, sub)
    out = [(0x600 + NODE, b"\xa4" + head + bytes([blksize, 0, 0, 0])),
           (0x580 + NODE, b"\xc6" + head + struct.pack("<I", len(raw))), (0x600 + NODE, b"\xa3" + b"\0" * 7)]
    segs = [raw[i:i + 7] for i in range(0, len(raw), 7)]
    pos = 0
    while pos < len(segs):
        block = segs[pos:pos + blksize]
        ack = len(block)
        for s, seg in enumerate(block, 1):
            last = pos + s == len(segs)
            if lose is not None and s == lose:
                ack = s - 1
                lose = None
                continue
            out.append((0x580 + NODE, bytes([0x80 * last | s]) + seg.ljust(7, b"\0")))
        out.append((0x600 + NODE, bytes([0xA2, ack, blksize]) + b"\0" * 5))
        pos += ack
    n = 7 - len(segs[-1])
    out.append((0x580 + NODE, bytes([0xC1 | n << 2]) + b"\0" * 7))
    out.append((0x600 + NODE, b"\xa1" + b"\0" * 7))
    return out


def _u32(v: int) -> bytes:
    return struct.pack("<I", v)


@functools.lru_cache(maxsize=1)
def _eds() -> Any:
    import canopen

    from feedrig import resources

    return canopen.objectdictionary.import_od(str(resources.eds_path()))


def _odv(index: int, sub: int, v: float) -> bytes:
    """``v`` as the drive's EDS types object index:sub (what canopen sends and the drive answers)."""
    import canopen

    obj = _eds()[index]
    var = obj if isinstance(obj, canopen.objectdictionary.ODVariable) else obj[sub]
    return bytes(var.encode_raw(v))


def _f64(v: float) -> bytes:
    return struct.pack("<d", v)


def _run_frames(samples: dict[int, np.ndarray], *, corrupt: bool = False) -> list[tuple[int, bytes]]:
    from feedrig import _native
    from feedrig.links.can_protocol import MOVE_KINDS

    ids = {d["name"]: int(d["id"]) for d in _native.param_table()}
    sig = {nm: i + 1 for i, nm in enumerate(_native.signal_names())}
    chans = ["ref_m", "encoder_m"]
    n = len(samples[0])
    fr: list[tuple[int, bytes]] = [(0x701, b"\x05"), (0x702, b"\x05")]  # heartbeats: not SDO
    fr += _up(0x201A, 0, _odv(0x201A, 0, 1.0 / 20000.0))
    fr += _down(0x2100, 1, _odv(0x2100, 1, 1))
    for name, v in (("ki", 13.5), ("ti_s", 0.005), ("kv", 260.0), ("tv_s", 0.0012), ("kp", 200.0)):
        fr += _down(0x2000 + ids[name], 0, _odv(0x2000 + ids[name], 0, v))
    fr += _down(0x2100, 2, _odv(0x2100, 2, 1))
    for sub, v in ((1, 2), (2, sig[chans[0]]), (3, sig[chans[1]]), (13, 1)):  # arm_trace
        fr += _down(0x2300, sub, _odv(0x2300, sub, v))
    for sub, v in ((1, MOVE_KINDS["step"]), (2, 0.01), (3, 0.0), (4, 0.0), (5, 0.0), (6, 0.001), (7, 0.0)):
        fr += _down(0x2200, sub, _odv(0x2200, sub, v))
    fr += [(0x600 + NODE, b"\x40\x00\x24\x02" + b"\0" * 4), (0x580 + NODE, b"\x80\x00\x24\x02" + _u32(0x06020000))]
    for s, v in ((1, 1), (2, 0), (3, 0), (4, 0)):  # status after the run (one read aborted above)
        fr += _up(0x2400, s, _odv(0x2400, s, v))
    info = {1: 3, 2: 2, 3: n, 4: 100, 5: 100, 6: 0, 7: 1, 8: sig[chans[0]], 9: sig[chans[1]]}
    for s in range(1, 16):
        fr += _up(0x2301, s, _odv(0x2301, s, info.get(s, 0)))
    for c in (0, 1):
        for first in range(0, n, 8):
            w = samples[c][first:first + 8]
            for sub, v in ((1, c), (2, first), (3, len(w))):
                fr += _down(0x2302, sub, _odv(0x2302, sub, v))
            raw = w.astype("<f8").tobytes()
            crc = zlib.crc32(raw) & 0xFFFFFFFF
            if corrupt and c == 1 and first == 8:
                raw = b"\xff" + raw[1:]
            fr += _block_up(0x2302, 4, raw + _u32(crc), lose=3 if first == 0 else None)
    return fr


def _write_log(path: Path, frames: list[tuple[int, bytes]]) -> None:
    import can

    w = can.io.CanutilsLogWriter(str(path), channel="vcan0")
    for i, (cid, data) in enumerate(frames):
        w.on_message_received(can.Message(timestamp=1000.0 + i * 1e-4, arbitration_id=cid, data=data,
                                          is_extended_id=False, channel="vcan0"))
    w.stop()


def _samples(n: int = 20) -> dict[int, np.ndarray]:
    rng = np.random.default_rng(7)
    return {0: np.full(n, 0.01), 1: rng.normal(0.0, 1e-3, n)}


@pytest.mark.unit
def test_reader_rebuilds_a_trace_from_a_small_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    s = _samples()
    log = tmp_path / "small.log"
    _write_log(log, _run_frames(s))
    assert recording_format(log) == "candump"
    runs = read_recording(log)
    assert len(runs) == 1
    t = runs[0].trace
    assert list(t.channels) == ["ref_m", "encoder_m"]
    assert t.channels["ref_m"].view(np.uint64).tolist() == s[0].view(np.uint64).tolist()
    assert t.channels["encoder_m"].view(np.uint64).tolist() == s[1].view(np.uint64).tolist()
    assert t.first_tick == 100 and t.tick_s == 1.0 / 20000.0 and t.sample_period_s == 1.0 / 20000.0
    assert t.faults == [] and runs[0].prefix == "vcan0 node 1"
    assert runs[0].test == {"kind": "step", "amplitude_m": 0.01, "duration_s": 0.001}
    assert t.metadata["gains"] == {"ki": 13.5, "ti_s": 0.005, "kv": 260.0, "tv_s": 0.0012, "kp": 200.0}
    rc = main(["replay", str(log), "--json"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    got = json.loads(out)
    assert got["format"] == "candump" and got["runs"][0]["n_samples"] == 20 and "fitness" in got["runs"][0]["metrics"]


@pytest.mark.unit
def test_sniffer_takes_expedited_and_segmented_transfers() -> None:
    sn = SdoSniffer()
    frames = _down(0x2001, 0, _f64(2.5)) + _up(0x2301, 3, _u32(77)) + _up(0x201A, 0, _f64(5e-5))
    got = [t for cid, d in frames if (t := sn.feed(cid, d)) is not None]
    assert [(t.write, t.index, t.sub, t.data) for t in got] == [
        (True, 0x2001, 0, _f64(2.5)), (False, 0x2301, 3, _u32(77)), (False, 0x201A, 0, _f64(5e-5))]


@pytest.mark.unit
def test_a_log_without_a_trace_read_back_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "heartbeats.log"
    _write_log(log, [(0x701, b"\x05"), (0x702, b"\x05"), (0x181, b"\x37\x02\xf0")])
    with pytest.raises(ReplayError, match="no trace read-back"):
        read_candump_log(log)
    rc = main(["replay", str(log), "--json"])
    out, err = capsys.readouterr()
    assert rc == 2 and "no trace read-back" in err and json.loads(out)["exit_status"] == 2
    # a window whose data do not match their CRC and are never read again: the samples are missing
    cut = tmp_path / "corrupt.log"
    _write_log(cut, _run_frames(_samples(), corrupt=True))
    rc = main(["replay", str(cut)])
    _, err = capsys.readouterr()
    assert rc == 2 and "lacks 8 of 20 samples of channel encoder_m" in err, err
