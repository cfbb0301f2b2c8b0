#!/usr/bin/env bash
# The benchmarks (`make bench`). Figures go to stdout, one `name ... value` line
# each, and to build/bench-results.txt. Not tests: nothing here fails on a slow machine.
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$top"
build_dir=${FEEDRIG_BUILD_DIR:-build}
out=$build_dir/bench-results.txt
py=.venv/bin/python
: >"$out"
say() { printf '%s\n' "$*" | tee -a "$out"; }

say "# feedrig benchmarks, $(date -u +%Y-%m-%dT%H:%M:%SZ), $(nproc) cores, $(uname -m)"

# Firmware: instructions per controller tick (full cascade, step reference, fault
# checks, 8-channel trace) counted by callgrind inside fr_axis_step, and ns/tick.
ticks=200000
cg=$(mktemp)
valgrind --tool=callgrind --callgrind-out-file="$cg" --toggle-collect=fr_axis_step \
  "$build_dir/bench/firmware/firmware_bench" "$ticks" >/dev/null 2>"$cg.log"
ir=$(grep -oP 'Collected : \K[0-9]+' "$cg.log")
say "firmware_instructions_per_tick $(( ir / (ticks + ticks / 2000) )) (callgrind, -O2, x86-64; goal <= 400)"
rm -f "$cg" "$cg.log"
say "$("$build_dir/bench/firmware/firmware_bench" 4000000)"

# Plant: ns per tick with 10 retained modes.
for b in "$build_dir"/bench/sim/*; do
  [[ -x $b && -f $b ]] && say "$("$b")"
done

# The linked rig's lockstep loop alone (firmware + plant, 7-channel trace):
# instructions per tick (callgrind inside LinkedRig::run_ticks, 20 steps of 2000
# ticks on paper-rigid), then ns per tick.
reps=20
valgrind --tool=callgrind --callgrind-out-file="$cg" --toggle-collect='feedrig::LinkedRig::run_ticks*' \
  "$build_dir/bench/linked/linked_bench" sim/rigs/paper-rigid.toml "$reps" >/dev/null 2>"$cg.log"
ir=$(grep -oP 'Collected : \K[0-9]+' "$cg.log")
say "linked_instructions_per_tick paper-rigid.toml $(( ir / (reps * 2000) )) (callgrind, firmware + plant + trace)"
rm -f "$cg" "$cg.log"
# ns per tick of the same loop on both paper rigs.
for r in paper-rigid paper-flexible; do
  say "$("$build_dir/bench/linked/linked_bench" "sim/rigs/$r.toml")"
done

# One step through the Python API against python-control's forced_response.
say "$($py bench/host/step_vs_control.py)"

# Tuning at paper scale, and the split links, once they exist.
for f in bench/tune_bench.py bench/lcm/lcm_bench.py bench/can/bench_can.py; do
  [[ -f $f ]] && say "$($py "$f")"
done
say "# written to $out"
