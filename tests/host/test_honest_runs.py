"""Issue 13, honest results: a diverging loop is a fault on every rig and link, every
accepted --duration is recorded whole, a time not reached is not printed as a number, a
failed tune writes no gain files, --gains reads a tune's gains file, and compare --runs 1 is
refused. Beside them, the proof that the paper's Table 3 steps are unchanged bit for bit."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import feedrig
from feedrig.cli import main
from feedrig.optim import PAPER_TABLE3
from feedrig.rig import StepTest, Trace

from lcm_env import require_multicast

#: the gains of issue 13 that diverge on the ideal paper rigs (5.9e110 A in 0.1 s on main)
DIVERGING = "13.4,0.005,261,0.001,20000"


def cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, Any, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    if "--json" in argv:
        lines = out.splitlines()
        assert len(lines) == 1, out  # exactly one JSON object
        return rc, json.loads(lines[0]), err
    return rc, out, err


def _digest(tr: Trace) -> str:
    h = hashlib.sha256()
    h.update(repr((tr.sample_period_s, tr.first_tick, tr.trigger_tick, tr.n_samples, list(tr.channels))).encode())
    for v in tr.channels.values():
        h.update(np.ascontiguousarray(v, dtype="<f8").tobytes())
    return h.hexdigest()


# ---- the Table 3 steps: bit for bit as before the divergence guard ---------------------------

#: sha256 of the whole trace (timing, channel names, every sample's bytes) of each Table 3
#: step (0.1 m, 0.1 s, seed 0, linked; the other links give the same bits, test_links), computed
#: on main before the divergence guard (commit fa5bd9b) with the digest above
TABLE3_SHA256 = {
    "paper-rigid/non_optimized": "1686119e13656dda44bfc29d5b20f9b7a6ec16577851d27877e336e61ff1913d",
    "paper-rigid/ga_control_model": "2cfd16f082ce7994705e6f563f9141bff9f82d67f5162d0576620ffd5bc784d3",
    "paper-rigid/aga_rigid_flexible": "62685db8d7f3122374016cd35ef4e6c5bc990ad5b78bc669e9cdade3f7659fa2",
    "paper-flexible/non_optimized": "c401eb549e2259d96b5b93de35d25e9770e90855310ad6e7b95b7d2c79e8d88f",
    "paper-flexible/ga_control_model": "953f19a2f9d9a43ebf46c0c89a6b1c4112319ded0405993c3aaaacd68fb9f0a5",
    "paper-flexible/aga_rigid_flexible": "01f779e447d7b8d67d9df6fc0ce594edc556f3d03ae3ca7e2f36661c1645cb45",
}


@pytest.mark.rig
@pytest.mark.parametrize("rig", ["paper-rigid", "paper-flexible"])
def test_table3_steps_bit_for_bit_unchanged(rig: str) -> None:
    with feedrig.open_rig(rig, link="linked") as r:
        for name, g in PAPER_TABLE3.items():
            r.set_gains(g)
            tr = r.run(StepTest(amplitude_m=0.1, duration_s=0.1))
            assert tr.faults == [], name
            assert tr.n_samples == 2000 and tr.sample_period_s == r.tick_s
            assert _digest(tr) == TABLE3_SHA256[f"{rig}/{name}"], name
            # the guard (1 GA, 1 km) is far from what the paper's gains draw: 4.6-14.9 kA peaks on the ideal rigs
            assert np.abs(tr["i_meas_a"]).max() < 0.02 * 1.0e6 and np.abs(tr["encoder_m"]).max() < 1.0


# ---- 1. divergence is a fault ---------------------------------------------------------------


def _check_diverged(rc: int, rep: dict[str, Any], err: str) -> None:
    assert rc == 1, rep
    assert rep["exit_status"] == 1 and "diverged" in rep["faults"]
    assert "diverged" in rep["error"] and "diverged" in err
    assert rep["settled"] is False and rep["fitness"] == 0.0
    # it stopped at the guard's bounds (1 GA, 1 km), not at 5.9e110 A
    assert rep["peak_current_a"] < 1e10
    assert 0.0 < rep["fault_time_s"] < 0.1


@pytest.mark.rig
@pytest.mark.parametrize("rig", ["paper-rigid", "paper-flexible"])
def test_diverging_step_is_a_fault_linked(rig: str, capsys: pytest.CaptureFixture[str]) -> None:
    rc, rep, err = cli(capsys, "step", "--rig", rig, "--gains", DIVERGING, "--json")
    _check_diverged(rc, rep, err)
    assert err.count("\n") == 1 and "Traceback" not in err


@pytest.mark.lcm
def test_diverging_step_is_a_fault_over_lcm(capsys: pytest.CaptureFixture[str]) -> None:
    require_multicast()
    rc, lcm, err = cli(capsys, "step", "--rig", "paper-rigid", "--gains", DIVERGING, "--link", "lcm", "--json")
    _check_diverged(rc, lcm, err)
    rc, linked, _ = cli(capsys, "step", "--rig", "paper-rigid", "--gains", DIVERGING, "--json")
    # the same fault on the same tick, the same metrics up to it
    assert {k: v for k, v in lcm.items() if k != "link"} == {k: v for k, v in linked.items() if k != "link"}


@pytest.mark.rig
def test_diverging_candidate_is_infeasible_in_the_tuner() -> None:
    """With the widest envelope the drive takes (nothing else trips), the tuner scores the
    diverging gains infeasible with the fault named; it does not crash or score them."""
    from feedrig.optim.space import Gains
    from feedrig.tuning import RigEvaluator, SafetyEnvelope

    env = SafetyEnvelope(-999.0, 999.0, math.inf, math.inf)
    with RigEvaluator("paper-rigid", workers=1, envelope=env) as ev:
        ev.start()
        bad = ev.score(Gains(*map(float, DIVERGING.split(","))))
        good = ev.score(PAPER_TABLE3["aga_rigid_flexible"])
    assert bad.fitness == 0.0 and bad.reason == "fault: diverged"
    assert good.ok and good.fitness > 0.0


# ---- 2. long tests are recorded whole -------------------------------------------------------


@pytest.mark.rig
def test_long_step_recorded_whole_decimated(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    csv = tmp_path / "long.csv"
    rc, rep, err = cli(capsys, "step", "--rig", "paper-rigid", "--gains", "aga_rigid_flexible", "--duration", "1",
                       "--json", "--trace-out", str(csv))
    assert rc == 0, (rep, err)
    # 20000 ticks on 7 channels: 9362 samples per channel fit, so one every 3 ticks
    assert rep["decimation"] == 3 and rep["sample_period_s"] == pytest.approx(3 / 20000)
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert rows.shape[0] == 6667 and rows[-1, 0] == pytest.approx(0.9999)
    assert rep["settled"] is True and rep["faults"] == []
    rc, text, _ = cli(capsys, "step", "--rig", "paper-rigid", "--gains", "aga_rigid_flexible", "--duration", "1")
    assert rc == 0 and "trace decimated: one sample every 3 ticks" in text


@pytest.mark.lcm
def test_long_step_over_lcm_equals_linked(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    require_multicast()
    got = {}
    for link in ("linked", "lcm"):
        csv = tmp_path / f"{link}.csv"
        rc, rep, err = cli(capsys, "step", "--rig", "paper-rigid", "--gains", "aga_rigid_flexible", "--duration",
                           "1", "--link", link, "--json", "--trace-out", str(csv))
        assert rc == 0, err
        assert rep["decimation"] == 3
        got[link] = csv.read_bytes()
    assert got["lcm"] == got["linked"]


@pytest.mark.rig
def test_longest_accepted_step_runs(capsys: pytest.CaptureFixture[str]) -> None:
    rc, rep, err = cli(capsys, "step", "--rig", "paper-rigid", "--gains", "aga_rigid_flexible",
                       "--duration", "100", "--json")
    assert rc == 0, (rep, err)
    assert rep["decimation"] == math.ceil(2_000_000 / (65536 // 7))
    assert rep["settled"] is True


@pytest.mark.rig
def test_rig_run_decimation_automatic_or_refused_up_front() -> None:
    with feedrig.open_rig("paper-rigid", link="linked") as r:
        r.set_gains(PAPER_TABLE3["aga_rigid_flexible"])
        tr = r.run(StepTest(0.1, 2.0))
        assert tr.sample_period_s == pytest.approx(5 * r.tick_s) and tr.n_samples == 8000
        ticks = r.status()["ticks_run"]
        with pytest.raises(ValueError, match=r"trace buffer holds 65536 samples \(9362 per channel\).*"
                                             r"decimation >= 5"):
            r.run(StepTest(0.1, 2.0), decimation=1)
        assert r.status()["ticks_run"] == ticks  # refused before anything ran
        short = r.run(StepTest(0.1, 0.1))  # the default test: every tick, as ever
        assert short.sample_period_s == r.tick_s and short.n_samples == 2000


@pytest.mark.rig
def test_long_sine_too_sparse_is_refused_before_it_runs(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = cli(capsys, "sine", "--rig", "paper-rigid", "--gains", "aga_rigid_flexible", "--frequency", "25",
                       "--duration", "100")
    assert rc == 2 and out == ""
    assert err.startswith("feedrig: --duration:") and "at most 18.72 s at this frequency" in err
    rc, rep, err = cli(capsys, "sine", "--rig", "paper-rigid", "--gains", "aga_rigid_flexible", "--frequency", "25",
                       "--duration", "2", "--json")
    assert rc == 0, err
    assert rep["decimation"] == 5 and math.isfinite(rep["amplitude_ratio"])


# ---- 3. not reached is not a number -----------------------------------------------------------


@pytest.mark.rig
def test_not_reached_says_so(capsys: pytest.CaptureFixture[str]) -> None:
    slow = "13.453,0.005133,261.67,0.0012,2"  # K_p = 2/s: 10 % of the step takes longer than 0.1 s
    rc, rep, _ = cli(capsys, "step", "--rig", "paper-rigid", "--gains", slow, "--json")
    assert rc == 0
    assert rep["settled"] is False and rep["rise_reached"] is False
    # JSON keeps the fitness's t_u (the test length) beside the flags
    assert rep["settling_time_s"] == pytest.approx(0.09995) and rep["rise_time_s"] == pytest.approx(0.09995)
    rc, text, _ = cli(capsys, "step", "--rig", "paper-rigid", "--gains", slow)
    assert rc == 0
    assert "not settled" in text and "rise not reached" in text
    settling_line = next(line for line in text.splitlines() if line.startswith("settling time"))
    assert settling_line.split()[4:6] == ["not", "settled"] and "at the end of the 0.09995 s test" in settling_line
    rise_line = next(line for line in text.splitlines() if line.startswith("rise time"))
    assert "0.09995" not in rise_line


@pytest.mark.rig
def test_fault_time_is_not_a_settling_time(capsys: pytest.CaptureFixture[str]) -> None:
    rc, text, err = cli(capsys, "step", "--rig", "paper-rigid", "--gains", DIVERGING)
    assert rc == 1 and "diverged" in err
    line = next(ln for ln in text.splitlines() if ln.startswith("settling time"))
    assert "not settled" in line and "faulted at" in line


# ---- 4. a failed tune writes no gain files ----------------------------------------------------


@pytest.mark.rig
def test_infeasible_tune_writes_no_gain_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    rc, r, err = cli(capsys, "tune", "--rig", "paper-rigid", "--current-limit-a", "30", "--population", "4",
                     "--generations", "1", "--workers", "1", "--json", "--out", str(out))
    assert rc == 1, r
    assert r["feasible"] is False and r["best_gains"] is None and r["after"] is None
    assert "no feasible gain set" in r["error"] and "overcurrent" in r["failure"]
    assert sum(r["infeasible_reasons"].values()) == r["evaluations"] == r["infeasible"]
    files = {p.name for p in out.iterdir()}
    assert not files & {"best_gains.h", "best_gains.dcf", "best_gains.json"}, files
    res = json.loads((out / "result.json").read_text())
    assert res["feasible"] is False and res["failure"] == r["failure"]
    assert not {"best_gains.h", "best_gains.dcf", "best_gains.json"} & set(res["files"])


# ---- 5. --gains reads a gains file; a wrong name lists the names ------------------------------


@pytest.mark.rig
def test_gains_from_the_tunes_own_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    rc, r, _ = cli(capsys, "tune", "--rig", "paper-rigid", "--population", "4", "--generations", "1",
                   "--workers", "1", "--json", "--out", str(out))
    assert rc == 0 and (out / "best_gains.json").is_file()
    g = r["best_gains"]
    rc, from_file, _ = cli(capsys, "step", "--rig", "paper-rigid", "--gains", str(out / "best_gains.json"), "--json")
    numbers = ",".join(repr(g[k]) for k in ("ki", "ti_s", "kv", "tv_s", "kp"))
    rc2, from_numbers, _ = cli(capsys, "step", "--rig", "paper-rigid", "--gains", numbers, "--json")
    assert rc == rc2 == 0
    assert from_file["gains"] == g and from_file == from_numbers
    plain = tmp_path / "plain.json"
    plain.write_text(json.dumps(g))
    rc, rep, _ = cli(capsys, "step", "--rig", "paper-rigid", "--gains", str(plain), "--json")
    assert rc == 0 and rep["gains"] == g


@pytest.mark.unit
@pytest.mark.parametrize("value, match", [
    ("aga_rigid", "unknown gain set 'aga_rigid' (known: non_optimized, ga_control_model, aga_rigid_flexible"),
    ("nonsense.json", "cannot read nonsense.json"),
    ("@BAD@", "is not JSON"),
    ("@MISSING@", "needs exactly the keys ki, ti_s, kv, tv_s, kp (missing kp)"),
    ("@NEGATIVE@", "Gains.kv must be finite and > 0"),
])
def test_bad_gains_argument(value: str, match: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                            capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    files = {"@BAD@": "{not json", "@MISSING@": json.dumps({"gains": {"ki": 1, "ti_s": 1, "kv": 1, "tv_s": 1}}),
             "@NEGATIVE@": json.dumps({"ki": 1, "ti_s": 1, "kv": -1, "tv_s": 1, "kp": 1})}
    if value in files:
        (tmp_path / "g.json").write_text(files[value])
        value = "g.json"
    rc, out, err = cli(capsys, "step", "--gains", value)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("feedrig: --gains:") and "Traceback" not in err
    assert match in err


# ---- 6. compare --runs 1 ----------------------------------------------------------------------


@pytest.mark.unit
def test_compare_one_run_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = cli(capsys, "compare", "--runs", "1", "--out", str(tmp_path / "c"))
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("feedrig: --runs: must be at least 2")
    assert not (tmp_path / "c").exists()


@pytest.mark.unit
def test_can_link_names_the_diverged_fault() -> None:
    """Over CAN the host reads the fault bits (0x2400) and names them by bit number, and
    decodes the EMCY code: bit 7 and 0x8500 are the divergence guard's (the drive side:
    tests/canopen/test_drive.cpp)."""
    from feedrig.links import can_link, can_protocol

    assert can_protocol.FAULT_NAMES[7] == "diverged"
    assert "diverged" in can_link.emcy_text(0x8500)
