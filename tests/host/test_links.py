"""One suite, run against every link, asserting the same results (back to back,
as python-can's test/back2back_test.py does for its interfaces).

Each test is parametrised over the link ("linked", "lcm"); traces are compared
bit for bit with a reference recorded on the linked rig, so the LCM split
(firmware and plant as two processes) must give exactly what the in-process
rig gives.
"""

from __future__ import annotations

import math
from typing import Any, Iterator

import numpy as np
import pytest

import feedrig
from feedrig import _native, frf
from feedrig.optim.space import PAPER_TABLE3
from feedrig.rig import DriveError, ParamRefused, Rig, SCurveTest, SineTest, StepTest, Trace, TraceError, open_rig

from lcm_env import require_multicast
from can_env import require_vcan

LINKS = ["linked", pytest.param("lcm", marks=pytest.mark.lcm), pytest.param("can", marks=pytest.mark.can)]
GAINS = PAPER_TABLE3["aga_rigid_flexible"]

#: (rig, test) pairs compared bit for bit between links
CASES = {
    "rigid-step": ("paper-rigid", StepTest(amplitude_m=0.1, duration_s=0.05)),
    "flexible-step": ("paper-flexible", StepTest(amplitude_m=0.1, duration_s=0.05)),
    "flexible-sine": ("paper-flexible", SineTest(frequency_hz=25.0, amplitude_m=0.02, duration_s=0.04)),
}

pytestmark = pytest.mark.rig


def _open(link: str, rig: str = "paper-rigid", **kw: Any) -> Rig:
    if link == "lcm":
        require_multicast()
    if link == "can":
        require_vcan()
        # inside the emulated VM a loaded host can hold a process off the CPU for longer than the
        # drive's 250 ms default tick timeout: a fault these tests are not about
        kw.setdefault("fw_tick_timeout_ms", 2000.0)
    return open_rig(rig, link=link, seed=3, **kw)


@pytest.fixture(params=LINKS)
def link(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture
def rig(link: str) -> Iterator[Rig]:
    r = _open(link)
    try:
        yield r
    finally:
        r.close()


@pytest.fixture(scope="module")
def reference() -> dict[str, tuple[Trace, dict[str, Any]]]:
    """The linked rig's trace and status for every case."""
    out = {}
    for key, (rig_name, test) in CASES.items():
        with open_rig(rig_name, link="linked", seed=3) as r:
            r.set_gains(GAINS)
            tr = r.run(test)
            out[key] = (tr, r.status())
    return out


# ---- parameters -----------------------------------------------------------------------


def test_set_gains(rig: Rig) -> None:
    rig.set_gains(GAINS)
    assert rig.gains() == GAINS
    p = rig.params()
    assert p["kp"] == GAINS.kp and p["ti_s"] == GAINS.ti_s
    assert rig.info["tick_hz"] == 20000.0 and rig.info["name"] == "paper-rigid"


@pytest.mark.parametrize("name, value", [("kp", math.nan), ("ti_s", math.nan), ("kv", -1.0),
                                         ("ti_s", 0.0), ("kp", 1e12), ("watchdog_ticks", 2.5)])
def test_refused_value_names_field_and_range(rig: Rig, name: str, value: float) -> None:
    rig.set_gains(GAINS)
    before = rig.params()
    with pytest.raises(ParamRefused) as ei:
        rig.set_params({name: value})
    e = ei.value
    assert e.param == name
    assert e.reason.startswith(f"{name}: ")
    assert "allowed" in e.reason and ("[" in e.reason or "(" in e.reason)
    assert e.code < 0
    after = rig.params()
    assert list(before) == list(after)
    assert all(np.array_equal(before[k], after[k], equal_nan=True) for k in before)  # previous set stays
    assert rig.status()["params_refused"] == 1


def test_refused_set_is_atomic(rig: Rig) -> None:
    rig.set_gains(GAINS)
    with pytest.raises(ParamRefused) as ei:
        rig.set_params({"kp": 100.0, "kv": math.nan})  # the first is fine, the second is not
    assert ei.value.param == "kv"
    assert rig.gains() == GAINS


def test_unknown_parameter(rig: Rig) -> None:
    with pytest.raises(ParamRefused) as ei:
        rig.set_params({"kq": 1.0})
    assert ei.value.param == "kq" and "unknown parameter" in ei.value.reason


def test_same_refusals(link: str) -> None:
    """Refusals carry the same code, field and reason on every link."""
    got = []
    with _open(link) as r:
        lk = r.link
        got.append(lk.write_params([("kp", math.nan)]))
        got.append(lk.write_params([("tv_s", -2.0)]))
        got.append(lk.arm_trace(["ref_m", "nope"], 1, 0, 10))
        got.append(lk.arm_trace(["ref_m"], 1, 0, 10**9))
        got.append(lk.start_move("step", 0.1, 0.05))  # not enabled
        got.append(lk.start_move("wobble", 0.1, 0.05))
        lk.enable()
        got.append(lk.start_move("step", 0.1, math.nan))
    with _open("linked") as r:
        lk = r.link
        want = [lk.write_params([("kp", math.nan)]), lk.write_params([("tv_s", -2.0)]),
                lk.arm_trace(["ref_m", "nope"], 1, 0, 10), lk.arm_trace(["ref_m"], 1, 0, 10**9),
                lk.start_move("step", 0.1, 0.05), lk.start_move("wobble", 0.1, 0.05)]
        lk.enable()
        want.append(lk.start_move("step", 0.1, math.nan))
    assert all(g is not None for g in got)
    assert got == want


# ---- runs ---------------------------------------------------------------------------------


def test_step_and_status(rig: Rig) -> None:
    rig.set_gains(GAINS)
    tr = rig.run(StepTest(amplitude_m=0.1, duration_s=0.05))
    n = int(round(0.05 * 20000))
    assert tr.n_samples == n and not tr.faults
    assert tr.metadata["ticks_run"] == n and tr.metadata["link"] == rig.link.name
    s = rig.status()
    assert s["state"] == "disabled" and s["faults"] == [] and s["first_fault"] is None
    assert s["moves_done"] == 1 and s["trace_state"] == "done" and s["missing_samples"] == 0
    assert s["ticks_run"] == n and s["tick"] == n - 1
    # it moved: the encoder ends near the step
    assert abs(tr["encoder_m"][-1] - 0.1) < 0.01


@pytest.mark.parametrize("case", list(CASES))
def test_trace_equal_between_links(link: str, case: str, reference: dict[str, tuple[Trace, dict[str, Any]]]) -> None:
    rig_name, test = CASES[case]
    ref, ref_status = reference[case]
    with _open(link, rig_name) as r:
        r.set_gains(GAINS)
        tr = r.run(test)
        status = r.status()
    assert tr.equal(ref), f"{link}: trace differs from the linked rig's for {case}"
    assert tr.trigger_tick == ref.trigger_tick and tr.pre_trigger == ref.pre_trigger
    assert status == ref_status
    assert tr.faults == ref.faults == []
    m, mr = dict(tr.metadata), dict(ref.metadata)
    assert m.pop("link") == link and mr.pop("link") == "linked"
    assert m == mr


def test_repeated_runs_equal(rig: Rig) -> None:
    """Every run starts from a plant reset at tick 0: the second equals the first."""
    rig.set_gains(GAINS)
    a = rig.run(StepTest(amplitude_m=0.05, duration_s=0.02))
    b = rig.run(StepTest(amplitude_m=0.05, duration_s=0.02))
    assert a.equal(b)


def test_pre_trigger_and_decimation(link: str) -> None:
    with _open(link, "paper-flexible") as r, _open("linked", "paper-flexible") as ref:
        for x in (r, ref):
            x.set_gains(GAINS)
        kw = dict(channels=["ref_m", "encoder_m", "i_cmd_a"], decimation=3, pre_trigger=10)
        test = StepTest(amplitude_m=0.05, duration_s=0.03)
        assert r.run(test, **kw).equal(ref.run(test, **kw))


# ---- frequency response (the excitation move) --------------------------------------------------

#: (rig, settings) of short measurements compared bit for bit between links
FRF_CASES = {
    "rigid-position-multisine": ("paper-rigid", frf.FrfSettings(loop="position", response="closed",
                                                                resolution_hz=100.0, averages=2, settle_periods=1)),
    "flexible-plant-prbs": ("paper-flexible", frf.FrfSettings(response="plant", signal="prbs", resolution_hz=100.0,
                                                              averages=2, settle_periods=1, amplitude=0.5)),
}


def _frf_run(link: str, rig_name: str, settings: frf.FrfSettings) -> tuple[frf.Plan, list[Trace]]:
    with _open(link, rig_name) as r:
        r.set_gains(GAINS)
        plan = frf.plan_measurement(settings, r.params())
        traces = frf.measure(r, plan)
        assert r.params()["ex_signal"] == 0.0  # the excitation switched off again
    return plan, traces


@pytest.mark.parametrize("case", list(FRF_CASES))
def test_frf_measurement_equal_between_links(link: str, case: str) -> None:
    """The excitation move gives the same traces, so the same estimate, on every link."""
    rig_name, settings = FRF_CASES[case]
    plan, traces = _frf_run(link, rig_name, settings)
    ref_plan, ref = _frf_run("linked", rig_name, settings)
    assert plan == ref_plan and len(traces) == len(ref) == plan.tests
    for a, b in zip(traces, ref):
        assert a.equal(b), f"{link}: the {case} trace differs from the linked rig's"
        assert a.metadata["test"] == {"kind": "excite", "amplitude_m": 0.0,
                                      "duration_s": plan.periods_per_test * plan.period_ticks * plan.tick_s}
    assert np.ptp(traces[0]["excitation"]) > 0.0
    e, er = frf.estimate(traces, plan), frf.estimate(ref, ref_plan)
    for k in er.responses:
        assert np.array_equal(e.responses[k], er.responses[k]), k


# ---- setpoint / feedback filters and a jerk-limited move (docs/filters.md) ------------------------

#: a notch on the current setpoint, low-passes on the setpoint and the speed feedback (high enough
#: for the paper's kHz-bandwidth loops on paper-flexible: 3 kHz on the setpoint and 2.5 kHz on the
#: feedback together make them unstable)
FILTERS: dict[str, float] = {
    "i_filt1_type": 2, "i_filt1_f_hz": 480.0, "i_filt1_width_hz": 150.0, "i_filt1_depth_db": 30.0,
    "i_filt2_type": 1, "i_filt2_f_hz": 6000.0, "i_filt2_zeta": 0.7,
    "v_filt1_type": 1, "v_filt1_f_hz": 6000.0, "v_filt1_zeta": 0.8,
}
FILTER_CHANNELS = ("ref_m", "encoder_m", "i_sp_a", "i_filt1_a", "i_filt2_a", "i_cmd_a", "v_lag_m_s", "v_fb_m_s")
SCURVE = SCurveTest(distance_m=0.02, v_max_m_s=0.3, a_max_m_s2=20.0, j_max_m_s3=4000.0, duration_s=0.12)


def _filtered_scurve(r: Rig) -> tuple[Trace, dict[str, float], dict[str, Any]]:
    r.set_gains(GAINS)
    r.set_params(FILTERS)
    tr = r.run(SCURVE, channels=FILTER_CHANNELS, decimation=2)
    return tr, r.params(), r.status()


def test_filtered_scurve_equal_between_links(link: str) -> None:
    """An S-curve with a notch and low-passes on: the same trace bit for bit on every link."""
    with _open(link, "paper-flexible") as r:
        tr, params, status = _filtered_scurve(r)
    with _open("linked", "paper-flexible") as r:
        ref, ref_params, ref_status = _filtered_scurve(r)
    assert tr.equal(ref), f"{link}: the trace differs from the linked rig's"
    assert status == ref_status and not tr.faults
    assert params == ref_params and all(params[k] == v for k, v in FILTERS.items())
    assert not np.array_equal(tr["i_filt1_a"], tr["i_sp_a"])  # the filters acted
    assert not np.array_equal(tr["v_fb_m_s"], tr["v_lag_m_s"])
    assert np.array_equal(tr["i_cmd_a"], tr["i_filt2_a"])  # no current limit on paper-flexible
    end_s = _native.move_profile_s("scurve", SCURVE.distance_m, SCURVE.v_max_m_s, SCURVE.a_max_m_s2,
                                           SCURVE.j_max_m_s3)
    assert np.all(tr["ref_m"][tr.t_s >= end_s] == SCURVE.distance_m)  # the exact end position
    assert abs(tr["encoder_m"][-1] - SCURVE.distance_m) < 1e-4


def test_same_filter_refusals(link: str) -> None:
    """A filter outside its loop's band or its table range: refused whole, naming the parameter
    and the range, the same code and text on every link; the previous set stays active."""
    cases: list[dict[str, float]] = [
        {"i_filt1_type": 2, "i_filt1_f_hz": 9500.0},  # above 0.45 / 50 us = 9 kHz
        {"v_filt2_type": 2, "v_filt2_f_hz": 100.0, "v_filt2_width_hz": 300.0},  # the band below 0 Hz
        {"i_filt2_type": 1, "i_filt2_zeta": 0.01},  # the table's range
        {"v_filt1_type": 3.0},
        {"i_filt1_depth_db": -3.0},
        {"kp": 300.0, "i_filt1_type": 1, "i_filt1_f_hz": 9000.0},  # the gain in it does not apply either
    ]
    got: list[tuple[str, str, int]] = []
    want: list[tuple[str, str, int]] = []
    for lk, out in ((link, got), ("linked", want)):
        with _open(lk) as r:
            r.set_gains(GAINS)
            before = r.params()
            for c in cases:
                with pytest.raises(ParamRefused) as ei:
                    r.set_params(c)
                out.append((ei.value.param, ei.value.reason, ei.value.code))
            assert r.params() == before
    assert got == want
    assert got[0] == ("i_filt1_f_hz", "i_filt1_f_hz: inconsistent with another parameter (allowed (0, 9000) Hz, "
                      "below 0.45 / the speed loop's period tick_s x speed_div, got 9500)", -3)
    assert got[1] == ("v_filt2_width_hz", "v_filt2_width_hz: inconsistent with another parameter (allowed (0, 200) "
                      "Hz, the notch's band f_hz -+ width_hz/2 inside (0, 9000) Hz, below 0.45 / the speed loop's "
                      "period tick_s x speed_div, got 300)", -3)
    assert got[2][0] == "i_filt2_zeta" and "allowed [0.05, 10] 1, got 0.01" in got[2][1]
    assert got[3][0] == "v_filt1_type" and "allowed [0, 2], integer enum" in got[3][1]
    assert got[4][0] == "i_filt1_depth_db" and "allowed [0, inf] dB" in got[4][1]
    assert got[5][0] == "i_filt1_f_hz" and "got 9000)" in got[5][1]


def test_feedforward_settable_by_name(rig: Rig) -> None:
    """The speed and acceleration feedforward are parameters by name (tuner genes, issue 17)."""
    rig.set_gains(GAINS)
    rig.set_params({"kvff": 0.8, "kaff_a_per_m_s2": 0.15})
    p = rig.params()
    assert p["kvff"] == 0.8 and p["kaff_a_per_m_s2"] == 0.15
    with pytest.raises(ParamRefused) as ei:
        rig.set_params({"kvff": 2.5})
    assert ei.value.param == "kvff" and "allowed [0, 2]" in ei.value.reason


# ---- trace read-back ----------------------------------------------------------------------


def test_rerequested_chunk(link: str, reference: dict[str, tuple[Trace, dict[str, Any]]]) -> None:
    """A chunk that arrives corrupt is asked for again and the trace is whole."""
    with _open(link) as r:
        r.set_gains(GAINS)
        real = r.link.read_trace
        calls: list[tuple[int, int, int]] = []

        def corrupt_first(channel: int, first: int, count: int) -> Any:
            calls.append((channel, first, count))
            got = real(channel, first, count)
            if len(calls) == 1 and isinstance(got, tuple):
                samples, crc = got
                bad = np.array(samples, copy=True)
                bad.view(np.uint64)[7] ^= 1  # one bit flipped in transit
                if crc is None:  # an in-process link sends no CRC: make it one that fails
                    crc = (feedrig.rig.crc32_f64(samples) ^ 1)
                return bad, crc
            return got

        r.link.read_trace = corrupt_first  # type: ignore[method-assign]
        if hasattr(r.link, "run_test"):  # in process the run and its capture come in one call:
            r.link.run_test = None  # take the steps and the chunked read-back the split links take
        tr = r.run(CASES["rigid-step"][1])
    assert calls[0] == calls[1]  # the same chunk asked for again
    assert tr.equal(reference["rigid-step"][0])


def test_trace_request_for_missing_data(rig: Rig) -> None:
    """Refused with a reason; the rig goes on."""
    lk = rig.link
    r0 = lk.read_trace(0, 0, 10)  # nothing captured yet
    assert isinstance(r0, dict) and r0["param"] == "trace" and r0["code"] < 0 and r0["reason"].startswith("trace: ")
    rig.set_gains(GAINS)
    tr = rig.run(StepTest(amplitude_m=0.1, duration_s=0.01))
    n = tr.n_samples
    for ch, first, count in ((99, 0, 10), (0, n, 1), (0, n - 5, 10)):
        r = lk.read_trace(ch, first, count)
        assert isinstance(r, dict) and r["param"] == "trace" and r["code"] < 0, (ch, first, count)
        assert r["reason"].startswith("trace: ")
    ok = lk.read_trace(0, 0, n)
    assert isinstance(ok, tuple) and np.array_equal(ok[0], tr[next(iter(tr.channels))])
    assert rig.run(StepTest(amplitude_m=0.1, duration_s=0.01)).equal(tr)


def test_refused_move_is_drive_error(rig: Rig) -> None:
    with pytest.raises(DriveError, match="channels: unknown signal 'nope'"):
        rig.run(StepTest(0.1, 0.01), channels=["ref_m", "nope"])
    # 8 x 200000 samples: over the drive's capacity. The drive refuses such a capture itself ...
    r = rig.link.arm_trace(["ref_m"] * 8, 1, 0, 200000)
    assert isinstance(r, dict) and r["reason"].startswith("trace: length x channels")
    # ... so Rig.run refuses an explicit decimation that needs it before anything runs, and by
    # default records the whole test at the smallest decimation that fits (issue 13)
    with pytest.raises(ValueError, match="trace buffer holds 65536 samples"):
        rig.run(StepTest(0.1, 10.0), channels=["ref_m"] * 8, decimation=1)
    rig.link.disable()


def test_fault_stops_run(link: str) -> None:
    """A following-error fault stops the run on the same tick on every link."""
    results = []
    for lk_name in (link, "linked"):
        with _open(lk_name) as r:
            r.set_gains(GAINS)
            r.set_params({"following_error_m": 0.001})
            lk = r.link
            lk.disable()
            lk.clear_faults()
            lk.reset_plant(3)
            assert lk.arm_trace(["ref_m", "encoder_m"], 1, 0, 400) is None
            assert lk.enable() is None
            assert lk.start_move("step", 0.1, 0.02) is None
            ran = lk.run_ticks(400, True)
            s = lk.status()
            results.append((ran, s))
            # faults again: the run returns the capture up to the fault tick, with its faults
            tr = r.run(StepTest(0.1, 0.02))
            assert tr.faults == ["following_error"]
            assert 0 < tr.n_samples < 400
    (ran, s), (ran_ref, s_ref) = results
    assert s["state"] == "fault" and s["faults"] == ["following_error"]
    assert ran == ran_ref < 400 and s == s_ref


class _StepByStep:
    """The in-process link without its one-call run_test: Rig.run then takes the split
    links' step-by-step procedure and chunked read-back over the same native rig."""

    def __init__(self, link: Any) -> None:
        self._link = link
        self.name = link.name
        self.run_test = None

    def __getattr__(self, name: str) -> Any:
        return getattr(self._link, name)


@pytest.mark.parametrize("kw, params", [
    ({}, {}),
    ({"pre_trigger": 25, "decimation": 3}, {}),
    ({"channels": ["encoder_m", "i_cmd_a", "speed_integ_a"]}, {}),
    ({}, {"following_error_m": 0.001}),                        # faults: a shorter trace
    ({"stop_on_fault": False}, {"following_error_m": 0.001}),  # runs on: the capture froze
])
def test_linked_run_test_is_the_step_by_step_procedure(kw: dict[str, Any], params: dict[str, float]) -> None:
    """The linked link's one native call gives what the steps give one by one: the same
    trace bit for bit, the same faults, metadata and drive status after the run."""
    got = []
    for step_by_step in (False, True):
        with open_rig("paper-flexible", link="linked", seed=3) as r:
            r.set_gains(GAINS)
            r.set_params(params)
            if step_by_step:
                r.link = _StepByStep(r.link)
            for _ in range(2):  # a second run from the state the first left
                tr = r.run(SineTest(frequency_hz=25.0, amplitude_m=0.02, duration_s=0.03), **kw)
            got.append((tr, r.status()))
    (a, sa), (b, sb) = got
    assert a.equal(b) and a.n_samples == b.n_samples > 0
    assert a.faults == b.faults == (["following_error"] if params else [])
    assert (a.first_tick, a.trigger_tick, a.pre_trigger) == (b.first_tick, b.trigger_tick, b.pre_trigger)
    assert a.metadata == b.metadata
    assert sa == sb


@pytest.mark.parametrize("params", [{}, {"following_error_m": 0.001}])
def test_linked_run_test_outcome_is_status_and_trace_info(params: dict[str, float]) -> None:
    """The plain values the one call returns are the fields of status() and trace_info()."""
    with open_rig("paper-rigid", link="linked", seed=3) as r:
        r.set_gains(GAINS)
        r.set_params(params)
        ran, refused, outcome, rows = r.link.run_test(["ref_m", "encoder_m"], 2, 5, 105, 3, "step", 0.1, 0.01,
                                                      0.0, 0.0, 0.0, 200, True)
        st, info = r.link.status(), r.link.trace_info()
        assert refused is None and ran == st["ticks_run"]
        assert outcome == (info["state"], info["n_samples"], info["first_tick"], info["trigger_tick"],
                           info["pre_trigger"], info["decimation"], st["faults"], st["first_fault"],
                           st["limit_events"])
        assert rows.shape == (info["n_samples"], 2) and info["channels"] == ["ref_m", "encoder_m"]
        assert (st["faults"] == ["following_error"]) == bool(params)


def test_linked_run_test_refusals_match_the_steps() -> None:
    """A refused step stops the one-call run where the steps would stop, with the same error,
    and nothing runs: the next run is whole."""
    with open_rig("paper-rigid", link="linked", seed=3) as r:
        r.set_gains(GAINS)
        for channels, match in ((["ref_m", "nope"], "channels: unknown signal 'nope'"),
                                (["ref_m"] * 9, "channels: 1 to 8 signals, got 9")):
            with pytest.raises(DriveError, match=match):
                r.run(StepTest(0.1, 0.01), channels=channels)
            assert r.status()["ticks_run"] == 0
        ran, refused, outcome, rows = r.link.run_test(["ref_m"], 1, 0, 200, 3, "warp", 0.1, 0.01,
                                                      0.0, 0.0, 0.0, 200, True)
        assert (ran, outcome, rows) == (0, None, None)
        assert refused["param"] == "move.kind" and refused["reason"].startswith("move.kind: ")
        assert r.run(StepTest(0.1, 0.01)).n_samples == 200
        with pytest.raises(ValueError, match="pre_trigger x decimation must be at most 4294967295 ticks"):
            r.run(StepTest(0.1, 10.0), pre_trigger=5000, decimation=1_000_000)
        before = r.status()
        ran, refused, *_ = r.link.run_test(["ref_m"], 1_000_000, 5000, 5001, 3, "step", 0.1, 10.0,
                                           0.0, 0.0, 0.0, 200000, True)
        assert ran == 0 and refused["param"] == "pre_trigger" and "4294967295" in refused["reason"]
        assert r.status() == before  # refused before anything was done
