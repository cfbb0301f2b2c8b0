"""Where feedrig's files are: in a checkout, or in an installed wheel.

The one place that knows the layout (issue 20). Two layouts:

- **checkout** (``make setup``: ``.venv`` with the editable install of ``host/``): the
  package is ``<repo>/host/feedrig``; the rig files, EDS, DBC and Modelica models are in
  the source tree, the programs and the generated LCM types in the build tree
  (``$FEEDRIG_BUILD_DIR``, relative to the repository when relative, or ``<repo>/build``:
  the same rule as ``scripts/setup.sh``).
- **installed** (``pip install .``: a platform wheel, scikit-build-core driving the
  CMake build and its install rules, ``cmake/FeedrigInstall.cmake``): everything inside
  the package, ``feedrig/bin/`` (the programs), ``feedrig/share/feedrig/`` (``rigs/``,
  ``canopen/``, ``can/``, ``modelica/``, ``lcm_types/``), ``feedrig/lib/`` and
  ``feedrig/include/`` (the plant's C API and the CMake / pkg-config package).

``$FEEDRIG_BUILD_DIR`` set takes the programs and LCM types from that build tree in
either layout, ``$FEEDRIG_RIG_DIR`` the rig files from that folder.

Run state (``feedrig rig up``'s state files and the pair's logs) goes to a per-user
folder, never into the install or the checkout: :func:`run_dir`.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["PACKAGE_DIR", "layout", "checkout_root", "build_dir", "share_dir", "rig_dir", "modelica_dir",
           "eds_path", "dbc_path", "dbc_classic_path", "lcm_types_dir", "lcm_python_types_dir",
           "program_path", "PROGRAMS", "run_dir", "run_dir_candidates"]

PACKAGE_DIR = Path(__file__).resolve().parent

#: the programs the split links start: where each is in a build tree (the installed
#: package has them all in feedrig/bin/)
PROGRAMS: dict[str, Path] = {
    "feedrig-fw": Path("firmware/port/linux/feedrig-fw"),
    "feedrig-plant": Path("sim/port/feedrig-plant"),
    "feedrig-can-fw": Path("firmware/port/linux/feedrig-can-fw"),
    "feedrig-can-plant": Path("sim/port/feedrig-can-plant"),
}


def checkout_root() -> Path | None:
    """The repository when the package runs from its checkout (host/feedrig), else None."""
    root = PACKAGE_DIR.parents[1]
    if (root / "CMakeLists.txt").is_file() and (root / "sim" / "rigs").is_dir() and PACKAGE_DIR.parent.name == "host":
        return root
    return None


def _installed_share() -> Path | None:
    p = PACKAGE_DIR / "share" / "feedrig"
    return p if (p / "rigs").is_dir() else None


def layout() -> str:
    """'checkout' or 'installed' (what the files are found in)."""
    return "checkout" if checkout_root() is not None else "installed"


def build_dir() -> Path | None:
    """The build tree whose programs and LCM types are used: $FEEDRIG_BUILD_DIR, or the
    checkout's build/; None for an installed package without $FEEDRIG_BUILD_DIR."""
    env = os.environ.get("FEEDRIG_BUILD_DIR")
    root = checkout_root()
    if env:
        p = Path(env)
        return p if p.is_absolute() or root is None else root / p
    return root / "build" if root is not None else None


def share_dir() -> Path:
    """The installed package's data folder (feedrig/share/feedrig); in a checkout the
    source tree's files are used instead, so this is only for the installed layout."""
    s = _installed_share()
    if s is None:
        raise FileNotFoundError(f"feedrig: no data folder {PACKAGE_DIR / 'share' / 'feedrig'} and no checkout "
                                f"around {PACKAGE_DIR}: a broken install (reinstall the wheel)")
    return s


def _source_or_share(source_rel: str, share_rel: str) -> Path:
    root = checkout_root()
    return root / source_rel if root is not None else share_dir() / share_rel


def rig_dir() -> Path:
    """Where the shipped rig files are ($FEEDRIG_RIG_DIR overrides)."""
    env = os.environ.get("FEEDRIG_RIG_DIR")
    if env:
        return Path(env)
    return _source_or_share("sim/rigs", "rigs")


def modelica_dir() -> Path:
    """The committed Modelica reference models (sim/modelica)."""
    return _source_or_share("sim/modelica", "modelica")


def eds_path() -> Path:
    """The drive's EDS (firmware/port/canopen/feedrig-drive.eds)."""
    return _source_or_share("firmware/port/canopen/feedrig-drive.eds", "canopen/feedrig-drive.eds")


def dbc_path() -> Path:
    """The CAN bus's DBC (transport/can/feedrig.dbc)."""
    return _source_or_share("transport/can/feedrig.dbc", "can/feedrig.dbc")


def dbc_classic_path() -> Path:
    """The classic-bus segment frames' DBC (--can-mode classic)."""
    return dbc_path().with_name("feedrig-classic.dbc")


def lcm_types_dir() -> Path:
    """The LCM message definitions (*.lcm)."""
    return _source_or_share("lcm_types", "lcm_types")


def lcm_python_types_dir() -> Path:
    """The lcm-gen Python package ``feedrig_lcm`` of the message types (its folder)."""
    b = build_dir()
    if b is not None:
        return b / "lcm_types" / "python" / "feedrig_lcm"
    return share_dir() / "lcm_types" / "python" / "feedrig_lcm"


def program_path(name: str) -> Path:
    """Where program ``name`` (a key of PROGRAMS) is: the build tree's, or the installed one."""
    if name not in PROGRAMS:
        raise KeyError(f"unknown program {name!r} (one of {', '.join(PROGRAMS)})")
    b = build_dir()
    if b is not None:
        return b / PROGRAMS[name]
    return PACKAGE_DIR / "bin" / name


def run_dir_candidates() -> list[Path]:
    """Where run state may go, in order: $FEEDRIG_RUN_DIR (``feedrig --run-dir DIR`` sets it)
    alone when set; else $XDG_STATE_HOME/feedrig (default ~/.local/state/feedrig),
    $XDG_RUNTIME_DIR/feedrig, and <tmp>/feedrig-<uid>."""
    env = os.environ.get("FEEDRIG_RUN_DIR")
    if env:
        return [Path(env)]
    cands: list[Path] = []
    xdg_state = os.environ.get("XDG_STATE_HOME")
    if xdg_state and Path(xdg_state).is_absolute():
        cands.append(Path(xdg_state) / "feedrig")
    else:
        home = os.environ.get("HOME")
        if home and Path(home).is_absolute():
            cands.append(Path(home) / ".local" / "state" / "feedrig")
    xdg_rt = os.environ.get("XDG_RUNTIME_DIR")
    if xdg_rt and Path(xdg_rt).is_absolute():
        cands.append(Path(xdg_rt) / "feedrig")
    cands.append(Path(tempfile.gettempdir()) / f"feedrig-{os.getuid()}")
    return cands


def run_dir() -> Path:
    """The first writable folder of :func:`run_dir_candidates` (made if missing);
    OSError naming them all when none is."""
    cands = run_dir_candidates()
    for c in cands:
        try:
            c.mkdir(parents=True, exist_ok=True)
            if os.access(c, os.W_OK):
                return c
        except OSError:
            continue
    raise OSError(f"no writable run directory among {', '.join(map(str, cands))} (give one with --run-dir DIR)")
