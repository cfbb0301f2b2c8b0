#!/usr/bin/env bash
# One-step set-up of a feedrig checkout on Debian 12: system packages, the Python
# virtual environment .venv (pinned versions from host/requirements.lock) and the
# native build in build/. Idempotent; prints nothing when nothing needs doing.
#
#   scripts/setup.sh            everything
#   FEEDRIG_BUILD_DIR=dir       build somewhere else (default: build)
#
# Not root? Install the packages listed in DEBIAN_PACKAGES below yourself:
#   sudo apt-get install <the list printed by this script>
set -euo pipefail

top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$top"
build_dir=${FEEDRIG_BUILD_DIR:-build}

# Debian packages the build and the tests need (clang and its runtime: the
# libFuzzer targets of the CANopen decoders; gcc-arm-none-eabi, newlib and
# qemu-system-arm: the Cortex-M target build of the firmware core and its
# tests under qemu, docs/target.md; the qemu VM for the CAN tests is
# installed by scripts/can-vm.sh on first use).
DEBIAN_PACKAGES=(
  build-essential cmake ninja-build pkg-config
  python3 python3-venv python3-dev
  catch2 libeigen3-dev libtomlplusplus-dev
  valgrind iproute2
  clang libclang-rt-14-dev
  gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm
  ccache
)

say() { printf 'setup: %s\n' "$*" >&2; }

missing=()
for p in "${DEBIAN_PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if ((${#missing[@]})); then
  if [[ $(id -u) -eq 0 ]]; then
    say "installing Debian packages: ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >/dev/null
    apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
  else
    say "missing Debian packages: ${missing[*]}"
    say "run: sudo apt-get install ${missing[*]}"
    exit 1
  fi
fi

# Python virtual environment with pinned versions; re-done when the lock changes.
lock=host/requirements.lock
stamp=.venv/.feedrig-lock.sha256
want=$(sha256sum "$lock" host/pyproject.toml | sha256sum | cut -d' ' -f1)
if [[ ! -x .venv/bin/python || ! -f $stamp || $(cat "$stamp") != "$want" ]]; then
  say "creating the Python environment .venv"
  [[ -x .venv/bin/python ]] || python3 -m venv .venv
  .venv/bin/python -m pip install -q --disable-pip-version-check -r "$lock"
  .venv/bin/python -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e host >/dev/null
  echo "$want" >"$stamp"
fi

# LCM runs over UDP multicast on loopback (ttl=0): as root, make sure lo carries
# it (not persistent across reboots; docs/lcm.md says what to run by hand).
if [[ $(id -u) -eq 0 ]] && command -v ip >/dev/null; then
  ip link set lo multicast on 2>/dev/null || true
  if ! ip route get 239.255.76.67 2>/dev/null | grep -q " dev lo"; then
    ip route replace 239.255.76.67/32 dev lo 2>/dev/null && say "multicast route 239.255.76.67 via lo added (for LCM)"
  fi
fi

# Native build (CMake is the build of record; this only drives it).
lcm_dir=$(.venv/bin/python -c 'import lcm, pathlib; print(pathlib.Path(lcm.__file__).parent.parent / "lib" / "lcm" / "cmake")')
pybind_dir=$(.venv/bin/python -c 'import pybind11; print(pybind11.get_cmake_dir())')
# ccache (when installed): the wheel's build tree (build-wheel/, tests/host/test_wheel.py) then
# takes these objects instead of compiling them again (the same compile lines at the same depth).
launcher=()
if command -v ccache >/dev/null && [[ -z ${CMAKE_CXX_COMPILER_LAUNCHER:-} ]]; then
  launcher=(-DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
fi
if [[ ! -f $build_dir/build.ninja ]]; then
  say "configuring the native build in $build_dir"
  cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=Release "${launcher[@]}" \
    -DPython_EXECUTABLE="$top/.venv/bin/python" \
    -Dlcm_DIR="$lcm_dir" -Dpybind11_DIR="$pybind_dir" \
    -DFEEDRIG_TESTS=ON -DFEEDRIG_SANITIZERS=ON -DFEEDRIG_BENCH=ON >/dev/null
fi
out=$(cmake --build "$build_dir" -j "$(nproc 2>/dev/null || echo 2)" 2>&1) || { printf '%s\n' "$out" >&2; exit 1; }
if grep -qv -e '^ninja: no work to do' -e 'Re-checking globbed directories' <<<"$out"; then
  say "native build updated in $build_dir"
fi
