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


def test_write_rig_puts_the_measured_joint_into_a_copy_of_the_rig(tmp_path: Path,
                                                                   capsys: pytest.CaptureFixture[str]) -> None:
    """joint-id --write-rig (issue 24): the identified K and c in a copy of the rig, which loads and
    gives them back; the stiffness divided by the rig's joint-stiffness scale."""
    from feedrig.rig_overrides import get_key, rig_document

    _sdof_csv(tmp_path / "frf.csv", 14.9, 2.76e6 * 1.2, 150.0)
    out = tmp_path / "identified.toml"
    rc, r = _cli(capsys, "joint-id", "--frf", str(tmp_path / "frf.csv"), "--mass-kg", "14.9", "--rig", "paper-flexible",
                 "--joint", "bench-normal", "--write-rig", str(out))
    assert rc == 0 and r["source"]["kind"] == "measured" and r["rig_file"] == str(out) and r["joint"] == "bench-normal"
    k_key, c_key = "mechanics.bench_joint.k_normal_n_m", "mechanics.bench_joint.c_normal_n_s_m"
    assert r["written"] == {k_key: r["stiffness_n_per_m"], c_key: r["damping_n_s_per_m"]}
    assert r["stiffness_n_per_m"] == pytest.approx(2.76e6 * 1.2, rel=0.01)
    doc = rig_document(out)
    assert get_key(doc, k_key) == r["stiffness_n_per_m"] and get_key(doc, c_key) == r["damping_n_s_per_m"]
    base = rig_document(resolve_rig("paper-flexible"))
    assert get_key(doc, "mechanics.bench_joint.k_parallel_n_m") == get_key(base, "mechanics.bench_joint.k_parallel_n_m")
    assert "joint-id: bench-normal" in doc["description"]
    # the output rig loads (every key checked, the mechanics built) and runs
    assert main(["modal", "--rig", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["modes"]
    assert main(["step", "--rig", str(out), "--gains", "non_optimized", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["fitness"] > 0
    # the assembly scales every joint stiffness: the file gets K / scale, the rig's joint is K
    assert "scale" not in base["mechanics"]
    scaled = tmp_path / "scaled.toml"
    scaled.write_text(resolve_rig("paper-flexible").read_text() + "\n[mechanics.scale]\njoint_stiffness = 2.0\n")
    out2 = tmp_path / "identified-scaled.toml"
    rc, r2 = _cli(capsys, "joint-id", "--frf", str(tmp_path / "frf.csv"), "--mass-kg", "14.9", "--rig", str(scaled),
                  "--joint", "bench-normal", "--write-rig", str(out2))
    assert rc == 0 and get_key(rig_document(out2), k_key) == r2["stiffness_n_per_m"] / 2.0


def test_write_rig_from_the_rigs_own_response(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Simulated on a rig with its parallel joint changed, written into the shipped rig: the
    written rig's own response identifies the same joint again."""
    from feedrig.rig_overrides import derived_rig, get_key, rig_document

    changed = derived_rig(resolve_rig("paper-flexible"), {"mechanics.bench_joint.k_parallel_n_m": 1.38e5 * 1.5})
    argv = ["--band-hz", "100,200", "--mass-kg", "10", "--relative-to", "motor"]
    rc, r = _cli(capsys, "joint-id", "--rig", str(changed), *argv)
    assert rc == 0
    out = tmp_path / "id.toml"
    rc, w = _cli(capsys, "joint-id", "--frf", str(_write(tmp_path, changed, r)), "--mass-kg", "10",
                 "--rig", "paper-flexible", "--joint", "bench-parallel", "--write-rig", str(out))
    assert rc == 0 and w["stiffness_n_per_m"] == pytest.approx(r["stiffness_n_per_m"], rel=1e-9)
    assert get_key(rig_document(out), "mechanics.bench_joint.k_parallel_n_m") == w["stiffness_n_per_m"]
    assert get_key(rig_document(out), "mechanics.bench_joint.c_parallel_n_s_m") == w["damping_n_s_per_m"]
    # a rigid rig has no joints to write
    rc = main(["joint-id", "--frf", str(tmp_path / "rcpt.csv"), "--mass-kg", "10", "--rig", "paper-rigid",
               "--joint", "bench-parallel", "--write-rig", str(tmp_path / "x.toml")])
    err = capsys.readouterr().err
    assert rc == 2 and "--write-rig" in err and 'mechanics.model = "flexible"' in err, err
    assert not (tmp_path / "x.toml").exists()


def _write(tmp_path: Path, rig: Path, r: dict) -> Path:  # type: ignore[type-arg]
    f = np.linspace(r["source"]["band_hz"][0], r["source"]["band_hz"][1], r["source"]["points"])
    h = np.abs(rig_receptance(rig, f, at="mirror", force_at="motor", relative_to="motor"))
    p = tmp_path / "rcpt.csv"
    write_frf_csv(p, f, h)
    return p
