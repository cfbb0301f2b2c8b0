"""What produced a result: library versions, the source commit, the rig file's bytes.

A run folder holds ``run.json`` with :func:`versions` and :func:`source_commit`, and a copy of
the rig file with its SHA-256 (:func:`copy_rig_file`), so a user rig is recorded by its
content, not by a relative path that means something else tomorrow (issue 24)."""

from __future__ import annotations

import hashlib
import importlib.metadata
import platform
import shutil
import subprocess
from pathlib import Path
from typing import Any

__all__ = ["copy_rig_file", "rig_file_record", "source_commit", "versions"]

#: distributions whose versions a result depends on (the optional ones where installed)
_DISTRIBUTIONS = ("numpy", "scipy", "cma", "matplotlib", "python-can", "canopen", "cantools", "lcm", "control",
                  "dask", "distributed")


def versions() -> dict[str, str | None]:
    """feedrig, the firmware, Python and every library above (None: not installed)."""
    import feedrig
    from feedrig import _native

    out: dict[str, str | None] = {"feedrig": feedrig.__version__, "firmware": _native.FIRMWARE_VERSION,
                                  "python": platform.python_version()}
    for name in _DISTRIBUTIONS:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    return out


def source_commit() -> str | None:
    """``git describe --always --dirty --abbrev=40`` of the checkout this package runs from, or
    None when it is not run from a git checkout (an installed wheel)."""
    here = Path(__file__).resolve().parent
    try:
        r = subprocess.run(["git", "-C", str(here), "describe", "--always", "--dirty", "--abbrev=40"],
                           capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return r.stdout.strip() or None if r.returncode == 0 else None


def rig_file_record(path: str | Path) -> dict[str, Any]:
    """The rig file's absolute path, size and SHA-256."""
    p = Path(path).resolve()
    data = p.read_bytes()
    return {"path": str(p), "bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}


def copy_rig_file(path: str | Path, out_dir: str | Path) -> dict[str, Any]:
    """Copy the rig file into ``out_dir`` (as ``rig.toml``) and return :func:`rig_file_record`
    of the original with the copy's name."""
    rec = rig_file_record(path)
    dest = Path(out_dir) / "rig.toml"
    shutil.copyfile(rec["path"], dest)
    rec["copy"] = dest.name
    return rec
