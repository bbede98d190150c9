#!/usr/bin/env bash
# The cost of the deterministic mode on one core: the default kitchen trial (`wmra trial
# --no-record`) run REPS times (default 3) as it ships and with --deterministic, alternately,
# pinned to CPU 0. Prints each mode's fastest wall time, its CPU time (user + system) and the
# real-time factor (simulated s / wall s), then the mode's cost. Usage:
#   scripts/determinism-cost.sh [REPS] [WMRA]     (WMRA: the binary, default target/release/wmra)
set -euo pipefail
cd "$(dirname "$0")/.."
reps=${1:-3}
bin=${2:-target/release/wmra}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
run() { # mode flags...: one timed trial; prints "wall cpu simulated"
  local mode=$1; shift
  local t0 t1
  t0=$(date +%s.%N)
  /usr/bin/time -f "%U %S" -o "$out/time" taskset -c 0 "$bin" trial --no-record --out "$out/$mode" "$@" >"$out/log"
  t1=$(date +%s.%N)
  local sim
  sim=$(sed -n 's/.* in \([0-9.]*\) s simulated.*/\1/p' "$out/log")
  awk -v a="$t0" -v b="$t1" -v sim="$sim" '{ printf "%.3f %.3f %s\n", b - a, $1 + $2, sim }' "$out/time"
}
: >"$out/default.txt"
: >"$out/deterministic.txt"
for _ in $(seq "$reps"); do
  run default >>"$out/default.txt"
  run deterministic --deterministic >>"$out/deterministic.txt"
done
report() { # mode: fastest wall, fastest CPU, simulated time, factor
  sort -n "$out/$1.txt" | head -1 | awk -v m="$1" '{ printf "%-14s %5.1f s simulated, wall %6.2f s (%5.1fx real time),", m, $3, $1, $3 / $1 }'
  sort -n -k2 "$out/$1.txt" | head -1 | awk '{ printf " CPU %6.2f s\n", $2 }'
}
echo "one core (taskset -c 0), fastest of $reps, $("$bin" --version)"
report default
report deterministic
d0=$(sort -n -k2 "$out/default.txt" | head -1 | cut -d' ' -f2)
d1=$(sort -n -k2 "$out/deterministic.txt" | head -1 | cut -d' ' -f2)
awk -v a="$d0" -v b="$d1" 'BEGIN { printf "deterministic mode: %+.1f %% CPU time\n", 100 * (b - a) / a }'
