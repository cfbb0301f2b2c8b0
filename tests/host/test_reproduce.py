"""feedrig reproduce: the report folder end to end (--quick), its JSON beside
the paper's figures, the run record, bad options, and the study helpers."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from feedrig.cli import main

PNGS = {"fig16_step.png", "fig18_sine.png", "fig20_payload.png", "fig15_convergence.png", "current_limit.png"}
CSVS = {"step.csv", "sine.csv", "payload.csv", "current_limit.csv", "optimiser_runs.csv", "optimiser_stats.csv",
        "convergence_median_run.csv", "claims.csv"}


def _run_json(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, dict[str, object]]:
    code = main(argv)
    cap = capsys.readouterr()
    lines = cap.out.splitlines()
    assert len(lines) == 1, cap.out  # exactly one JSON object, nothing else
    return code, json.loads(lines[0])


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, dict[str, object], Path]:
    import contextlib
    import io

    out = tmp_path_factory.mktemp("reproduce") / "tmp"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["reproduce", "--quick", "--out", str(out), "--json"])
    lines = buf.getvalue().splitlines()
    assert len(lines) == 1, buf.getvalue()  # --json prints one JSON object and nothing else
    return code, json.loads(lines[0]), out


@pytest.mark.rig
@pytest.mark.slow
def test_quick_report_folder(quick_run: tuple[int, dict[str, object], Path]) -> None:
    code, r, out = quick_run
    assert code == 0, r
    names = {p.name for p in out.iterdir()}
    assert {"report.md", "results.json", "run.json", "optimiser_runs.json"} | PNGS | CSVS <= names
    assert set(r["files"]) <= names  # type: ignore[arg-type]
    for png in PNGS:
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = (out / "report.md").read_text()
    for heading in ("## 1. Step responses", "## 2. Sine tracking", "## 3. Payload", "## 4. AGA against the traditional GA",
                    "## 5. Sensitivity"):
        assert heading in report
    for fig in ("Fig. 16", "Fig. 18", "Fig. 20", "Fig. 15"):
        assert fig in report
    for png in PNGS:
        assert f"({png})" in report  # every figure is linked from the report
    # the paper's own figures stand beside ours
    for paper_fig in ("18.436", "16.896", "| 35 |", "| 69 |", "| 13 |"):
        assert paper_fig in report
    assert "No parameter of any rig was tuned to match the paper" in report
    assert "**disagrees**" in report  # the model disagrees with the paper, and says so
    # traces of the step and sine studies
    assert len(list((out / "traces").glob("step-*.csv"))) == 6
    assert len(list((out / "traces").glob("sine-*.csv"))) == 6


@pytest.mark.rig
@pytest.mark.slow
def test_quick_json_holds_paper_beside_ours(quick_run: tuple[int, dict[str, object], Path]) -> None:
    _, r, out = quick_run
    res = json.loads((out / "results.json").read_text())
    assert res["paper"]["aga_vs_ga"]["mean_best_fitness"] == {"aga": 18.436, "ga": 16.896}
    assert res["no_parameter_tuned_to_the_paper"] is True
    rows = res["studies"]["step"]["rows"]
    assert {row["rig"] for row in rows} == {"paper-rigid", "paper-flexible"}
    paper = {"non_optimized": (0.035, 27.0), "ga_control_model": (0.027, 69.0), "aga_rigid_flexible": (0.020, 13.0)}
    for row in rows:
        assert (row["paper"]["settling_time_s"], row["paper"]["overshoot_pct"]) == paper[row["gain_set"]]
        for sensor in ("encoder", "interferometer"):
            assert 0.0 < row[sensor]["settling_time_s"] <= 0.1
            assert row[sensor]["overshoot_pct"] >= 0.0
    # the paper's rigid control model does not overshoot (SPEC: 0 % for all three)
    assert all(row["encoder"]["overshoot_pct"] < 1e-6 for row in rows if row["rig"] == "paper-rigid")
    sine = res["studies"]["sine"]
    assert sine["test"] == {"kind": "sine", "frequency_hz": 25.0, "amplitude_m": 0.05, "duration_s": 0.2}
    for row in sine["rows"]:
        e = row["encoder"]
        assert 0.0 < e["amplitude_ratio"] < 2.0 and isinstance(e["peak_overshoots"], bool)
        assert e["peak_tracking_error_m"] > 0.0
    pay = res["studies"]["payload"]
    assert [row["payload_kg"] for row in pay["rows"]] == [0.0, 10.0, 20.0]
    assert all(row["vibration"]["relative_pp_m"] > 0.0 for row in pay["rows"])
    opt = res["studies"]["optimisers"]
    assert opt["algorithms"] == ["ga", "aga", "aga-prose", "cmaes", "de"]
    assert opt["budget"] == 8 * 4 and len(opt["seeds"]) == 3
    for a in opt["algorithms"]:
        st = opt["stats"][a]
        assert st["runs"] == 3 and {"mean", "std", "median", "reached", "p_value_vs_first"} <= set(st)
    assert 0.0 <= opt["rank_tests"]["aga vs ga"]["p_two_sided"] <= 1.0
    runs = json.loads((out / "optimiser_runs.json").read_text())
    assert len(runs) == 15 and all(run["evaluations"] <= opt["budget"] for run in runs)
    # every claim has a verdict; the JSON on stdout is results.json plus the report path
    assert all(isinstance(c["holds"], bool) for c in res["claims"])
    assert r["report"] == str(out / "report.md") and r["summary"] == res["summary"]
    with open(out / "step.csv") as f:
        srows = list(csv.DictReader(f))
    assert len(srows) == 6 and float(srows[0]["paper_settling_time_s"]) == 0.035
    assert "encoder_settling_time_s" in srows[0] and "interferometer_overshoot_pct" in srows[0]


@pytest.mark.rig
@pytest.mark.slow
def test_quick_run_record(quick_run: tuple[int, dict[str, object], Path]) -> None:
    _, _, out = quick_run
    run = json.loads((out / "run.json").read_text())
    assert run["kind"] == "reproduce" and run["seed"] == 0
    assert {"feedrig", "firmware", "numpy", "python"} <= set(run["versions"])
    assert run["arguments"]["quick"] is True
    cfg = run["config"]
    assert cfg["seeds"] == 3 and cfg["population"] == 8 and cfg["generations"] == 3 and cfg["budget"] == 32
    res = json.loads((out / "results.json").read_text())
    assert res["run"]["versions"] == run["versions"] and res["config"] == cfg


@pytest.mark.rig
@pytest.mark.slow
def test_text_output_and_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "r"
    code = main(["reproduce", "--quick", "--algorithms", "ga,aga", "--seeds", "2", "--out", str(out)])
    text = capsys.readouterr().out
    assert code == 0
    assert "checked statements of the paper hold" in text and str(out / "report.md") in text
    res = json.loads((out / "results.json").read_text())
    assert res["studies"]["optimisers"]["algorithms"] == ["ga", "aga"]
    assert "aga-prose vs ga" not in res["studies"]["optimisers"]["rank_tests"]


@pytest.mark.rig
@pytest.mark.slow
def test_optimiser_study_does_not_depend_on_workers() -> None:
    from feedrig.reproduce import ReproduceConfig, study_optimisers

    cfg = ReproduceConfig(seeds=2, population=6, generations=2, algorithms=("ga", "aga", "de"))
    one = study_optimisers(cfg)
    two = study_optimisers(ReproduceConfig(**{**cfg.__dict__, "workers": 2}))
    strip = ("wall_s",)
    a = [{k: v for k, v in r.items() if k not in strip} for r in one["runs"]]
    b = [{k: v for k, v in r.items() if k not in strip} for r in two["runs"]]
    assert a == b
    assert one["stats"] == two["stats"]


@pytest.mark.unit
@pytest.mark.parametrize("argv, msg", [
    (["--load-kg", "10"], "--load-kg"),
    (["--algorithms", "ga,nope"], "--algorithms"),
    (["--algorithms", "ga,ga"], "--algorithms"),
    (["--seeds", "1"], "--seeds"),
    (["--population", "2"], "--population"),
    (["--rig", "no-such-rig"], "rig"),
])
def test_bad_options_exit_2(argv: list[str], msg: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, r = _run_json(["reproduce", "--quick", "--out", str(tmp_path / "x"), "--json", *argv], capsys)
    assert code == 2 and r["exit_status"] == 2
    assert msg in str(r["error"])
    assert not (tmp_path / "x").exists()  # nothing ran


# ---- helpers -------------------------------------------------------------------------------------


@pytest.mark.unit
def test_paper_figures_match_the_demo() -> None:
    from feedrig.commands.demo import PAPER_FIG16
    from feedrig.reproduce import PAPER

    for name, (ts, os_) in PAPER_FIG16.items():
        assert PAPER["fig16_step"]["gain_sets"][name] == {"settling_time_s": ts, "overshoot_pct": os_}


@pytest.mark.unit
def test_oscillation_pp() -> None:
    from feedrig.reproduce import oscillation_pp

    t = np.linspace(0.0, 0.1, 2001)
    mono = 0.1 * (1.0 - np.exp(-t / 0.005))
    assert oscillation_pp(t, mono, 0.1) == 0.0
    assert oscillation_pp(t, -mono, -0.1) == 0.0  # a negative step
    wd, zeta = 2 * math.pi * 100.0, 0.1
    ring = 0.1 * (1.0 - np.exp(-zeta * wd * t) * np.cos(wd * t))
    pp = oscillation_pp(t, ring, 0.1)
    # from the first peak (1 + e^{-pi zeta}) A down to the first trough (1 - e^{-2 pi zeta}) A
    assert pp == pytest.approx(0.1 * (math.exp(-math.pi * zeta) + math.exp(-2 * math.pi * zeta)), rel=1e-2)
    # a response that never reaches 98 % has no oscillation about the target
    assert oscillation_pp(t, 0.5 * ring, 0.1) == 0.0


@pytest.mark.unit
def test_peak_overshoot_and_monotone() -> None:
    from feedrig.reproduce import minimum_current_a, monotone_up, peak_overshoot

    t = np.linspace(0.0, 0.2, 4001)
    y = 0.05 * 1.1 * np.sin(2 * math.pi * 25 * t)
    p = peak_overshoot(t, y, 0.05)
    assert p["overshoots"] and p["peak_overshoot_pct"] == pytest.approx(10.0, rel=1e-3)
    p = peak_overshoot(t, 0.9 * y / 1.1, 0.05, window_start_s=0.04)
    assert not p["overshoots"] and p["peak_overshoot_pct"] == pytest.approx(-10.0, rel=1e-3)
    assert monotone_up([1.0, 2.0, 3.0]) and not monotone_up([1.0, 1.0, 3.0])
    assert not monotone_up([1.0, None, 3.0]) and not monotone_up([3.0, 2.0, 1.0])
    # 0.1 m rest to rest in 20 ms on 14.9 kg at 94.9 N/A: a = 1000 m/s^2 -> 157 A
    assert minimum_current_a(0.1, 0.02, 14.9, 94.9) == pytest.approx(157.0, abs=0.1)


@pytest.mark.unit
def test_claims_rules() -> None:
    from feedrig.reproduce import GAIN_SETS, payload_claims, step_claims

    def row(gs: str, ts: float, os_: float) -> dict[str, object]:
        m = {"settling_time_s": ts, "overshoot_pct": os_}
        return {"rig": "r", "gain_set": gs, "encoder": m, "interferometer": m}

    # the paper's own figures satisfy every Fig. 16 statement
    paper = {"non_optimized": (0.035, 27.0), "ga_control_model": (0.027, 69.0), "aga_rigid_flexible": (0.020, 13.0)}
    claims = step_claims([row(g, *paper[g]) for g in GAIN_SETS])
    assert len(claims) == 10 and all(c["holds"] for c in claims)
    # no overshoot at all: the overshoot statements fail
    claims = step_claims([row(g, paper[g][0], 0.0) for g in GAIN_SETS])
    assert {c["claim"] for c in claims if not c["holds"]} == {
        c["claim"] for c in claims if "overshoot" in c["claim"]}

    def prow(kg: float, rise: float, osc: float, rel: float) -> dict[str, object]:
        m = {"rise_time_s": rise, "settling_time_s": 2 * rise}
        return {"rig": "r", "payload_kg": kg, "encoder": m, "interferometer": m,
                "vibration": {"relative_pp_m": rel, "relative_residual_pp_m": rel / 2,
                              "oscillation_pp_m": {"encoder": osc, "interferometer": osc}}}

    up = payload_claims([prow(0, 0.01, 1e-6, 1e-5), prow(10, 0.012, 2e-6, 2e-5), prow(20, 0.014, 3e-6, 3e-5)])
    assert len(up) == 8 and all(c["holds"] for c in up)
    down = payload_claims([prow(0, 0.014, 3e-6, 3e-5), prow(10, 0.012, 2e-6, 2e-5), prow(20, 0.01, 1e-6, 1e-5)])
    assert not any(c["holds"] for c in down)


# ---- the help shows the configuration's defaults --------------------------------------------------


def _reproduce_help() -> str:
    import argparse

    from feedrig.commands import reproduce as cmd

    sub = argparse.ArgumentParser().add_subparsers()
    cmd.add_parser(sub)
    return " ".join(sub.choices["reproduce"].format_help().split())


@pytest.mark.unit
def test_help_defaults_come_from_the_config(monkeypatch: pytest.MonkeyPatch) -> None:
    import feedrig.reproduce as rp

    d = rp.ReproduceConfig()
    text = _reproduce_help()
    assert f"(G + 1) evaluations (default {d.generations}: {d.budget} evaluations)" in text
    assert f"(default {d.seeds};" in text and f"(default {d.population});" in text
    assert f"(default {','.join(d.algorithms)})" in text
    q = rp.ReproduceConfig(**rp.QUICK)
    assert f"({q.seeds} seeds, population {q.population}, {q.generations} generations)" in text
    # another default in the configuration, another help text: no second copy of the number
    cfg = rp.ReproduceConfig
    monkeypatch.setattr(rp, "ReproduceConfig", lambda **kw: cfg(**{"generations": 7, "seeds": 11, **kw}))
    text = _reproduce_help()
    assert "(default 7: 160 evaluations)" in text and "(default 11;" in text


@pytest.mark.unit
def test_can_runs_the_optimiser_study_on_one_worker(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, r = _run_json(["reproduce", "--quick", "--link", "can", "--workers", "2", "--out", str(tmp_path / "x"),
                         "--json"], capsys)
    assert code == 2 and "--link can: one drive per CAN interface" in str(r["error"])
    assert not (tmp_path / "x").exists()
    from feedrig.reproduce import ReproduceConfig, check_optimisers

    with pytest.raises(ValueError, match="--workers 2"):
        check_optimisers(ReproduceConfig(link="can", workers=2))


# ---- the reasons describe the rig actually used -------------------------------------------------------


@pytest.mark.rig
@pytest.mark.slow
def test_paper_rig_reasons(quick_run: tuple[int, dict[str, object], Path]) -> None:
    _, _, out = quick_run
    report = (out / "report.md").read_text()
    assert "without current or voltage limits on `paper-flexible`" in report
    assert "**Nothing limits the current** on `paper-rigid`, `paper-flexible`" in report
    assert "C_x = 1900 N s/m" in report


@pytest.mark.rig
@pytest.mark.slow
def test_reasons_on_the_realistic_rig(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """With --rig realistic (139.72 A / 340 V limits: the catalogue axis of issue 16, 2 I_N of the 1FN3900-4WB0 and
    just below the SVPWM limit of its 600 V bus; 20 A / 170 V before) the report must not give the
    paper rigs' reasons (no limits, kiloamperes)."""
    out = tmp_path / "r"
    code, r = _run_json(["reproduce", "--quick", "--rig", "realistic", "--out", str(out), "--json"], capsys)
    assert code == 0, r
    report = (out / "report.md").read_text()
    assert "without current or voltage limits" not in report
    assert "both ideal" not in report
    assert "`realistic` (flexible mechanics, a 139.72 A current limit and a 340 V voltage limit" in report
    assert "**`realistic` limits the current command to 139.72 A**" in report
    nothing = [ln for ln in report.splitlines() if ln.startswith("**Nothing limits the current**")]
    assert nothing and all("`realistic`" not in ln for ln in nothing)  # only paper-rigid is unlimited
    assert "on `realistic` with a 139.72 A current limit and a 340 V voltage limit" in report
    assert "the rig's own limit is 139.72 A" in report
    res = json.loads((out / "results.json").read_text())
    assert res["studies"]["optimisers"]["rig_facts"]["i_limit_a"] == 139.72


@pytest.mark.rig
def test_payload_reasons_from_a_users_rig(tmp_path: Path) -> None:
    """A rig with another guide damping, mirror height and bench joint: the
    over-damped modes, the ringing mode and the Abbe offset come from it."""
    from feedrig.reproduce import payload_claims, payload_reasons, rig_facts
    from feedrig.rig import resolve_rig

    text = resolve_rig("paper-flexible").read_text()
    for old, new in (('name = "paper-flexible"', 'name = "my-rig"'), ("c_x_n_s_m = 1900.0", "c_x_n_s_m = 2500.0"),
                     ("z_m = 0.050", "z_m = 0.080"), ("k_normal_n_m = 2.76e6", "k_normal_n_m = 1.0e6")):
        assert old in text
        text = text.replace(old, new)
    rig = tmp_path / "my-rig.toml"
    rig.write_text(text)
    facts = [rig_facts(rig, p) for p in (0.0, 10.0, 20.0)]
    ring = facts[0]["ringing_mode"]
    assert ring is not None and abs(ring["frequency_hz"] - 124.47) > 10.0  # not the paper rig's pitch

    def prow(kg: float, rise: float, osc: float, rel: float) -> dict[str, object]:
        m = {"rise_time_s": rise, "settling_time_s": 2 * rise, "settled": True}
        return {"rig": "my-rig", "payload_kg": kg, "encoder": m, "interferometer": m, "peak_current_a": 5e3,
                "limit_events": [], "vibration": {"relative_pp_m": rel, "relative_residual_pp_m": rel / 2,
                                                  "oscillation_pp_m": {"encoder": osc, "interferometer": osc}}}

    rows = [prow(0, 0.014, 3e-6, 3e-5), prow(10, 0.012, 2e-6, 2e-5), prow(20, 0.01, 1e-6, 1e-5)]
    st = {"rig": "my-rig", "gain_set": "aga_rigid_flexible", "rows": rows, "claims": payload_claims(rows),
          "test": {"kind": "step", "amplitude_m": 0.1, "duration_s": 0.1}, "rig_by_payload": facts}
    out = " ".join(payload_reasons(st))
    assert "1900" not in out and "124 Hz" not in out and "50 mm" not in out
    assert "C_x = 2500 N s/m" in out and "80 mm Abbe offset" in out
    assert f"{ring['frequency_hz']:.0f}" in out and "pitch of the table" in out
