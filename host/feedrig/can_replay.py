"""Reading a recorded CAN run back: ``feedrig replay FILE`` of a ``candump -L`` log.

The log (``--record FILE`` on ``--link can``, or ``candump -L IF`` on the bus during the run) is
read with python-can's :class:`can.io.CanutilsLogReader`. The host reads the drive over SDO
(docs/can.md, :class:`feedrig.links.can_link.CanLink`), so its SDO frames (0x600 + node from the
host, 0x580 + node from the drive) hold the whole run: :class:`SdoSniffer` follows them as a
third party (CiA 301: expedited, segmented and block transfers, aborts, block retransmissions)
and yields each transfer the drive confirmed. From those, per run:

- the gains and parameters: the committed parameter transaction (0x2000 + id writes between
  0x2100 sub 1 = 1 and 0x2100 sub 2 = 1);
- the test: the 0x2200 writes (kind, amplitude, frequency, v_max, a_max, duration, j_max);
- a new run: the arm of the trace (0x2300 sub 13 = 1);
- its faults and limit events: the last reads of 0x2400 (subs 2, 3, 4) before the read-back;
- the capture: the reads of 0x2301 (state, channels, samples, ticks, decimation) and 0x201A;
- the trace: each window the host chose (0x2302 subs 1..3) and its block upload of 0x2302
  sub 4 (the samples as REAL64, then their CRC-32, checked as the live
  :class:`feedrig.rig.Rig` checks it).

Values are decoded with the drive's EDS through canopen's object dictionary; the names and
bits with :mod:`feedrig.links.can_protocol`'s tables. The result is the live run's
:class:`~feedrig.rig.Trace`, bit for bit. A log with no trace read-back, or with part of a
trace missing, is a :class:`~feedrig.recorded.ReplayError` (exit 2), never a shorter trace.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator

import numpy as np

from feedrig.gains import GENE_NAMES
from feedrig.links.can_protocol import LIMIT_NAMES, MOVE_KINDS, TRACE_STATES, fault_name
from feedrig.recorded import RecordedRun, ReplayError
from feedrig.rig import Trace, crc32_f64

__all__ = ["SdoTransfer", "SdoSniffer", "read_candump_log", "runs_from_frames"]

#: the trace read-out object and its window / data subs (can_link.CanLink.read_trace)
TRACE_READ = 0x2302
#: the test-move arguments 0x2200 sub -> the name in the trace's metadata (sub 1 is the kind)
_MOVE_SUBS = {2: "amplitude_m", 3: "frequency_hz", 4: "v_max_m_s", 5: "a_max_m_s2", 6: "duration_s",
              7: "j_max_m_s3"}


@dataclass
class SdoTransfer:
    """One SDO transfer the server confirmed: ``write`` (a download) or a read (an upload)."""

    node: int
    write: bool
    index: int
    sub: int
    data: bytes


@dataclass
class _Pending:
    write: bool
    index: int
    sub: int
    buf: bytearray = field(default_factory=bytearray)
    block: bool = False  # a block upload
    in_segments: bool = False  # the server's block segments are coming
    seg: dict[int, bytes] = field(default_factory=dict)
    last_seq: int | None = None
    got_last: bool = False
    done: bool = False  # the last download segment sent: the server's answer confirms


class SdoSniffer:
    """Follows the SDO frames of the nodes on a bus as a third party (CiA 301) and returns the
    confirmed transfers; an abort from either side, or a frame out of place, drops the
    transfer in progress (the host asks again, and that transfer is taken)."""

    def __init__(self) -> None:
        self._pending: dict[int, _Pending | None] = {}

    def feed(self, can_id: int, data: bytes) -> SdoTransfer | None:
        if 0x601 <= can_id <= 0x67F:
            return self._client(can_id - 0x600, bytes(data).ljust(8, b"\0"))
        if 0x581 <= can_id <= 0x5FF:
            return self._server(can_id - 0x580, bytes(data).ljust(8, b"\0"))
        return None

    def _client(self, node: int, d: bytes) -> SdoTransfer | None:
        ccs, b0 = d[0] >> 5, d[0]
        p = self._pending.get(node)
        index, sub = d[1] | d[2] << 8, d[3]
        if ccs == 4:  # abort
            self._pending[node] = None
        elif ccs == 1:  # initiate download
            t = _Pending(True, index, sub)
            if b0 & 0x02:  # expedited
                n = (b0 >> 2) & 3 if b0 & 0x01 else 0
                t.buf += d[4:8 - n]
                t.done = True
            self._pending[node] = t
        elif ccs == 0 and p is not None and p.write and not p.done:  # download segment
            n = (b0 >> 1) & 7
            p.buf += d[1:8 - n]
            p.done = bool(b0 & 0x01)
        elif ccs == 2:  # initiate upload
            self._pending[node] = _Pending(False, index, sub)
        elif ccs == 5:
            cs = b0 & 0x03
            if cs == 0:  # initiate block upload
                self._pending[node] = _Pending(False, index, sub, block=True)
            elif p is not None and p.block and cs == 3:  # start: the first block comes
                p.in_segments, p.seg, p.last_seq = True, {}, None
            elif p is not None and p.block and cs == 2:  # acknowledgement of a block
                ackseq = d[1]
                for s in range(1, ackseq + 1):
                    if s not in p.seg:
                        self._pending[node] = None
                        return None
                    p.buf += p.seg[s]
                p.got_last = p.last_seq is not None and p.last_seq <= ackseq
                p.in_segments, p.seg, p.last_seq = not p.got_last, {}, None
            elif p is not None and p.block and cs == 1 and p.done:  # end confirmed
                self._pending[node] = None
                return SdoTransfer(node, False, p.index, p.sub, bytes(p.buf))
        return None

    def _server(self, node: int, d: bytes) -> SdoTransfer | None:
        p = self._pending.get(node)
        if p is None:
            return None
        b0 = d[0]
        if p.block and p.in_segments:
            seq = b0 & 0x7F
            if seq == 0:  # 0x80: an abort, not a segment
                self._pending[node] = None
                return None
            p.seg[seq] = d[1:8]
            if b0 & 0x80:
                p.last_seq = seq
            return None
        scs = b0 >> 5
        if scs == 4:  # abort
            self._pending[node] = None
            return None
        if p.write:
            if (scs == 3 or scs == 1) and p.done:  # initiate / segment response to the last part
                self._pending[node] = None
                return SdoTransfer(node, True, p.index, p.sub, bytes(p.buf))
            return None
        if p.block:
            if scs == 6 and b0 & 0x03 == 1 and p.got_last:  # end of the block upload
                n = (b0 >> 2) & 7
                if n:
                    del p.buf[-n:]
                p.done = True
            return None
        if scs == 2:  # initiate upload response
            if b0 & 0x02:
                n = (b0 >> 2) & 3 if b0 & 0x01 else 0
                self._pending[node] = None
                return SdoTransfer(node, False, p.index, p.sub, d[4:8 - n])
            return None
        if scs == 0:  # upload segment
            n = (b0 >> 1) & 7
            p.buf += d[1:8 - n]
            if b0 & 0x01:
                self._pending[node] = None
                return SdoTransfer(node, False, p.index, p.sub, bytes(p.buf))
        return None


class _CanRun:
    """One run's state while the log is read (see the module's text)."""

    def __init__(self, node: int, channel: str, test: dict[str, Any], params: dict[str, float]) -> None:
        self.node, self.channel, self.test, self.params = node, channel, dict(test), dict(params)
        self.info: dict[int, int] | None = None
        self.status: dict[int, int] | None = None
        self.tick_s: float | None = None
        self.chunks: dict[int, dict[int, np.ndarray]] = {}
        self.bad = 0

    def where(self) -> str:
        return f"{self.channel} node {self.node}"

    def trace(self, signal_names: dict[int, str]) -> Trace:
        assert self.info is not None and self.tick_s is not None
        v = self.info
        n = int(v[3])
        names = [signal_names.get(v.get(8 + c, 0), "?") for c in range(int(v[2]))]
        data: dict[str, np.ndarray] = {}
        for ci, name in enumerate(names):
            out = np.empty(n, dtype=np.float64)
            have = np.zeros(n, dtype=bool)
            for first, s in sorted(self.chunks.get(ci, {}).items()):
                end = min(n, first + len(s))
                out[first:end] = s[:end - first]
                have[first:end] = True
            if not have.all():
                missing = int(np.count_nonzero(~have))
                raise ReplayError(f"replay: the recording of the run on {self.where()} lacks {missing} of {n} "
                                  f"samples of channel {name} (a capture cut short, or frames lost)")
            data[name] = out
        tick_s = _host_tick_s(self.tick_s)
        st = self.status or {}
        faults_bits, first, limits = int(st.get(2, 0)), int(st.get(3, 0)), int(st.get(4, 0))
        faults = [fault_name(i) for i in range(32) if faults_bits & (1 << i)]
        meta = {"rig": None, "rig_path": None, "rig_version": None, "link": "can (replayed)", "seed": None,
                "payload_kg": None,
                "gains": {k: self.params[k] for k in GENE_NAMES} if all(k in self.params for k in GENE_NAMES)
                else None,
                "test": dict(self.test), "tick_s": tick_s,
                "limit_events": [nm for i, nm in enumerate(LIMIT_NAMES) if limits & (1 << i)],
                "first_fault": next((fault_name(i) for i in range(32) if first == 1 << i), None),
                "can_if": self.channel, "node_id": self.node}
        return Trace(data, tick_s * int(v[7]), int(v[4]), int(v[5]), int(v[6]), meta, faults, tick_s)


def _host_tick_s(drive_tick_s: float) -> float:
    """The tick as the live host has it, 1 / tick_hz of the rig (the drive's 0x201A agrees with it
    to 1e-9, as CanLink checks at open): 1 / the whole tick rate when that is what it is."""
    hz = round(1.0 / drive_tick_s)
    cand = 1.0 / float(hz)
    return cand if hz > 0 and abs(cand * (1.0 / drive_tick_s) - 1.0) <= 1e-9 else float(drive_tick_s)


def runs_from_frames(frames: Iterable[tuple[int, bytes, str]]) -> tuple[list[RecordedRun], int]:
    """The whole runs of a sequence of (CAN id, data, interface) frames, and the frames read."""
    import canopen

    from feedrig import _native, resources

    params = {int(d["id"]): str(d["name"]) for d in _native.param_table()}
    signal_names = {i + 1: str(nm) for i, nm in enumerate(_native.signal_names())}
    kinds = {v: k for k, v in MOVE_KINDS.items()}
    od = canopen.objectdictionary.import_od(str(resources.eds_path()))
    sniffer = SdoSniffer()
    per_node: dict[int, dict[str, Any]] = {}
    runs: list[_CanRun] = []
    n_frames = 0
    for can_id, data, channel in frames:
        n_frames += 1
        t = sniffer.feed(can_id, data)
        if t is None:
            continue
        st = per_node.setdefault(t.node, {"staged": {}, "params": {}, "test": {}, "regs": {}, "run": None,
                                          "window": {}})
        try:
            obj = od[t.index]
            var = obj if isinstance(obj, canopen.objectdictionary.ODVariable) else obj[t.sub]
            value = var.decode_raw(t.data) if not (t.index == TRACE_READ and t.sub == 4) else t.data
        except Exception:  # noqa: BLE001 - an object not in the EDS, a value of another length
            continue
        idx, sub = t.index, t.sub
        if t.write:
            if idx == 0x2100 and sub == 1:  # open (1) or abandon (0) a parameter transaction
                st["staged"] = {}
            elif idx == 0x2100 and sub == 2 and value:
                st["params"].update(st["staged"])
                st["staged"] = {}
            elif 0x2000 < idx < 0x2100 and (idx - 0x2000) in params:
                st["staged"][params[idx - 0x2000]] = float(value)
            elif idx == 0x2200 and sub == 1:
                st["test"] = {"kind": kinds.get(int(value), f"kind {value}")}
            elif idx == 0x2200 and sub in _MOVE_SUBS:
                st["test"][_MOVE_SUBS[sub]] = float(value)
            elif idx == 0x2300 and sub == 13 and value:  # the trace armed: a new run
                st["run"] = _CanRun(t.node, channel, {}, st["params"])
                st["window"] = {}
            elif idx == TRACE_READ and sub in (1, 2, 3):
                st["window"][sub] = int(value)
            continue
        if idx == TRACE_READ and sub == 4:
            run = st["run"]
            w = st["window"]
            if run is None or not all(k in w for k in (1, 2, 3)):
                continue
            regs = st["regs"]
            if run.info is None:  # the first window: the capture and the status the host read before it
                info, status = regs.get(0x2301), regs.get(0x2400)
                if info is None or 0x201A not in regs or int(info.get(1, 0)) != TRACE_STATES.index("done"):
                    continue
                run.info, run.status, run.tick_s = dict(info), dict(status or {}), float(regs[0x201A][0])
                run.test = _test_record(st["test"])
                runs.append(run)
            raw = bytes(value)
            count = w[3]
            if len(raw) != 8 * count + 4:
                run.bad += 1
                continue
            samples = np.frombuffer(raw[:-4], dtype="<f8").astype(np.float64)
            if crc32_f64(samples) != int.from_bytes(raw[-4:], "little"):
                run.bad += 1  # the live Rig re-requests such a window; a good copy may follow
                continue
            run.chunks.setdefault(w[1], {})[w[2]] = samples
        else:
            st["regs"].setdefault(idx, {})[sub] = value
    return [RecordedRun(r.trace(signal_names), r.where(), dict(r.test), n_frames, dict(r.params)) for r in runs], \
        n_frames


def _test_record(test: dict[str, Any]) -> dict[str, Any]:
    """The test as the live trace's metadata has it: kind, amplitude, duration and the arguments
    the move has (those it sent as 0 it does not have)."""
    out: dict[str, Any] = {k: test[k] for k in ("kind", "amplitude_m", "duration_s") if k in test}
    for k in ("frequency_hz", "v_max_m_s", "a_max_m_s2", "j_max_m_s3"):
        if test.get(k):
            out[k] = test[k]
    return out


def _frames(path: Path) -> Iterator[tuple[int, bytes, str]]:
    import can

    try:
        reader = can.io.CanutilsLogReader(str(path))
        for msg in reader:
            if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
                continue
            yield int(msg.arbitration_id), bytes(msg.data), str(msg.channel or "")
    except (ValueError, IndexError) as e:
        raise ReplayError(f"replay: {path} is not a candump -L log python-can can read: {e}") from None


def read_candump_log(path: str | os.PathLike[str]) -> list[RecordedRun]:
    """The whole runs of a ``candump -L`` log (see the module's text); ReplayError when it holds
    no trace read-back or a trace only in part."""
    p = Path(path)
    runs, n_frames = runs_from_frames(_frames(p))
    if not runs:
        raise ReplayError(f"replay: {path}: no trace read-back in {n_frames} CAN frames (no SDO block upload of "
                          f"0x{TRACE_READ:04X} sub 4 after a finished capture): record the run itself, "
                          "--record FILE on --link can, or candump -L on its bus while it runs")
    return runs
