"""The step, sine, modal and demo commands: JSON on stdout, CSV traces with units,
plots, and the exit codes (0 ok, 2 bad input with a one-line reason, 1 failed run)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from feedrig.cli import main

pytestmark = pytest.mark.rig


def run_cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    rc = main(args)
    out, err = capsys.readouterr()
    return rc, out, err


def test_step_json_csv_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    csv_path, png = tmp_path / "s.csv", tmp_path / "s.png"
    rc, out, err = run_cli(["step", "--gains", "13.453,0.005133,261.67,0.0012,208.333", "--rig", "paper-rigid",
                            "--json", "--trace-out", str(csv_path), "--plot", str(png)], capsys)
    assert rc == 0, err
    obj = json.loads(out)  # exactly one JSON object
    for k in ("settling_time_s", "overshoot_pct", "iae", "iso", "fitness", "rise_time_s", "steady_state_error_m",
              "peak_current_a", "faults", "rig", "link", "gains"):
        assert k in obj
    assert obj["rig"] == "paper-rigid" and obj["link"] == "linked" and obj["faults"] == []
    assert obj["gains"]["kp"] == 208.333
    assert 0.0 < obj["settling_time_s"] < 0.1
    with csv_path.open() as f:
        rows = list(csv.reader(f))
    assert rows[0][:4] == ["t_s", "ref_m", "encoder_m", "interferometer_m"]
    assert len(rows) == 1 + 2000
    assert png.stat().st_size > 1000


def test_sine_and_modal(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = run_cli(["sine", "--gains", "aga_rigid_flexible", "--json"], capsys)
    assert rc == 0
    s = json.loads(out)
    assert 0.5 < s["amplitude_ratio"] < 1.5 and s["phase_lag_deg"] > 0.0
    rc, out, _ = run_cli(["modal", "--load-kg", "10", "--json"], capsys)
    assert rc == 0
    m = json.loads(out)
    assert m["modes"][0]["frequency_hz"] == 0.0
    assert m["modes"][0]["modal_mass_kg"] == pytest.approx(24.9)


@pytest.mark.parametrize("argv, needle", [
    (["step", "--gains", "1,2,3"], "--gains: expected 5"),
    (["step", "--gains", "1,2,3,4,-5"], "kp"),
    (["step", "--gains", "non_optimized", "--rig", "no-such-rig"], "unknown rig"),
    (["step", "--gains", "non_optimized", "--load-kg", "-1"], "--load-kg"),
    (["step", "--gains", "non_optimized", "--duration", "0"], "--duration: must be a finite number in (0, 100] s"),
    (["sine", "--gains", "non_optimized", "--frequency", "nan"], "--frequency: must be a finite number in (0, 10000] Hz"),
    (["step", "--gains", "30,0.00001,300,0.1,100"], "ti_s"),  # refused by the drive: below the tick
    (["nosuch"], "invalid choice"),
])
def test_bad_input_exits_2_with_a_reason(argv: list[str], needle: str, capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = run_cli(argv, capsys)
    assert rc == 2
    assert needle in err
    assert err.count("\n") == 1  # one line
    assert out == ""


def test_failed_run_exits_1_with_the_reason_in_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rig = tmp_path / "tight.toml"
    src = (Path(__file__).resolve().parents[2] / "sim" / "rigs" / "paper-rigid.toml").read_text()
    rig.write_text(src + "\n[drive]\ntravel_max_m = 0.05\n" if "[drive]" not in src
                   else src.replace("[drive]", "[drive]\ntravel_max_m = 0.05", 1))
    rc, out, err = run_cli(["step", "--gains", "non_optimized", "--rig", str(rig), "--json"], capsys)
    assert rc == 1
    obj = json.loads(out)
    assert obj["exit_status"] == 1 and "travel_limit" in obj["error"]
    assert obj["faults"] == ["travel_limit"]
    assert "travel_limit" in err


def test_demo_says_when_a_long_duration_is_decimated(capsys: pytest.CaptureFixture[str]) -> None:
    # 0.6 s at 20 kHz does not fit the trace buffer with the default channels (0.468 s): every
    # sample-th tick, said in the text and in the JSON
    rc, out, _ = run_cli(["demo", "--link", "linked", "--no-tune", "--duration", "0.6", "--out", ""], capsys)
    assert rc == 0
    assert "trace decimated: one sample every 2 ticks" in out
    rc, out, _ = run_cli(["demo", "--link", "linked", "--no-tune", "--duration", "0.6", "--json", "--out", ""], capsys)
    assert rc == 0
    assert {r["decimation"] for r in json.loads(out)["table3"].values()} == {2}
    rc, out, _ = run_cli(["demo", "--link", "linked", "--no-tune", "--out", ""], capsys)
    assert rc == 0 and "decimated" not in out  # 0.1 s fits


def test_demo_without_tune_and_with_a_tiny_tune(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = run_cli(["demo", "--link", "linked", "--no-tune", "--json", "--out", str(tmp_path / "a")], capsys)
    assert rc == 0
    obj = json.loads(out)
    assert set(obj["table3"]) == {"non_optimized", "ga_control_model", "aga_rigid_flexible"}
    assert (tmp_path / "a" / "table3" / "run.json").is_file()
    rc, out, _ = run_cli(["demo", "--link", "linked", "--population", "6", "--generations", "2", "--json",
                          "--out", str(tmp_path / "b")], capsys)
    assert rc == 0
    obj = json.loads(out)
    assert obj["tune"]["best_fitness"] > 0.0
    assert obj["tune"]["best_gains"].keys() == {"ki", "ti_s", "kv", "tv_s", "kp"}
    assert (tmp_path / "b" / "tune" / "best_gains.h").is_file()


def test_console_script_is_installed() -> None:
    exe = Path(sys.executable).with_name("feedrig")
    r = subprocess.run([str(exe), "--version"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.startswith("feedrig ")


def test_step_metrics_of_a_trace_matches_the_cli(capsys: pytest.CaptureFixture[str]) -> None:
    import feedrig

    with feedrig.open_rig("paper-rigid") as rig:
        rig.set_gains(feedrig.PAPER_TABLE3["non_optimized"])
        m = feedrig.metrics.step_metrics(rig.run(feedrig.StepTest(0.1, 0.1)))
    rc, out, _ = run_cli(["step", "--gains", "non_optimized", "--rig", "paper-rigid", "--json"], capsys)
    assert rc == 0
    cli = json.loads(out)
    for k in ("settling_time_s", "overshoot_pct", "iae", "iso", "fitness", "rise_time_s", "peak_current_a"):
        assert m[k] == cli[k]
    assert m["rig"] == "paper-rigid" and m["faults"] == []


# ---- modal --out / --export / --link ----------------------------------------------------------


def test_modal_out_writes_json_csv_and_the_export(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import tomllib

    out = tmp_path / "modal"
    export = out / "modes.toml"  # inside --out: the folder is made first
    rc, text, err = run_cli(["modal", "--rig", "paper-flexible", "--load-kg", "10", "--out", str(out),
                             "--export", str(export), "--json"], capsys)
    assert rc == 0, err
    obj = json.loads(text)
    assert obj["exported"] == str(export) and len(obj["modes"]) > 2
    assert json.loads((out / "modes.json").read_text()) == obj
    with (out / "modes.csv").open() as f:
        rows = list(csv.reader(f))
    # the undamped modes carry no damping ratio (issue 16: the damping is not proportional)
    assert rows[0] == ["mode", "undamped_frequency_hz", "modal_mass_kg", "participation_encoder",
                       "participation_mirror"]
    assert len(rows) == 1 + len(obj["modes"])
    keys = ["frequency_hz", "modal_mass_kg", "participation_encoder", "participation_mirror"]
    for i, (row, m) in enumerate(zip(rows[1:], obj["modes"])):
        assert int(row[0]) == i
        assert [float(x) for x in row[1:]] == [m[k] for k in keys]  # the same values, bit for bit
    with (out / "complex_modes.csv").open() as f:
        crows = list(csv.reader(f))
    assert crows[0][:2] == ["mode", "kind"] and "damping_ratio" in crows[0]
    assert len(crows) == 1 + len(obj["complex_modes"])
    zi = crows[0].index("damping_ratio")
    for row, c in zip(crows[1:], obj["complex_modes"]):
        if c["kind"] == "oscillatory":
            assert float(row[zi]) == c["damping_ratio"]
    run = json.loads((out / "run.json").read_text())
    assert run["arguments"]["command"] == "modal" and run["arguments"]["load_kg"] == 10.0
    assert run["rig_metadata"]["name"] == "paper-flexible" and run["rig_metadata"]["payload_kg"] == 10.0
    data = tomllib.loads(export.read_text())
    assert data["schema"] == "feedrig-modal"
    assert data["frequencies_hz"] == pytest.approx([m["frequency_hz"] for m in obj["modes"]])
    # the text form writes the same files and says so
    rc, text, err = run_cli(["modal", "--rig", "paper-rigid", "--out", str(tmp_path / "t")], capsys)
    assert rc == 0 and "modes.csv" in text and (tmp_path / "t" / "modes.csv").is_file()


@pytest.mark.parametrize("link", ["lcm", "can"])
def test_modal_refuses_a_link_it_would_not_use(link: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = run_cli(["modal", "--link", link, "--out", str(tmp_path / "m")], capsys)
    assert rc == 2 and out == "" and err.count("\n") == 1
    assert err.startswith(f"feedrig: modal: --link {link}: the mode table is computed on the host")
    assert not (tmp_path / "m").exists()
    rc, out, _ = run_cli(["modal", "--link", link, "--json"], capsys)
    assert rc == 2 and json.loads(out)["exit_status"] == 2


def test_modal_help_says_the_link_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as e:
        main(["modal", "--help"])
    assert e.value.code == 0
    help_text = " ".join(capsys.readouterr().out.split())
    assert "computed on the host from the rig file" in help_text and "--link lcm / can" in help_text
    assert "modes.csv" in help_text


# ---- a rig that fails only when its mechanics are assembled ------------------------------------


@pytest.fixture
def unassemblable_rig(tmp_path: Path) -> Path:
    src = (Path(__file__).resolve().parents[2] / "sim" / "rigs" / "paper-flexible.toml").read_text()
    assert "\nk_parallel_n_m = " in src
    lines = [("k_parallel_n_m = 1e30" if ln.startswith("k_parallel_n_m = ") else ln) for ln in src.splitlines()]
    p = tmp_path / "stiff.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


@pytest.mark.parametrize("argv", [
    ["modal"],
    ["modal", "--export", "{dir}/never.toml"],
    ["step", "--gains", "non_optimized"],
    ["sine", "--gains", "non_optimized"],
    ["step", "--gains", "non_optimized", "--link", "lcm"],  # checked on the host before a pair starts
], ids=["modal", "modal-export", "step", "sine", "step-lcm"])
def test_rig_that_fails_assembly_exits_2(argv: list[str], unassemblable_rig: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    reason = f"rig: {unassemblable_rig}: mechanics: assembled model has a second mechanism"
    argv = [a.replace("{dir}", str(unassemblable_rig.parent)) for a in argv]
    rc, out, err = run_cli([*argv, "--rig", str(unassemblable_rig)], capsys)
    assert rc == 2 and out == ""
    assert err.startswith(f"feedrig: {reason}") and err.count("\n") == 1
    rc, out, err = run_cli([*argv, "--rig", str(unassemblable_rig), "--json"], capsys)
    assert rc == 2
    obj = json.loads(out)  # the one JSON object, as for any bad input
    assert obj["exit_status"] == 2 and obj["error"].startswith(reason)
    assert not (unassemblable_rig.parent / "never.toml").exists()


def test_open_rig_of_such_a_rig_is_a_rig_file_error(unassemblable_rig: Path) -> None:
    import feedrig

    for link in ("linked", "lcm"):
        with pytest.raises(feedrig.RigFileError, match="second mechanism"):
            feedrig.open_rig(unassemblable_rig, link=link)
