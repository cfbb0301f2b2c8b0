#!/usr/bin/env bash
# Runs a bare-metal test image of the target build in qemu-system-arm:
# semihosting on (the image's stdout is this script's stdout, its exit status
# this script's), no display, no serial port, a wall-clock limit. The board's
# Ethernet controller gets a restricted user-mode backend (no route anywhere;
# the images never touch it; no IPv6, whose router advertisements it could not
# deliver): without one qemu warns that the NIC has no peer.
#
#   firmware/target/qemu-run.sh MACHINE IMAGE.elf [qemu options...]
#   e.g. firmware/target/qemu-run.sh mps2-an500 build/target/closed_loop.elf
#        ... -icount shift=10      (deterministic instruction counting: bench/target/tick_insns.c)
set -euo pipefail
if [[ $# -lt 2 ]]; then
  echo "usage: firmware/target/qemu-run.sh MACHINE IMAGE.elf [qemu options...]" >&2
  exit 2
fi
machine=$1 image=$2
shift 2
[[ -f $image ]] || { echo "qemu-run: no image $image (build the target: cmake --build build)" >&2; exit 2; }
exec timeout "${FEEDRIG_QEMU_TIMEOUT_S:-120}" qemu-system-arm -M "$machine" -display none -nodefaults \
  -monitor none -serial none -nic user,restrict=on,ipv6=off -semihosting-config enable=on,target=native \
  "$@" -kernel "$image"
