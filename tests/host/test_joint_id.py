"""feedrig joint-id: the half-power method on measured (CSV) and simulated (a rig's
mechanics) receptances, through the CLI, and its errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from feedrig import _native
from feedrig.cli import main
from feedrig.joint_id import FORMULA, identify_joint, read_frf_csv, rig_receptance, write_frf_csv
from feedrig.rig import resolve_rig


def _cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, dict]:  # type: ignore[type-arg]
    rc = main([*argv, "--json"])
    return rc, json.loads(capsys.readouterr().out)


def _sdof_csv(path: Path, m: float, k: float, c: float) -> None:
    fn = math.sqrt(k / m) / (2 * math.pi)
    f = np.linspace(0.5 * fn, 1.5 * fn, 1001)
    w = 2 * math.pi * f
    write_frf_csv(path, f, 1.0 / np.abs(k - m * w * w + 1j * c * w))


def test_measured_sdof_gives_back_k_and_c(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # the paper's workbench-slider joint (normal direction) on the 14.9 kg mover
    _sdof_csv(tmp_path / "frf.csv", 14.9, 2.76e6, 138.0)
    rc, r = _cli(capsys, "joint-id", "--frf", str(tmp_path / "frf.csv"), "--mass-kg", "14.9")
    assert rc == 0 and r["source"]["kind"] == "measured"
    assert r["stiffness_n_per_m"] == pytest.approx(2.76e6, rel=0.01)
    assert r["damping_n_s_per_m"] == pytest.approx(138.0, rel=0.01)
    assert r["f1_hz"] < r["f_r_hz"] < r["f2_hz"]
    # c is the dimensionally correct 4 pi f_r xi M, not the paper's printed 4 M pi^2 f_r^2 xi
    assert r["damping_n_s_per_m"] == pytest.approx(4 * math.pi * r["f_r_hz"] * r["damping_ratio"] * 14.9, rel=1e-12)
    assert r["formula"] == FORMULA and "dimensionally correct" in FORMULA


def test_simulated_rig_mode_is_found(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """paper-flexible's lightly damped mode near 124 Hz, seen in the mirror's motion relative to
    the motor: f_r is the mode's frequency, xi near its modal damping ratio (the other modes
    add a background, so not exactly)."""
    modes = _native.rig_modes(str(resolve_rig("paper-flexible")), None)
    mode = max((m for m in modes if 100 < m["frequency_hz"] < 150 and m["damping_ratio"] < 0.1),
               key=lambda m: abs(m["participation_mirror"]))
    rc, r = _cli(capsys, "joint-id", "--rig", "paper-flexible", "--band-hz", "100,150", "--mass-kg",
                 repr(mode["modal_mass_kg"]), "--out", str(tmp_path / "out"))
    assert rc == 0 and r["source"]["kind"] == "simulated" and r["source"]["relative_to"] == "motor"
    assert r["f_r_hz"] == pytest.approx(mode["frequency_hz"], rel=0.01)
    assert r["damping_ratio"] == pytest.approx(mode["damping_ratio"], rel=0.2)
    for name in ("frf.csv", "joint.json", "joint.png"):
        assert (tmp_path / "out" / name).stat().st_size > 0
    # the written response, read back as a measurement, gives the same joint
    f, h = read_frf_csv(tmp_path / "out" / "frf.csv")
    again = identify_joint(f, h, mode["modal_mass_kg"])
    assert again.stiffness_n_per_m == r["stiffness_n_per_m"]
    assert json.loads((tmp_path / "out" / "joint.json").read_text())["damping_n_s_per_m"] == r["damping_n_s_per_m"]


def test_rigid_body_motion_hides_the_mode_unless_taken_out() -> None:
    f = np.linspace(100, 150, 501)
    absolute = np.abs(rig_receptance("paper-flexible", f, at="mirror", force_at="motor"))
    relative = np.abs(rig_receptance("paper-flexible", f, at="mirror", force_at="motor", relative_to="motor"))
    assert np.all(np.diff(absolute) < 0)  # the free axis' mass line: no peak to find
    assert 0 < int(np.argmax(relative)) < len(f) - 1


@pytest.mark.parametrize("argv, needle", [
    (["--mass-kg", "1"], "exactly one of --frf"),
    (["--mass-kg", "1", "--rig", "paper-flexible"], "--band-hz: needed with --rig"),
    (["--mass-kg", "0", "--rig", "paper-flexible", "--band-hz", "100,150"], "--mass-kg: must be a finite number in (0, 1e+06] kg"),
    (["--mass-kg", "1", "--rig", "paper-flexible", "--band-hz", "150,100"], "--band-hz: needs 0 < F1 < F2"),
    (["--mass-kg", "1", "--rig", "paper-flexible", "--band-hz", "200,300"], "--band-hz 200,300: no resonance peak"),
    (["--mass-kg", "1", "--rig", "paper-flexible", "--band-hz", "100,150", "--at", "motor"],
     "--relative-to: must differ from --at"),
])
def test_usage_errors_exit_2(argv: list[str], needle: str, capsys: pytest.CaptureFixture[str]) -> None:
    rc, r = _cli(capsys, "joint-id", *argv)
    assert rc == 2 and needle in r["error"], r


@pytest.mark.parametrize("text, needle", [
    ("freq,mag\n1,2\n", "header lacks frequency_hz, magnitude_m_per_n"),
    ("frequency_hz,magnitude_m_per_n\n1,1e-9\n2,x\n3,1e-9\n", "line 3: magnitude_m_per_n: not a number"),
    ("frequency_hz,magnitude_m_per_n\n1,1e-9\n0,1e-9\n3,1e-9\n", "line 3: frequency_hz: must be finite and > 0"),
    ("frequency_hz,magnitude_m_per_n\n1,1e-9\n", "needs at least 3 samples"),
    ("frequency_hz,magnitude_m_per_n\n1,1e-9\n3,2e-9\n2,1e-9\n", "f must be strictly increasing"),
])
def test_bad_frf_files_name_what_is_wrong(tmp_path: Path, text: str, needle: str,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "frf.csv"
    p.write_text(text)
    rc, r = _cli(capsys, "joint-id", "--frf", str(p), "--mass-kg", "1")
    assert rc == 2 and needle in r["error"], r
