"""The distribution (issue 20): the platform wheel `pip install .` builds, installed into a new
virtual environment outside the checkout, runs `feedrig step`, `feedrig tune` and an LCM step
from another folder with the same results as the checkout; its run state goes to the user's
state folder, never into the install.

The wheel is built from this checkout as `pip install .` does (scikit-build-core driving the
CMake build), without build isolation (the build requirements are .venv's, pinned) and in a
build tree of its own, `build-wheel/` beside `build/` (reused from run to run: an unchanged
checkout rebuilds nothing; with ccache, a fresh one takes build/'s objects: the same compile
lines at the same depth). The new environment gets the wheel and the dependencies it declares
from the package index, as a user's `pip install` does, constrained to host/requirements.lock
(the versions the rest of the suite runs; pip's cache serves them after the first time).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path
from typing import Any

import pytest

from lcm_env import require_multicast

pytestmark = [pytest.mark.wheel, pytest.mark.slow]

WHEEL_BUILD_DIR = "build-wheel"
STEP = ["step", "--gains", "aga_rigid_flexible", "--rig", "paper-flexible", "--duration", "0.02", "--seed", "2",
        "--json"]


def _tomllib() -> Any:
    import tomllib

    return tomllib


@pytest.mark.unit
def test_the_two_pyproject_files_declare_the_same_package(repo_root: Path) -> None:
    """pyproject.toml (the wheel) and host/pyproject.toml (the checkout's editable install)."""
    tl = _tomllib()
    top = tl.loads((repo_root / "pyproject.toml").read_text())["project"]
    dev = tl.loads((repo_root / "host" / "pyproject.toml").read_text())["project"]
    for k in ("name", "version", "requires-python", "dependencies", "optional-dependencies", "scripts"):
        assert top[k] == dev[k], k
    assert set(top["optional-dependencies"]) == {"modelica", "peers", "dev", "dask"}
    import feedrig

    assert feedrig.__version__ == top["version"]


def _build_compilers(repo_root: Path) -> dict[str, str]:
    """CC and CXX as the checkout's build tree was configured with (scripts/setup.sh lets CMake
    pick them: /usr/bin/cc and /usr/bin/c++ on Debian, where scikit-build-core's configure picks
    gcc and g++). ccache hashes the compiler's name, so the wheel's tree must name the same ones
    to be served build/'s objects."""
    cache = repo_root / os.environ.get("FEEDRIG_BUILD_DIR", "build") / "CMakeCache.txt"
    out: dict[str, str] = {}
    if cache.is_file():
        for line in cache.read_text().splitlines():
            for key, var in (("CMAKE_C_COMPILER:FILEPATH=", "CC"), ("CMAKE_CXX_COMPILER:FILEPATH=", "CXX")):
                if line.startswith(key) and Path(line[len(key):]).is_file():
                    out[var] = line[len(key):]
    return out


@pytest.fixture(scope="module")
def wheel(repo_root: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    dist = tmp_path_factory.mktemp("dist")
    env = {**os.environ, "CMAKE_BUILD_PARALLEL_LEVEL": os.environ.get("CMAKE_BUILD_PARALLEL_LEVEL", "2")}
    if shutil.which("ccache") and "CMAKE_CXX_COMPILER_LAUNCHER" not in env:
        # as scripts/setup.sh configures build/ (CCACHE_BASEDIR, if any, from the environment for both),
        # with build/'s compilers (a new build-wheel/ takes them; an existing one keeps its own)
        env.update(CMAKE_C_COMPILER_LAUNCHER="ccache", CMAKE_CXX_COMPILER_LAUNCHER="ccache")
        for var, path in _build_compilers(repo_root).items():
            env.setdefault(var, path)
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-build-isolation", "--no-deps", "-q",
                        "--disable-pip-version-check", "-w", str(dist), "-C", f"build-dir={WHEEL_BUILD_DIR}", "."],
                       cwd=repo_root, env=env, capture_output=True, text=True, timeout=3000)
    assert r.returncode == 0, (r.stdout + r.stderr)[-4000:]
    wheels = list(dist.glob("feedrig-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


def test_the_wheel_holds_the_native_parts_and_the_files(wheel: Path) -> None:
    tag = sysconfig.get_platform().replace("-", "_").replace(".", "_")
    assert wheel.name.endswith(f"-{tag}.whl") and "-none-any" not in wheel.name, wheel.name
    names = set(zipfile.ZipFile(wheel).namelist())
    need = ["feedrig/cli.py", "feedrig/resources.py", "feedrig/bin/feedrig-fw", "feedrig/bin/feedrig-plant",
            "feedrig/bin/feedrig-can-fw", "feedrig/bin/feedrig-can-plant",
            "feedrig/share/feedrig/rigs/paper-flexible.toml", "feedrig/share/feedrig/rigs/paper-rigid.toml",
            "feedrig/share/feedrig/rigs/realistic.toml", "feedrig/share/feedrig/canopen/feedrig-drive.eds",
            "feedrig/share/feedrig/can/feedrig.dbc", "feedrig/share/feedrig/can/feedrig-classic.dbc",
            "feedrig/share/feedrig/lcm_types/lcmt_sensors.lcm",
            "feedrig/share/feedrig/lcm_types/python/feedrig_lcm/__init__.py",
            "feedrig/share/feedrig/lcm_types/python/feedrig_lcm/lcmt_trace_chunk.py",
            "feedrig/share/feedrig/modelica/Fig8Control.mo",
            "feedrig/lib/cmake/feedrig/feedrigConfig.cmake", "feedrig/include/feedrig/fr_plant.h"]
    missing = [n for n in need if n not in names]
    assert not missing, missing
    assert any(n.startswith("feedrig/_native.") and n.endswith(".so") for n in names)
    assert not any("__pycache__" in n or n.startswith(("build", "tests/")) for n in names)
    meta = next(n for n in names if n.endswith(".dist-info/METADATA"))
    text = zipfile.ZipFile(wheel).read(meta).decode()
    for extra in ("modelica", "peers", "dev", "dask"):
        assert f"Provides-Extra: {extra}" in text
    # the programs name no build machine path (RUNPATH relative to $ORIGIN)
    for prog in ("feedrig-fw", "feedrig-plant"):
        data = zipfile.ZipFile(wheel).read(f"feedrig/bin/{prog}")
        assert b"$ORIGIN" in data and os.fsencode(str(Path(sys.prefix))) not in data, prog


@pytest.fixture(scope="module")
def venv(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    v = tmp_path_factory.mktemp("venv") / "v"
    base = getattr(sys, "_base_executable", sys.executable)
    subprocess.run([base, "-m", "venv", str(v)], check=True, timeout=300)
    py = v / "bin" / "python"
    lock = Path(__file__).resolve().parents[2] / "host" / "requirements.lock"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check", "-c", str(lock),
                    str(wheel)], check=True, timeout=1800)
    return v


def _run(venv: Path, cwd: Path, *argv: str, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "FEEDRIG_BUILD_DIR", "FEEDRIG_RIG_DIR", "FEEDRIG_RUN_DIR", "VIRTUAL_ENV",
                        "XDG_STATE_HOME", "XDG_RUNTIME_DIR")}
    env["HOME"] = str(cwd / "home")
    env["PATH"] = str(venv / "bin") + os.pathsep + env.get("PATH", "")
    return subprocess.run(list(argv), cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


def test_the_installed_wheel_runs_outside_the_checkout(venv: Path, repo_root: Path,
                                                       tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    work = tmp_path / "elsewhere"
    (work / "home").mkdir(parents=True)
    site = Path(_run(venv, work, str(venv / "bin" / "python"), "-c",
                     "import sysconfig; print(sysconfig.get_paths()['platlib'])").stdout.strip())
    before = sorted(str(p) for p in (site / "feedrig").rglob("*") if "__pycache__" not in p.parts)

    r = _run(venv, work, str(venv / "bin" / "python"), "-c",
             "import json, feedrig, feedrig._native, feedrig.resources as r; "
             "print(json.dumps({'file': feedrig.__file__, 'native': feedrig._native.__file__, 'layout': r.layout(),"
             " 'rigs': feedrig.list_rigs(), 'fw': str(r.program_path('feedrig-fw'))}))")
    assert r.returncode == 0, r.stderr
    where = json.loads(r.stdout)
    assert where["layout"] == "installed"
    for k in ("file", "native", "fw"):
        assert Path(where[k]).is_relative_to(venv), where
        assert not Path(where[k]).is_relative_to(repo_root), where
    assert {"paper-flexible", "paper-rigid", "realistic"} <= set(where["rigs"])

    # feedrig step: the checkout's result, exactly
    r = _run(venv, work, "feedrig", *STEP)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout)
    from feedrig.cli import main

    assert main(STEP) == 0
    want = json.loads(capsys.readouterr().out)
    for k in ("fitness", "settling_time_s", "overshoot_pct", "iae", "iso", "peak_current_a"):
        assert got[k] == want[k], k
    assert got["versions"]["feedrig"] == want["versions"]["feedrig"]

    # feedrig tune, a tiny budget, its run folder where asked (the current folder's runs/ by default)
    r = _run(venv, work, "feedrig", "tune", "--rig", "paper-rigid", "--population", "4", "--generations", "1",
             "--duration", "0.02", "--workers", "1", "--out", str(work / "tune"), "--json")
    assert r.returncode == 0, r.stderr
    tune = json.loads(r.stdout)
    assert tune["evaluations"] >= 4 and (work / "tune" / "best_gains.json").is_file()

    # the split LCM link: the installed programs, the same trace as linked
    require_multicast()
    r = _run(venv, work, "feedrig", *STEP, "--link", "lcm")
    assert r.returncode == 0, r.stderr
    lcm_rep = json.loads(r.stdout)
    assert lcm_rep["link"] == "lcm"
    for k in ("fitness", "settling_time_s", "overshoot_pct", "iae", "iso", "peak_current_a"):
        assert lcm_rep[k] == want[k], k

    # rig up / down: the state file and logs in the user's state folder, nothing in the install
    prefix = f"W{os.getpid()}_"
    r = _run(venv, work, "feedrig", "rig", "up", "--link", "lcm", "--prefix", prefix, "--json")
    try:
        assert r.returncode == 0, r.stderr
        up = json.loads(r.stdout)
        state = Path(up["state_file"])
        assert state.is_relative_to(work / "home" / ".local" / "state" / "feedrig"), state
        assert state.is_file()
    finally:
        d = _run(venv, work, "feedrig", "rig", "down", "--link", "lcm", "--prefix", prefix)
        assert d.returncode == 0, d.stderr
    after = sorted(str(p) for p in (site / "feedrig").rglob("*") if "__pycache__" not in p.parts)
    assert after == before  # nothing written into the install
