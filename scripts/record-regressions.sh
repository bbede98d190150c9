#!/bin/sh
# Regenerates the regression recordings in tests/recordings/ (docs/recording.md), which
# `cargo test --test recordings` replays through the controller of the build: run it after
# changing the controller on purpose, check that the changed commands are the intended ones,
# and commit the new files.
#
#   scripts/record-regressions.sh
#
# sim.mcap: the kitchen trial (its default seed) in the simulator, its first 2 s.
# hil.mcap: the same through the hardware path against the in-process emulators
#           (tests/hil.toml), its first 1.5 s in real time.
set -eu
cd "$(dirname "$0")/.."
cargo build --release --bin wmra
wmra=target/release/wmra
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$wmra" trial --max-time 2 --out "$tmp/sim" | grep '^recording:'
"$wmra" trial --backend hw --config tests/hil.toml --max-time 1.5 --out "$tmp/hil" |
    grep '^recording:'
mkdir -p tests/recordings
cp "$tmp/sim/run.mcap" tests/recordings/sim.mcap
cp "$tmp/hil/run.mcap" tests/recordings/hil.mcap
for f in tests/recordings/sim.mcap tests/recordings/hil.mcap; do
    "$wmra" replay "$f" | grep 'commands compared'
done
