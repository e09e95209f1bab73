#!/usr/bin/env bash
# The firmware-in-the-loop suite under load: RUNS runs in a row of
# `ctest -L fil -j 2` (no retry) beside two `valverl bench train` processes that keep both
# cores busy, each restarted when it finishes. One line per run in OUT/summary; each run's
# whole ctest log in OUT/full_N.log.
#
#   tools/fil/load_test.sh [RUNS] [OUT]      # from the source tree, after building into build/
set -uo pipefail
runs=${1:-10}
out=${2:-/tmp/valverl_fil_load}
cd "$(dirname "$0")/../.."
mkdir -p "$out"
rm -f "$out/stop" "$out/summary"
valverl=$(find build -name valverl -type f -perm -u+x | head -n 1)
for i in 1 2; do
  (while [ ! -f "$out/stop" ]; do
     "$valverl" bench train --agent td3 --steps 2000000 > /dev/null 2>&1 &
     echo $! > "$out/bench_$i.pid"
     wait $!
   done) &
done
sleep 5
green=0
for r in $(seq 1 "$runs"); do
  start=$(date +%s)
  ctest --test-dir build -L fil -j 2 --timeout 900 --output-on-failure > "$out/run_$r.log" 2>&1
  rc=$?
  # Every test's output, the passing ones' measured lines included.
  cp build/Testing/Temporary/LastTest.log "$out/full_$r.log" 2> /dev/null
  [ $rc -eq 0 ] && green=$((green + 1))
  echo "run $r: rc $rc, $(( $(date +%s) - start )) s, $(grep -E 'tests passed' "$out/run_$r.log"), $(uptime | sed 's/.*load/load/'), bench %CPU: $(ps -o pcpu= -p "$(cat "$out/bench_1.pid")" -p "$(cat "$out/bench_2.pid")" | tr '\n' ' ')" | tee -a "$out/summary"
done
touch "$out/stop"
kill "$(cat "$out/bench_1.pid")" "$(cat "$out/bench_2.pid")" 2> /dev/null
echo "$green of $runs runs fully green" | tee -a "$out/summary"
