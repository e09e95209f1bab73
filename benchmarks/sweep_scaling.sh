#!/usr/bin/env bash
# Sweep throughput on this machine: the same sweep (benchmarks/sweep_scaling.yaml, 4 training
# runs + 8 evaluations) with 1 and 2 worker processes, then under MPI with 1 and 2 ranks of one
# worker each, every time into a fresh directory. Prints wall seconds, runs per minute and the
# speed-up over one worker. The four are run in turn REPEATS times (default 3) and each
# reported by its median wall time and range, so that a neighbour's burst does not decide it.
#   [REPEATS=3] benchmarks/sweep_scaling.sh [VALVERL_BINARY]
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

REPEATS=${REPEATS:-3}
declare -A walls
measure() {  # label, command...
  local label=$1; shift
  local dir="$WORK/$(echo "$label" | tr ' ,' '__')_$rep"
  local t0 t1
  t0=$(date +%s.%N)
  "$@" --out "$dir" > "$dir.log" 2>&1 || { echo "$label failed, see:"; tail -20 "$dir.log"; exit 1; }
  t1=$(date +%s.%N)
  local wall
  wall=$(echo "$t1 - $t0" | bc -l)
  # Every rank prints "finished in T s: D done now, ...": the Ds must add up to every job, once.
  local done_now
  done_now=$(grep "finished in" "$dir.log" | awk '{s += $(NF-9)} END {print s + 0}')
  [ "$done_now" = "$runs" ] || { echo "$label: $done_now of $runs jobs ran"; grep "finished in" "$dir.log"; exit 1; }
  walls[$label]="${walls[$label]:-} $wall"
  printf "  run %d: %-16s %6.1f s\n" "$rep" "$label" "$wall"
  rm -rf "$dir"
}
labels=("pool, 1 worker" "pool, 2 workers")
MPIRUN=(mpirun --oversubscribe)
[ "$(id -u)" = 0 ] && MPIRUN+=(--allow-run-as-root)
command -v mpirun > /dev/null && labels+=("MPI, 1 rank" "MPI, 2 ranks") || echo "no mpirun: MPI rows skipped"
for rep in $(seq 1 "$REPEATS"); do
  measure "pool, 1 worker" "$VALVERL" sweep "$SWEEP" --jobs 1
  measure "pool, 2 workers" "$VALVERL" sweep "$SWEEP" --jobs 2
  if command -v mpirun > /dev/null; then
    measure "MPI, 1 rank" "${MPIRUN[@]}" -n 1 "$VALVERL" sweep "$SWEEP" --jobs 1
    measure "MPI, 2 ranks" "${MPIRUN[@]}" -n 2 "$VALVERL" sweep "$SWEEP" --jobs 1
  fi
done
median() { tr ' ' '\n' | grep . | sort -g | awk '{a[NR] = $1} END {print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2}'; }
range() { tr ' ' '\n' | grep . | sort -g | awk 'NR == 1 {lo = $1} {hi = $1} END {printf "%.1f-%.1f", lo, hi}'; }
echo
echo "median of $REPEATS (range), $runs jobs each:"
base=$(echo "${walls["pool, 1 worker"]}" | median)
mpi_base=""
for label in "${labels[@]}"; do
  m=$(echo "${walls[$label]}" | median)
  [ "$label" = "MPI, 1 rank" ] && mpi_base=$m
  ref=$base
  [[ "$label" == MPI* ]] && ref=${mpi_base:-$base}
  printf "%-16s %7.1f s (%s)  %6.2f jobs/min  speed-up %.2fx over its 1\n" "$label" "$m" \
    "$(echo "${walls[$label]}" | range)" "$(echo "$runs * 60 / $m" | bc -l)" "$(echo "$ref / $m" | bc -l)"
done
