"""Bad arguments, table-driven, for every sub-command: each is refused with exit status 2,
one line on stderr naming the option, no traceback, and nothing left behind (no run folder,
no partial file, no state file), before any rig is opened (``open_rig`` is replaced by one that
fails the test). Output paths (--out, --plot, --trace-out, --export) are checked before the run.

In-process ``feedrig.cli.main`` calls with captured output; a few as real subprocesses."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from feedrig.cli import build_parser, main

pytestmark = pytest.mark.unit

NUMBERS_BAD = ("nan", "inf", "abc")  # refused by every numeric option
HUGE = "1e300"

#: the valid arguments of each sub-command that the bad one is added to
BASE: dict[str, list[str]] = {
    "step": ["step", "--gains", "non_optimized"],
    "sine": ["sine", "--gains", "non_optimized"],
    "modal": ["modal"],
    "tune": ["tune", "--population", "4", "--generations", "1"],
    "compare": ["compare", "--population", "4", "--generations", "1", "--runs", "2", "--algorithms", "aga,ga"],
    "reproduce": ["reproduce", "--quick"],
    "rig": ["rig", "up", "--link", "lcm"],
    "joint-id": ["joint-id", "--rig", "paper-flexible", "--band-hz", "100,150", "--mass-kg", "10"],
    "demo": ["demo", "--no-tune", "--link", "linked"],
    "frf": ["frf", "--gains", "non_optimized", "--rig", "paper-rigid"],
    "margins": ["margins", "--gains", "non_optimized", "--rig", "paper-rigid"],
    "gains": ["gains", "push", "--gains", "non_optimized", "--rig", "paper-rigid"],
    "replay": ["replay", "{file}"],
    "score": ["score"],
    "fit": ["fit", "--trace", "no-such-trace.csv", "--gains", "non_optimized", "--free", "mechanics.mass_kg",
            "--rig", "paper-rigid"],
}


def _num(opt: str, *bad: str, ok: tuple[str, ...] = ()) -> list[tuple[str, list[str]]]:
    return [(opt, [opt, v]) for v in (*NUMBERS_BAD, *bad) if v not in ok]


def _common(cmd: str) -> list[tuple[str, list[str]]]:
    cases = _num("--seed", "-1", "1.5", str(2**64), "1e3") + _num("--load-kg", "-1", HUGE, "1000.5")
    cases += [("--out", ["--out", "/proc/feedrig-x"]), ("--out", ["--out", "{file}"]),
              ("--out", ["--out", "{file}/sub"]), ("--rig", ["--rig", "no-such-rig"]),
              ("--set", ["--set", "mass"]), ("--set", ["--set", "nosuch.x=1"]), ("--set", ["--set", "drive.kp=word"])]
    if cmd == "rig":
        cases = [c for c in cases if c[0] != "--out"]
    return cases


CASES: dict[str, list[tuple[str, list[str]]]] = {
    "step": _num("--amplitude", "0", HUGE, "10.5") + _num("--duration", "0", "-1", HUGE, "100.5")
    + [("--plot", ["--plot", "/nonexistent_dir/x.png"]), ("--trace-out", ["--trace-out", "/proc/x.csv"]),
       ("--trace-out", ["--trace-out", "{dir}"]), ("--plot", ["--plot", "{file}/x.png"]),
       ("--gains", ["--gains", "nan,1,1,1,1"]), ("--gains", ["--gains", "1,2"]),
       ("--gains", ["--gains", "-1,0.005,261,0.001,200"]), ("--gains", ["--gains", "no_such_set"]),
       ("--gains", ["--gains", "/nonexistent_dir/best_gains.json"]), ("--gains", ["--gains", "{file}"])]
    + [("--move", ["--move", "bogus"])]
    + _num("--v-max-m-s", "0", "-1", "1001") + _num("--a-max-m-s2", "0", "-1", "2e6")
    + _num("--j-max-m-s3", "0", "-1", "2e10")
    + [("--duration", ["--move", "trapezoid", "--amplitude", "10", "--v-max-m-s", "0.01"]),
       ("--param", ["--param", "no_such=1"]), ("--param", ["--param", "kp"]), ("--param", ["--param", "=1"]),
       ("--param", ["--param", "kp=abc"]), ("--param", ["--param", "kp=nan"]), ("--param", ["--param", "kp=-1"]),
       ("--param", ["--param", "kp=inf"]), ("--param", ["--param", "i_filt1_type=3"]),
       ("--param", ["--param", "i_filt1_type=1.5"]), ("--param", ["--param", "i_filt1_zeta=0.01"]),
       ("--param", ["--param", "v_filt2_depth_db=-1"])],
    "sine": _num("--frequency", "0", "-1", HUGE) + _num("--amplitude", "0", "-1", HUGE)
    + _num("--duration", "0", "-1", HUGE)
    + [("--plot", ["--plot", "/nonexistent_dir/x.png"]), ("--trace-out", ["--trace-out", "/proc/x.csv"])],
    "modal": [("--export", ["--export", "/nonexistent_dir/m.toml"]), ("--export", ["--export", "/proc/m.toml"]),
              ("--link", ["--link", "lcm"]), ("--link", ["--link", "bogus"])],
    "tune": _num("--population", "0", "-1", "3", "1e9", str(10**9)) + _num("--generations", "-1", "0.5")
    + _num("--amplitude", "0", "10.5", HUGE) + _num("--duration", "0", "-1", HUGE)
    + _num("--workers", "0", "-1", str(10**6)) + _num("--max-evaluations", "0", "-1")
    + _num("--current-limit-a", "0", "-1", ok=("inf",)) + _num("--following-error-m", "0", "-1") + _num("--target-fitness")
    + [("--travel-m", ["--travel-m", "nan,0.1"]), ("--travel-m", ["--travel-m", "0.2,0.1"]),
       ("--loads", ["--loads", "-1"]), ("--loads", ["--loads", "nan"]), ("--loads", ["--loads", "1e9"]),
       ("--range", ["--range", "ki=nan:1"]), ("--range", ["--range", "bogus=1:2"]),
       ("--algorithm", ["--algorithm", "bogus"]), ("--combine", ["--combine", "bogus"]),
       ("--resume", ["--resume", "{dir}"]), ("--resume", ["--resume", "/nonexistent_dir"]),
       # the commissioning objective's options: refused with the paper objective (the default on the
       # paper rigs), and their values checked with it
       ("--objective", ["--objective", "bogus"]), ("--phase-margin-deg", ["--phase-margin-deg", "30"]),
       ("--in-position-um", ["--in-position-um", "5"]), ("--plant-frf", ["--plant-frf", "/nonexistent_dir/p.csv"]),
       ("--range", ["--range", "kvff=0:1"]), ("--no-plots", ["--no-plots=yes"]),
       ("--dask", ["--dask", "bogus://x"]), ("--dask", ["--dask", "/nonexistent_dir/scheduler.json"])]
    + [(opt, ["--objective", "commissioning", opt, v]) for opt, vals in (
        ("--phase-margin-deg", ("nan", "-1", "91", "abc")), ("--gain-margin-db", ("nan", "-1", "61")),
        ("--peak-sensitivity-db", ("inf", "-1")), ("--voltage-saturation-max", ("1.5", "-0.1", "nan")),
        ("--in-position-um", ("0", "-1", "nan")), ("--hold-s", ("0", "11")), ("--limit-cycle-um", ("0", "abc")),
        ("--peak-current-a", ("0", "-1", "nan")), ("--amplitudes-mm", ("0", "abc", "1,1", "2000")),
        ("--profile", ("0.1,0.2", "0,0.2,2", "0.1,-1,2", "0.1,x,2")), ("--margin-loops", ("bogus", "speed,x")),
        ("--plant-frf", ("/nonexistent_dir/p.csv", "{dir}", "{file}")), ("--amplitude", ("0.01",)),
        ("--duration", ("0.05",)), ("--notches", ("bogus",)), ("--plant-frf-current-gains", ("1,2",)))
       for v in vals],
    "compare": _num("--runs", "0", "-1", "1", str(10**9)) + _num("--budget", "0", "-1") + _num("--reach")
    + _num("--bootstrap-resamples", "99", "-1", "1.5")
    + [("--algorithms", ["--algorithms", "aga,bogus"]), ("--algorithms", ["--algorithms", "aga,aga"]),
       ("--no-plots", ["--no-plots=yes"]), ("--dask", ["--dask", "bogus://x"])],
    "reproduce": _num("--seeds", "0", "1", "-1", str(10**9)) + _num("--population", "3", "-1")
    + _num("--generations", "0", "-1") + _num("--workers", "0") + _num("--reach")
    + [("--algorithms", ["--algorithms", "bogus"])],
    "rig": _num("--rt-priority", "-1", "100") + _num("--wait", "0", "-1", HUGE)
    + _num("--realtime-hz", "0", "-1", HUGE) + _num("--fw-tick-timeout-ms", "0", "-1")
    + _num("--plant-tick-timeout-ms", "0", "-1")
    + _num("--feedback-timeout-ms", "0", "-1", "0.5", "1e9") + _num("--rate-hz", "0", "-1", "1e6")
    + _num("--deadline-us", "0", "-1", "1e8")
    + _num("--sync-period-us", "0", "-1", "1e8")
    + [("--can-mode", ["--can-mode", "half"]), ("--can-if", ["--can-if", "vcan0"]),
       ("--miss-policy", ["--miss-policy", "sometimes"]), ("--cpus", ["--realtime", "--cpus", "0"]),
       ("--cpus", ["--realtime", "--cpus", "0,4096"]), ("--cpus", ["--realtime", "--cpus", "a,b"]),
       ("--rate-hz", ["--rate-hz", "1000"]), ("--miss-policy", ["--miss-policy", "fault"]),
       ("--realtime-hz", ["--realtime", "--realtime-hz", "1000"]), ("--sync", ["--sync", "sometimes"]),
       ("--sync", ["--sync", "external"]),
       ("--firmware", ["--firmware", ""]), ("--firmware", ["--firmware", "'unclosed"]),
       ("--firmware", ["--firmware", "/nonexistent_dir/fw --x"])],
    "joint-id": _num("--points", "2", "-1", "1e9") + _num("--band-hz", "150,100", "-1,100")
    + [("--mass-kg", ["--mass-kg", v]) for v in (*NUMBERS_BAD, "0", "-1", HUGE)]
    + [("--out", ["--out", "/proc/x"]), ("--out", ["--out", "{file}"]), ("--load-kg", ["--load-kg", "-1"]),
       ("--load-kg", ["--load-kg", "nan"]), ("--at", ["--at", "bogus"]),
       ("--joint", ["--joint", "bench-normal"]), ("--joint", ["--joint", "bogus", "--write-rig", "x.toml"]),
       ("--write-rig", ["--write-rig", "x.toml"]),
       ("--write-rig", ["--write-rig", "/nonexistent_dir/x.toml", "--joint", "bench-normal"]),
       ("--write-rig", ["--write-rig", "{dir}", "--joint", "bench-normal"])],
    "demo": _num("--amplitude", "0", HUGE) + _num("--duration", "0", "-1", HUGE)
    + _num("--population", "0", "3", "-1") + _num("--generations", "-1"),
    "frf": _num("--amplitude", "0", "-1") + _num("--resolution-hz", "0", "-1", HUGE)
    + _num("--averages", "1", "-1", "1e9", "2.5") + _num("--settle-periods", "0", "-1", "1e9")
    + [("--band-hz", ["--band-hz", v]) for v in ("nan,100", "100,50", "-1,100", "abc")]  # above Nyquist: test_frf (the rig gives the tick)
    + [("--loop", ["--loop", "bogus"]), ("--response", ["--response", "bogus"]),
       ("--signal", ["--signal", "bogus"]), ("--plot", ["--plot", "/nonexistent_dir/x.png"]),
       ("--nyquist", ["--nyquist", "/proc/x.png"]), ("--csv-out", ["--csv-out", "/nonexistent_dir/x.csv"]),
       ("--gains", ["--gains", "no_such_set"])],
    "margins": [("--plant-frf", ["--plant-frf", "/nonexistent_dir/p.csv"]), ("--plant-frf", ["--plant-frf", "{dir}"]),
                ("--gains", ["--gains", "nan,1,1,1,1"])],
    "gains": [("--gains", ["--gains", "nan,1,1,1,1"]), ("--gains", ["--gains", "/nonexistent_dir/g.json"]),
              ("--gains", ["--gains", "{file}"]), ("--to", ["--to", "x.json"]), ("--dcf", ["--dcf", "x.dcf"]),
              ("--attach", ["--attach"]), ("--link", ["--link", "bogus"])],
    "score": [("--trace", []), ("--trace", ["--trace", "/nonexistent_dir/t.csv"]), ("--trace", ["--trace", "{dir}"]),
              ("--trace", ["--trace", "{file}"])]
    + [(o, ["--trace", "{file}", *a]) for o, a in _num("--amplitude", "0", HUGE, "10.5")],
    "fit": [("--trace", []), ("--free", ["--free", ","]), ("--free", ["--free", "a.b,a.b"]),
            ("--bounds", ["--bounds", "mechanics.mass_kg"]), ("--bounds", ["--bounds", "mechanics.mass_kg=3:1"]),
            ("--bounds", ["--bounds", "mechanics.mass_kg=a:b"]), ("--bounds", ["--bounds", "mechanics.mass_kg=0:inf"]),
            ("--max-evaluations", ["--max-evaluations", "2"]), ("--max-evaluations", ["--max-evaluations", "x"]),
            ("--amplitude", ["--amplitude", "nan"]), ("--amplitude", ["--amplitude", "0"]),
            ("--link", ["--link", "lcm"]),
            ("--frf", ["--frf", "/nonexistent_dir/f.csv"]), ("--frf", ["--frf", "{dir}"]), ("--frf", ["--frf", "{file}"]),
            ("--frf-loop", ["--frf-loop", "bogus"]), ("--frf-response", ["--frf-response", "bogus"])],
    "replay": [("--run", ["--run", v]) for v in ("0", "-1", "1.5", "abc")]
    + [("--trace-out", ["--trace-out", "/nonexistent_dir/x.csv"]), ("--trace-out", ["--trace-out", "{dir}"]),
       ("replay", [])],  # BASE's {file} is no recording: replay: ...
}
for _cmd in CASES:
    if _cmd not in ("joint-id", "score", "replay"):  # no --seed / --rig of the common options
        CASES[_cmd] = CASES[_cmd] + _common(_cmd)
# --run-dir (every command with the common options) and --record (step and sine, --link lcm)
for _cmd in ("step", "sine", "rig", "tune"):
    CASES[_cmd] = CASES[_cmd] + [("--run-dir", ["--run-dir", "/proc/feedrig-x"]),
                                 ("--run-dir", ["--run-dir", "{file}"])]
for _cmd in ("step", "sine"):
    CASES[_cmd] = CASES[_cmd] + [("--record", ["--record", "/nonexistent_dir/r.lcmlog", "--link", "lcm"]),
                                 ("--record", ["--record", "{dir}", "--link", "lcm"]),
                                 ("--record", ["--record", "r.lcmlog"]),  # --link linked
                                 ("--record", ["--record", "r.lcmlog", "--link", "can"])]
CASES["tune"] = CASES["tune"] + [("--record", ["--record", "r.lcmlog"])]

_PARSER = build_parser()

PARAMS = [pytest.param(cmd, opt, argv, id=f"{cmd}:{' '.join(argv) or repr('')}")
          for cmd, rows in CASES.items() for opt, argv in rows]


def test_every_sub_command_has_bad_argument_cases() -> None:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    assert set(sub.choices) == set(CASES) == set(BASE)  # a new sub-command needs its row here


def _import_every_module() -> None:
    import importlib
    import pkgutil

    import feedrig

    for m in pkgutil.walk_packages(feedrig.__path__, "feedrig."):
        if m.name.endswith("__main__"):  # the CLI itself, run on import
            continue
        try:
            importlib.import_module(m.name)
        except ImportError:  # an optional part whose library is not installed
            pass


@pytest.fixture()
def no_rig(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Path:
    """A clean working folder and run directory; opening any rig fails the test."""
    import feedrig.cli
    import feedrig.rig
    import feedrig.rigset

    def refuse(*a: object, **k: object) -> None:
        raise AssertionError("a rig was opened before the bad argument was refused")

    # every feedrig module imported before the patch: a module first imported while it is in
    # place (feedrig.reproduce loads its studies on first use) would keep `refuse` as its
    # open_rig for the rest of the session
    _import_every_module()
    monkeypatch.setattr(feedrig.rig, "open_rig", refuse)
    # one parser for all the cases (argparse parsers are reusable; building one takes ~0.1 s)
    monkeypatch.setattr(feedrig.cli, "build_parser", lambda: _PARSER)
    monkeypatch.setattr(feedrig.rigset, "open_rig", refuse)  # the tuner's rigs
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setenv("FEEDRIG_RUN_DIR", str(tmp_path / "rundir"))
    return work


def _listing(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


@pytest.mark.parametrize(("cmd", "opt", "bad"), PARAMS)
def test_bad_argument_exits_2_naming_the_option(cmd: str, opt: str, bad: list[str], no_rig: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    (no_rig / "a-file").write_text("x\n")
    (no_rig / "a-dir").mkdir()
    bad = [b.replace("{file}", str(no_rig / "a-file")).replace("{dir}", str(no_rig / "a-dir")) for b in bad]
    base = [b.replace("{file}", str(no_rig / "a-file")) for b in BASE[cmd]]
    before = _listing(no_rig.parent)
    rc = main([*base, *bad])
    out, err = capsys.readouterr()
    assert rc == 2, (out, err)
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("feedrig: "), err
    assert opt in lines[0], err
    assert out == ""
    assert _listing(no_rig.parent) == before  # no run folder, no partial file, no probe left
    assert not Path("/nonexistent_dir").exists()


@pytest.mark.parametrize(("argv", "opt"), [
    (["step", "--gains", "non_optimized", "--seed", "-1"], "--seed"),
    (["tune", "--out", "/proc/x"], "--out"),
    (["modal", "--out", "/proc/x"], "--out"),
    (["step", "--gains", "non_optimized", "--plot", "/nonexistent_dir/x.png"], "--plot"),
    (["step", "--gains", "non_optimized", "--trace-out", "/proc/x.csv", "--json"], "--trace-out"),
])
def test_bad_argument_from_a_shell(argv: list[str], opt: str, tmp_path: Path) -> None:
    """The console program itself: exit 2, one line, no traceback; with --json one JSON object."""
    env = {**os.environ, "FEEDRIG_RUN_DIR": str(tmp_path / "rundir")}
    r = subprocess.run([sys.executable, "-m", "feedrig", *argv], capture_output=True, text=True, cwd=tmp_path,
                       env=env, timeout=60)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1 and opt in r.stderr
    if "--json" in argv:
        obj = json.loads(r.stdout)
        assert obj["exit_status"] == 2 and opt in obj["error"]
    else:
        assert r.stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # not even the run directory


@pytest.mark.rig
def test_an_existing_out_dir_and_a_plot_inside_a_new_out_dir_are_fine(tmp_path: Path,
                                                                       capsys: pytest.CaptureFixture[str]) -> None:
    """The checks refuse only what cannot be written: an --out DIR that exists (or can be made),
    and a --plot inside an --out DIR still to be made, run (the linked rig, a short step)."""
    out = tmp_path / "new" / "deeper"
    rc = main(["step", "--gains", "non_optimized", "--rig", "paper-rigid", "--duration", "0.01", "--out", str(out),
               "--plot", str(out / "p.png"), "--trace-out", str(tmp_path / "t.csv"), "--json"])
    o, err = capsys.readouterr()
    assert rc == 0, err
    assert (out / "step.csv").is_file() and (out / "p.png").is_file() and (tmp_path / "t.csv").is_file()
    assert json.loads(o)["fitness"] > 0
