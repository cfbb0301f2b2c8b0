"""The CAN process pair: ``feedrig-fw --link can`` + ``feedrig-plant --link can`` as CANopen
nodes on one SocketCAN interface. Starting, watching and stopping are the LCM pair's
(:class:`feedrig.links.procs.BusPair`); this module gives the programs' command lines."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from feedrig.links import procs

__all__ = ["CanProcessPair", "program", "recorded_can_mode", "CAN_MODES"]

CAN_MODES = ("fd", "classic")


def program(name: str) -> Path:
    """feedrig-fw / feedrig-plant of the build: the same programs as the LCM link, run with --link can."""
    return procs.program(name, "can")


@dataclass
class CanProcessPair(procs.BusPair):
    """feedrig-fw --link can + feedrig-plant --link can on one interface."""

    rig_path: Path
    can_if: str = "vcan0"
    payload_kg: float | None = None
    seed: int = 0
    node_id: int = 1
    plant_node: int = 2
    fw_tick_timeout_ms: float | None = None
    plant_tick_timeout_ms: float | None = None
    plant_heartbeat_ms: float | None = None
    log_dir: Path | None = None
    #: the drive's SDO server timeout (--sdo-timeout-ms); None: the drive's default (5 s)
    fw_sdo_timeout_ms: float | None = None
    #: "fd" (default) or "classic" (--can-mode classic on both programs)
    can_mode: str = "fd"
    #: the drive's parameter file, kept (derived from the rig when missing); None: the pair's own
    #: (procs.pair_drive_params), removed when it stops
    drive_params: Path | None = None
    #: the drive's feedback time-out (--feedback-timeout-ms; None: its default, 2 s)
    feedback_timeout_ms: float | None = None
    #: real-time mode (docs/realtime.md): the plant's tick rate [Hz] (None: lockstep), both
    #: processes' SCHED_FIFO priority (0: normal) and the real-time options
    realtime_hz: float | None = None
    rt_priority: int = 0
    rt: procs.RealtimeOptions | None = None
    #: SYNC following (docs/realtime.md): "external" = a foreign master produces the SYNC and the pair
    #: follows it, one tick per SYNC; sync_period_us: its period, to judge a late SYNC (None: not judged)
    sync: str = "own"
    sync_period_us: float | None = None
    children: dict[str, procs.Child] = field(default_factory=dict)

    link = "can"
    #: in a session of its own (the supervisor's pair) a child outlives its parent's death
    DEATHSIG_IN_SESSION = False

    def __post_init__(self) -> None:
        self.init_drive_params()

    def label(self, name: str) -> str:
        return f"{name} --link can"

    def argv(self, name: str) -> list[str]:
        own, peer = (self.node_id, self.plant_node) if name == "feedrig-fw" else (self.plant_node, self.node_id)
        config = (["--params", str(self.drive_params_path)] if name == "feedrig-fw"
                  else ["--rig", str(self.rig_path), "--seed", str(int(self.seed))])
        a = [str(program(name)), "--link", "can", *config, "--can-if", self.can_if,
             "--node-id", str(own), "--peer-node", str(peer)]
        if self.payload_kg is not None and name != "feedrig-fw":
            a += ["--payload-kg", repr(float(self.payload_kg))]
        t = self.fw_tick_timeout_ms if name == "feedrig-fw" else self.plant_tick_timeout_ms
        if t is not None:
            a += ["--tick-timeout-ms", repr(float(t))]
        if name == "feedrig-fw" and self.plant_heartbeat_ms is not None:
            a += ["--peer-heartbeat-ms", repr(float(self.plant_heartbeat_ms))]
        if name == "feedrig-fw" and self.fw_sdo_timeout_ms is not None:
            a += ["--sdo-timeout-ms", repr(float(self.fw_sdo_timeout_ms))]
        if self.can_mode != "fd":
            a += ["--can-mode", self.can_mode]
        if self.realtime_hz and name == "feedrig-plant":
            a += ["--realtime-hz", repr(float(self.realtime_hz))]
        if self.sync == "external":
            a += ["--sync", "external"]
            if name == "feedrig-plant" and self.sync_period_us is not None:
                a += ["--sync-period-us", repr(float(self.sync_period_us))]
        if self.rt_priority:
            a += ["--rt-priority", str(int(self.rt_priority))]
        paced = self.realtime_hz or self.sync == "external"
        rt = self.rt if paced else None
        if rt is not None and name == "feedrig-fw":  # the plant paces and judges the misses; the drive: its CPU
            rt = procs.RealtimeOptions(cpu_fw=rt.cpu_fw)
        return a + procs.realtime_argv(name, self.feedback_timeout_ms, rt)


def recorded_can_mode(can_if: str) -> str:
    """The --can-mode of the pair `feedrig rig up --link can` started on can_if ("fd" if none)."""
    st = procs.read_state(procs.state_path(can_if, "can")) or {}
    m = st.get("can_mode") or "fd"
    return m if m in CAN_MODES else "fd"
