#!/usr/bin/env bash
# bench/build-times.sh BEFORE AFTER: make run's and make test's build steps from a fresh clone
# of each commit, back to back on this host (docs/benchmarks.md, "Build times"). Each clone
# goes to /tmp/build-times-<commit>; the --timings reports stay in its target/cargo-timings.
set -u
repo=$(cd "$(dirname "$0")/.." && pwd)
run_crates=$(sed -n 's/^RUN_CRATES := //p' "$repo/Makefile")
echo "machine: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) CPU(s), $(uname -sr)"
timed() { # label, command...: prints the label and the wall time of the command
  local label=$1; shift
  local start=$(date +%s.%N)
  "$@" > "$log" 2>&1; local rc=$?
  printf '  %-40s %7.1f s (rc %d)\n' "$label" "$(echo "$(date +%s.%N) - $start" | bc)" "$rc"
}
for commit in "$@"; do
  dir=/tmp/build-times-$commit; log=$dir.log
  rm -rf "$dir" && git clone -q "$repo" "$dir" && git -C "$dir" checkout -q "$commit"
  cd "$dir" || exit 2
  echo "$commit:"
  timed "make run's build (--timings)" cargo build --release $run_crates --timings
  timed "make run after it" make run
  timed "workspace build (--timings)" cargo build --release --workspace --timings
  timed "test binaries" cargo test --release --workspace --no-run
done
