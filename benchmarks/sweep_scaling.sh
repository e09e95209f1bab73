#!/usr/bin/env bash
# Sweep throughput on this machine: the same sweep (benchmarks/sweep_scaling.yaml, 4 training
# runs + 8 evaluations) with 1 and 2 worker processes, then under MPI with 1 and 2 ranks of one
# worker each, every time into a fresh directory. Prints wall seconds, runs per minute and the
# speed-up over one worker.
#   benchmarks/sweep_scaling.sh [VALVERL_BINARY]
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
VALVERL=${1:-${VALVERL:-$HERE/../build/experiments/valverl}}
SWEEP=$HERE/sweep_scaling.yaml
WORK=$(mktemp -d /tmp/valverl_sweep_scaling.XXXXXX)
trap 'rm -rf "$WORK"' EXIT
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
echo "machine: $(getconf _NPROCESSORS_ONLN) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
runs=$("$VALVERL" sweep "$SWEEP" --out "$WORK/dry" --dry-run | /usr/bin/python3 -c \
  'import json, sys; print(len(json.load(sys.stdin)["jobs"]))')
echo "sweep: $runs jobs (training runs and evaluations)"

base=""
measure() {  # label, command...
  local label=$1; shift
  local dir="$WORK/$(echo "$label" | tr ' ' '_')"
  local t0 t1
  t0=$(date +%s.%N)
  "$@" --out "$dir" > "$dir.log" 2>&1 || { echo "$label failed, see:"; tail -20 "$dir.log"; exit 1; }
  t1=$(date +%s.%N)
  local wall
  wall=$(echo "$t1 - $t0" | bc -l)
  [ -n "$base" ] || base=$wall
  # Every rank prints "finished in T s: D done now, ...": the Ds must add up to every job, once.
  local done_now
  done_now=$(grep "finished in" "$dir.log" | awk '{s += $(NF-9)} END {print s + 0}')
  [ "$done_now" = "$runs" ] || { echo "$label: $done_now of $runs jobs ran"; grep "finished in" "$dir.log"; exit 1; }
  printf "%-22s %7.1f s  %6.2f jobs/min  speed-up %.2fx\n" "$label" "$wall" \
    "$(echo "$runs * 60 / $wall" | bc -l)" "$(echo "$base / $wall" | bc -l)"
}
measure "pool, 1 worker" "$VALVERL" sweep "$SWEEP" --jobs 1
measure "pool, 2 workers" "$VALVERL" sweep "$SWEEP" --jobs 2
if command -v mpirun > /dev/null; then
  MPIRUN=(mpirun --oversubscribe)
  [ "$(id -u)" = 0 ] && MPIRUN+=(--allow-run-as-root)
  measure "MPI, 1 rank" "${MPIRUN[@]}" -n 1 "$VALVERL" sweep "$SWEEP" --jobs 1
  measure "MPI, 2 ranks" "${MPIRUN[@]}" -n 2 "$VALVERL" sweep "$SWEEP" --jobs 1
else
  echo "no mpirun: MPI rows skipped"
fi
