"""feedrig's errors: the bottom of the host's layers (nothing here imports the rest).

The links (:mod:`feedrig.links`) raise :class:`LinkError` for a transport that failed and hand
refusals back as values; the rig (:mod:`feedrig.rig`) turns refusals into :class:`ParamRefused`
and :class:`DriveError` and checks traces (:class:`TraceError`). The CLI maps them to exit
statuses (bad input 2, a failed run 1).
"""

from __future__ import annotations

import os

__all__ = ["FeedrigError", "RigFileError", "ParamRefused", "DriveError", "LinkError", "TraceError",
           "rig_file_error"]


class FeedrigError(Exception):
    """Base of feedrig's errors."""


class RigFileError(FeedrigError, ValueError):
    """A rig file that does not exist, does not parse, or has a bad value (names the key)."""


def rig_file_error(path: str | os.PathLike[str], e: BaseException) -> RigFileError:
    """The native loader's refusal as a RigFileError that names the file: ``rig: PATH: KEY: why``."""
    msg = str(e).removeprefix("rig: ")
    return RigFileError(f"rig: {msg}" if str(path) in msg else f"rig: {path}: {msg}")


class ParamRefused(FeedrigError, ValueError):
    """The drive refused a parameter set; the previous set stays active."""

    def __init__(self, param: str, reason: str, code: int = 0) -> None:
        super().__init__(reason)
        self.param = param
        self.reason = reason
        self.code = code


class DriveError(FeedrigError, RuntimeError):
    """The drive refused a command or faulted."""


class LinkError(FeedrigError, RuntimeError):
    """The link to the drive or the plant failed (timeout, lost process, bus error)."""


class TraceError(FeedrigError, RuntimeError):
    """A trace could not be read back whole and intact."""
