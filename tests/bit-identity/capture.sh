#!/bin/bash
# capture.sh BIN_DIR OUT_DIR: hil simulate, hil margin, a lock-step and an open-loop hil run of every built-in
# scenario, with the binaries in BIN_DIR (the project's FMUs in BIN_DIR/../fmu, as `hil fmu
# build` packs them). compare.py then says whether two captures are bit-identical.
set -u
B=$1; O=$2; mkdir -p "$O"
cd "$(dirname "$0")/../.."
for s in pendulum pendulum-ls pendulum-heavy msd pendulum-fmu pendulum-fmu3 rig rig-fmu; do
  "$B/hil" simulate "$s" --out "$O/sim-$s" > "$O/sim-$s.txt" 2>&1; echo "sim $s rc=$?" >> "$O/rc.txt"
  "$B/hil" margin "$s" > "$O/margin-$s.txt" 2>&1; echo "margin $s rc=$?" >> "$O/rc.txt"
  "$B/hil" run "$s" --lockstep --out "$O/run-$s" > "$O/run-$s.txt" 2>&1; echo "run $s rc=$?" >> "$O/rc.txt"
  "$B/hil" run "$s" --open-loop --out "$O/open-$s" > "$O/open-$s.txt" 2>&1; echo "open $s rc=$?" >> "$O/rc.txt"
done
