"""The CAN link: firmware and plant as two CANopen nodes on a SocketCAN bus.

:class:`CanLink` implements :class:`feedrig.links.base.Link` with the ``canopen``
package (SDO, PDO, NMT, EMCY, :class:`canopen.BaseNode402`) over ``python-can``'s
SocketCAN interface, and encodes the simulator-control frames of its own with
``cantools`` from the DBC (transport/can/feedrig.dbc): no frame is
packed by hand here.

By default it starts its own ``feedrig-fw --link can`` + ``feedrig-plant --link
can`` pair (the same programs of the build as the LCM link; ``feedrig-can-fw`` /
``feedrig-can-plant`` are built too, as the CAN ports alone) on ``can_if`` (default vcan0) and stops them on :meth:`CanLink.close`; with
``attach=True`` it talks to a pair already on the bus (``feedrig rig up --link
can``). Bus layout and objects: docs/can.md, the EDS
(firmware/port/canopen/feedrig-drive.eds) and the DBC. ``can_mode="classic"``
runs the pair with ``--can-mode classic`` (a classic bus, MTU 16: the plant-link
PDOs and SIM_STATUS as numbered 8-byte segments, transport/can/feedrig-classic.dbc),
and this side reassembles SIM_STATUS from its segments.

Every call has a timeout; refusals come back as ``{"code", "param", "reason"}``
naming the field, its range and the SDO abort code; a lost process, a silent
node, an aborted run or a drive fault raise :class:`~feedrig.rig.LinkError` or
are reported in :meth:`status` (``emcy``: the drive's emergency messages).
"""

from __future__ import annotations

import logging
import math
import os
import queue
import struct
import threading
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from feedrig import resources
from feedrig.errors import LinkError
from feedrig.links import procs
from feedrig.links.can_pair import CAN_MODES, CanProcessPair, program, recorded_can_mode
from feedrig.links.base import STATUS_KEYS, Refusal, TraceChunk, refusal
from feedrig.links.can_protocol import (CAUSES, FR_E_ARG, FR_E_NAN, FR_E_NOT_INTEGER, FR_E_RANGE, FR_E_STATE,
                                        FR_E_UNKNOWN, INJECT, LIMIT_NAMES, MODE_TEST_MOVE, MOVE_KINDS,
                                        RANGE_ABORTS, SIM_STATUS_TEXT, STATES, STRERROR, StatusSegments,
                                        TRACE_STATES, abort_text, emcy_text, fault_name, param_reason,
                                        transient_abort)

log = logging.getLogger(__name__)

__all__ = ["CanLink", "EDS_PATH", "DBC_PATH", "DBC_CLASSIC_PATH", "CAN_MODES", "abort_text", "emcy_text",
           "can_available"]

EDS_PATH = resources.eds_path()
DBC_PATH = resources.dbc_path()
#: the segment frames of a classic bus (--can-mode classic)
DBC_CLASSIC_PATH = DBC_PATH.with_name("feedrig-classic.dbc")

def can_available(ifname: str = "vcan0") -> bool:
    """Whether this machine has the SocketCAN interface up (else: scripts/can-vm.sh)."""
    try:
        return (int(Path(f"/sys/class/net/{ifname}/flags").read_text(), 16) & 1) == 1
    except (OSError, ValueError):
        return False


def _param_table() -> dict[str, dict[str, Any]]:
    from feedrig import _native

    return {d["name"]: d for d in _native.param_table()}


def _signal_ids() -> dict[str, int]:
    from feedrig import _native

    return {name: i + 1 for i, name in enumerate(_native.signal_names())}


#: the objects a resynchronisation reads in turn (read-only, expedited, always there): device
#: type and the identity record. Each attempt asks for another, so a late answer to the one
#: before is told apart (canopen checks the index and sub of an upload's answer).
_RESYNC_PROBES = ((0x1000, 0), (0x1018, 1), (0x1018, 2), (0x1018, 3), (0x1018, 4))
#: the pause after a failed resynchronisation attempt [s]: answers still on their way come in
#: meanwhile, and canopen drops what is queued when it sends the next request
RESYNC_PAUSE_S = 0.1

class CanLink:
    """The CAN link (see the module doc). Options: ``can_if``, ``node_id``, ``plant_node``,
    ``attach``, ``timeout_s`` (per request), ``fw_tick_timeout_ms``, ``plant_tick_timeout_ms``,
    ``plant_heartbeat_ms``, ``fw_sdo_timeout_ms``, ``log_dir``, ``can_mode``, ``drive_params``
    (the drive's parameter file to keep, derived from the rig when missing; default: the pair's
    own, removed when it stops).

    ``can_mode``: ``"fd"`` (default: each plant-link PDO one CAN FD frame) or ``"classic"``
    (``--can-mode classic`` on the programs it starts; SIM_STATUS is then reassembled from its
    seven classic segments). Attached and not given: the mode ``feedrig rig up`` recorded for
    the pair on ``can_if`` (its state file), else ``"fd"``.

    ``fw_sdo_timeout_ms``: how long the drive it starts waits for this client's next SDO frame
    (a block's acknowledgement) before aborting the transfer (0x05040000); by default
    ``timeout_s``, so that server and client give up alike (a drive that is attached to keeps its
    own, 5 s unless started otherwise)."""

    name = "can"

    def __init__(self, rig_path: Path, *, payload_kg: float | None = None, seed: int = 0, can_if: str = "vcan0",
                 node_id: int = 1, plant_node: int = 2, attach: bool = False, timeout_s: float = 5.0,
                 fw_tick_timeout_ms: float | None = None, plant_tick_timeout_ms: float | None = None,
                 plant_heartbeat_ms: float | None = None, log_dir: str | os.PathLike[str] | None = None,
                 fw_sdo_timeout_ms: float | None = None, can_mode: str | None = None,
                 drive_params: str | os.PathLike[str] | None = None,
                 feedback_timeout_ms: float | None = None, realtime_hz: float | None = None,
                 rt_priority: int = 0, rt: procs.RealtimeOptions | None = None, sync: str = "own",
                 sync_period_us: float | None = None) -> None:
        import can
        import canopen
        import cantools

        from feedrig import _native

        for n, v in (("node_id", node_id), ("plant_node", plant_node)):
            if not (isinstance(v, int) and 1 <= v <= 127):
                raise ValueError(f"{n} must be a CANopen node id in [1, 127] (got {v!r})")
        if node_id == plant_node:
            raise ValueError(f"node_id and plant_node must differ (both {node_id})")
        if can_mode is None:  # fd; attached: the mode `feedrig rig up` recorded for the pair on can_if
            can_mode = recorded_can_mode(can_if) if attach else "fd"
        if sync not in ("own", "external"):
            raise ValueError(f"sync must be own or external (got {sync!r})")
        if can_mode not in CAN_MODES:
            raise ValueError(f"can_mode must be one of {', '.join(CAN_MODES)} (got {can_mode!r})")
        self.can_mode = can_mode
        if not (0 < timeout_s <= 600):
            raise ValueError(f"timeout_s must be in (0, 600] s (got {timeout_s!r})")
        if fw_sdo_timeout_ms is None:  # the server waits as long as this client does
            fw_sdo_timeout_ms = max(1.0, float(timeout_s) * 1000.0)
        elif not (1 <= fw_sdo_timeout_ms <= 600000):
            raise ValueError(f"fw_sdo_timeout_ms must be in [1, 600000] ms (got {fw_sdo_timeout_ms!r})")
        self.rig_path = Path(rig_path)
        self.can_if = can_if
        self.node_id = node_id
        self.plant_node = plant_node
        self.timeout_s = float(timeout_s)
        self._plant_tick_timeout_s = (plant_tick_timeout_ms or 2000.0) / 1000.0
        self._info = dict(_native.rig_info(str(rig_path), payload_kg))
        self._info["link"] = "can"
        self._params = _param_table()
        self._signals = _signal_ids()
        self._db = cantools.database.load_file(str(DBC_PATH))
        self._segments = (StatusSegments(self._db, cantools.database.load_file(str(DBC_CLASSIC_PATH)))
                          if can_mode == "classic" else None)
        self._seq = 0
        self._replies: queue.Queue[dict[str, Any]] = queue.Queue()
        self._sim_status: queue.Queue[dict[str, Any]] = queue.Queue()
        self.emcy: list[dict[str, Any]] = []
        self._lock = threading.Lock()
        self._plant_hb = 0.0
        self._bootups = 0  # boot-up messages of the drive seen (NMT reset node, a restart)
        self._closed = False
        self.last_abort = 0
        self._probe = 0  # the next of _RESYNC_PROBES
        self._pause = time.sleep  # between resynchronisation attempts (a test's fake drive replaces it)
        self.pair: CanProcessPair | None = None
        if not can_available(can_if):
            raise LinkError(f"can: no SocketCAN interface {can_if} up on this machine (this kernel may have no CAN "
                            "support: run the command inside scripts/can-vm.sh, see docs/can-vm.md)")
        if not attach:
            self.pair = CanProcessPair(self.rig_path, can_if, payload_kg, int(seed), node_id, plant_node,
                                       fw_tick_timeout_ms, plant_tick_timeout_ms, plant_heartbeat_ms,
                                       Path(log_dir) if log_dir else None,
                                       fw_sdo_timeout_ms=float(fw_sdo_timeout_ms), can_mode=can_mode,
                                       drive_params=Path(drive_params) if drive_params is not None else None,
                                       feedback_timeout_ms=feedback_timeout_ms, realtime_hz=realtime_hz,
                                       rt_priority=int(rt_priority), rt=rt, sync=sync,
                                       sync_period_us=sync_period_us)
            self.pair.start()
        n = node_id
        filters = [{"can_id": i, "can_mask": 0x7FF, "extended": False}
                   for i in (0x080 + n, 0x280 + n, 0x580 + n, 0x700 + n, 0x700 + plant_node, 0x6D1, 0x6D2)]
        self.network = canopen.Network()
        try:
            self.network.connect(interface="socketcan", channel=can_if, fd=can_mode == "fd", can_filters=filters)
        except (OSError, can.CanError) as e:
            self._stop_pair()
            raise LinkError(f"can: cannot open {can_if}: {e}") from None
        try:
            self._setup(canopen)
        except BaseException:
            self.close()
            raise

    # ---- set-up ---------------------------------------------------------------------------

    def _setup(self, canopen: Any) -> None:
        self.network.subscribe(0x6D1, self._on_sim_reply)
        self.network.subscribe(0x6D2, self._on_sim_status)
        self.network.subscribe(0x700 + self.plant_node, self._on_plant_heartbeat)
        node = canopen.BaseNode402(self.node_id, str(EDS_PATH))
        self.network.add_node(node)
        node.sdo.RESPONSE_TIMEOUT = self.timeout_s
        # one attempt per request: a drive that does not answer within timeout_s raises
        # SdoCommunicationError (canopen counts MAX_RETRIES down to 0, so 0 would never raise)
        node.sdo.MAX_RETRIES = 1
        node.emcy.add_callback(self._on_emcy)
        node.nmt.add_heartbeat_callback(self._on_drive_heartbeat)
        self.node = node
        deadline = time.monotonic() + max(self.timeout_s, 10.0)
        while True:  # the drive's heartbeat (the processes may still be starting)
            try:
                node.nmt.wait_for_heartbeat(timeout=0.5)
                break
            except canopen.nmt.NmtError:
                if self.pair is not None:
                    self.pair.check("waiting for the drive's heartbeat")
                if time.monotonic() > deadline:
                    raise LinkError(f"can: no heartbeat from drive node {self.node_id} on {self.can_if} "
                                    f"within {max(self.timeout_s, 10.0):g} s") from None
        while self._plant_hb == 0.0:
            if self.pair is not None:
                self.pair.check("waiting for the plant's heartbeat")
            if time.monotonic() > deadline:
                raise LinkError(f"can: no heartbeat from plant node {self.plant_node} on {self.can_if}")
            time.sleep(0.02)
        # the drive's PDOs as its EDS gives them (CiA 402 defaults): controlword + mode in RPDO2,
        # statusword + mode display in TPDO2 (on change); subscribed before NMT start, so the
        # statusword the drive sends on entering OPERATIONAL is the one BaseNode402 reads
        node.tpdo.read(from_od=True)
        node.rpdo.read(from_od=True)
        node.setup_402_state_machine(read_pdos=False)
        self._sdo_write(0x6060, 0, MODE_TEST_MOVE, "mode")
        node.rpdo_pointers[0x6060].raw = MODE_TEST_MOVE  # RPDO2 carries the mode beside the controlword
        self._start_operational()
        tick_s = self._sdo_read(0x201A, 0)
        if abs(tick_s * float(self._info["tick_hz"]) - 1.0) > 1e-9:
            raise LinkError(f"can: the drive runs tick_s {tick_s:g} s but rig {self._info['name']} asks for "
                            f"{1.0 / float(self._info['tick_hz']):g} s (another rig's drive on {self.can_if}?)")

    # ---- callbacks (the canopen notifier thread) ---------------------------------------------

    def _on_sim_reply(self, can_id: int, data: bytearray, timestamp: float) -> None:
        try:
            self._replies.put(self._db.decode_message(can_id, bytes(data), decode_choices=False))
        except Exception:  # noqa: BLE001 - a malformed frame is counted by nobody else
            pass

    def _on_sim_status(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if self._segments is not None:  # classic: one of seven segments
            whole = self._segments.feed(bytes(data))
            if whole is not None:
                self._sim_status.put(whole)
            return
        try:
            self._sim_status.put(self._db.decode_message(can_id, bytes(data), decode_choices=False))
        except Exception:  # noqa: BLE001
            pass

    def _on_drive_heartbeat(self, state: int) -> None:
        if state == 0:
            self._bootups += 1

    def _on_plant_heartbeat(self, can_id: int, data: bytearray, timestamp: float) -> None:
        self._plant_hb = time.monotonic()

    def _on_emcy(self, err: Any) -> None:
        data = bytes(err.data) if err.data is not None else b""
        cause = data[1] if len(data) > 1 else 0
        tick = int.from_bytes(data[2:5], "little") if len(data) >= 5 else 0
        e = {"code": f"0x{err.code:04X}", "register": err.register, "fault_bit": data[0] if data else 0xFF,
             "cause": CAUSES.get(cause, str(cause)), "tick": tick, "text": emcy_text(err.code, cause),
             "time": err.timestamp}
        with self._lock:
            self.emcy.append(e)
            del self.emcy[:-64]

    # ---- SDO helpers ------------------------------------------------------------------------------

    def _var(self, index: int, sub: int) -> Any:
        obj = self.node.sdo[index]
        return obj[sub] if sub or not hasattr(obj, "raw") else obj

    def _sdo_read(self, index: int, sub: int) -> Any:
        import canopen

        self._alive(f"reading 0x{index:04X}:{sub}")
        try:
            return self._var(index, sub).raw
        except canopen.SdoAbortedError as e:
            raise LinkError(f"can: reading 0x{index:04X} sub {sub}: {abort_text(e.code)}") from None
        except canopen.SdoCommunicationError as e:
            self._alive(f"reading 0x{index:04X}:{sub}")
            raise LinkError(f"can: drive node {self.node_id} did not answer reading 0x{index:04X} sub {sub}: "
                            f"{e}") from None

    def _sdo_write(self, index: int, sub: int, value: Any, what: str) -> int:
        """0, or the SDO abort code (LinkError when the drive does not answer)."""
        import canopen

        self._alive(what)
        try:
            self._var(index, sub).raw = value
            return 0
        except canopen.SdoAbortedError as e:
            return int(e.code)
        except canopen.SdoCommunicationError as e:
            self._alive(what)
            raise LinkError(f"can: drive node {self.node_id} did not answer writing 0x{index:04X} sub {sub} "
                            f"({what}): {e}") from None

    def _sdo_download_raw(self, index: int, sub: int, data: bytes, what: str) -> int:
        import canopen

        self._alive(what)
        try:
            self.node.sdo.download(index, sub, data)
            return 0
        except canopen.SdoAbortedError as e:
            return int(e.code)
        except canopen.SdoCommunicationError as e:
            raise LinkError(f"can: drive node {self.node_id} did not answer writing 0x{index:04X} ({what}): {e}") from None

    def _last_refusal(self) -> tuple[int, int, float]:
        return (int(self._sdo_read(0x2101, 1)), int(self._sdo_read(0x2101, 2)), float(self._sdo_read(0x2101, 3)))

    def _alive(self, doing: str) -> None:
        if self._closed:
            raise LinkError("can: the link is closed")
        if self.pair is not None:
            self.pair.check(doing)

    # ---- refusals ------------------------------------------------------------------------------

    def _param_refusal(self, code: int, name: str, value: float, abort: int,
                       staged: Sequence[tuple[str, float]] = ()) -> Refusal:
        def read(n: str) -> float:  # the drive's running value of a parameter
            return float(self._sdo_read(0x2000 + self._params[n]["id"], 0))

        self.last_abort = abort
        return refusal(code, name, param_reason(self._params, code, name, value, staged, read))

    # ---- the Link protocol: drive ------------------------------------------------------------------

    def rig_info(self) -> dict[str, Any]:
        return dict(self._info)

    def read_params(self) -> dict[str, float]:
        return {name: float(self._sdo_read(0x2000 + d["id"], 0)) for name, d in self._params.items()}

    def write_params(self, values: Sequence[tuple[str, float]]) -> Refusal | None:
        values = [(str(k), float(v)) for k, v in values]
        if not values:
            return {"code": FR_E_ARG, "param": "params", "reason": "params: an empty parameter set"}
        for name, v in values:
            d = self._params.get(name)
            if d is None:
                return {"code": FR_E_UNKNOWN, "param": name, "reason": f"{name}: unknown parameter"}
            if d["integer"] and not (math.isfinite(v) and v == math.floor(v) and 0 <= v <= 0xFFFFFFFF):
                # an UNSIGNED32 object cannot carry it: the drive refuses the 8-byte value (and
                # counts the refused set); the reason is the firmware's check of the value
                code = FR_E_NOT_INTEGER if math.isfinite(v) and 0 <= v <= 0xFFFFFFFF else FR_E_RANGE
                abort = self._sdo_download_raw(0x2000 + d["id"], 0, struct.pack("<d", v), name)
                return self._param_refusal(code if not math.isnan(v) else FR_E_NAN, name, v, abort)
        if self._sdo_write(0x2100, 1, 1, "parameter transaction") != 0:
            raise LinkError("can: the drive refused to open a parameter transaction (0x2100)")
        for name, v in values:
            d = self._params[name]
            abort = self._sdo_write(0x2000 + d["id"], 0, int(v) if d["integer"] else v, name)
            if abort:
                code, _pid, _val = self._last_refusal()
                self._sdo_write(0x2100, 1, 0, "abandon")
                return self._param_refusal(code, name, v, abort)
        abort = self._sdo_write(0x2100, 2, 1, "commit")
        if abort:
            code, pid, val = self._last_refusal()
            name = next((n for n, d in self._params.items() if d["id"] == pid), "params")
            return self._param_refusal(code, name, val, abort, values)
        return None

    def store_params(self) -> Refusal | None:
        """CiA 301 0x1010 sub 1 = "save": the drive writes the parameters it runs with to its
        parameter file; NMT reset node and its next start boot with them. None, or the refusal."""
        return self._storage(0x1010, b"save", "store")

    def restore_defaults(self) -> Refusal | None:
        """CiA 301 0x1011 sub 1 = "load": the firmware defaults into the drive's parameter file;
        they apply after NMT reset node or the drive's next start. None, or the refusal."""
        return self._storage(0x1011, b"load", "restore")

    def _storage(self, index: int, signature: bytes, what: str) -> Refusal | None:
        abort = self._sdo_download_raw(index, 1, signature, what)
        if abort == 0:
            return None
        self.last_abort = abort
        why = {0x08000020: "the drive did not store (no parameter storage: started without --params, or "
                           "its file could not be written; the stored set is unchanged)",
               0x08000022: "not while a run is in progress"}.get(abort, "refused")
        return {"code": FR_E_STATE, "param": what, "reason": f"{what}: {why}; {abort_text(abort)}"}

    @property
    def boot_count(self) -> int:
        """How many boot-up messages of the drive this link has seen."""
        return self._bootups

    def reset_node(self, timeout_s: float = 10.0) -> None:
        """NMT reset node: the drive re-initialises from its stored parameters (0x1010 / 0x1011)
        and boots up again; then OPERATIONAL in the test-move mode, as at open."""
        since = self._bootups
        self._alive("reset node")
        self.node.nmt.state = "RESET"
        self.await_boot(since, timeout_s, "NMT reset node")

    def await_boot(self, since: int, timeout_s: float = 10.0, doing: str = "a restart") -> None:
        """Wait for a boot-up of the drive after `since` (boot_count before a reset or a restart
        of its process), then put it OPERATIONAL in the test-move mode, as at open."""
        deadline = time.monotonic() + timeout_s
        while self._bootups <= since:
            if time.monotonic() > deadline:
                self._alive(doing)
                raise LinkError(f"can: drive node {self.node_id} sent no boot-up within {timeout_s:g} s of {doing}")
            time.sleep(0.01)
        self._sdo_write(0x6060, 0, MODE_TEST_MOVE, "mode")
        self.node.rpdo_pointers[0x6060].raw = MODE_TEST_MOVE
        self._start_operational()

    #: the statusword TPDO's event timer [ms] (0x1801 sub 5): it also comes when nothing changes, so a
    #: link attached to a drive already OPERATIONAL (no TPDO on entering it) has its statusword too, and
    #: canopen (which takes a TPDO received twice as periodic and then waits up to 0.2 s for the next
    #: one in BaseNode402.check_statusword / op_mode) always gets one in time
    STATUS_EVENT_MS = 20

    def _start_operational(self) -> None:
        """NMT start (broadcast: drive and plant) and the drive's statusword TPDO that follows it."""
        status_pdo = self.node.tpdo_pointers[0x6041].pdo_parent
        before = status_pdo.timestamp
        abort = self._sdo_write(status_pdo.com_record.od.index, 5, self.STATUS_EVENT_MS,
                                "statusword TPDO event timer")
        if abort:
            raise LinkError(f"can: the drive refused the statusword TPDO's event timer: {abort_text(abort)}")
        self.network.nmt.state = "OPERATIONAL"
        deadline = time.monotonic() + self.timeout_s
        while status_pdo.timestamp == before:
            if time.monotonic() > deadline:
                self._alive("waiting for the statusword TPDO")
                raise LinkError(f"can: drive node {self.node_id} sent no statusword TPDO (0x{status_pdo.cob_id:03X}) "
                                f"within {self.timeout_s:g} s of NMT start")
            time.sleep(0.002)

    def _statusword(self) -> int:
        return int(self._sdo_read(0x6041, 0))

    def _controlword(self, cw: int, what: str) -> int:
        """The controlword by SDO: for the commands whose refusal matters (the test-move start)."""
        return self._sdo_write(0x6040, 0, cw, what)

    def _controlword_pdo(self, cw: int) -> None:
        """The controlword through its RPDO (with the mode), as BaseNode402 sends it."""
        self._alive("controlword")
        self.node.controlword = cw

    def enable(self) -> Refusal | None:
        sw = self._statusword()
        if sw & 0x4F == 0x08:
            return {"code": FR_E_STATE, "param": "enable", "reason": "enable: not allowed in this axis state"}
        try:
            self.node.state = "OPERATION ENABLED"
        except (RuntimeError, ValueError) as e:
            self._alive("enable")
            return {"code": FR_E_STATE, "param": "enable",
                    "reason": f"enable: the CiA 402 state machine did not reach OPERATION ENABLED ({e}; "
                              f"statusword 0x{self._statusword():04X})"}
        return None

    def disable(self) -> Refusal | None:
        self._controlword_pdo(0x0000)  # disable voltage: no state refuses it
        return None

    def clear_faults(self) -> Refusal | None:
        self._controlword_pdo(0x0000)
        self._controlword_pdo(0x0080)  # rising edge of bit 7 (transition 15)
        with self._lock:
            self.emcy.clear()
        return None

    def arm_trace(self, signals: Sequence[str], decimation: int, pre_trigger: int,
                  length: int) -> Refusal | None:
        if not 1 <= len(signals) <= 8:
            return {"code": FR_E_RANGE, "param": "channels",
                    "reason": f"channels: 1 to 8 signals, got {len(signals)}"}
        ids = []
        for s in signals:
            if s not in self._signals:
                return {"code": FR_E_UNKNOWN, "param": "channels", "reason": f"channels: unknown signal '{s}'"}
            ids.append(self._signals[s])
        why = (f"trace: length x channels must be 1..65536 samples, decimation >= 1 and pre_trigger < length "
               f"(got length {length} x {len(signals)} channels, decimation {decimation}, pre_trigger {pre_trigger})")
        if not (1 <= int(decimation) <= 0xFFFFFFFF and 0 <= int(pre_trigger) <= 0xFFFFFFFF and
                1 <= int(length) <= 0xFFFFFFFF):
            return {"code": FR_E_RANGE, "param": "trace", "reason": why}
        writes = [(1, len(ids))] + [(2 + i, ids[i] if i < len(ids) else 0) for i in range(8)] + [
            (10, int(decimation)), (11, int(pre_trigger)), (12, int(length)), (13, 1)]
        for sub, v in writes:
            abort = self._sdo_write(0x2300, sub, v, "arm_trace")
            if abort:
                self.last_abort = abort
                code = int(self._sdo_read(0x2101, 1)) if sub == 13 else FR_E_RANGE
                return {"code": code or FR_E_RANGE, "param": "trace", "reason": why}
        return None

    def start_move(self, kind: str, amplitude_m: float, duration_s: float, frequency_hz: float = 0.0,
                   v_max_m_s: float = 0.0, a_max_m_s2: float = 0.0,
                   j_max_m_s3: float = 0.0) -> Refusal | None:
        if kind not in MOVE_KINDS:
            return {"code": FR_E_ARG, "param": "move.kind", "reason": "move.kind: malformed argument"}
        hint = (" (duration_s > 0 and at least one tick, |amplitude_m| <= 10, 0 < frequency_hz <= 1e4, "
                "0 < v_max_m_s <= 1e3, 0 < a_max_m_s2 <= 1e6, S-curve 0 < j_max_m_s3 <= 1e10)")
        fields = [(1, MOVE_KINDS[kind], "kind"), (2, float(amplitude_m), "amplitude_m"),
                  (3, float(frequency_hz), "frequency_hz"), (4, float(v_max_m_s), "v_max_m_s"),
                  (5, float(a_max_m_s2), "a_max_m_s2"), (6, float(duration_s), "duration_s"),
                  (7, float(j_max_m_s3), "j_max_m_s3")]
        for sub, v, nm in fields:
            abort = self._sdo_write(0x2200, sub, v, "start_move")
            if abort:  # the firmware's move check decides the code, as on every link
                self.last_abort = abort
                code = FR_E_NAN if isinstance(v, float) and not math.isfinite(v) else FR_E_RANGE
                return {"code": code, "param": "move", "reason": f"move: {STRERROR[code]}{hint}"}
        abort = self._controlword(0x001F, "start_move")  # enable operation + bit 4: start
        if abort:
            code = int(self._sdo_read(0x2101, 1))
            reason = f"move: {STRERROR.get(code, 'refused')}"
            if code in (FR_E_RANGE, FR_E_NAN):
                reason += hint
            if code == FR_E_STATE:
                reason += " (the axis must be enabled and not faulted)"
            self.last_abort = abort
            return {"code": code, "param": "move", "reason": reason}
        self._controlword(0x000F, "start_move")  # bit 4 back down for the next start
        return None

    # ---- the Link protocol: simulator control --------------------------------------------------

    def _sim(self, op: str, arg: int = 0, flags: int = 0, kind: int = 0) -> int:
        self._seq = (self._seq + 1) & 0xFF
        ops = {"reset": 1, "run": 2, "stop": 3, "status": 4, "inject": 5}
        data = self._db.encode_message("SIM_CONTROL", {"op": ops[op], "seq": self._seq, "stop_on_fault": flags,
                                                       "inject_kind": kind, "arg": arg})
        while not self._replies.empty():
            self._replies.get_nowait()
        self.network.send_message(0x6D0, data)
        return self._seq

    def _reply(self, seq: int, what: str, silence_s: float) -> dict[str, Any]:
        heard = time.monotonic()
        while True:
            try:
                r = self._replies.get(timeout=0.05)
            except queue.Empty:
                self._alive(what)
                if time.monotonic() - heard > silence_s:
                    raise LinkError(f"can: feedrig-plant (node {self.plant_node}) silent for {silence_s:.3g} s "
                                    f"during {what} on {self.can_if}{self._drive_hint()}") from None
                continue
            if r["seq"] != seq:
                continue
            heard = time.monotonic()
            if r["kind"] == 1:  # progress
                continue
            return r

    def reset_plant(self, seed: int) -> None:
        seed = int(seed)
        if not 0 <= seed <= 0xFFFFFFFF:
            raise ValueError(f"seed must be in [0, 2^32 - 1] over the CAN link (got {seed})")
        r = self._reply(self._sim("reset", seed), "reset_plant", self.timeout_s)
        if r["status"] != 0:
            raise LinkError(f"can: feedrig-plant refused reset_plant: {SIM_STATUS_TEXT.get(r['status'])}")

    def run_ticks(self, n: int, stop_on_fault: bool = True) -> int:
        n = int(n)
        if not 0 <= n <= 0xFFFFFFFF:
            raise ValueError(f"n must be in [0, 2^32 - 1] ticks (got {n})")
        if n == 0:
            return 0
        what = f"run_ticks({n})"
        seq = self._sim("run", n, 1 if stop_on_fault else 0)
        r = self._reply(seq, what, max(self.timeout_s, self._plant_tick_timeout_s + 2.0))
        st = int(r["status"])
        if st in (0, 4, 5):
            return int(r["ticks"])
        raise LinkError(f"can: the plant's run ended at tick {r['ticks']} of {n}: {SIM_STATUS_TEXT.get(st, st)}"
                        f"{self._drive_hint()}")

    def inject(self, kind: str, tick: int = 0) -> None:
        """Fault injection in the plant for the next runs (tests): drop_sensor, stale_sensor, malformed,
        drop_actuation, duplicate, classic, drop_segment (classic mode only: segment 3 of the sensor
        PDO) at `tick`; clear removes them all."""
        if kind not in INJECT:
            raise ValueError(f"kind must be one of {', '.join(INJECT)} (got {kind!r})")
        r = self._reply(self._sim("inject", int(tick), 0, INJECT[kind]), "inject", self.timeout_s)
        if r["status"] != 0:
            raise LinkError(f"can: feedrig-plant refused inject({kind}): {SIM_STATUS_TEXT.get(r['status'])}")

    def plant_status(self) -> dict[str, Any]:
        while not self._sim_status.empty():
            self._sim_status.get_nowait()
        self._reply(self._sim("status"), "plant_status", self.timeout_s)
        try:
            s = self._sim_status.get(timeout=self.timeout_s)
        except queue.Empty:
            raise LinkError("can: feedrig-plant sent no SIM_STATUS") from None
        return {k: (float(v) if k == "ticks_per_s" else int(v)) for k, v in s.items()}

    def _drive_hint(self) -> str:
        try:
            s = self.can_status()
        except LinkError:
            return ""
        em = "; ".join(e["text"] for e in s["emcy"][-3:])
        return (f" (drive: state {s['state']}, faults {s['faults'] or 'none'}, CiA 402 {s['cia402']}"
                + (f"; {em}" if em else "") + ")")

    # ---- the Link protocol: status and trace ---------------------------------------------------------

    STATUS_KEYS = STATUS_KEYS

    def status(self) -> dict[str, Any]:
        """The drive status with the keys every link returns (can_status has the CAN details)."""
        full = self.can_status()
        return {k: full[k] for k in self.STATUS_KEYS}

    def can_status(self, plant: bool = False) -> dict[str, Any]:
        """status() plus NMT and CiA 402 state, statusword, error code, the link counters
        (0x2401), the EMCY messages received since the last clear_faults, and (plant=True)
        the plant's SIM_STATUS counters."""
        st = {k: int(self._sdo_read(0x2400, k)) for k in range(1, 15)}
        faults, first = st[2], st[3]
        lc_names = ["sensor_pdos", "sensor_lost", "sensor_stale", "malformed", "sync", "sync_mismatch",
                    "tick_timeouts", "heartbeat_timeouts", "bus_off", "error_passive", "sdo_aborts", "emcy_sent",
                    "tx_overflow", "epoch", "in_run", "cause"]
        link = {name: int(self._sdo_read(0x2401, i + 1)) for i, name in enumerate(lc_names)}
        link["cause"] = CAUSES.get(link["cause"], link["cause"])
        sw = int(self._sdo_read(0x6041, 0))
        with self._lock:
            emcy = list(self.emcy)
        out: dict[str, Any] = {
            "state": STATES[st[1]] if st[1] < 4 else "unknown",
            "faults": [fault_name(i) for i in range(32) if faults & (1 << i)],
            "first_fault": next((fault_name(i) for i in range(32) if first == 1 << i), None),
            "limit_events": [n for i, n in enumerate(LIMIT_NAMES) if st[4] & (1 << i)],
            "limit_ticks": st[5], "tick": st[6], "ticks_run": st[7], "moves_done": st[8],
            "missing_samples": st[9], "params_applied": st[10], "params_refused": st[11],
            "trace_state": TRACE_STATES[st[12]] if st[12] < 4 else "unknown",
            "nmt": {0: "INITIALISING", 4: "STOPPED", 5: "OPERATIONAL", 127: "PRE-OPERATIONAL"}.get(st[13], "?"),
            "cia402": self._state_name(sw), "statusword": sw, "error_code": int(self._sdo_read(0x603F, 0)),
            "link": link, "emcy": emcy,
        }
        if plant:
            out["plant"] = self.plant_status()
        return out

    @staticmethod
    def _state_name(sw: int) -> str:
        from canopen.profiles.p402 import State402

        for state, (mask, bits) in State402.SW_MASK.items():
            if sw & mask == bits:
                return state
        return "UNKNOWN"

    def trace_info(self) -> dict[str, Any]:
        v = {k: int(self._sdo_read(0x2301, k)) for k in range(1, 16)}
        names = {i: n for n, i in self._signals.items()}
        return {"state": TRACE_STATES[v[1]] if v[1] < 4 else "unknown",
                "channels": [names.get(v[8 + c], "?") for c in range(v[2])], "n_samples": v[3],
                "first_tick": v[4], "trigger_tick": v[5], "pre_trigger": v[6], "decimation": v[7],
                "tick_s": float(self._sdo_read(0x201A, 0))}

    def read_trace(self, channel: int, first: int, count: int) -> TraceChunk | Refusal:
        """One window by SDO block upload of 0x2302 sub 4: (samples, CRC-32), or a refusal dict.

        A refusal with ``"transient": True`` is a transfer that failed, not a request the drive
        refused (an SDO protocol abort such as 0x05040000 "timed out" from either side, or no
        answer in ``timeout_s``): the drive's SDO server is back to idle when it returns, and
        the same request may be made again (:meth:`feedrig.rig.Rig._read_chunk` does)."""
        import canopen

        why = f"trace: channel {channel}, samples [{first}, {first + count})"
        if not (0 <= channel <= 7 and 0 <= first < 65536 and 1 <= count <= 65536):
            return {"code": FR_E_RANGE, "param": "trace",
                    "reason": f"{why}: channel 0..7, first 0..65535 and count 1..65536"}
        for sub, v in ((1, channel), (2, first), (3, count)):
            abort = self._sdo_write(0x2302, sub, v, "read_trace")
            if abort:
                self.last_abort = abort
                if transient_abort(abort):
                    return self._trace_transient(why, abort_text(abort))
                return {"code": FR_E_RANGE, "param": "trace", "reason": f"{why}: {abort_text(abort)}"}
        self._alive("read_trace")
        try:
            try:
                with self.node.sdo.open(0x2302, 4, "rb", block_transfer=True) as f:
                    data = f.read()
            except AttributeError as e:
                # canopen 2.4's BlockUploadStream._end_upload calls a missing self.abort() when the
                # server's end does not come in time: that is the SdoCommunicationError it handles
                if isinstance(e.__context__, canopen.SdoCommunicationError):
                    raise e.__context__ from None
                raise
        except canopen.SdoAbortedError as e:
            code = int(e.code)
            self.last_abort = code
            if transient_abort(code):
                return self._trace_transient(why, abort_text(code))
            fr = RANGE_ABORTS.get(code)
            if fr is None:
                return {"code": FR_E_RANGE, "param": "trace", "reason": f"{why}: {abort_text(code)}"}
            return {"code": fr, "param": "trace",
                    "reason": f"{why}: {STRERROR[fr]} (the capture must hold the window); {abort_text(code)}"}
        except canopen.SdoCommunicationError as e:
            self._alive("read_trace")
            return self._trace_transient(why, f"block upload: {e}")
        if len(data) != 8 * count + 4:
            return TraceChunk(np.frombuffer(data[: (len(data) // 8) * 8], dtype="<f8").astype(np.float64), None)
        samples = np.frombuffer(data[:-4], dtype="<f8").astype(np.float64)
        return TraceChunk(samples, int.from_bytes(data[-4:], "little"))

    def _trace_transient(self, why: str, what: str) -> Refusal:
        log.info("can: %s: transfer failed (%s); resynchronising the SDO channel", why, what)
        self._sdo_resync("read_trace")
        return {"code": FR_E_STATE, "param": "trace", "transient": True, "reason": f"{why}: transfer failed: {what}"}

    def _sdo_resync(self, doing: str) -> None:
        """After a failed SDO transfer: the drive's SDO server back to idle, and this client's
        response queue in step with it. An SDO abort (the server leaves whatever transfer it is
        in and is idle: CiA 301), then uploads of small read-only objects until one is answered
        by its own answer. What can sit between a request and its answer: frames of an
        abandoned block, the abort answering a late acknowledgement, or the answer to an
        earlier attempt that came late (a slow drive); an attempt that takes one of them fails
        (a wrong command, or canopen's index check, each attempt asking for another object of
        _RESYNC_PROBES), and the pause before the next one lets what is still on its way come in
        so that canopen drops it when it sends. The drive answers in order, so once an attempt
        gets its own answer nothing older is in flight: none can be taken for the answer to a
        later request. LinkError when the drive does not answer within timeout_s."""
        import can
        import canopen

        sdo = self.node.sdo
        self._alive(doing)
        try:
            sdo.abort(0x05040000)
        except (OSError, can.CanError) as e:
            raise LinkError(f"can: cannot send on {self.can_if} ({doing}): {e}") from None
        deadline = time.monotonic() + self.timeout_s
        while True:
            index, sub = _RESYNC_PROBES[self._probe % len(_RESYNC_PROBES)]
            self._probe += 1
            try:
                sdo.upload(index, sub)
                log.debug("can: SDO channel back in step after %d probe(s) (%s)", self._probe, doing)
                return
            except (canopen.SdoAbortedError, canopen.SdoCommunicationError) as e:
                # a stale frame taken for the answer, or no answer yet
                log.debug("can: SDO resync probe 0x%04X:%d failed (%s): %s", index, sub, doing, e)
            self._alive(doing)
            if time.monotonic() > deadline:
                raise LinkError(f"can: drive node {self.node_id} did not answer within {self.timeout_s:g} s "
                                f"after a failed SDO transfer ({doing})") from None
            self._pause(RESYNC_PAUSE_S)

    # ---- closing ---------------------------------------------------------------------------------

    def _stop_pair(self) -> None:
        if self.pair is not None:
            self.pair.stop()
            self.pair = None

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self.network.disconnect()
        except Exception:  # noqa: BLE001
            pass
        self._stop_pair()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001
            pass
