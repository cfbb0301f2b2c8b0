"""Rigs: one host-side interface over every way of running the firmware and plant.

A :class:`Rig` talks to the drive only through a :class:`Link` (push parameters,
arm the scope, start a test move, read status and trace chunks) and to the
simulator only through the link's simulator-control calls (reset the plant,
advance lockstep ticks). The test procedure lives here, once, so that the three
links (``linked``, ``lcm``, ``can``) run exactly the same sequence and so give
the same trace bit for bit:

1. disable the drive, clear faults, reset the plant to rest at tick 0 (seeded);
2. stage the gains and parameters (refused values raise and change nothing);
3. arm the scope on the requested channels, enable, start the move;
4. advance the lockstep ticks of the move (stopping early on a fault);
5. read the capture back channel by channel in CRC-checked chunks.
"""

from __future__ import annotations

import logging
import math
import os
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from feedrig.errors import DriveError, FeedrigError, LinkError, ParamRefused, RigFileError, TraceError, rig_file_error
from feedrig.gains import GENE_NAMES, Gains
from feedrig.links.base import Link, Refusal, whole_test
from feedrig.rig_overrides import OverrideError, derived_rig
from feedrig.trace_csv import read_trace_csv

__all__ = [
    "FeedrigError",
    "RigFileError",
    "check_rig_keys",
    "rig_file_error",
    "ParamRefused",
    "DriveError",
    "LinkError",
    "TraceError",
    "StepTest",
    "SineTest",
    "TrapezoidTest",
    "TestMove",
    "Trace",
    "Link",
    "Rig",
    "open_rig",
    "check_rig",
    "resolve_rig",
    "rig_dir",
    "list_rigs",
    "DEFAULT_CHANNELS",
    "trace_decimation",
]

FloatArray = NDArray[np.float64]

log = logging.getLogger(__name__)


# ---- tests ------------------------------------------------------------------------


def _positive(name: str, v: float, hi: float | None = None) -> float:
    fv = float(v)
    if not (np.isfinite(fv) and fv > 0.0) or (hi is not None and fv > hi):
        rng = f"(0, {hi:g}]" if hi is not None else "> 0"
        raise ValueError(f"{name} must be finite and in {rng} (got {v!r})")
    return fv


@dataclass(frozen=True)
class StepTest:
    """A step of ``amplitude_m`` from the position held, recorded for ``duration_s``."""

    amplitude_m: float = 0.1
    duration_s: float = 0.1

    def __post_init__(self) -> None:
        a = float(self.amplitude_m)
        if not np.isfinite(a) or a == 0.0 or abs(a) > 10.0:
            raise ValueError(f"amplitude_m must be finite, non-zero and |a| <= 10 m (got {self.amplitude_m!r})")
        object.__setattr__(self, "duration_s", _positive("duration_s", self.duration_s, 100.0))

    kind = "step"

    def move_args(self) -> dict[str, float]:
        return {"amplitude_m": self.amplitude_m, "duration_s": self.duration_s}


@dataclass(frozen=True)
class SineTest:
    """A sine of ``amplitude_m`` at ``frequency_hz`` around the position held."""

    frequency_hz: float = 25.0
    amplitude_m: float = 0.05
    duration_s: float = 0.2

    def __post_init__(self) -> None:
        _positive("frequency_hz", self.frequency_hz, 1.0e4)
        _positive("amplitude_m", self.amplitude_m, 10.0)
        _positive("duration_s", self.duration_s, 100.0)

    kind = "sine"

    def move_args(self) -> dict[str, float]:
        return {"amplitude_m": self.amplitude_m, "duration_s": self.duration_s,
                "frequency_hz": self.frequency_hz}


#: The drive's limits on a profiled move's speed, acceleration and jerk (fr_refgen.h FR_MOVE_*).
MOVE_V_MAX_M_S = 1.0e3
MOVE_A_MAX_M_S2 = 1.0e6
MOVE_J_MAX_M_S3 = 1.0e10


def _check_profiled(move: TrapezoidTest | SCurveTest, j_max_m_s3: float | None = None) -> None:
    """A profiled move's checks (the trapezoid's; the S-curve's adds its jerk limit)."""
    d = float(move.distance_m)
    if not np.isfinite(d) or d == 0.0 or abs(d) > 10.0:
        raise ValueError(f"distance_m must be finite, non-zero and |d| <= 10 m (got {move.distance_m!r})")
    _positive("v_max_m_s", move.v_max_m_s, MOVE_V_MAX_M_S)
    _positive("a_max_m_s2", move.a_max_m_s2, MOVE_A_MAX_M_S2)
    if j_max_m_s3 is not None:
        _positive("j_max_m_s3", j_max_m_s3, MOVE_J_MAX_M_S3)
    _positive("duration_s", move.duration_s, 100.0)


@dataclass(frozen=True)
class TrapezoidTest:
    """A profiled move of ``distance_m`` with speed and acceleration limits (the drive's
    trapezoid: constant acceleration, cruise, constant braking; triangular when too short)."""

    distance_m: float = 0.1
    v_max_m_s: float = 0.5
    a_max_m_s2: float = 10.0
    duration_s: float = 0.5

    def __post_init__(self) -> None:
        _check_profiled(self)

    kind = "trapezoid"

    def move_args(self) -> dict[str, float]:
        return {"amplitude_m": self.distance_m, "duration_s": self.duration_s,
                "v_max_m_s": self.v_max_m_s, "a_max_m_s2": self.a_max_m_s2}


@dataclass(frozen=True)
class SCurveTest:
    """A jerk-limited profiled move of ``distance_m`` (the drive's S-curve: seven segments with
    speed, acceleration and jerk limits; a move too short for a limit peaks below it)."""

    distance_m: float = 0.1
    v_max_m_s: float = 0.5
    a_max_m_s2: float = 10.0
    j_max_m_s3: float = 1000.0
    duration_s: float = 0.5

    def __post_init__(self) -> None:
        _check_profiled(self, self.j_max_m_s3)

    kind = "scurve"

    def move_args(self) -> dict[str, float]:
        return {"amplitude_m": self.distance_m, "duration_s": self.duration_s,
                "v_max_m_s": self.v_max_m_s, "a_max_m_s2": self.a_max_m_s2, "j_max_m_s3": self.j_max_m_s3}


TestMove = StepTest | SineTest | TrapezoidTest | SCurveTest

#: Channels recorded by default (firmware signal names), in CSV column order.
DEFAULT_CHANNELS: tuple[str, ...] = (
    "ref_m", "encoder_m", "interferometer_m", "v_fb_m_s", "i_cmd_a", "i_meas_a", "u_cmd_v",
)


# ---- traces ------------------------------------------------------------------------


@dataclass
class Trace:
    """One recorded test: a numpy array per channel and what produced it."""

    channels: dict[str, FloatArray]
    sample_period_s: float
    first_tick: int
    trigger_tick: int
    pre_trigger: int
    metadata: dict[str, Any] = field(default_factory=dict)
    faults: list[str] = field(default_factory=list)
    tick_s: float = 0.0  #: the base tick [s]; sample k is at tick first_tick + k * decimation
    #: the time of each sample [s] where it was read rather than recorded (``from_csv``)
    sample_times_s: FloatArray | None = None

    @property
    def n_samples(self) -> int:
        return len(next(iter(self.channels.values()))) if self.channels else 0

    @property
    def t_s(self) -> FloatArray:
        """Time of each sample from the trigger (the move's start) [s]."""
        if self.sample_times_s is not None:
            return self.sample_times_s
        k = np.arange(self.n_samples, dtype=np.float64)
        if self.tick_s > 0.0:
            # ticks are uint32 on the drive: take the difference modulo 2^32, signed
            d = ((self.first_tick - self.trigger_tick + 2**31) % 2**32) - 2**31
            return d * self.tick_s + k * self.sample_period_s
        return (k - float(self.pre_trigger)) * self.sample_period_s

    def __getitem__(self, name: str) -> FloatArray:
        try:
            return self.channels[name]
        except KeyError:
            raise KeyError(f"no channel {name!r} in this trace (has {sorted(self.channels)})") from None

    def to_csv(self, path: str | os.PathLike[str]) -> None:
        """CSV with a header row of names carrying their units (t_s, ref_m, ...)."""
        names = ["t_s", *self.channels]
        data = np.column_stack([self.t_s, *self.channels.values()])
        np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.17g")

    @classmethod
    def from_csv(cls, path: str | os.PathLike[str]) -> Trace:
        """A trace read back from CSV: the project's own (``to_csv``, bit for bit) or the
        generic measured layout (``time_s, reference_m, position_m[, current_a]``; see
        :mod:`feedrig.trace_csv`). Raises ``feedrig.trace_csv.TraceCsvError`` naming the
        file, row and column of what is wrong."""
        tc = read_trace_csv(path)
        return cls(channels=tc.channels, sample_period_s=tc.sample_period_s, first_tick=0, trigger_tick=0,
                   pre_trigger=0, metadata={"source": str(tc.path), "csv_layout": tc.layout},
                   sample_times_s=tc.t_s)

    def equal(self, other: Trace) -> bool:
        """Bit-for-bit equality of every channel and the timing."""
        return (
            self.sample_period_s == other.sample_period_s
            and self.first_tick == other.first_tick
            and list(self.channels) == list(other.channels)
            and all(np.array_equal(self.channels[k].view(np.uint64), other.channels[k].view(np.uint64))
                    for k in self.channels)
        )


# ---- rig files -------------------------------------------------------------------------


def rig_dir() -> Path:
    """Where the shipped rig files are (FEEDRIG_RIG_DIR overrides)."""
    from feedrig import resources

    return resources.rig_dir()


def list_rigs() -> list[str]:
    return sorted(p.stem for p in rig_dir().glob("*.toml"))


def resolve_rig(rig: str | os.PathLike[str]) -> Path:
    """A shipped rig's name ('paper-flexible') or a path to a rig file."""
    s = os.fspath(rig)
    p = Path(s)
    if p.suffix == ".toml" or os.sep in s or p.exists():
        if not p.is_file():
            raise RigFileError(f"rig: no such rig file {s!r}")
        return p.resolve()
    cand = rig_dir() / f"{s}.toml"
    if not cand.is_file():
        raise RigFileError(f"rig: unknown rig {s!r} (shipped: {', '.join(list_rigs())}; or give a path to a .toml file)")
    return cand


def _versions() -> dict[str, str]:
    from feedrig import _native
    from feedrig.version import __version__

    return {"feedrig": __version__, "firmware": str(_native.FIRMWARE_VERSION),
            "numpy": np.__version__}


# ---- the rig -------------------------------------------------------------------------------


def _trace_capacity() -> int:
    from feedrig import _native

    return int(_native.TRACE_CAPACITY)


def trace_decimation(n_ticks: int, n_channels: int, pre_trigger: int = 0, capacity: int | None = None) -> int:
    """The smallest decimation (ticks per sample) at which a test of ``n_ticks`` ticks on
    ``n_channels`` channels, with ``pre_trigger`` samples before it, fits in the drive's trace
    buffer of ``capacity`` samples (default: the firmware's ``TRACE_CAPACITY``). ValueError
    when ``pre_trigger`` alone fills the buffer."""
    cap = _trace_capacity() if capacity is None else int(capacity)
    per = cap // max(1, n_channels)
    room = per - pre_trigger
    if n_channels < 1 or room < 1:
        raise ValueError(f"trace: {n_channels} channels with {pre_trigger} pre-trigger samples leave no room "
                         f"in the drive's trace buffer of {cap} samples ({per} per channel)")
    return max(1, -(-int(n_ticks) // room))


def _int_in(name: str, v: Any, lo: int, hi: int) -> int:
    if type(v) is int and lo <= v <= hi:  # the common case first (bool is not int here either)
        return v
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= int(v) <= hi:
        raise ValueError(f"{name} must be an integer in [{lo}, {hi}] (got {v!r})")
    return int(v)


def _raise_refusal(r: Refusal | None, exc: type[FeedrigError] = DriveError) -> None:
    if r is None:
        return
    if exc is ParamRefused:
        raise ParamRefused(str(r.get("param", "")), str(r["reason"]), int(r.get("code", 0)))
    raise exc(str(r["reason"]))


class Rig:
    """A rig reached through a link: set gains, run tests, read status.

    Use as a context manager (``with feedrig.open_rig(...) as rig:``).
    """

    #: trace chunk size for read-back [samples]
    CHUNK = 4096
    #: how many times a corrupt or missing chunk is re-requested
    RETRIES = 3

    def __init__(self, link: Link, *, rig_path: Path, seed: int = 0, payload_kg: float | None = None,
                 channels: Sequence[str] = DEFAULT_CHANNELS) -> None:
        self.link = link
        self.rig_path = rig_path
        self.seed = int(seed)
        self.payload_kg = payload_kg
        self.channels = tuple(channels)
        self.info = link.rig_info()
        self._gains: Gains | None = None
        self._gains_dict: dict[str, float] | None = None  # the gains as each trace's metadata records them
        self._rig_path_str = str(rig_path)
        self.tick_s = 1.0 / float(self.info["tick_hz"])
        self._versions = _versions()
        #: the drive's trace buffer [samples, all channels together]
        self.trace_capacity = _trace_capacity()

    def _per_channel(self, n_channels: int) -> int:
        return self.trace_capacity // max(1, n_channels)

    # context manager
    def __enter__(self) -> Rig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self.link.close()

    # parameters
    def set_gains(self, gains: Gains | Mapping[str, float]) -> None:
        """Stage the five gains; a refused set raises ParamRefused and changes nothing."""
        g = gains if isinstance(gains, Gains) else Gains.from_dict(gains)
        d = g.as_dict()
        _raise_refusal(self.link.write_params(list(d.items())), ParamRefused)
        self._gains, self._gains_dict = g, d

    def set_params(self, values: Mapping[str, float]) -> None:
        """Stage any firmware parameters by name, atomically."""
        _raise_refusal(self.link.write_params([(k, float(v)) for k, v in values.items()]), ParamRefused)

    def params(self) -> dict[str, float]:
        return self.link.read_params()

    def store_params(self) -> None:
        """The drive stores the parameters it runs with (its parameter file; CiA 301 0x1010
        "save" on CAN): it starts with them from then on. DriveError when refused (the linked
        rig's drive has no storage)."""
        self._storage("store_params")

    def restore_defaults(self) -> None:
        """The drive stores the firmware defaults (CiA 301 0x1011 "load" on CAN), which it
        starts with next time (after NMT reset node on CAN). DriveError when refused."""
        self._storage("restore_defaults")

    def _storage(self, what: str) -> None:
        fn = getattr(self.link, what, None)
        if fn is None:
            raise DriveError(f"{what}: the {getattr(self.link, 'name', 'linked')} rig's drive has no parameter "
                             "storage (the split links' drives have: link='lcm' or 'can')")
        _raise_refusal(fn(), DriveError)

    def gains(self) -> Gains:
        p = self.link.read_params()
        return Gains(**{k: p[k] for k in GENE_NAMES})

    def status(self) -> dict[str, Any]:
        return self.link.status()

    def modes(self) -> list[dict[str, float]]:
        from feedrig import _native

        return list(_native.rig_modes(str(self.rig_path), self.payload_kg))

    # tests
    def run(self, test: TestMove, *, channels: Sequence[str] | None = None, decimation: int | None = None,
            pre_trigger: int = 0, stop_on_fault: bool = True) -> Trace:
        """Run one test move from rest and return its trace (whole, CRC-checked).

        The drive's trace buffer holds ``TRACE_CAPACITY`` samples shared by the channels
        (65536: 9362 per channel with the 7 default channels, 0.468 s at 20 kHz). With
        ``decimation=None`` (the default) the whole test is recorded: one sample every tick
        when it fits, else one every ``d`` ticks with the smallest ``d`` that fits
        (:func:`trace_decimation`; the trace's ``sample_period_s`` says which). An explicit
        ``decimation`` whose capture does not fit raises ValueError before anything runs."""
        chans = tuple(channels) if channels is not None else self.channels
        pre_trigger = _int_in("pre_trigger", pre_trigger, 0, 1_000_000)
        n_ticks = math.floor(test.duration_s / self.tick_s + 0.5)  # as the drive rounds (floor(d/dt + 0.5))
        if n_ticks < 1:
            raise ValueError(f"duration_s must be at least one tick ({self.tick_s:g} s)")
        if decimation is None and n_ticks + pre_trigger <= self._per_channel(len(chans)):
            decimation = 1  # the common case: every tick fits
        elif decimation is None:
            decimation = trace_decimation(n_ticks, len(chans), pre_trigger, self.trace_capacity)
        else:
            decimation = _int_in("decimation", decimation, 1, 1_000_000)
        length = pre_trigger + -(-n_ticks // decimation)
        if chans and length * len(chans) > self.trace_capacity:
            need = trace_decimation(n_ticks, len(chans), pre_trigger, self.trace_capacity)
            raise ValueError(f"trace: {n_ticks} ticks at decimation {decimation} need {length} samples per channel "
                             f"x {len(chans)} channels, but the drive's trace buffer holds {self.trace_capacity} "
                             f"samples ({self._per_channel(len(chans))} per channel): use decimation >= {need}, "
                             "or leave it out (the smallest that fits)")
        if pre_trigger * decimation > 0xFFFFFFFF:  # the drive counts ticks in 32 bits
            raise ValueError(f"pre_trigger x decimation must be at most {0xFFFFFFFF} ticks "
                             f"(got {pre_trigger} x {decimation})")
        link = self.link
        a = test.move_args()
        # passed positionally: keyword parsing is a measurable part of a linked run
        move = (test.kind, a["amplitude_m"], a["duration_s"], a.get("frequency_hz", 0.0),
                a.get("v_max_m_s", 0.0), a.get("a_max_m_s2", 0.0), a.get("j_max_m_s3", 0.0))
        fast = whole_test(link)
        if fast is not None:  # in process: the steps below and the read-back in one native call
            res = fast.run_test(chans, decimation, pre_trigger, length, self.seed, *move[:6], n_ticks,
                                stop_on_fault, move[6])
            ran, whole = res.ticks_run, res.rows
            _raise_refusal(res.refused, DriveError)
            o = res.outcome
            assert o is not None  # not refused: the outcome is there
            # the drive armed exactly these names (it takes only its own), in this order
            state, n, first_tick, trigger_tick = o.state, o.n_samples, o.first_tick, o.trigger_tick
            kept_pre, decim = o.pre_trigger, o.decimation
            faults, first_fault, limit_events = o.faults, o.first_fault, o.limit_events
            names: Sequence[str] = chans
        else:
            link.disable()
            link.clear_faults()
            link.reset_plant(self.seed)
            _raise_refusal(link.arm_trace(list(chans), decimation, pre_trigger, length), DriveError)
            _raise_refusal(link.enable(), DriveError)
            ran = 0
            if pre_trigger:  # hold at rest while the pre-trigger samples fill
                ran += link.run_ticks(pre_trigger * decimation, stop_on_fault)
            _raise_refusal(link.start_move(*move), DriveError)
            ran += link.run_ticks(n_ticks, stop_on_fault)
            status = link.status()
            info = link.trace_info()
            whole = None
            faults, first_fault, limit_events = list(status["faults"]), status["first_fault"], list(status["limit_events"])
            state, n, names = info["state"], int(info["n_samples"]), info["channels"]
            first_tick, trigger_tick = int(info["first_tick"]), int(info["trigger_tick"])
            kept_pre, decim = int(info["pre_trigger"]), int(info["decimation"])
        # a fault ends the capture early (the drive freezes it on the fault
        # tick): the shorter trace comes back with its faults; otherwise it must be whole
        if state != "done" or (not faults and n != length):
            raise TraceError(f"trace: capture incomplete ({n} of {length} samples, state {state}) "
                             f"after {ran} ticks" + (f"; faults: {', '.join(faults)}" if faults else ""))
        if whole is not None:  # in process: the whole capture in one copy (and disabled), nothing to check
            data = dict(zip(names, whole.T))  # a column view per channel
        else:
            data = {name: self._read_channel(c, n) for c, name in enumerate(names)}
            link.disable()
        meta = {
            "rig": self.info["name"], "rig_path": self._rig_path_str, "rig_version": self.info["version"],
            "link": link.name, "seed": self.seed, "payload_kg": self.info["payload_kg"],
            "gains": dict(self._gains_dict) if self._gains_dict is not None else None,
            "test": {"kind": test.kind, **a}, "ticks_run": ran,
            "tick_s": self.tick_s, "limit_events": limit_events,
            "first_fault": first_fault, "versions": dict(self._versions),
        }
        # positional (keywords cost a microsecond here): channels, sample_period_s, first_tick,
        # trigger_tick, pre_trigger, metadata, faults, tick_s
        return Trace(data, self.tick_s * decim, first_tick, trigger_tick, kept_pre, meta, faults, self.tick_s)

    def _read_channel(self, channel: int, n: int) -> FloatArray:
        out = np.empty(n, dtype=np.float64)
        for first in range(0, n, self.CHUNK):
            count = min(self.CHUNK, n - first)
            out[first:first + count] = self._read_chunk(channel, first, count)
        return out

    def _read_chunk(self, channel: int, first: int, count: int) -> FloatArray:
        """One chunk, re-requested up to RETRIES times when it arrives corrupt or short, or when
        the link says its transfer failed (a refusal with ``"transient": True``, e.g. an SDO
        timeout on the CAN link); any other refusal is final."""
        last = "no answer"
        for _ in range(self.RETRIES + 1):
            r = self.link.read_trace(channel, first, count)
            if isinstance(r, dict):
                if not r.get("transient"):
                    raise TraceError(str(r["reason"]))
                reason = str(r["reason"])
                last = reason[len("trace: "):] if reason.startswith("trace: ") else reason
                log.info("%s; asking again", reason)
                continue
            samples, crc = r
            # crc None: an in-process link, where no bytes crossed a transport
            if len(samples) == count and (crc is None or crc32_f64(samples) == crc):
                return samples
            last = f"chunk {first}+{count} of channel {channel}: CRC or length mismatch"
            log.info("trace: %s; asking again", last)
        raise TraceError(f"trace: {last} after {self.RETRIES} re-requests")


def crc32_f64(samples: FloatArray) -> int:
    """The CRC-32 of samples as little-endian float64 (a trace chunk's ``crc32`` field)."""
    return zlib.crc32(np.ascontiguousarray(samples, dtype="<f8").tobytes()) & 0xFFFFFFFF


def check_rig(path: Path, payload_kg: float | None = None) -> None:
    """Load and assemble the rig on the host: a RigFileError naming the file (and the key, when
    the parser knows it) for a rig that the firmware and plant processes could not load either.
    Assembly errors (e.g. a stiffness that leaves a second zero-frequency mode) come from the
    native module as RuntimeError; they are bad input too."""
    from feedrig import _native

    check_rig_keys(path)
    try:
        _native.rig_modes(str(path), payload_kg)
    except (_native.RigFileError, RuntimeError) as e:
        raise rig_file_error(path, e) from None


def check_rig_keys(path: str | os.PathLike[str]) -> None:
    """Every key of the rig file, the [drive] section's parameters included, checked by the
    loaders (the file parsed, not assembled: cheap), so that a command that only reads the
    mechanics (``feedrig modal``) refuses a typo in [drive] as ``feedrig step`` does."""
    from feedrig import _native

    try:
        _native.check_drive_params(str(path))
    except (_native.RigFileError, RuntimeError) as e:
        raise rig_file_error(path, e) from None


def open_rig(rig: str | os.PathLike[str] = "paper-flexible", link: str = "linked", *, seed: int = 0,
             payload_kg: float | None = None, channels: Sequence[str] = DEFAULT_CHANNELS,
             overrides: Mapping[str, Any] | None = None, **options: Any) -> Rig:
    """Open a rig by name or path over a link ('linked', 'lcm' or 'can'); ``overrides`` sets
    rig-file keys by their dotted names without editing the file ({"mechanics.mass_kg": 20.0},
    :mod:`feedrig.rig_overrides`): the rig opened is the base file with them applied."""
    path = resolve_rig(rig)
    if overrides:
        try:
            path = derived_rig(path, overrides)
        except OverrideError as e:
            raise RigFileError(str(e)) from None
    if payload_kg is not None and not (np.isfinite(payload_kg) and 0.0 <= payload_kg <= 1000.0):
        raise ValueError(f"payload_kg must be in [0, 1000] kg (got {payload_kg!r})")
    if link not in ("linked", "lcm", "can"):
        raise ValueError(f"link must be one of linked, lcm, can (got {link!r})")
    if link == "linked":
        if options:
            raise TypeError(f"unknown options for the linked link: {sorted(options)}")
        from feedrig.links.linked import LinkedLink

        lk: Link = LinkedLink(path, payload_kg, seed)
        return Rig(lk, rig_path=path, seed=seed, payload_kg=payload_kg, channels=channels)
    check_rig(path, payload_kg)  # bad input (exit 2), not a process that exits at start (a LinkError)
    if link == "lcm":
        from feedrig.links.lcm_link import LcmLink

        lk = LcmLink(path, payload_kg=payload_kg, seed=seed, **options)
    else:
        from feedrig.links.can_link import CanLink

        lk = CanLink(path, payload_kg=payload_kg, seed=seed, **options)
    return Rig(lk, rig_path=path, seed=seed, payload_kg=payload_kg, channels=channels)


def iter_chunks(n: int, size: int) -> Iterator[tuple[int, int]]:
    for first in range(0, n, size):
        yield first, min(size, n - first)
