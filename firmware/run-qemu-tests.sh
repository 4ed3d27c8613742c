#!/usr/bin/env bash
# Builds every firmware binary for thumbv7em-none-eabihf and checks the estimator replays
# under QEMU (mps2-an386) against the host, bit for bit:
#   0. dynamocap-estimator builds for the target (no_std);
#   per replay configuration (the default simulated trial of models/arm6, and the KUKA
#   iiwa trial_1 + model from ../shared/data/kuka_iiwa7):
#   1. the host test runs the same replay loop (tests/replay.rs) and gives the reference
#      per-step lines and total checksum;
#   2. qemu_replay, qemu_profile and nostd_link build, the host checksum embedded in
#      qemu_replay (DYNAMOCAP_REPLAY_EXPECT), nostd_link without a global allocator;
#   3. qemu_replay exits 0 under QEMU with the icount plugin (self-checks passed and its
#      total checksum equals the host's), and its per-step lines equal the host's;
#   4. (informational) instructions per step, stack, flash and static RAM;
#   then the STM32F405 board binary builds (own target dir: another linker script).
# ../shared missing: the KUKA replay is skipped with a message, or fails under CI=true.
# Prints "N passed, M failed"; exit status 0 only if nothing failed.
# Env: CARGO_TARGET_DIR (default target/fw in the repository).
set -uo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
shared=$root/../shared
tools=$shared/tools
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$root/target/fw}
target=thumbv7em-none-eabihf
elf_dir=$CARGO_TARGET_DIR/$target/release
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
pass=0 fail=0
ok() { echo "PASS: $1"; pass=$((pass + 1)); }
ko() { echo "FAIL: $1"; fail=$((fail + 1)); }
cd "$root" || exit 1
unset DYNAMOCAP_REPLAY_MODEL_DIR DYNAMOCAP_REPLAY_TRIAL DYNAMOCAP_REPLAY_CONFIG \
  DYNAMOCAP_REPLAY_MAX_STEPS DYNAMOCAP_REPLAY_ITERATIONS DYNAMOCAP_REPLAY_EXPECT

if cargo build -q -p dynamocap-estimator --target $target --release; then
  ok "dynamocap-estimator builds for $target"
else
  ko "dynamocap-estimator build for $target"
fi

# Per-step instruction statistics from an icount log: windows 2..STEPS+1 are the steps
# (qemu_replay's layout line); step 0 (no prediction) is left out of mean and median.
step_stats() {
  local log=$1 steps=$2
  grep '^icount window' "$log" | awk -F'[ :]+' -v s="$steps" '$3 >= 3 && $3 <= s + 1 { print $4 }' \
    | sort -n | awk '{ v[NR] = $1; sum += $1 }
      END {
        if (NR == 0) { print "none"; exit }
        printf "mean %d median %d max %d over %d steps\n", sum / NR, v[int((NR + 1) / 2)], v[NR], NR
      }'
}

# replay <label>: host reference, target build, QEMU run, comparison (env selects the trial).
replay() {
  local label=$1 host_ck steps
  echo "--- replay: $label"
  if cargo test -q -p dynamocap-firmware --features replay --test replay -- --nocapture --test-threads 1 >"$out/host.txt" 2>&1; then
    ok "$label: host replay test"
  else
    ko "$label: host replay test"; grep -E 'panicked|error' "$out/host.txt" | head -5
  fi
  host_ck=$(sed -n 's/^host total checksum \([0-9a-f]*\)$/\1/p' "$out/host.txt")
  if DYNAMOCAP_REPLAY_EXPECT=$host_ck cargo build -q -p dynamocap-firmware --target $target --release \
    --features mcu --bin qemu_replay --bin qemu_profile --bin nostd_link; then
    ok "$label: build qemu_replay, qemu_profile, nostd_link (no global allocator)"
  else
    ko "$label: firmware build"; return
  fi
  ICOUNT_TARGET_DIR=$CARGO_TARGET_DIR/qemu-icount-plugin "$tools/icount.sh" "$elf_dir/qemu_replay" >"$out/run.txt" 2>&1
  local rc=$?
  [ "$rc" -eq 0 ] && ok "$label: qemu_replay exit status 0 (self-checks, checksum $host_ck embedded)" \
    || ko "$label: qemu_replay exit status $rc (1 panic, 2 self-check, 3 HardFault, 5 not bit-exact, 124 timeout)"
  grep -E '^(qemu_replay:|config:|filter:|link:|truth:|stack:|bit-exact|FAILED|panic|HARDFAULT)' "$out/run.txt"
  if [ -n "$host_ck" ] && diff <(grep '^step ' "$out/host.txt") <(grep '^step ' "$out/run.txt") >"$out/diff.txt"; then
    ok "$label: $(grep -c '^step ' "$out/run.txt") step lines identical on host and target (bit-exact, total $host_ck)"
  else
    ko "$label: host and target step lines differ"; head -6 "$out/diff.txt"
  fi
  steps=$(sed -n 's/^qemu_replay: [0-9]* IMUs x \([0-9]*\) samples.*/\1/p' "$out/run.txt")
  echo "instructions per step: $(step_stats "$out/run.txt" "${steps:-0}")"
  arm-none-eabi-size "$elf_dir/qemu_replay" "$elf_dir/nostd_link" 2>/dev/null \
    | awk 'NR == 1 { next } { printf "size %s: flash (text+data) %d B, static RAM (data+bss) %d B\n", $6, $1 + $2, $2 + $3 }'
}

replay "default (simulated arm6 trial)"

kuka=$shared/data/kuka_iiwa7
if [ -f "$kuka/model.toml" ] && [ -f "$kuka/trial_1.csv" ]; then
  DYNAMOCAP_REPLAY_MODEL_DIR=$kuka DYNAMOCAP_REPLAY_TRIAL=$kuka/trial_1.csv replay "KUKA iiwa7 trial_1"
elif [ "${CI:-}" = "true" ]; then
  ko "KUKA replay: $kuka not found (../shared is required under CI=true)"
else
  echo "SKIP: KUKA replay: $kuka not found (../shared missing; set CI=true to make this a failure)"
fi

if CARGO_TARGET_DIR=$CARGO_TARGET_DIR/stm32f405 cargo build -q -p dynamocap-firmware --target $target \
  --release --features mcu,board-stm32f405 --bin stm32f405; then
  ok "build stm32f405 (board binary)"
  arm-none-eabi-size "$CARGO_TARGET_DIR/stm32f405/$target/release/stm32f405" 2>/dev/null | tail -1
else
  ko "build stm32f405"
fi

if DEFMT_LOG=info CARGO_TARGET_DIR=$CARGO_TARGET_DIR/stm32f405-defmt cargo build -q -p dynamocap-firmware --target $target \
  --release --features mcu,board-stm32f405,defmt --bin stm32f405; then
  ok "build stm32f405 with defmt logging over RTT"
else
  ko "build stm32f405 with defmt"
fi

echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
