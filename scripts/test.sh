#!/usr/bin/env bash
# Every test: the Catch2 suites through CTest (firmware, its sanitizer build,
# sim) and the pytest suites (host, split links, CAN in a VM).
#
#   scripts/test.sh                 everything (what `make test` and CI run)
#   scripts/test.sh ctest [-L sim]  only CTest, extra arguments go to ctest
#   scripts/test.sh pytest [-m unit] only pytest, extra arguments go to pytest
# Groups: CTest labels firmware, sanitize, sim, canopen, fuzz, target, capi, examples, subproject; pytest markers unit, rig, lcm, can, slow, wheel (builds the wheel into build-wheel/, runs it from a new venv).
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$top"
build_dir=${FEEDRIG_BUILD_DIR:-build}
what=${1:-all}
[[ $# -gt 0 ]] && shift

run_ctest() {
  ctest --test-dir "$build_dir" --output-on-failure -j "$(nproc)" "$@"
}
run_pytest() {
  .venv/bin/python -m pytest "$@"
}

case $what in
  ctest) run_ctest "$@" ;;
  pytest) run_pytest "$@" ;;
  all)
    run_ctest
    run_pytest
    ;;
  *) echo "usage: scripts/test.sh [all|ctest|pytest] [args...]" >&2; exit 2 ;;
esac
