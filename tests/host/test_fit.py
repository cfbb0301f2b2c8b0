"""Rigs from data (issue 24): rig-file overrides without editing files (`open_rig(overrides=)`,
`--set KEY=VALUE`), and `feedrig fit` recovering two keys of a rig from a noisy step of that rig
with those keys changed by tens of percent, and warning when two keys trade off."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from feedrig.cli import main
from feedrig.fit import fit_rig
from feedrig.optim import PAPER_TABLE3
from feedrig.rig import RigFileError, StepTest, Trace, open_rig, resolve_rig
from feedrig.rig_overrides import OverrideError, apply_overrides, derived_rig, parse_set, rig_document

pytestmark = pytest.mark.rig

GAINS = PAPER_TABLE3["non_optimized"]


def _step(rig: str | Path, overrides: dict[str, float] | None = None) -> Trace:
    with open_rig(rig, overrides=overrides) as r:
        r.set_gains(GAINS)
        return r.run(StepTest(amplitude_m=0.1, duration_s=0.1))


@pytest.mark.unit
def test_parse_set_reads_toml_values_and_names_the_key() -> None:
    assert parse_set("mechanics.mass_kg=20") == ("mechanics.mass_kg", 20)
    assert parse_set("drive.i_limit_a=inf") == ("drive.i_limit_a", float("inf"))
    assert parse_set('mechanics.model="rigid"') == ("mechanics.model", "rigid")
    for bad, words in (("mass", "KEY=VALUE"), ("=1", "KEY=VALUE"), ("a..b=1", "dotted"),
                       ("mechanics.model=rigid", "not a TOML value")):
        with pytest.raises(OverrideError, match=words):
            parse_set(bad)


@pytest.mark.unit
def test_apply_overrides_checks_the_tables() -> None:
    doc = {"mechanics": {"mass_kg": 1.0, "payload": {"x": 1}}, "name": "r"}
    out = apply_overrides(doc, {"mechanics.mass_kg": 2.0, "mechanics.new_key": 3.0})
    assert out["mechanics"]["mass_kg"] == 2.0 and doc["mechanics"]["mass_kg"] == 1.0  # a copy
    for over, words in (({"nosuch.x": 1}, "no table \\[nosuch\\]"), ({"name.x": 1}, "a value, not a table"),
                        ({"mechanics.payload": 1}, "is a table"), ({"mechanics.mass_kg": float("nan")}, "nan")):
        with pytest.raises(OverrideError, match=words):
            apply_overrides(doc, over)


def test_an_override_is_the_edited_file(tmp_path: Path) -> None:
    """open_rig(overrides=) runs exactly what a hand-edited copy of the file runs."""
    text = Path(resolve_rig("paper-rigid")).read_text()
    edited = tmp_path / "edited.toml"
    edited.write_text(text.replace("mass_kg = 14.9 ", "mass_kg = 18.5 ", 1))
    assert "mass_kg = 18.5" in edited.read_text()
    a = _step("paper-rigid", {"mechanics.mass_kg": 18.5})
    b = _step(edited)
    c = _step("paper-rigid")
    assert a.equal(b) and not a.equal(c)
    # the same overrides give the same file; the base is not touched
    p1 = derived_rig(resolve_rig("paper-rigid"), {"mechanics.mass_kg": 18.5})
    p2 = derived_rig(resolve_rig("paper-rigid"), {"mechanics.mass_kg": 18.5})
    assert p1 == p2 and rig_document(p1)["mechanics"]["mass_kg"] == 18.5
    with pytest.raises(RigFileError, match="mas_kg"):
        open_rig("paper-rigid", overrides={"mechanics.mas_kg": 1.0})


def test_set_on_the_cli(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["step", "--rig", "paper-rigid", "--gains", "non_optimized", "--set", "mechanics.mass_kg=18.5",
                 "--json"]) == 0
    with_set = json.loads(capsys.readouterr().out)
    assert main(["step", "--rig", "paper-rigid", "--gains", "non_optimized", "--json"]) == 0
    plain = json.loads(capsys.readouterr().out)
    assert with_set["fitness"] != plain["fitness"]
    for bad, words in ((["--set", "mechanics.mass_kg=-1"], "mechanics.mass_kg: out of range"),
                       (["--set", "mechanics.mas_kg=1"], "mechanics.mas_kg: unknown key"),
                       (["--set", "mechanics.mass_kg=1", "--set", "mechanics.mass_kg=2"], "given twice")):
        assert main(["step", "--rig", "paper-rigid", "--gains", "non_optimized", *bad]) == 2
        err = capsys.readouterr().err
        assert err.startswith("feedrig: --set: ") and words in err, err


@pytest.fixture(scope="module")
def viscous_rig() -> Path:
    """paper-rigid with a viscous guide drag, so both keys below move the step."""
    return derived_rig(resolve_rig("paper-rigid"), {"friction.viscous_n_s_m": 300.0})


def test_fit_recovers_two_keys_from_a_noisy_step(viscous_rig: Path, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    truth = {"mechanics.mass_kg": 14.9 * 1.3, "friction.viscous_n_s_m": 300.0 * 0.65}  # +30 %, -35 %
    measured = _step(viscous_rig, truth)
    rng = np.random.default_rng(2024)
    measured.channels["encoder_m"] = measured["encoder_m"] + rng.normal(0.0, 2e-6, measured.n_samples)
    csv_path = tmp_path / "measured.csv"
    measured.to_csv(csv_path)
    out = tmp_path / "fit"
    rc = main(["fit", "--rig", str(viscous_rig), "--trace", str(csv_path), "--gains", "non_optimized",
               "--free", "mechanics.mass_kg,friction.viscous_n_s_m", "--amplitude", "0.1", "--json",
               "--out", str(out)])
    res = json.loads(capsys.readouterr().out)
    assert rc == 0, res
    for k, v in truth.items():
        assert res["fitted"][k] == pytest.approx(v, rel=0.05), (k, res["fitted"][k], v)
        lo, hi = res["ci95"][k]
        assert lo < res["fitted"][k] < hi
    assert res["identifiable"] and res["warnings"] == []
    assert res["rms_fit_m"] < 0.1 * res["rms_start_m"]
    # the calibrated rig file runs the measured step (less the noise)
    cal = Path(res["rig_file"])
    assert cal == out / "calibrated.toml" and (out / "fit.json").is_file() and (out / "fit.png").is_file()
    doc = rig_document(cal)
    assert doc["mechanics"]["mass_kg"] == res["fitted"]["mechanics.mass_kg"]
    again = _step(cal)
    assert np.max(np.abs(again["encoder_m"] - _step(viscous_rig, truth)["encoder_m"])) < 1e-4


def test_fit_warns_when_two_keys_trade_off() -> None:
    """A rigid axis's step sees the thrust constant and the mass only as their ratio."""
    measured = _step("paper-rigid", {"mechanics.mass_kg": 18.0})
    res = fit_rig("paper-rigid", measured, GAINS, ["mechanics.mass_kg", "motor.thrust_constant_n_a"],
                  amplitude_m=0.1, max_evaluations=60)
    assert not res.identifiable
    assert any("mechanics.mass_kg and motor.thrust_constant_n_a trade off" in w for w in res.warnings), res.warnings
    # the ratio is what the trace fixes
    assert res.fitted["motor.thrust_constant_n_a"] / res.fitted["mechanics.mass_kg"] == pytest.approx(94.9 / 18.0,
                                                                                                      rel=1e-3)


@pytest.mark.unit
def test_fit_bad_input(tmp_path: Path) -> None:
    tr = Trace(channels={"ref_m": np.full(10, 0.1), "encoder_m": np.linspace(0, 0.1, 10)}, sample_period_s=1e-3,
               first_tick=0, trigger_tick=0, pre_trigger=0)
    with pytest.raises(ValueError, match="free: mechanics.nosuch: no mechanics.nosuch"):
        fit_rig("paper-rigid", tr, GAINS, ["mechanics.nosuch"])
    with pytest.raises(ValueError, match="give its range"):
        fit_rig("paper-rigid", tr, GAINS, ["friction.coulomb_n"])
    with pytest.raises(ValueError, match="outside"):
        fit_rig("paper-rigid", tr, GAINS, ["mechanics.mass_kg"], bounds={"mechanics.mass_kg": (20.0, 30.0)})
    with pytest.raises(ValueError, match="not a number"):
        fit_rig("paper-rigid", tr, GAINS, ["mechanics.model"])


@pytest.mark.unit
def test_every_command_checks_every_key_and_names_the_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A typo in [drive] is refused by `modal` (which reads only the mechanics) as by `step`, and a
    refusal names the rig file (issue 24)."""
    text = resolve_rig("paper-rigid").read_text()
    bad = tmp_path / "typo.toml"
    bad.write_text(text.replace("i_limit_a = inf", "i_limt_a = inf", 1))
    for argv in (["modal"], ["step", "--gains", "non_optimized"]):
        assert main([*argv, "--rig", str(bad)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"feedrig: --rig: {bad}: drive.i_limt_a") and "unknown parameter" in err, err
    neg = tmp_path / "neg.toml"
    neg.write_text(text.replace("mass_kg = 14.9 ", "mass_kg = -3 ", 1))
    assert main(["modal", "--rig", str(neg)]) == 2
    assert f"{neg}: mechanics.mass_kg: out of range" in capsys.readouterr().err


@pytest.mark.unit
def test_a_mode_count_the_mechanics_do_not_have_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """modes = 30 on paper-flexible (the FE model has fewer visible modes, the plant takes 23
    flexible ones): exit 2 naming the file, the key, the range (issue 24: it passed silently)."""
    text = resolve_rig("paper-flexible").read_text()
    bad = tmp_path / "thirty.toml"
    bad.write_text(text.replace("modes = 6 ", "modes = 30 ", 1))
    assert "modes = 30 " in bad.read_text()
    for argv in (["modal"], ["step", "--gains", "non_optimized"]):
        assert main([*argv, "--rig", str(bad)]) == 2
        err = capsys.readouterr().err
        assert f"{bad}: mechanics.modes: out of range: 30 not in [0, " in err and "flexible modes visible" in err, err
    # the shipped rigs load and build as before
    for name in ("paper-rigid", "paper-flexible", "realistic"):
        assert main(["modal", "--rig", name, "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["modes"]


@pytest.mark.unit
def test_a_sensor_off_its_workbench_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = resolve_rig("paper-flexible").read_text()
    enc = tmp_path / "encoder-off.toml"
    enc.write_text(text.replace("[mechanics.encoder]\nx_m = 0.20", "[mechanics.encoder]\nx_m = 0.45", 1))
    assert "x_m = 0.45" in enc.read_text()
    assert main(["modal", "--rig", str(enc)]) == 2
    err = capsys.readouterr().err
    assert f"{enc}: mechanics.encoder.x_m: the sensor at x 0.45 m is off the workbench" in err, err
    assert "spans [0, 0.4] m" in err
    # the shipped mirror sits on the end face: a longer table takes it along (issue 24: it stayed behind)
    assert main(["modal", "--rig", "paper-flexible", "--set", "mechanics.workbench.length_m=0.5", "--json"]) == 0
    capsys.readouterr()
    longer = derived_rig(resolve_rig("paper-flexible"), {"mechanics.workbench.length_m": 0.5})
    assert rig_document(longer)["mechanics"]["mirror"] == {"from_end_m": 0.0, "z_m": 0.05}
    assert main(["modal", "--rig", "paper-flexible", "--set", "mechanics.mirror.from_end_m=0.6"]) == 2
    err = capsys.readouterr().err
    assert "--set: mechanics.mirror.from_end_m: the sensor at 0.6 m from the end face is off the workbench" in err, err


def _frf_csv(tmp_path: Path, name: str, rig: str | Path, argv: list[str]) -> Path:
    """`feedrig frf` measured on the simulated rig (the drive's excitation, H1), as a CSV."""
    out = tmp_path / name
    assert main(["frf", "--rig", str(rig), "--gains", "non_optimized", *argv, "--csv-out", str(out), "--json"]) == 0
    return out


def test_fit_recovers_the_mass_from_a_measured_frf(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The closed position loop of paper-rigid with its mass raised 30 %, measured by `feedrig frf`
    (with 0.2 dB / 1 degree of scatter added); fitted from the unchanged rig by the model response."""
    import time

    changed = derived_rig(resolve_rig("paper-rigid"), {"mechanics.mass_kg": 14.9 * 1.3})
    clean = _frf_csv(tmp_path, "closed.csv", changed, [])
    capsys.readouterr()
    # a measurement's scatter: 0.2 dB and 1 degree rms on every bin
    rng = np.random.default_rng(24)
    head = clean.read_text().splitlines()[0]
    data = np.loadtxt(clean, delimiter=",", skiprows=1)
    data[:, 1] += rng.normal(0.0, 0.2, data.shape[0])
    data[:, 2] += rng.normal(0.0, 1.0, data.shape[0])
    csv_path = tmp_path / "noisy.csv"
    np.savetxt(csv_path, data, delimiter=",", header=head, comments="", fmt="%.17g")
    out = tmp_path / "fit"
    t0 = time.perf_counter()
    rc = main(["fit", "--rig", "paper-rigid", "--frf", str(csv_path), "--gains", "non_optimized",
               "--free", "mechanics.mass_kg", "--json", "--out", str(out)])
    wall = time.perf_counter() - t0
    res = json.loads(capsys.readouterr().out)
    assert rc == 0, res
    err = res["fitted"]["mechanics.mass_kg"] / (14.9 * 1.3) - 1.0
    with capsys.disabled():
        print(f"\nfrf fit mass: {res['fitted']['mechanics.mass_kg']:.6g} kg (true {14.9 * 1.3:.6g}, error {err:+.3%}), "
              f"{res['evaluations']} evaluations, {wall:.2f} s, rms log ratio {res['rms_frf_start']:.3g} -> "
              f"{res['rms_frf_fit']:.3g}")
    assert abs(err) < 0.05
    assert res["frf_response"] == "position.closed" and res["frf_points"] > 10
    assert res["rms_frf_fit"] < 0.3 * res["rms_frf_start"]
    lo, hi = res["ci95"]["mechanics.mass_kg"]
    assert lo < 14.9 * 1.3 < hi
    assert res["rms_start_m"] is None and res["samples"] == 0 and res["identifiable"]
    assert wall < 60.0
    assert (out / "calibrated.toml").is_file() and (out / "fit_frf.png").is_file() and not (out / "fit.png").exists()
    assert rig_document(out / "calibrated.toml")["mechanics"]["mass_kg"] == res["fitted"]["mechanics.mass_kg"]


def test_fit_recovers_a_joint_stiffness_from_a_plant_frf(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """paper-flexible's workbench-slider joint (parallel) 40 % stiffer, its plant response (current
    command to encoder) measured by `feedrig frf --response plant`; the stiffness fitted from the
    shipped rig, and with a step trace of the same rig beside it."""
    import time

    key = "mechanics.bench_joint.k_parallel_n_m"
    truth = 1.38e5 * 1.4
    changed = derived_rig(resolve_rig("paper-flexible"), {key: truth})
    csv_path = _frf_csv(tmp_path, "plant.csv", changed, ["--response", "plant", "--band-hz", "20,1000"])
    capsys.readouterr()
    t0 = time.perf_counter()
    rc = main(["fit", "--rig", "paper-flexible", "--frf", str(csv_path), "--frf-response", "plant",
               "--gains", "non_optimized", "--free", key, "--json", "--out", str(tmp_path / "fit")])
    wall = time.perf_counter() - t0
    res = json.loads(capsys.readouterr().out)
    assert rc == 0, res
    err = res["fitted"][key] / truth - 1.0
    with capsys.disabled():
        print(f"\nfrf fit {key}: {res['fitted'][key]:.6g} (true {truth:.6g}, error {err:+.3%}), "
              f"{res['evaluations']} evaluations, {wall:.2f} s")
    assert abs(err) < 0.05 and res["frf_response"] == "plant.encoder_m_per_a"
    # the step and the FRF together
    step = _step(changed)
    step_csv = tmp_path / "step.csv"
    step.to_csv(step_csv)
    t0 = time.perf_counter()
    rc = main(["fit", "--rig", "paper-flexible", "--frf", str(csv_path), "--frf-response", "plant",
               "--trace", str(step_csv), "--amplitude", "0.1", "--gains", "non_optimized", "--free", key,
               "--json", "--out", str(tmp_path / "both")])
    wall2 = time.perf_counter() - t0
    both = json.loads(capsys.readouterr().out)
    assert rc == 0, both
    with capsys.disabled():
        print(f"\nfrf + step fit {key}: {both['fitted'][key]:.6g} (error {both['fitted'][key] / truth - 1.0:+.3%}), "
              f"{both['evaluations']} evaluations, {wall2:.2f} s")
    assert both["fitted"][key] == pytest.approx(truth, rel=0.05)
    assert both["rms_fit_m"] is not None and both["rms_frf_fit"] is not None


@pytest.mark.unit
def test_fit_frf_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from feedrig.fit import FrfData, read_frf

    bad = tmp_path / "bad.csv"
    bad.write_text("frequency_hz,magnitude_db,phase_deg\n10,0,0\n5,0,0\n20,0,0\n")
    with pytest.raises(ValueError, match=f"frf: {bad}: line 3: frequency_hz: must increase"):
        read_frf(bad)
    with pytest.raises(ValueError, match="frf: response: one of"):
        FrfData(np.array([1.0, 2.0, 3.0]), np.ones(3, dtype=complex), response="bode")
    with pytest.raises(ValueError, match="trace: give a measured step"):
        fit_rig("paper-rigid", None, GAINS, ["mechanics.mass_kg"])
    assert main(["fit", "--rig", "paper-rigid", "--gains", "non_optimized", "--free", "mechanics.mass_kg"]) == 2
    assert "give --trace FILE.csv (a measured step) or --frf FILE.csv" in capsys.readouterr().err
    assert main(["fit", "--rig", "paper-rigid", "--gains", "non_optimized", "--free", "mechanics.mass_kg",
                 "--frf", str(bad)]) == 2
    assert capsys.readouterr().err.startswith(f"feedrig: --frf: {bad}: line 3")


def test_fit_frf_from_python_and_the_trade_off_warning() -> None:
    """fit_rig(frf=FrfData(...)) from Python; a rigid axis's closed loop sees K_F and the mass only
    as their ratio, so fitting both warns (as the step does)."""
    from feedrig.fit import FrfData
    from feedrig.frf import LinearModel

    f = np.geomspace(5.0, 2000.0, 80)
    changed = derived_rig(resolve_rig("paper-rigid"), {"mechanics.mass_kg": 12.0})
    h = LinearModel(changed, GAINS).responses(f)["position.closed"]
    data = FrfData(f, h, "position", "closed", "model")
    res = fit_rig("paper-rigid", None, GAINS, ["mechanics.mass_kg"], frf=data)
    assert res.fitted["mechanics.mass_kg"] == pytest.approx(12.0, rel=1e-6) and res.identifiable
    both = fit_rig("paper-rigid", None, GAINS, ["mechanics.mass_kg", "motor.thrust_constant_n_a"], frf=data,
                   max_evaluations=60)
    assert not both.identifiable
    assert any("mechanics.mass_kg and motor.thrust_constant_n_a trade off" in w and "frequency response" in w
               for w in both.warnings), both.warnings
    assert both.fitted["motor.thrust_constant_n_a"] / both.fitted["mechanics.mass_kg"] == pytest.approx(94.9 / 12.0,
                                                                                                        rel=1e-3)
