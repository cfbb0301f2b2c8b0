"""Recording a split-link run in the field's own log formats (``--record FILE``).

- LCM: an LCM event log, the format ``lcm-logger`` writes and ``lcm-logplayer``,
  ``lcm-spy`` and the LCM bindings (``lcm.EventLog``) read. It holds every message of
  the drive link on the pair's channel prefix, both ways (what ``lcm-logger
  --lcm-url URL -c 'PREFIX.*'`` captures): the host's commands and the drive's and
  the plant's answers, among them the trace as the drive sent it (``TRACE_INFO``,
  ``TRACE_CHUNK``). The plant link (``SENSORS`` / ``ACTUATION``, one pair per tick on
  the tick URL) is the two processes' own and is not in it; ``lcm-logger --lcm-url
  TICK_URL`` captures it (docs/field-tools.md).

:func:`feedrig.replay.read_recording` reads a recording (or an ``lcm-logger`` capture)
back into the traces and metrics of its runs.
"""

from __future__ import annotations

import os
import re
import time
from pathlib import Path
from typing import Any

__all__ = ["LcmRecorder"]


class LcmRecorder:
    """Every message on ``prefix.*`` of an open ``lcm.LCM`` into an event log at ``path``
    (written as it arrives: the LCM instance dispatches to it while the link pumps).
    :meth:`close` takes what is still queued, then closes the log."""

    def __init__(self, lc: Any, prefix: str, path: str | os.PathLike[str]) -> None:
        import lcm

        self.path = Path(path)
        self.events = 0
        self._lc = lc
        self._log = lcm.EventLog(str(self.path), "w", overwrite=True)
        self._sub = lc.subscribe(re.escape(prefix) + ".*", self._on_message)

    def _on_message(self, channel: str, data: bytes) -> None:
        self._log.write_event(int(time.time() * 1e6), channel, data)
        self.events += 1

    def close(self, drain_s: float = 0.05) -> None:
        """Take the messages still queued (up to ``drain_s`` of silence), then close the log."""
        if self._log is None:
            return
        try:
            deadline = time.monotonic() + 1.0
            while time.monotonic() < deadline and self._lc.handle_timeout(max(1, int(drain_s * 1000))) > 0:
                pass
        except Exception:  # the instance may be gone with the pair; what was written stays
            pass
        try:
            self._lc.unsubscribe(self._sub)
        except Exception:
            pass
        self._log.close()
        self._log = None
