"""Starting, supervising and stopping the firmware + plant process pair.

:class:`ProcessPair` starts ``feedrig-fw`` and ``feedrig-plant`` from the build
tree, polls them (so that an exited process is reaped at once and reported with
its exit status, never left a zombie) and stops them (SIGTERM, then SIGKILL).
Each child gets ``PR_SET_PDEATHSIG`` = SIGTERM, so it does not outlive the
process that started it.

Paths (:mod:`feedrig.resources`): the build tree is ``$FEEDRIG_BUILD_DIR`` (relative
to the repository when relative) or ``<repo>/build`` — the same rule as
``scripts/setup.sh`` — or, installed from the wheel, the package's ``bin/``.
The drive (``feedrig-fw``) never reads the rig file: it gets its own parameter
file (``--params``, docs/drive-params.md), which :func:`derive_drive_params`
writes from the rig's ``[drive]`` section before the pair starts (a pair's own
temporary file, removed when it stops, unless ``drive_params`` names one to keep).
State files of ``feedrig rig up`` live in the run directory,
``$FEEDRIG_RUN_DIR`` (``feedrig --run-dir DIR``) or a per-user folder,
``$XDG_STATE_HOME/feedrig`` (``~/.local/state/feedrig``; falling back to
``$XDG_RUNTIME_DIR/feedrig`` or ``/tmp/feedrig-<uid>`` when that is not writable).
"""

from __future__ import annotations

import ctypes
import json
import logging
import os
import re
import secrets
import shlex
import signal
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Sequence

from feedrig import resources
from feedrig.errors import LinkError

__all__ = [
    "repo_root", "build_dir", "program", "run_dir", "state_path", "describe_exit",
    "ProcessPair", "BusPair", "Child", "PROGRAMS", "set_pdeathsig", "read_state", "write_state", "pid_alive", "derive_drive_params",
    "RealtimeOptions", "realtime_argv",
]

log_ = logging.getLogger(__name__)

DEFAULT_URL = "udpm://239.255.76.67:7667?ttl=0"
DEFAULT_PREFIX = "FEEDRIG_"


def default_tick_url(url: str) -> str:
    """The plant link's URL for a drive-link URL: its udpm port + 1 (as the programs do)."""
    m = re.match(r"^(udpm://[^:/?]+:)(\d+)(.*)$", url)
    if not m or not 0 < int(m.group(2)) < 65535:
        return url
    return f"{m.group(1)}{int(m.group(2)) + 1}{m.group(3)}"


def unique_url(url: str) -> str:
    """`url` with a random even port (17000..31998): a spawned pair's own drive link,
    whose plant link is then the port + 1. Every socket joined to a group and port
    receives all of its datagrams: with a port of its own, a pair never sees another
    pair's trace chunks or ticks, which could overflow its receive buffers."""
    m = re.match(r"^(udpm://[^:/?]+:)(\d+)(.*)$", url)
    if not m:
        return url
    return f"{m.group(1)}{17000 + 2 * secrets.randbelow(7500)}{m.group(3)}"


def unique_tick_url(url: str) -> str:
    """The drive-link URL with a random port (17000..31999): a spawned pair's own plant
    link, so that concurrent pairs' tick traffic never shares a socket."""
    m = re.match(r"^(udpm://[^:/?]+:)(\d+)(.*)$", url)
    if not m:
        return url
    return f"{m.group(1)}{17000 + secrets.randbelow(15000)}{m.group(3)}"

#: the name of a foreign firmware process in a pair (`feedrig rig up --firmware CMD`)
FOREIGN_FIRMWARE = "firmware"


def foreign_firmware_argv(cmd: str) -> list[str]:
    """The argv of `--firmware CMD` (shell words, no shell); ValueError naming the option."""
    try:
        argv = shlex.split(cmd)
    except ValueError as e:
        raise ValueError(f"--firmware: {e} in {cmd!r}") from None
    if not argv:
        raise ValueError("--firmware: an empty command")
    return argv


#: the programs of a pair, relative to a build tree (feedrig.resources knows both layouts)
PROGRAMS = {k: v for k, v in resources.PROGRAMS.items() if k in ("feedrig-fw", "feedrig-plant")}


def derive_drive_params(rig_path: Path, out: Path) -> None:
    """Write the drive's parameter file for a rig: its [drive] section over the firmware
    defaults, tick_s = 1 / tick_hz (the native module, the format's one writer; atomic).
    RigFileError for a rig file that does not load, LinkError when the file cannot be written."""
    from feedrig import _native
    from feedrig.errors import RigFileError

    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        _native.write_drive_params(str(rig_path), str(out))
    except _native.RigFileError as e:
        raise RigFileError(f"rig: {rig_path}: {e}") from None
    except (OSError, RuntimeError) as e:
        raise LinkError(f"the drive's parameter file {out}: {e}") from None


def pair_drive_params(given: Path | None, log_dir: Path | None = None) -> tuple[Path, bool]:
    """The drive's parameter file of a pair and whether the pair owns it (derives it at
    start, removes it at stop): `given` is kept (derived only when it does not exist yet);
    else one beside the logs, or a temporary one."""
    if given is not None:
        return Path(given), False
    if log_dir is not None:
        return Path(log_dir) / "feedrig-fw.params", True
    return Path(tempfile.gettempdir()) / f"feedrig-drive-{os.getpid()}-{secrets.token_hex(4)}.params", True


def prepare_drive_params(rig_path: Path, path: Path, owned: bool) -> None:
    if owned or not path.exists():
        derive_drive_params(rig_path, path)


def repo_root() -> Path:
    """The checkout (an installed package: the package folder; feedrig.resources)."""
    return resources.checkout_root() or resources.PACKAGE_DIR


def build_dir() -> Path:
    """The build tree of the programs (feedrig.resources.build_dir; an installed package
    without $FEEDRIG_BUILD_DIR: the package folder, whose bin/ has them)."""
    return resources.build_dir() or resources.PACKAGE_DIR


def program(name: str, link: str = "lcm") -> Path:
    """The path of feedrig-fw or feedrig-plant, built or installed (LinkError if missing); the
    same programs serve both buses (``--link can`` for CAN)."""
    p = resources.program_path(name)
    if not os.access(p, os.X_OK):
        how = ("run `make setup` (or set FEEDRIG_BUILD_DIR to the build tree)" if resources.build_dir() is not None
               else "a broken install: reinstall the feedrig wheel")
        what = f"{name} --link can" if link == "can" else name
        raise LinkError(f"{link}: {what} is not built (expected {p}); {how}")
    return p


def run_dir() -> Path:
    """Where `feedrig rig up` keeps its state files and logs: feedrig.resources.run_dir."""
    try:
        return resources.run_dir()
    except OSError as e:
        raise LinkError(f"lcm: {e}") from None


def state_path(prefix: str, link: str = "lcm") -> Path:
    """The state file of the rig that `feedrig rig up` started: per LCM prefix
    (lcm-rig-P.json), or per CAN interface for --link can (can-rig-IF.json)."""
    safe = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in prefix) or "default"
    return run_dir() / f"{link}-rig-{safe}.json"


def describe_exit(rc: int | None) -> str:
    """'running', 'exited with status 3' or 'killed by signal 9 (SIGKILL)'."""
    if rc is None:
        return "running"
    if rc < 0:
        try:
            name = signal.Signals(-rc).name
        except ValueError:
            name = "?"
        return f"killed by signal {-rc} ({name})"
    return f"exited with status {rc}"


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    # a zombie is not alive
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return True


def set_pdeathsig() -> None:
    """PR_SET_PDEATHSIG = SIGTERM: runs in the child between fork and exec."""
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM, 0, 0, 0)  # PR_SET_PDEATHSIG
    except OSError:
        pass


@dataclass
class Child:
    name: str
    argv: list[str]
    proc: subprocess.Popen[bytes]
    log: IO[bytes]
    log_path: str | None
    returncode: int | None = None

    @property
    def pid(self) -> int:
        return self.proc.pid

    def poll(self) -> int | None:
        if self.returncode is None:
            self.returncode = self.proc.poll()
        return self.returncode

    def log_tail(self, n: int = 8) -> str:
        try:
            self.log.flush()
            self.log.seek(0)
            lines = self.log.read().decode(errors="replace").splitlines()
        except (OSError, ValueError):
            return ""
        return "\n".join(lines[-n:])


class BusPair:
    """What starting, watching and stopping a firmware + plant pair takes on either bus; the
    LCM pair (:class:`ProcessPair`) and the CAN pair (:class:`feedrig.links.can_pair.CanProcessPair`)
    give their programs' names and command lines.

    A subclass is a dataclass with ``rig_path``, ``log_dir``, ``drive_params`` and ``children``
    and calls :meth:`init_drive_params` from its ``__post_init__``."""

    #: the bus, the prefix of its errors ("lcm: ...", "can: ...")
    link: str = "lcm"
    #: each child's own session (``start(new_session=True)``, the supervisor's) keeps PR_SET_PDEATHSIG
    DEATHSIG_IN_SESSION: bool = True
    rig_path: Path
    log_dir: Path | None
    drive_params: Path | None
    children: dict[str, Child]
    drive_params_path: Path
    owns_drive_params: bool

    def init_drive_params(self) -> None:
        self.drive_params_path, self.owns_drive_params = pair_drive_params(self.drive_params, self.log_dir)

    def names(self) -> tuple[str, ...]:
        return ("feedrig-fw", "feedrig-plant")

    def argv(self, name: str) -> list[str]:
        raise NotImplementedError

    def env(self, name: str) -> dict[str, str] | None:
        """The environment of a child (None: this process's)."""
        return None

    def label(self, name: str) -> str:
        """How errors name a child."""
        return name

    def uses_drive_params(self) -> bool:
        return True

    def start(self, *, new_session: bool = False) -> None:
        if self.uses_drive_params():
            prepare_drive_params(self.rig_path, self.drive_params_path, self.owns_drive_params)
        deathsig = set_pdeathsig if (self.DEATHSIG_IN_SESSION or not new_session) else None
        for name in self.names():
            try:
                argv = self.argv(name)
            except ValueError as e:
                self.stop()
                raise LinkError(f"{self.link}: {e}") from None
            if self.log_dir is not None:
                self.log_dir.mkdir(parents=True, exist_ok=True)
                log_path: str | None = str(self.log_dir / f"{name}.log")
                log: IO[bytes] = open(log_path, "w+b")  # noqa: SIM115 (kept open with the child)
            else:
                log_path = None
                log = tempfile.TemporaryFile()
            try:
                proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                                        preexec_fn=deathsig, start_new_session=new_session,
                                        close_fds=True, env=self.env(name))
            except OSError as e:
                log.close()
                self.stop()
                raise LinkError(f"{self.link}: cannot start {name}: {e}") from None
            self.children[name] = Child(name, argv, proc, log, log_path)
            log_.info("%s: started %s (pid %d): %s", self.link, name, proc.pid, shlex.join(argv))

    def poll(self) -> list[Child]:
        """The children that have exited (reaped), in start order."""
        return [c for c in self.children.values() if c.poll() is not None]

    def check(self, doing: str, who: str | None = None) -> None:
        """LinkError naming the process and its exit status if one (or `who`) has exited."""
        dead = [c for c in self.poll() if who is None or c.name in who]
        if dead:
            parts = []
            for c in dead:
                tail = c.log_tail(4)
                parts.append(f"{self.label(c.name)} (pid {c.pid}) {describe_exit(c.returncode)}"
                             + (f"; its last output:\n{tail}" if tail else ""))
            raise LinkError(f"{self.link}: {'; '.join(parts)} (while {doing})")

    def stop(self, timeout_s: float = 3.0) -> dict[str, str]:
        """SIGTERM both, wait, SIGKILL what is left, reap; returns name -> how it ended."""
        for c in self.children.values():
            if c.poll() is None:
                try:
                    c.proc.send_signal(signal.SIGTERM)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + timeout_s
        for c in self.children.values():
            try:
                c.proc.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                log_.info("%s: %s (pid %d) did not stop on SIGTERM within %g s: SIGKILL",
                          self.link, c.name, c.pid, timeout_s)
                c.proc.kill()
                c.proc.wait(5.0)
            c.returncode = c.proc.returncode
        out = {c.name: describe_exit(c.returncode) for c in self.children.values()}
        for c in self.children.values():
            try:
                c.log.close()
            except OSError:
                pass
        if getattr(self, "owns_drive_params", False):
            self.drive_params_path.unlink(missing_ok=True)
        return out


@dataclass
class ProcessPair(BusPair):
    """feedrig-fw + feedrig-plant for one rig on one LCM URL and channel prefix."""

    rig_path: Path
    prefix: str
    url: str = DEFAULT_URL
    tick_url: str | None = None  # None: default_tick_url(url)
    payload_kg: float | None = None
    seed: int = 0
    realtime_hz: float | None = None
    fw_tick_timeout_ms: float | None = None
    plant_tick_timeout_ms: float | None = None
    log_dir: Path | None = None
    rt_priority: int = 0
    #: the drive's parameter file, kept (derived from the rig when missing); None: a temporary one
    drive_params: Path | None = None
    #: a foreign firmware's command line instead of feedrig-fw (a "minimal drive",
    #: docs/firmware-api.md): started with FEEDRIG_PREFIX / FEEDRIG_LCM_URL / FEEDRIG_TICK_URL /
    #: FEEDRIG_RIG / FEEDRIG_SEED in its environment; it speaks the plant link
    firmware: str | None = None
    #: feedback watch and real-time mode (docs/realtime.md): see realtime_argv
    feedback_timeout_ms: float | None = None
    rt: RealtimeOptions | None = None
    children: dict[str, Child] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.init_drive_params()

    def names(self) -> tuple[str, ...]:
        return (FOREIGN_FIRMWARE if self.firmware else "feedrig-fw", "feedrig-plant")

    def foreign_env(self) -> dict[str, str]:
        """The environment a foreign firmware gets: where the plant link is, the rig, the seed."""
        return {**os.environ, "FEEDRIG_PREFIX": self.prefix, "FEEDRIG_LCM_URL": self.url,
                "FEEDRIG_TICK_URL": self.tick_url or default_tick_url(self.url),
                "FEEDRIG_RIG": str(self.rig_path), "FEEDRIG_SEED": str(int(self.seed))}

    def argv(self, name: str) -> list[str]:
        if name == FOREIGN_FIRMWARE:
            return foreign_firmware_argv(self.firmware or "")
        own = (["--params", str(self.drive_params_path)] if name == "feedrig-fw"
               else ["--rig", str(self.rig_path), "--seed", str(int(self.seed))])
        a = [str(program(name)), *own, "--lcm-url", self.url,
             "--tick-url", self.tick_url or default_tick_url(self.url), "--prefix", self.prefix]
        if self.payload_kg is not None and name != "feedrig-fw":
            a += ["--payload-kg", repr(float(self.payload_kg))]
        if self.realtime_hz:
            a += ["--realtime-hz", repr(float(self.realtime_hz))]
        if self.rt_priority:
            a += ["--rt-priority", str(int(self.rt_priority))]
        t = self.fw_tick_timeout_ms if name == "feedrig-fw" else self.plant_tick_timeout_ms
        if t is not None:
            a += ["--tick-timeout-ms", repr(float(t))]
        return a + realtime_argv(name, self.feedback_timeout_ms, self.rt)

    def env(self, name: str) -> dict[str, str] | None:
        return self.foreign_env() if name == FOREIGN_FIRMWARE else None

    def uses_drive_params(self) -> bool:
        return not self.firmware


@dataclass(frozen=True)
class RealtimeOptions:
    """Real-time mode of a split pair (docs/realtime.md): each process's CPU (None: not
    pinned), a tick's deadline after its release [us] (None: one period), what a miss does
    ("count": counted, the run goes on; "fault": the run ends, the drive faults) and the
    plant's per-run statistics file (JSON lines; None: none)."""

    cpu_fw: int | None = None
    cpu_plant: int | None = None
    deadline_us: float | None = None
    miss_policy: str = "count"
    stats_file: Path | None = None


def realtime_argv(name: str, feedback_timeout_ms: float | None, rt: RealtimeOptions | None) -> list[str]:
    """The feedback and real-time options of feedrig-fw / feedrig-plant (both links)."""
    a: list[str] = []
    if name == "feedrig-fw" and feedback_timeout_ms is not None:
        a += ["--feedback-timeout-ms", repr(float(feedback_timeout_ms))]
    if rt is None:
        return a
    cpu = rt.cpu_fw if name == "feedrig-fw" else rt.cpu_plant
    if cpu is not None:
        a += ["--cpu", str(int(cpu))]
    if rt.deadline_us is not None:
        a += ["--deadline-us", repr(float(rt.deadline_us))]
    if rt.miss_policy != "count":
        a += ["--miss-policy", rt.miss_policy]
    if name == "feedrig-plant" and rt.stats_file is not None:
        a += ["--stats-file", str(rt.stats_file)]
    return a


def read_state(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def write_state(path: Path, state: dict[str, Any]) -> None:
    tmp = path.with_suffix(path.suffix + f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(state, indent=2) + "\n")
    os.replace(tmp, path)


def all_states(link: str = "lcm") -> list[tuple[Path, dict[str, Any]]]:
    out = []
    for p in sorted(run_dir().glob(f"{link}-rig-*.json")):
        s = read_state(p)
        if s is not None:
            out.append((p, s))
    return out


def running_pair(link: str, key: str) -> tuple[Path, dict[str, Any]] | None:
    """The pair `feedrig rig up` started on bus address ``key`` (an LCM prefix, or a CAN
    interface for ``link="can"``) if its supervisor is alive, else None."""
    path = state_path(key, link)
    st = read_state(path)
    if not st:
        return None
    sup = int(st.get("supervisor", {}).get("pid", 0) or 0)
    return (path, st) if sup and pid_alive(sup) else None


def bus_conflict(link: str, key: str, *, starting: str = "this command") -> str | None:
    """One drive per bus address: why ``starting`` may not start a firmware/plant pair on ``key``
    (the LCM prefix, or the CAN interface for ``link="can"``) when `feedrig rig up` has one up
    there, with the ways out (--attach, `feedrig rig down`); None when the address is free.
    A second CAN pair would be a second drive node 1 on the bus (its SDO answers and PDOs mixed
    with the first's); a second LCM pair on one prefix would answer the same channels."""
    found = running_pair(link, key)
    if found is None:
        return None
    _, st = found
    sup = st.get("supervisor", {}).get("pid")
    if link == "can":
        where, opt = f"{key} (drive node {st.get('node_id') or 1})", f"--can-if {key}"
    else:
        where, opt = f"prefix {key}", f"--prefix {key}"
    return (f"--link {link}: a rig is already up on {where}, started by `feedrig rig up` (supervisor pid {sup}); "
            f"{starting} would start a second drive there: use the running one with --attach, or stop it with "
            f"`feedrig rig down --link {link} {opt}`")


def children_argv(state: dict[str, Any]) -> Sequence[str]:
    return [c.get("name", "?") for c in state.get("processes", [])]
