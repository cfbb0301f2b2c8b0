"""The native layers and their one-way arrows (docs/architecture.md, "Native layers").

    transport/   <-  firmware/ (core, then its ports)
    transport/   <-  sim/      (plant, then its ports)
    firmware/ + sim/  <-  linked/  (the in-process rig)

Every quoted ``#include`` of a C/C++ file in these folders is resolved to the one
header of the repository it names (or to a generated LCM type, lcm_types/), and
the arrow from the file's layer to the header's layer must be allowed; the CMake
files must not link across the same boundaries either. A header name that two
layers both provide, or that nothing provides, fails too: the check cannot be
dodged by a duplicate or a typo.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

SOURCES = (".c", ".h", ".cpp", ".hpp")
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)
LCM_TYPE = re.compile(r"^feedrig_lcm/lcmt_\w+\.hpp$")

#: the layer of a path (first match), and what each layer may include
LAYERS = (
    ("firmware/port/", "firmware-port"),
    ("firmware/", "firmware-core"),
    ("sim/", "sim"),
    ("transport/", "transport"),
    ("linked/", "linked"),
    ("lcm_types/", "lcm-types"),
)
ALLOWED = {
    "transport": {"transport", "lcm-types"},
    "firmware-core": {"firmware-core", "transport"},
    "firmware-port": {"firmware-port", "firmware-core", "transport", "lcm-types"},
    "sim": {"sim", "transport", "lcm-types"},
    "linked": {"linked", "firmware-port", "firmware-core", "sim", "transport"},
}
#: CMake targets each layer's CMakeLists.txt may not link
FORBIDDEN_TARGETS = {
    "transport": {"feedrig_firmware", "feedrig_port", "feedrig_canopen", "feedrig_sim", "feedrig_linked"},
    "firmware-core": {"feedrig_sim", "feedrig_linked", "feedrig_port"},
    "firmware-port": {"feedrig_sim", "feedrig_linked", "feedrig_can_plant"},
    "sim": {"feedrig_firmware", "feedrig_port", "feedrig_canopen", "feedrig_linked", "feedrig_can_fw"},
}
LINK = re.compile(r"target_link_libraries\s*\(([^)]*)\)", re.S)


def layer_of(rel: str) -> str | None:
    for prefix, name in LAYERS:
        if rel.startswith(prefix):
            return name
    return None


def include_violations(root: Path) -> list[str]:
    """Every forbidden, ambiguous or unresolved include under root's layers, as text."""
    files = [p for p in root.rglob("*") if p.suffix in SOURCES and p.is_file()
             and layer_of(p.relative_to(root).as_posix()) is not None]
    headers = [p.relative_to(root).as_posix() for p in files if p.suffix in (".h", ".hpp")]
    out: list[str] = []
    for f in files:
        rel = f.relative_to(root).as_posix()
        me = layer_of(rel)
        assert me is not None
        for m in INCLUDE.finditer(f.read_text(errors="replace")):
            inc = m.group(1)
            beside = (f.parent / inc).resolve()
            if beside.is_file() and beside.is_relative_to(root.resolve()):
                cands = [beside.relative_to(root.resolve()).as_posix()]
            else:
                cands = [h for h in headers if h == inc or h.endswith("/" + inc)]
            if not cands and LCM_TYPE.match(inc):
                cands = ["lcm_types/" + inc]
            layers = {layer_of(c) for c in cands}
            if not cands:
                out.append(f"{rel}: #include \"{inc}\": no header of the repository has that name")
            elif len(layers) > 1:
                out.append(f"{rel}: #include \"{inc}\": ambiguous, provided by {', '.join(sorted(cands))}")
            elif (to := layers.pop()) not in ALLOWED.get(me, set()):
                out.append(f"{rel} ({me}) includes {cands[0]} ({to}): {me} may include only "
                           f"{', '.join(sorted(ALLOWED[me]))}")
    return out


def link_violations(root: Path) -> list[str]:
    out: list[str] = []
    for f in root.rglob("CMakeLists.txt"):
        rel = f.relative_to(root).as_posix()
        me = layer_of(rel)
        if me not in FORBIDDEN_TARGETS:
            continue
        for m in LINK.finditer(f.read_text()):
            for t in sorted(set(m.group(1).split()[1:]) & FORBIDDEN_TARGETS[me]):  # [0]: the target itself
                out.append(f"{rel} ({me}) links {t}")
    return out


def test_no_arrow_runs_the_wrong_way(repo_root: Path) -> None:
    assert include_violations(repo_root) == []
    assert link_violations(repo_root) == []


def test_every_layer_is_scanned(repo_root: Path) -> None:
    """The check sees the files it is about (a moved folder would otherwise pass silently)."""
    for rel in ("transport/can/co_link.h", "transport/include/feedrig/fr_io.h", "transport/lcm/lcm_port.hpp",
                "transport/socketcan/socketcan.hpp", "firmware/port/linux/feedrig_fw.cpp",
                "firmware/port/linux/can_fw.cpp", "sim/port/feedrig_plant.cpp", "sim/port/can_plant.cpp",
                "linked/linked_rig.hpp", "firmware/include/feedrig/fr_axis.h"):
        assert (repo_root / rel).is_file(), rel
        assert layer_of(rel) is not None


def _tree(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return root


def test_the_check_catches_each_wrong_arrow(tmp_path: Path) -> None:
    root = _tree(tmp_path, {
        "transport/include/feedrig/fr_io.h": "",
        "transport/can/co_link.h": '#include "feedrig/fr_axis.h"\n',  # transport -> firmware
        "firmware/include/feedrig/fr_axis.h": '#include "feedrig/fr_io.h"\n',  # allowed
        "firmware/port/linux/fw.cpp": '#include "feedrig/sim/rig.hpp"\n#include "co_link.h"\n'
                                      '#include "feedrig_lcm/lcmt_sensors.hpp"\n',  # -> sim; then allowed
        "sim/include/feedrig/sim/rig.hpp": '#include "feedrig/fr_io.h"\n',  # allowed
        "sim/port/plant.cpp": '#include "drive_service.hpp"\n#include "nowhere.hpp"\n',  # -> firmware port; unknown
        "firmware/port/common/drive_service.hpp": "",
        "linked/linked_rig.hpp": '#include "drive_service.hpp"\n#include "feedrig/sim/rig.hpp"\n',  # allowed
        "sim/CMakeLists.txt": "target_link_libraries(feedrig_sim PUBLIC Eigen3::Eigen feedrig_firmware)\n",
        "firmware/port/linux/CMakeLists.txt": "target_link_libraries(feedrig-fw PRIVATE feedrig_port)\n",
    })
    got = include_violations(root)
    assert sorted(got) == sorted([
        "transport/can/co_link.h (transport) includes firmware/include/feedrig/fr_axis.h (firmware-core): "
        "transport may include only lcm-types, transport",
        "firmware/port/linux/fw.cpp (firmware-port) includes sim/include/feedrig/sim/rig.hpp (sim): "
        "firmware-port may include only firmware-core, firmware-port, lcm-types, transport",
        "sim/port/plant.cpp (sim) includes firmware/port/common/drive_service.hpp (firmware-port): "
        "sim may include only lcm-types, sim, transport",
        'sim/port/plant.cpp: #include "nowhere.hpp": no header of the repository has that name',
    ])
    assert link_violations(root) == ["sim/CMakeLists.txt (sim) links feedrig_firmware"]
    # a header two layers both provide is refused, not resolved to the allowed one
    _tree(tmp_path, {"sim/include/drive_service.hpp": ""})
    assert any("ambiguous" in v and "drive_service.hpp" in v for v in include_violations(root))
