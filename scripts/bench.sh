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
host_ipt=$(( ir / (ticks + ticks / 2000) ))
say "firmware_instructions_per_tick $host_ipt (callgrind, -O2, x86-64; goal <= 400)"
rm -f "$cg" "$cg.log"
say "$("$build_dir/bench/firmware/firmware_bench" 4000000)"

# The firmware core on the Cortex-M target (docs/target.md): instructions per
# tick in the same scenario, counted by qemu (-icount: every instruction is
# 1024 ns of virtual time, read with SysTick around each fr_axis_step), beside
# the host's figure; the load at 20 kHz on a 400 MHz part, assuming one cycle
# per instruction (qemu does not model cycles); the core's size, RAM and stack
# against firmware/target/size-budget.txt.
tinfo=$build_dir/target/target-build.txt
if [[ -f $tinfo ]]; then
  machine=$(awk '$1 == "qemu_machine" {print $2}' "$tinfo")
  cpu=$(awk '$1 == "cpu_flags" {sub(/^cpu_flags /, ""); print}' "$tinfo")
  line=$(firmware/target/qemu-run.sh "$machine" "$build_dir/target/tick_insns.elf" -icount shift=10)
  ipt=$(awk '{print $2}' <<<"$line")
  run=${line#*(}
  say "target_instructions_per_tick $ipt (qemu $machine -icount, $cpu -O2; host x86-64 callgrind: $host_ipt; ${run%)})"
  say "$(awk -v n="$ipt" 'BEGIN { c = 400e6 / 20e3; printf "target_tick_load_percent %.2f (%s instructions of the %d cycles a 50 us tick has on a 400 MHz part at 20 kHz, at 1 cycle per instruction (assumed: qemu does not model cycles); headroom %.2f %%)", 100 * n / c, n, c, 100 - 100 * n / c }')"
  while IFS= read -r l; do say "$l"; done < <("$py" firmware/target/size_report.py "$build_dir/target")
else
  say "target_instructions_per_tick none (no target build in $build_dir: configured with -DFEEDRIG_TARGET=OFF)"
fi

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
for f in bench/tune_bench.py bench/tune_cli_bench.py bench/lcm/lcm_bench.py bench/can/bench_can.py; do
  [[ -f $f ]] && say "$($py "$f")"
done
say "# written to $out"
