#!/usr/bin/env bash
# The cost of `render --margins`: the seed room rendered with and without the map, one after
# the other, five times; prints each run's wall time and the median ratio. Usage:
#   scripts/bench-margins.sh [SCENE] [extra render arguments]
set -euo pipefail
cd "$(dirname "$0")/.."
scene=${1:-scenes/seed-room.xml}
shift || true
cargo build --release -q
bin=target/release/refray
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
ratios=()
for run in 1 2 3 4 5; do
  t0=$(date +%s.%N)
  "$bin" render "$scene" -o "$out/plain.exr" -q "$@"
  t1=$(date +%s.%N)
  "$bin" render "$scene" -o "$out/map.exr" -q --margins "$@"
  t2=$(date +%s.%N)
  plain=$(awk "BEGIN { print $t1 - $t0 }")
  map=$(awk "BEGIN { print $t2 - $t1 }")
  ratio=$(awk "BEGIN { print $map / $plain }")
  printf 'run %d: without %.2f s, with --margins %.2f s, ratio %.1f\n' "$run" "$plain" "$map" "$ratio"
  ratios+=("$ratio")
done
printf '%s\n' "${ratios[@]}" | sort -g | sed -n 3p | xargs printf 'median ratio %.1f\n'
