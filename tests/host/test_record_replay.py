"""Recording and replay (issue 20): `--record FILE` on --link lcm writes an LCM event log that
`feedrig replay FILE` reads back into the live run's trace bit for bit; the LCM Python bindings
and an `lcm-logger` capture of the same run read the same; a recording that lost part of the
trace is refused, never read as a shorter trace."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from feedrig.cli import main
from feedrig.replay import ReplayError, read_recording, recording_format

from lcm_env import require_multicast

GAINS = (13.453, 0.005133, 261.67, 0.0012, 208.333)


def _lcm_logger() -> str | None:
    here = Path(sys.executable).parent / "lcm-logger"  # the lcm wheel's, beside the venv's python
    return str(here) if here.is_file() else shutil.which("lcm-logger")


@pytest.mark.lcm
def test_lcm_recording_and_an_lcm_logger_capture_replay_the_live_trace(tmp_path: Path) -> None:
    require_multicast()
    import lcm

    import feedrig
    from feedrig.links.lcm_link import load_types

    rec, cap = tmp_path / "run.lcmlog", tmp_path / "logger.lcmlog"
    logger_exe = _lcm_logger()
    with feedrig.open_rig("paper-rigid", link="lcm", seed=5, record=rec) as rig:
        logger = None
        if logger_exe is not None:  # the field's own capture of the same drive link, beside ours
            prefix = rig.link.prefix
            logger = subprocess.Popen([logger_exe, f"--lcm-url={rig.link.url}", "-c", f"{prefix}.*", "-q", "-f",
                                       "--flush-interval=20", str(cap)],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            # subscribed before the run's first message: probes on the prefix until one is in its log
            probe = lcm.LCM(rig.link.url)
            deadline = time.monotonic() + 30.0
            while not (cap.is_file() and cap.stat().st_size > 0) and time.monotonic() < deadline:
                probe.publish(prefix + "PROBE", b"probe")
                time.sleep(0.1)
            assert cap.is_file() and cap.stat().st_size > 0, "lcm-logger did not start"
        rig.set_gains(feedrig.Gains(*GAINS))
        live = rig.run(feedrig.StepTest(amplitude_m=0.05, duration_s=0.02))
        time.sleep(0.2)
        if logger is not None:
            logger.send_signal(signal.SIGINT)
            logger.wait(10)
    assert recording_format(rec) == "lcm"
    runs = read_recording(rec)
    assert len(runs) == 1
    got = runs[0].trace
    assert got.equal(live) and got.n_samples == live.n_samples == 400
    assert got.faults == live.faults == [] and got.tick_s == live.tick_s
    assert got.trigger_tick == live.trigger_tick and got.pre_trigger == live.pre_trigger
    assert got.metadata["gains"] == live.metadata["gains"] and got.metadata["rig"] == "paper-rigid"
    assert got.metadata["test"] == {"kind": "step", "amplitude_m": 0.05, "duration_s": 0.02}

    # the LCM Python bindings read it: every event decodes with the generated types
    t = load_types()
    chunks = 0
    for ev in lcm.EventLog(str(rec), "r"):
        if ev.channel.endswith("TRACE_CHUNK"):
            c = t.lcmt_trace_chunk.decode(ev.data)
            name = list(live.channels)[c.channel]
            assert np.array_equal(np.asarray(c.samples), live[name][c.first:c.first + c.count])
            chunks += 1
    assert chunks >= len(live.channels)

    if logger_exe is not None:
        cap_runs = read_recording(cap)
        assert len(cap_runs) == 1 and cap_runs[0].trace.equal(live)


@pytest.mark.lcm
def test_record_and_replay_from_the_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`feedrig step --link lcm --record F` then `feedrig replay F`: the same CSV byte for byte and
    the same metrics; a recording missing a trace chunk is refused (exit 2) naming what is missing."""
    require_multicast()
    rec, live_csv, rep_csv = tmp_path / "step.lcmlog", tmp_path / "live.csv", tmp_path / "replay.csv"
    rc = main(["step", "--gains", "aga_rigid_flexible", "--rig", "paper-flexible", "--duration", "0.02",
               "--link", "lcm", "--record", str(rec), "--trace-out", str(live_csv), "--json"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    live = json.loads(out)
    rc = main(["replay", str(rec), "--trace-out", str(rep_csv), "--json"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    got = json.loads(out)
    assert got["n_runs"] == 1 and got["format"] == "lcm"
    assert rep_csv.read_bytes() == live_csv.read_bytes()
    m = got["runs"][0]["metrics"]
    for k in ("fitness", "settling_time_s", "overshoot_pct", "iae", "iso", "peak_current_a"):
        assert m[k] == live[k], k

    # drop the events of one trace chunk: the replay names the missing samples (exit 2)
    import lcm

    cut = tmp_path / "cut.lcmlog"
    src, dst = lcm.EventLog(str(rec), "r"), lcm.EventLog(str(cut), "w", overwrite=True)
    dropped = 0
    for ev in src:
        if ev.channel.endswith("TRACE_CHUNK") and dropped == 0:
            dropped += 1
            continue
        dst.write_event(ev.timestamp, ev.channel, ev.data)
    src.close()
    dst.close()
    with pytest.raises(ReplayError, match="lacks"):
        read_recording(cut)
    rc = main(["replay", str(cut), "--json"])
    out, err = capsys.readouterr()
    assert rc == 2 and "lacks" in err and json.loads(out)["exit_status"] == 2


@pytest.mark.unit
def test_replay_refuses_what_is_not_a_recording(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "x.bin"
    bad.write_bytes(b"not a log at all")
    for argv in (["replay", str(bad)], ["replay", str(tmp_path / "missing.lcmlog")]):
        rc = main(argv)
        _, err = capsys.readouterr()
        assert rc == 2 and len(err.strip().splitlines()) == 1 and "replay:" in err
    dump = tmp_path / "run.log"  # a candump -L log: named as such, not read as an empty recording
    dump.write_text("(1.500000) vcan0 701#05\n")
    rc = main(["replay", str(dump)])
    _, err = capsys.readouterr()
    assert rc == 2 and "candump -L" in err and "not supported" in err
    rc = main(["step", "--gains", "non_optimized", "--record", str(tmp_path / "r.lcmlog")])  # --link linked
    _, err = capsys.readouterr()
    assert rc == 2 and "--record" in err
    assert not (tmp_path / "r.lcmlog").exists()
