"""feedrig score and Trace.from_csv (issue 24): a trace written by `feedrig step` scores exactly
as the step did, in the project's layout and in the generic measured one; bad files are refused
naming the file, the row and the column."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from feedrig.analysis import STEP_KEYS
from feedrig.cli import main
from feedrig.rig import Trace
from feedrig.trace_csv import TraceCsvError, read_trace_csv

pytestmark = pytest.mark.rig

_COMPARED = (*STEP_KEYS, "itae", "settled", "settled_5pct", "rise_reached", "settling_time_5pct_s")


def _json(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, dict]:
    rc = main(argv)
    out, err = capsys.readouterr()
    assert out.count("\n") == 1, (out, err)
    return rc, json.loads(out)


@pytest.mark.parametrize("gains, name", [("non_optimized", "calm"), ("13.4,0.005,100,0.01,600", "wild")])
@pytest.mark.parametrize("amplitude", [0.1, -0.05])
def test_score_of_a_step_trace_is_the_steps_own(gains: str, name: str, amplitude: float, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / f"{name}.csv"
    rc, step = _json(["step", "--rig", "paper-rigid", "--gains", gains, "--amplitude", repr(amplitude),
                      "--trace-out", str(path), "--json"], capsys)
    assert rc == 0, step
    for extra in ([], ["--amplitude", repr(amplitude)]):
        rc, sc = _json(["score", "--trace", str(path), *extra, "--json"], capsys)
        assert rc == 0, sc
        for k in _COMPARED:
            assert sc[k] == step[k], (k, sc[k], step[k])  # exactly, not approximately
        assert sc["interferometer"] == step["interferometer"]
        assert sc["samples"] == 2000 and sc["csv_layout"] == "feedrig"
    if name == "wild":
        assert step["iso"] > 0.0  # the overshooting case exercises Eq. 5's second branch


def test_from_csv_round_trips_bit_for_bit(tmp_path: Path) -> None:
    from feedrig.optim import PAPER_TABLE3
    from feedrig.rig import StepTest, open_rig

    with open_rig("paper-rigid") as rig:
        rig.set_gains(PAPER_TABLE3["non_optimized"])
        tr = rig.run(StepTest(amplitude_m=0.1, duration_s=0.02))
    tr.to_csv(tmp_path / "t.csv")
    back = Trace.from_csv(tmp_path / "t.csv")
    assert list(back.channels) == list(tr.channels)
    assert np.array_equal(back.t_s.view(np.uint64), tr.t_s.view(np.uint64))
    for k, v in tr.channels.items():
        assert np.array_equal(back[k].view(np.uint64), v.view(np.uint64)), k


def test_generic_layout_scores_the_same(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    own = tmp_path / "own.csv"
    rc, step = _json(["step", "--rig", "paper-rigid", "--gains", "non_optimized", "--trace-out", str(own),
                      "--json"], capsys)
    assert rc == 0
    with open(own) as f:
        rows = list(csv.DictReader(f))
    gen = tmp_path / "measured.csv"
    with open(gen, "w", newline="") as f:  # another column order, an extra column kept, no interferometer
        w = csv.writer(f)
        w.writerow(["position_m", "time_s", "current_a", "reference_m", "temperature_c"])
        for r in rows:
            w.writerow([r["encoder_m"], r["t_s"], r["i_meas_a"], r["ref_m"], "21.5"])
    rc, sc = _json(["score", "--trace", str(gen), "--json"], capsys)
    assert rc == 0 and sc["csv_layout"] == "generic"
    for k in STEP_KEYS:
        assert sc[k] == step[k], k
    tc = read_trace_csv(gen)
    assert list(tc.channels) == ["encoder_m", "i_meas_a", "ref_m", "temperature_c"]
    # without a current column the metrics stand and the peak current is unknown
    with open(gen, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time_s", "reference_m", "position_m"])
        for r in rows:
            w.writerow([r["t_s"], r["ref_m"], r["encoder_m"]])
    rc, sc = _json(["score", "--trace", str(gen), "--json"], capsys)
    assert rc == 0 and sc["peak_current_a"] is None and sc["fitness"] == step["fitness"]


def test_faulted_scores_zero(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "t.csv"
    _json(["step", "--rig", "paper-rigid", "--gains", "non_optimized", "--trace-out", str(path), "--json"], capsys)
    rc, sc = _json(["score", "--trace", str(path), "--faulted", "--json"], capsys)
    assert rc == 0 and sc["fitness"] == 0.0 and sc["faults"] and sc["settled"] is False


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


@pytest.mark.unit
@pytest.mark.parametrize("text, words", [
    ("", "empty"),
    ("a,b,c\n1,2,3\n", "no time column"),
    ("t_s,ref_m\n0,0\n1,1\n", "missing column encoder_m"),
    ("time_s,reference_m\n0,0\n1,1\n", "missing column position_m"),
    ("t_s,ref_m,encoder_m\n0,0,0\n", "at least 2"),
    ("t_s,ref_m,encoder_m\n0,0,0\n1,1\n", "row 3: 2 values for 3 columns"),
    ("t_s,ref_m,encoder_m\n0,0,0\n1,abc,0\n", "row 3, column ref_m: not a number"),
    ("t_s,ref_m,encoder_m\n0,0,0\n1,nan,0\n", "row 3, column ref_m: must be finite"),
    ("t_s,ref_m,encoder_m\n0,0,0\n1,0,0\n1,0,0\n", "row 4, column t_s: time must increase"),
    ("t_s,ref_m,encoder_m\n0,0,0\n1,0,0\n3,0,0\n4,0,0\n", "uniform grid"),
    ("t_s,ref_m,ref_m\n0,0,0\n1,0,0\n", "given twice"),
])
def test_bad_trace_files_name_the_place(text: str, words: str, tmp_path: Path) -> None:
    p = _write(tmp_path / "bad.csv", text)
    with pytest.raises(TraceCsvError) as e:
        read_trace_csv(p)
    assert str(p) in str(e.value) and words in str(e.value), str(e.value)


@pytest.mark.unit
def test_score_cli_refuses_a_bad_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = _write(tmp_path / "bad.csv", "t_s,ref_m,encoder_m\n0,0,0\n1,abc,0\n")
    assert main(["score", "--trace", str(p)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("feedrig: --trace: ") and "row 3, column ref_m" in err
    assert main(["score", "--trace", str(tmp_path / "none.csv")]) == 2
    assert "cannot read" in capsys.readouterr().err
