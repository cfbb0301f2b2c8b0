"""Faults and bad input on the LCM link: the firmware watchdog, lost, duplicated
and out-of-order messages, a killed plant, a killed firmware, messages that do
not decode, nobody answering. In each case the survivor reports the fault, the
host call ends with a clear LinkError (or the drive's fault) within a bounded
time, and nothing hangs (every wait here is bounded by the link's timeouts).
"""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterator

import pytest

from feedrig.links.lcm_link import LcmLink
from feedrig.optim.space import PAPER_TABLE3
from feedrig.rig import LinkError, RigFileError, StepTest, open_rig, resolve_rig

from lcm_env import require_multicast

pytestmark = pytest.mark.lcm

GAINS = PAPER_TABLE3["aga_rigid_flexible"]
FW_TIMEOUT_MS = 250.0
PLANT_TIMEOUT_MS = 600.0
WATCHDOG = 3


@pytest.fixture
def link() -> Iterator[LcmLink]:
    require_multicast()
    lk = LcmLink(resolve_rig("paper-rigid"), seed=3, fw_tick_timeout_ms=FW_TIMEOUT_MS,
                 plant_tick_timeout_ms=PLANT_TIMEOUT_MS)
    try:
        yield lk
    finally:
        lk.close()


def start_step(lk: LcmLink, n: int = 2000, watchdog: int = WATCHDOG) -> None:
    """The Rig's procedure up to run_ticks (a 0.1 m step of n ticks)."""
    assert lk.write_params(list(GAINS.as_dict().items()) + [("watchdog_ticks", float(watchdog))]) is None
    lk.disable()
    lk.clear_faults()
    lk.reset_plant(3)
    assert lk.arm_trace(["ref_m", "encoder_m"], 1, 0, n) is None
    assert lk.enable() is None
    assert lk.start_move("step", 0.1, n / 20000.0) is None


def eventually(cond: Callable[[], Any], timeout_s: float, what: str) -> Any:
    deadline = time.monotonic() + timeout_s
    while True:
        v = cond()
        if v:
            return v
        if time.monotonic() > deadline:
            raise AssertionError(f"not within {timeout_s} s: {what}")
        time.sleep(0.02)


# ---- watchdog and lost / duplicated / out-of-order messages --------------------------------


def test_watchdog_trips_pwm_off(link: LcmLink) -> None:
    """No sensor sample for watchdog_ticks ticks during a run: watchdog fault, PWM off."""
    start_step(link)
    link.inject(drop_sensors_from=500, drop_sensors_count=50)
    t0 = time.monotonic()
    ran = link.run_ticks(2000, True)
    took = time.monotonic() - t0
    assert ran == 500 + WATCHDOG  # stopped on the tick the watchdog tripped
    assert took < 2.0 + WATCHDOG * FW_TIMEOUT_MS / 1e3
    s = link.status()
    assert s["state"] == "fault" and s["faults"] == ["watchdog"] and s["first_fault"] == "watchdog"
    assert s["missing_samples"] == WATCHDOG
    d = link.drive_port_status()
    assert d["sensor_timeouts"] == WATCHDOG and d["fault_bits"] == 1 << 4 and not d["in_run"]
    p = link.plant_status()
    assert p["last_enable"] is False  # the last actuation had the power stage off
    assert p["drive_fault_bits"] == 1 << 4 and p["stopped_on_fault"] and p["injected_drops"] == WATCHDOG
    assert p["actuation_sample_missing"] == WATCHDOG
    # the host sees the fault code on the next Rig run too, and clear_faults recovers
    link.inject()
    start_step(link, 200)
    assert link.run_ticks(200, True) == 200 and link.status()["faults"] == []


def test_fewer_drops_than_watchdog_are_counted_not_silent(link: LcmLink) -> None:
    start_step(link, 400, watchdog=5)
    link.inject(drop_sensors_from=100, drop_sensors_count=2)
    assert link.run_ticks(400, True) == 400
    s = link.status()
    assert s["faults"] == [] and s["missing_samples"] == 2  # reported, never skipped silently
    assert link.drive_port_status()["sensor_timeouts"] == 2
    assert link.plant_status()["actuation_sample_missing"] == 2


@pytest.mark.parametrize("kind, counter", [("duplicate_sensors_tick", "sensor_duplicates"),
                                           ("stale_sensors_tick", "sensor_out_of_order")])
def test_duplicated_or_out_of_order_sample_is_a_sequence_fault(link: LcmLink, kind: str, counter: str) -> None:
    start_step(link, 400)
    link.inject(**{kind: 123})
    ran = link.run_ticks(400, True)
    assert ran < 400
    s = link.status()
    assert s["state"] == "fault" and s["faults"] == ["tick_sequence"]
    d = link.drive_port_status()
    assert d[counter] == 1


def test_dropped_actuation_aborts_the_run(link: LcmLink) -> None:
    """The plant gets no actuation for a tick: the run ends with a LinkError that
    says so, and the drive takes an external (lost link) fault."""
    start_step(link, 2000)
    link.inject(drop_actuation_tick=300)
    t0 = time.monotonic()
    # the drive's sample timeout (250 ms) comes before the plant's (600 ms): the drive
    # steps tick 301 without a sample and the plant learns its actuation 300 was lost
    with pytest.raises(LinkError, match=r"no actuation for tick 300 arrived \(lost\)"):
        link.run_ticks(2000, True)
    assert time.monotonic() - t0 < 3.0
    assert link.plant_status()["actuation_out_of_order"] == 1
    s = eventually(lambda: (st := link.status())["state"] == "fault" and st, 2.0, "drive fault")
    assert "external" in s["faults"]


def test_stop_request_ends_a_run(link: LcmLink) -> None:
    start_step(link, 20000)
    got: dict[str, Any] = {}

    def run() -> None:
        try:
            got["ran"] = link.run_ticks(400000, True)
        except Exception as e:  # pragma: no cover - reported below
            got["error"] = e

    # the STOP goes through a second link on the same prefix (the first is busy)
    th = threading.Thread(target=run)
    th.start()
    time.sleep(0.3)
    with LcmLink(resolve_rig("paper-rigid"), attach=True, prefix=link.prefix, lcm_url=link.url) as other:
        other.stop_run()
    th.join(5.0)
    assert not th.is_alive()
    assert "error" not in got and 0 < got["ran"] < 400000
    assert link.status()["faults"] == []  # a stop is not a fault


# ---- lost processes -------------------------------------------------------------------------


def _kill_during_run(link: LcmLink, name: str) -> tuple[LinkError, float]:
    start_step(link, 20000, watchdog=4)
    victim = link.pair.children[name].proc  # type: ignore[union-attr]
    timer = threading.Timer(0.4, lambda: os.kill(victim.pid, signal.SIGKILL))
    timer.start()
    t0 = time.monotonic()
    try:
        with pytest.raises(LinkError) as ei:
            link.run_ticks(4_000_000, True)  # minutes of ticks: only the kill ends it
    finally:
        timer.cancel()
    return ei.value, time.monotonic() - t0


def test_kill_plant_mid_run(link: LcmLink) -> None:
    err, took = _kill_during_run(link, "feedrig-plant")
    assert "feedrig-plant" in str(err) and "killed by signal 9 (SIGKILL)" in str(err)
    assert took < 0.4 + 1.0
    # the firmware survives and reports the watchdog fault (no samples while a run was in progress)
    s = eventually(lambda: (st := link.status())["faults"] and st, 2.0, "watchdog fault on the drive")
    assert s["faults"] == ["watchdog"] and s["state"] == "fault"
    assert link.pair.children["feedrig-plant"].returncode == -signal.SIGKILL  # reaped, no zombie
    with pytest.raises(LinkError, match="feedrig-plant .* killed by signal 9"):
        link.reset_plant(0)


def test_kill_firmware_mid_run(link: LcmLink) -> None:
    err, took = _kill_during_run(link, "feedrig-fw")
    assert "feedrig-fw" in str(err) and "killed by signal 9 (SIGKILL)" in str(err)
    assert took < 0.4 + 1.0
    # the plant survives: it aborts the run for want of actuation and says so
    p = eventually(lambda: (st := link.plant_status())["actuation_timeouts"] == 1 and st, 2.0,
                   "actuation timeout on the plant")
    assert not p["running"]
    with pytest.raises(LinkError, match="feedrig-fw .* killed by signal 9"):
        link.status()


def test_kill_plant_attached_link_times_out() -> None:
    """Attached (not our processes): the run ends on the plant's silence, bounded."""
    require_multicast()
    with LcmLink(resolve_rig("paper-rigid"), plant_tick_timeout_ms=PLANT_TIMEOUT_MS,
                 fw_tick_timeout_ms=FW_TIMEOUT_MS) as owner:
        with LcmLink(resolve_rig("paper-rigid"), attach=True, prefix=owner.prefix, lcm_url=owner.url, timeout_s=1.0,
                     plant_tick_timeout_ms=PLANT_TIMEOUT_MS) as lk:
            start_step(lk, 20000)
            plant = owner.pair.children["feedrig-plant"].proc  # type: ignore[union-attr]
            timer = threading.Timer(0.4, lambda: os.kill(plant.pid, signal.SIGKILL))
            timer.start()
            t0 = time.monotonic()
            with pytest.raises(LinkError, match="feedrig-plant silent for"):
                lk.run_ticks(4_000_000, True)
            assert time.monotonic() - t0 < 0.4 + 1.0 + PLANT_TIMEOUT_MS / 1e3 + 1.0
        timer.cancel()


def test_nobody_answers() -> None:
    require_multicast()
    t0 = time.monotonic()
    with pytest.raises(LinkError, match=r"no answer from feedrig-fw and feedrig-plant to a status request at start within 0.5 s .*is a pair up"):
        LcmLink(resolve_rig("paper-rigid"), attach=True, prefix="FEEDRIG_NOBODY_HERE_", timeout_s=0.5)
    assert time.monotonic() - t0 < 2.0


def test_process_that_fails_to_start_is_reported(tmp_path: Path) -> None:
    require_multicast()
    # the drive refuses its parameter file: it exits with status 2, reported with its last output
    bad_params = tmp_path / "bad.params"
    bad_params.write_text("format = feedrig-drive-params\nversion = 1\nkp = -1\n")
    with pytest.raises(LinkError, match=r"feedrig-fw \(pid \d+\) exited with status 2(.|\n)*kp: out of range"):
        LcmLink(resolve_rig("paper-rigid"), drive_params=bad_params)
    # a rig file neither process could load is refused before any starts, naming the file
    bad = tmp_path / "bad.toml"
    bad.write_text('schema = "feedrig-rig"\nversion = 1\nname = "bad"\n[motor]\nresistance_ohm = -1\n')
    with pytest.raises(RigFileError, match=r"bad.toml"):
        LcmLink(bad)


def test_not_built(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("FEEDRIG_BUILD_DIR", str(tmp_path))
    with pytest.raises(LinkError, match="feedrig-fw is not built .* run `make setup`"):
        LcmLink(resolve_rig("paper-rigid"))


# ---- bad input ------------------------------------------------------------------------------


def test_undecodable_messages_are_refused_and_counted(link: LcmLink) -> None:
    start_step(link, 200)
    assert link.run_ticks(200, True) == 200
    link.publish_raw("PARAM_WRITE", b"\x00garbage that is no lcmt_param_write")
    link.publish_raw("DRIVE_COMMAND", b"")
    link.publish_raw("SENSORS", b"\xff" * 40)
    link.publish_raw("SIM_CONTROL", b"\x01\x02\x03")
    d = eventually(lambda: (st := link.drive_port_status())["decode_errors"] == 3 and st, 2.0, "3 decode errors")
    assert d["requests_refused"] >= 3
    p = eventually(lambda: (st := link.plant_status())["decode_errors"] == 1 and st, 2.0, "plant decode error")
    assert p["requests_refused"] == 1
    reasons = [e["reason"] for e in link.events if e.get("reason")]
    assert any("PARAM_WRITE do not decode as feedrig_lcm.lcmt_param_write" in r for r in reasons)
    assert any("SIM_CONTROL do not decode as feedrig_lcm.lcmt_sim_control" in r for r in reasons)
    # the run goes on: the same result as before
    s0 = link.status()
    start_step(link, 200)
    assert link.run_ticks(200, True) == 200
    assert link.status()["faults"] == [] and s0["faults"] == []


def test_rig_with_lcm_equals_linked_after_bad_input() -> None:
    require_multicast()
    test = StepTest(amplitude_m=0.1, duration_s=0.02)
    with open_rig("paper-rigid", link="linked", seed=1) as r:
        r.set_gains(GAINS)
        ref = r.run(test)
    with open_rig("paper-rigid", link="lcm", seed=1) as r:
        r.set_gains(GAINS)
        r.link.publish_raw("TRACE_REQUEST", b"nonsense")
        with pytest.raises(Exception):
            r.set_params({"kp": float("nan")})
        assert r.run(test).equal(ref)


def test_realtime_mode_reports_jitter_and_matches() -> None:
    """Real-time pacing changes when ticks happen, not what they compute."""
    require_multicast()
    test = StepTest(amplitude_m=0.1, duration_s=0.05)
    with open_rig("paper-rigid", link="linked", seed=1) as r:
        r.set_gains(GAINS)
        ref = r.run(test)
    with open_rig("paper-rigid", link="lcm", seed=1, realtime_hz=4000.0) as r:
        r.set_gains(GAINS)
        t0 = time.monotonic()
        tr = r.run(test)
        took = time.monotonic() - t0
        ps = r.link.port_status()
    assert tr.equal(ref)
    assert took >= 1000 / 4000.0 * 0.9  # 1000 ticks paced at 4 kHz
    plant, drive = ps["plant"], ps["drive"]
    assert plant["realtime_hz"] == 4000.0 and drive["realtime_hz"] == 4000.0
    for d in (plant, drive):
        assert 0.0 <= d["jitter_p50_us"] <= d["jitter_p99_us"] <= d["jitter_max_us"]
        assert d["deadline_misses"] >= 0
    assert drive["jitter_samples"] == 1000
    assert 0.0 < plant["rtt_p50_us"] <= plant["rtt_p99_us"] <= plant["rtt_max_us"]
    assert 0.0 < plant["ticks_per_s"] < 4100.0  # at most the paced rate (less when deadlines are missed)


def test_refusals_are_counted_and_the_run_goes_on(link: LcmLink) -> None:
    """NaN / out-of-range gains and a trace request for data that does not exist:
    refused with a reason, counted in the drive's status, and the next run is fine."""
    before = link.drive_port_status()
    r = link.write_params([("kv", float("nan"))])
    assert r is not None and r["param"] == "kv" and "allowed" in r["reason"]
    r = link.write_params([("tv_s", 1e9)])
    assert r is not None and r["param"] == "tv_s" and "allowed" in r["reason"]
    r = link.read_trace(5, 0, 100)
    assert isinstance(r, dict) and r["param"] == "trace" and "the capture has" in r["reason"]
    after = link.drive_port_status()
    assert after["requests_refused"] == before["requests_refused"] + 3
    assert after["params_refused"] == before["params_refused"] + 2
    start_step(link, 200)
    assert link.run_ticks(200, True) == 200 and link.status()["faults"] == []
