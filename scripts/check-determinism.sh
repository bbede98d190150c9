#!/usr/bin/env bash
# The deterministic mode's promise, checked on two CPUs: this machine's, and an emulated one
# without AVX, AVX2, FMA or AVX-512 (qemu-user's Nehalem). The first SECONDS of simulated time
# (default 14: the approach and the start of the grasp, SIFT and the visual servo included) of
# the default trial with --deterministic must give identical fingerprints (`wmra diff-runs`),
# reports and trajectories. Needs qemu-user (scripts/setup.sh). See docs/determinism.md.
#   scripts/check-determinism.sh [SECONDS]
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-14}
cargo build --release --quiet
bin=target/release/wmra
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
args=(trial --deterministic --no-record --max-time "$secs" --fingerprint-every 1)
"$bin" "${args[@]}" --out "$out/native" >"$out/native.log" 2>&1 || { cat "$out/native.log"; exit 1; }
# Under qemu-user the program must not start itself again (the new process would run natively):
# the mode's environment (src/trial/deterministic.rs) is set here, and the restart marker makes a
# shortfall an error instead of a restart.
pins=(GALLIUM_OVERRIDE_CPU_CAPS=sse4.1 LP_NATIVE_VECTOR_WIDTH=128
  GLIBC_TUNABLES=glibc.cpu.hwcaps=-FMA,-FMA4 WMRA_DETERMINISTIC_RESTARTED=1)
started=$(date +%s)
env "${pins[@]}" qemu-x86_64 -cpu Nehalem "$bin" "${args[@]}" --out "$out/nehalem" \
  >"$out/nehalem.log" 2>&1 || { cat "$out/nehalem.log"; exit 1; }
echo "native and emulated Nehalem, $secs s simulated (emulated in $(($(date +%s) - started)) s):"
"$bin" diff-runs "$out/native" "$out/nehalem"
for f in report.json trajectory.csv; do
  cmp "$out/native/$f" "$out/nehalem/$f"
done
grep -q '"deterministic": true' "$out/nehalem/report.json" || {
  echo "the emulated run was not in the deterministic mode" >&2
  exit 1
}
echo "report.json and trajectory.csv byte-identical"
