"""The field's tools read the project's files (issue 20, docs/field-tools.md): `cantools decode`
decodes a `candump -L` log of the bus's frames with the project's DBC; lcm-gen's Java binding
is built where a JDK is (for lcm-spy)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from feedrig import resources

pytestmark = pytest.mark.unit


def test_cantools_decode_reads_a_candump_log_with_the_dbc(tmp_path: Path) -> None:
    import can
    import cantools

    db = cantools.database.load_file(str(resources.dbc_path()))
    sensors = db.get_message_by_name("SENSORS")
    values = {s.name: 0 for s in sensors.signals}
    values.update(tick=1234, encoder_pos_m=0.0123456789, current_a=-4.5, interferometer_m=0.0123)
    data = sensors.encode(values, strict=False)
    log = tmp_path / "run.log"
    w = can.CanutilsLogWriter(str(log), channel="vcan0")
    w.on_message_received(can.Message(arbitration_id=sensors.frame_id, data=data, is_extended_id=False,
                                      is_fd=len(data) > 8, timestamp=1.5))
    hb = db.get_message_by_name("HEARTBEAT_DRIVE")
    w.on_message_received(can.Message(arbitration_id=hb.frame_id, data=bytes([5]), is_extended_id=False,
                                      timestamp=1.6))
    w.stop()
    text = log.read_text()
    assert text.startswith("(1.500000) vcan0 182##") or text.startswith("(1.500000) vcan0 182#"), text
    r = subprocess.run([sys.executable, "-m", "cantools", "decode", str(resources.dbc_path())],
                       input=text, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "SENSORS(" in r.stdout and "encoder_pos_m: 0.0123456789 m" in r.stdout, r.stdout
    assert "tick: 1234 ticks" in r.stdout and "HEARTBEAT_DRIVE(" in r.stdout, r.stdout
    # cantools plot, as docs/field-tools.md gives it, into a file
    png = tmp_path / "plot.png"
    r = subprocess.run([sys.executable, "-m", "cantools", "plot", str(resources.dbc_path()), "*SENSORS.encoder_pos_m",
                        "-o", str(png)], input=text, capture_output=True, text=True, timeout=120,
                       env={**os.environ, "MPLBACKEND": "Agg"})
    assert r.returncode == 0, r.stderr
    assert png.is_file() and png.read_bytes()[:4] == b"\x89PNG"


def test_the_java_lcm_types_are_built_where_a_jdk_is(repo_root: Path) -> None:
    if shutil.which("javac") is None:
        pytest.skip("no JDK here: the Java LCM types (lcm-spy) are not built (docs/field-tools.md)")
    build = resources.build_dir()
    assert build is not None
    jar = build / "lcm_types" / "feedrig_lcmtypes.jar"
    assert jar.is_file(), f"{jar}: a JDK is here, so the build makes it (lcm_types/CMakeLists.txt)"
    import zipfile

    names = set(zipfile.ZipFile(jar).namelist())
    assert "feedrig_lcm/lcmt_trace_chunk.class" in names and "feedrig_lcm/lcmt_sensors.class" in names
