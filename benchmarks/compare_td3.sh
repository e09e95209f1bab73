#!/usr/bin/env bash
# TD3 training throughput, valverl beside the plain-PyTorch peer, in one run on one machine:
#   benchmarks/compare_td3.sh [STEPS] [VALVERL_BINARY]
# Same work on both sides: one env step and one gradient step per step after 1000 random
# steps, batch 256, 2 x 64 ReLU networks, one thread. Measured: TD3 and PI-RL on the fast
# path's two kernels (native: agents/fast/simd.h, the default; blas: the installed sgemm_),
# the peer, and two TD3 runs at once (one per core). The machine is shared, so every rate is
# given per CPU second as well as per wall second, with the load average; the floor is the
# rate if the matrix products ran at the SGEMM peak that `valverl bench train` measures. It
# counts the dense products' FLOP; the native kernels skip the terms with a zero from a ReLU
# (agents/fast/simd.h, sparse_a), so on them "% floor" can pass 100.
# Then TD3 native with SEEDS (default "1 5 15") seeds batched in one process (`bench train
# --seeds N`, STEPS/2 steps per seed; rates in seed-steps); SEEDS="" skips them.
set -euo pipefail
STEPS=${1:-20000}
SEEDS=${SEEDS-1 5 15}
HERE=$(cd "$(dirname "$0")" && pwd)
VALVERL=${2:-${VALVERL:-$HERE/../build/experiments/valverl}}
PEER=${PEER:-$HERE/../../shared/peers/td3_reference.py}
[ -f "$PEER" ] || PEER=/work/shared/peers/td3_reference.py
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
OUT=$(mktemp -d /tmp/compare_td3.XXXXXX)

field() { grep -E "^$1:" "$2" | head -1 | awk '{print $2}'; }
bench() {  # NAME AGENT KERNELS [MORE ARGS]
  "$VALVERL" bench train --agent "$2" --kernels "$3" --steps "$STEPS" "${@:4}" > "$OUT/$1.txt"
}
echo "machine: $(getconf _NPROCESSORS_ONLN) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2-)"
echo "load at start: $(cut -d' ' -f1-3 /proc/loadavg)"
# Interleaved, so that a neighbour's load hits every side alike.
bench td3_blas td3 blas
bench td3_native td3 native
# The peer's CPU time: its whole process minus a --steps 1 run (start-up, warm-up).
/usr/bin/time -f "%U %S" -o "$OUT/peer.time" /usr/bin/python3 "$PEER" --steps "$STEPS" --threads 1 > "$OUT/peer.txt"
/usr/bin/time -f "%U %S" -o "$OUT/peer0.time" /usr/bin/python3 "$PEER" --steps 1 --threads 1 > /dev/null
bench pirl_blas pirl blas
bench pirl_native pirl native
# Two at once: one TD3 run per core.
bench two_a td3 native & bench two_b td3 native & wait
for s in $SEEDS; do
  "$VALVERL" bench train --agent td3 --kernels native --steps $((STEPS / 2)) --seeds "$s" \
    > "$OUT/seeds_$s.txt"
done
echo "load at end: $(cut -d' ' -f1-3 /proc/loadavg)"

peer_cpu=$(awk '{print $1 + $2}' "$OUT/peer.time")
peer_cpu0=$(awk '{print $1 + $2}' "$OUT/peer0.time")
peer_cpu_rate=$(echo "($STEPS - 1) / ($peer_cpu - $peer_cpu0)" | bc -l)
peer_rate=$(field steps_per_s "$OUT/peer.txt")
floor=$(field floor_steps_per_s "$OUT/td3_native.txt")
echo
echo "FLOP per step (shapes): $(field flop_per_step "$OUT/td3_native.txt") MFLOP;" \
  "SGEMM peak $(field sgemm_peak_gflops "$OUT/td3_native.txt") GFLOP/s per CPU second;" \
  "floor $floor steps/s"
printf "%-22s %12s %14s %10s %8s\n" run steps/s steps/cpu-s "% floor" "x peer"
row() {  # LABEL WALL CPU
  printf "%-22s %12.1f %14.1f %10.1f %8.2f\n" "$1" "$2" "$3" "$(echo "100 * $3 / $floor" | bc -l)" \
    "$(echo "$3 / $peer_cpu_rate" | bc -l)"
}
for r in td3_blas td3_native pirl_blas pirl_native two_a two_b; do
  row "valverl $r" "$(field steps_per_s "$OUT/$r.txt")" "$(field steps_per_cpu_s "$OUT/$r.txt")"
done
for s in $SEEDS; do
  row "valverl ${s} seeds batched" "$(field steps_per_s "$OUT/seeds_$s.txt")" \
    "$(field steps_per_cpu_s "$OUT/seeds_$s.txt")"
done
row "peer (torch)" "$peer_rate" "$peer_cpu_rate"
printf "pirl / td3 per CPU second: blas %.2f, native %.2f\n" \
  "$(echo "$(field steps_per_cpu_s "$OUT/pirl_blas.txt") / $(field steps_per_cpu_s "$OUT/td3_blas.txt")" | bc -l)" \
  "$(echo "$(field steps_per_cpu_s "$OUT/pirl_native.txt") / $(field steps_per_cpu_s "$OUT/td3_native.txt")" | bc -l)"
echo "(x peer: per CPU second; batched rows: seed-steps summed over the seeds; raw outputs in $OUT)"
