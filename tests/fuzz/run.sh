#!/usr/bin/env bash
# `make fuzz`: each cargo-fuzz target from its seeds to RUNS executions (default 10^6), with
# libFuzzer's figures at the end. Nightly Rust and cargo-fuzz are needed (make fuzz installs
# cargo-fuzz). A crash stops the script with libFuzzer's reproducer path.
set -euo pipefail
cd "$(dirname "$0")/../.."
RUNS=${RUNS:-1000000}
TARGETS=${TARGETS:-"scenario report trajectory_csv model_description"}
for t in $TARGETS; do
  corpus=target/fuzz-corpus/$t
  mkdir -p "$corpus"
  cp -n tests/fuzz/seeds/$t/* "$corpus"/
  echo "== $t: $RUNS runs"
  start=$(date +%s)
  cargo +nightly fuzz run --fuzz-dir tests/fuzz "$t" "$corpus" -- \
    -runs="$RUNS" -max_len=65536 -rss_limit_mb=2048 -timeout=10 -print_final_stats=1 \
    2> "target/fuzz-$t.log" || { tail -40 "target/fuzz-$t.log"; exit 1; }
  grep -E "^(stat::number_of_executed_units|stat::average_exec_per_sec|stat::peak_rss_mb)|Done [0-9]+ runs" \
    "target/fuzz-$t.log" | tr '\n' ' '
  echo "cov $(grep -oE 'cov: [0-9]+' "target/fuzz-$t.log" | tail -1) in $(( $(date +%s) - start )) s"
done
