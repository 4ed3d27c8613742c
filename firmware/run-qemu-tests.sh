#!/usr/bin/env bash
# Builds the QEMU replay firmware and checks it under QEMU (mps2-an386):
#   1. qemu_replay exits 0 (all self-checks passed);
#   2. it printed one step line per embedded sample and "qemu_replay: OK";
#   3. its total checksum equals the host run of the same loop (bit-exact host/target);
#   4. with the icount plugin: instruction-count windows are reported (informational).
# Prints "N passed, M failed"; exit status 0 only if nothing failed.
# Env: CARGO_TARGET_DIR (default /work/target-fw), DYNAMOCAP_REPLAY_TRIAL / _MAX_STEPS.
set -uo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
tools=$root/../shared/tools
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-/work/target-fw}
elf=$CARGO_TARGET_DIR/thumbv7em-none-eabihf/release/qemu_replay
out=$(mktemp -d)
pass=0 fail=0
ok() { echo "PASS: $1"; pass=$((pass + 1)); }
ko() { echo "FAIL: $1"; fail=$((fail + 1)); }

cd "$root" || exit 1
if cargo build -q -p dynamocap-firmware --target thumbv7em-none-eabihf --release --features mcu --bin qemu_replay; then
  ok "build qemu_replay"
else
  ko "build qemu_replay"; echo "0 passed, 1 failed"; exit 1
fi
arm-none-eabi-size "$elf" 2>/dev/null || true

"$tools/qemu-run.sh" "$elf" >"$out/run.txt" 2>&1
rc=$?
[ "$rc" -eq 0 ] && ok "qemu_replay exit status 0" || ko "qemu_replay exit status $rc (1 panic, 2 self-check, 3 HardFault, 124 timeout)"
steps=$(grep -c '^step ' "$out/run.txt")
expected=$(sed -n 's/^qemu_replay: [0-9]* IMUs x \([0-9]*\) samples.*/\1/p' "$out/run.txt")
[ -n "$expected" ] && [ "$steps" -eq "$expected" ] && grep -q '^qemu_replay: OK' "$out/run.txt" \
  && ok "$steps step lines" || ko "step lines: $steps of ${expected:-?}"
grep -E '^(imu|link|queue|stack|total)' "$out/run.txt"

target_ck=$(sed -n 's/^total checksum \([0-9a-f]*\)/\1/p' "$out/run.txt")
host_ck=$(cargo test -q -p dynamocap-firmware --test replay -- --nocapture 2>/dev/null | sed -n 's/^host total checksum \([0-9a-f]*\)/\1/p')
[ -n "$target_ck" ] && [ "$target_ck" = "$host_ck" ] && ok "host == target checksum $target_ck" \
  || ko "checksum: target '${target_ck}' host '${host_ck}'"

if ICOUNT_TARGET_DIR=$CARGO_TARGET_DIR/qemu-icount-plugin "$tools/icount.sh" "$elf" >"$out/icount.txt" 2>&1; then
  grep '^icount' "$out/icount.txt"
  n=$(grep -c '^icount window' "$out/icount.txt")
  [ "$n" -ge 3 ] && ok "icount windows: $n (init_all, first hub.sample, step 0, encode_frame 0, step 1, step 2)" || ko "icount windows: $n"
else
  ko "icount run"; tail -3 "$out/icount.txt"
fi
rm -rf "$out"
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
