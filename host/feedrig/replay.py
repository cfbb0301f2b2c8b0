"""Reading a recorded split-link run back: ``feedrig replay FILE``.

An LCM event log (``--record FILE`` on ``--link lcm``, or what ``lcm-logger`` captured on the
drive link's URL) holds the host's requests and the drive's answers. The trace of each run
is rebuilt from the drive's own ``TRACE_INFO`` (channels, samples, first tick, decimation)
and ``TRACE_CHUNK`` messages (the samples as float64, each chunk checked against the
CRC-32 the drive sent, as the live :class:`feedrig.rig.Rig` checks it), its faults from the
last ``DRIVE_STATUS`` before it, its test from ``TEST_MOVE``, its gains from ``PARAM_WRITE``
and its rig from ``RIG_INFO``: the same :class:`~feedrig.rig.Trace`, bit for bit, as the live
run returned (tests/host/test_record_replay.py).

A recording that does not hold a whole trace (a capture cut short, a chunk missing or
corrupt) is an error naming what is missing, never a shorter trace.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from feedrig.rig import Trace

__all__ = ["ReplayError", "RecordedRun", "read_recording", "read_lcm_log", "recording_format", "LCM_LOG_MAGIC"]

#: the first four bytes of every event of an LCM log (big-endian)
LCM_LOG_MAGIC = 0xEDA1DA01

#: drive-link channel suffix -> lcm-gen type name (lcm_link.py publishes and subscribes these)
_SUFFIX_TYPES = {
    "PARAM_WRITE": "lcmt_param_write", "PARAM_ACK": "lcmt_param_ack", "PARAM_VALUES": "lcmt_param_values",
    "DRIVE_COMMAND": "lcmt_drive_command", "DRIVE_ACK": "lcmt_drive_ack", "DRIVE_STATUS": "lcmt_drive_status",
    "TRACE_ARM": "lcmt_trace_arm", "TEST_MOVE": "lcmt_test_move", "TRACE_INFO": "lcmt_trace_info",
    "TRACE_REQUEST": "lcmt_trace_request", "TRACE_CHUNK": "lcmt_trace_chunk", "SIM_CONTROL": "lcmt_sim_control",
    "SIM_REPLY": "lcmt_sim_reply", "RIG_INFO": "lcmt_rig_info", "SENSORS": "lcmt_sensors",
    "ACTUATION": "lcmt_actuation",
}
_GAIN_NAMES = ("ki", "ti_s", "kv", "tv_s", "kp")


class ReplayError(ValueError):
    """A recording that cannot be read back whole (exit 2: bad input)."""


@dataclass
class RecordedRun:
    """One run of a recording: its trace and what the log says about it."""

    trace: Trace
    prefix: str
    test: dict[str, Any]
    events: int = 0
    params: dict[str, float] = field(default_factory=dict)


def recording_format(path: str | os.PathLike[str]) -> str:
    """'lcm' (an LCM event log) or 'candump' (a ``candump -L`` text log); ReplayError otherwise."""
    p = Path(path)
    try:
        with open(p, "rb") as f:
            head = f.read(64)
    except OSError as e:
        raise ReplayError(f"replay: cannot read {path}: {e.strerror or e}") from None
    if len(head) >= 4 and struct.unpack(">I", head[:4])[0] == LCM_LOG_MAGIC:
        return "lcm"
    if head.startswith(b"("):
        return "candump"
    raise ReplayError(f"replay: {path} is neither an LCM event log (lcm-logger, --record on --link lcm) "
                      "nor a candump -L log")


def read_recording(path: str | os.PathLike[str]) -> list[RecordedRun]:
    """Every whole run of a recording, in order (ReplayError when it holds none)."""
    fmt = recording_format(path)
    if fmt == "lcm":
        return read_lcm_log(path)
    raise ReplayError(f"replay: {path}: a candump -L log; replaying a CAN recording into a trace is not "
                      "supported yet (decode it with cantools decode and the project's DBC, docs/field-tools.md)")


def _events(path: Path) -> Iterator[tuple[int, str, bytes]]:
    import lcm

    try:
        log = lcm.EventLog(str(path), "r")
    except (OSError, ValueError) as e:
        raise ReplayError(f"replay: cannot open {path} as an LCM log: {e}") from None
    try:
        for ev in log:
            yield int(ev.timestamp), str(ev.channel), bytes(ev.data)
    finally:
        log.close()


class _Run:
    def __init__(self, info: Any, status: Any, test: dict[str, Any], params: dict[str, float],
                 rig: Any, prefix: str) -> None:
        self.info, self.status, self.test, self.params, self.rig, self.prefix = info, status, test, params, rig, prefix
        self.chunks: dict[int, dict[int, np.ndarray]] = {}
        self.bad = 0

    def add(self, c: Any) -> None:
        from feedrig.rig import crc32_f64

        if int(c.code) != 0:
            return
        s = np.asarray(c.samples, dtype=np.float64)
        if len(s) != int(c.count) or crc32_f64(s) != int(c.crc32):
            self.bad += 1  # the live Rig re-requests such a chunk; a good copy may follow
            return
        self.chunks.setdefault(int(c.channel), {})[int(c.first)] = s

    def trace(self) -> Trace:
        info = self.info
        n = int(info.n_samples)
        names = list(info.channel)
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
                raise ReplayError(f"replay: the recording of the run on prefix {self.prefix} lacks {missing} of "
                                  f"{n} samples of channel {name} (a capture cut short, or chunks lost)")
            data[name] = out
        tick_s = 1.0 / float(self.rig.tick_hz) if self.rig is not None and self.rig.tick_hz > 0 else float(info.tick_s)
        decim = int(info.decimation)
        faults = list(self.status.fault_names) if self.status is not None else []
        meta = {"rig": self.rig.name if self.rig is not None else None,
                "rig_path": self.rig.path if self.rig is not None else None,
                "rig_version": int(self.rig.version) if self.rig is not None else None,
                "link": "lcm (replayed)", "seed": int(self.rig.seed) if self.rig is not None else None,
                "payload_kg": float(self.rig.payload_kg) if self.rig is not None else None,
                "gains": {k: self.params[k] for k in _GAIN_NAMES} if all(k in self.params for k in _GAIN_NAMES)
                else None,
                "test": dict(self.test), "tick_s": tick_s,
                "limit_events": list(self.status.limit_names) if self.status is not None else [],
                "first_fault": (self.status.first_fault or None) if self.status is not None else None}
        return Trace(data, tick_s * decim, int(info.first_tick), int(info.trigger_tick), int(info.pre_trigger),
                     meta, faults, tick_s)


def read_lcm_log(path: str | os.PathLike[str]) -> list[RecordedRun]:
    """The whole runs of an LCM event log (see the module's text)."""
    from feedrig.links.lcm_link import load_types, move_kinds

    t = load_types()
    kinds = {v: k for k, v in move_kinds(t).items()}  # lcmt_test_move.kind -> name, from the .lcm file
    types = {suffix: getattr(t, name) for suffix, name in _SUFFIX_TYPES.items()}
    p = Path(path)
    per_prefix: dict[str, dict[str, Any]] = {}
    runs: list[tuple[_Run, int]] = []
    n_events = 0
    for _ts, channel, data in _events(p):
        n_events += 1
        suffix = next((s for s in _SUFFIX_TYPES if channel.endswith(s)), None)
        if suffix is None:
            continue
        prefix = channel[: -len(suffix)]
        try:
            msg = types[suffix].decode(data)
        except Exception:
            continue  # another program's message on a look-alike channel
        st = per_prefix.setdefault(prefix, {"params": {}, "test": {}, "status": None, "rig": None, "run": None})
        if suffix == "RIG_INFO":
            st["rig"] = msg
        elif suffix == "PARAM_WRITE":
            st["params"].update({str(k): float(v) for k, v in zip(msg.name, msg.value)})
        elif suffix == "TEST_MOVE":
            st["test"] = {"kind": kinds.get(int(msg.kind), f"kind {msg.kind}"),
                          "amplitude_m": float(msg.amplitude_m), "duration_s": float(msg.duration_s)}
            for k in ("frequency_hz", "v_max_m_s", "a_max_m_s2", "j_max_m_s3"):
                if getattr(msg, k):
                    st["test"][k] = float(getattr(msg, k))
        elif suffix == "TRACE_ARM":
            st["run"] = None  # a new capture: the previous run's chunks are done
        elif suffix == "DRIVE_STATUS" and int(msg.request_id) > 0:
            st["status"] = msg
        elif suffix == "TRACE_INFO" and msg.state == "done" and int(msg.n_samples) > 0:
            cur = st["run"]
            same = cur is not None and not cur.chunks and _same_info(cur.info, msg)
            if not same:
                st["run"] = _Run(msg, st["status"], st["test"], dict(st["params"]), st["rig"], prefix)
                runs.append((st["run"], n_events))
        elif suffix == "TRACE_CHUNK" and st["run"] is not None:
            st["run"].add(msg)
    if not runs:
        raise ReplayError(f"replay: {path}: no run with a whole trace in {n_events} events (a recording of the drive "
                          "link of a run: --record FILE on --link lcm, or lcm-logger on the drive link's URL)")
    return [RecordedRun(r.trace(), r.prefix, dict(r.test), n_events, dict(r.params)) for r, _ in runs]


def _same_info(a: Any, b: Any) -> bool:
    return (list(a.channel) == list(b.channel) and int(a.n_samples) == int(b.n_samples)
            and int(a.first_tick) == int(b.first_tick) and int(a.decimation) == int(b.decimation))
