"""Recording a CAN run in ``candump -L`` format (``--record FILE`` on ``--link can``).

:class:`CanRecorder` opens a second python-can SocketCAN bus on the link's interface, with no
filter and ``receive_own_messages`` on, and hands every frame it sees to python-can's own
:class:`can.io.CanutilsLogWriter` through a :class:`can.Notifier`: the host's SDO requests,
NMT and controlword PDOs (SocketCAN loops them back to every other socket), the drive's and
the plant's answers, PDOs and heartbeats, among them the trace as the drive sent it (the SDO
block uploads of 0x2302 sub 4). The file is what ``candump -L IF`` writes, read by
``canplayer``, ``cantools decode`` and python-can's ``can.LogReader``;
:mod:`feedrig.can_replay` reads it back into the run's trace (``feedrig replay FILE``).
"""

from __future__ import annotations

import os
import socket
import time
from pathlib import Path
from typing import Any

from feedrig.errors import LinkError

__all__ = ["CanRecorder", "RECORD_RCVBUF_BYTES"]

#: the recording socket's receive buffer [bytes]: the drive answers a trace window's block upload
#: with up to 127 frames at once, faster than the writer's thread takes them, and a socket with
#: the default buffer (net.core.rmem_default) drops some (SO_RCVBUFFORCE as root, else up to
#: net.core.rmem_max)
RECORD_RCVBUF_BYTES = 8 << 20
#: SO_RCVBUFFORCE (Linux, socket(7)) where the socket module does not name it
_SO_RCVBUFFORCE = getattr(socket, "SO_RCVBUFFORCE", 33)


class CanRecorder:
    """Every frame on ``can_if`` into the ``candump -L`` log ``path``, from construction until
    :meth:`close` (``fd``: open the bus as CAN FD, to see FD frames too)."""

    def __init__(self, can_if: str, path: str | os.PathLike[str], *, fd: bool = True) -> None:
        import can

        self.path = Path(path)
        self.can_if = can_if
        try:
            self._bus: Any = can.Bus(interface="socketcan", channel=can_if, fd=fd, receive_own_messages=True)
        except (OSError, can.CanError) as e:
            raise LinkError(f"can: --record: cannot open {can_if} to record: {e}") from None
        sock = getattr(self._bus, "socket", None)
        if sock is not None:
            try:
                sock.setsockopt(socket.SOL_SOCKET, _SO_RCVBUFFORCE, RECORD_RCVBUF_BYTES)
            except OSError:  # not root: as much as net.core.rmem_max allows
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECORD_RCVBUF_BYTES)
        try:
            self._writer: Any = can.io.CanutilsLogWriter(self.path, channel=can_if)
        except OSError as e:
            self._bus.shutdown()
            raise LinkError(f"can: --record: cannot write {self.path}: {e.strerror or e}") from None
        self._notifier: Any = can.Notifier(self._bus, [self._writer], timeout=0.05)

    def close(self, drain_s: float = 0.1) -> None:
        """Take the frames still on their way (``drain_s``), then stop and close the log."""
        if self._notifier is None:
            return
        time.sleep(max(0.0, drain_s))
        try:
            self._notifier.stop(timeout=1.0)
        finally:
            self._notifier = None
            self._writer.stop()
            self._bus.shutdown()
