#!/usr/bin/env bash
# TD3 training throughput, valverl beside the plain-PyTorch peer, in one run on one machine:
#   benchmarks/compare_td3.sh [STEPS] [VALVERL_BINARY]
# Same work on both sides: one env step and one gradient step per step after 1000 random
# steps, batch 256, 2 x 64 ReLU networks, one thread. The runs alternate (valverl, peer,
# valverl PI-RL) so that a neighbour's load hits both alike; each prints steps_per_s.
set -euo pipefail
STEPS=${1:-20000}
HERE=$(cd "$(dirname "$0")" && pwd)
VALVERL=${2:-${VALVERL:-$HERE/../build/experiments/valverl}}
PEER=${PEER:-$HERE/../../shared/peers/td3_reference.py}
[ -f "$PEER" ] || PEER=/work/shared/peers/td3_reference.py
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1

rate() { grep -E '^steps_per_s:' | awk '{print $2}'; }
# CPU seconds (user + sys) of a whole command: on a shared machine the wall clock also
# measures the neighbours, so the ratio is given per CPU second too. The peer's start-up
# and warm-up are removed by subtracting a --steps 1 run.
cpu_of() { /usr/bin/time -f "%U %S" -o /tmp/compare_td3.time "$@" > /dev/null; awk '{print $1 + $2}' /tmp/compare_td3.time; }
echo "machine: $(getconf _NPROCESSORS_ONLN) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
"$VALVERL" bench train --agent td3 --steps "$STEPS" | tee /tmp/compare_td3.valverl.txt
ours=$(rate < /tmp/compare_td3.valverl.txt)
/usr/bin/python3 "$PEER" --steps "$STEPS" --threads 1 | tee /tmp/compare_td3.peer.txt
peer=$(rate < /tmp/compare_td3.peer.txt)
"$VALVERL" bench train --agent pirl --steps "$STEPS" | tee /tmp/compare_td3.pirl.txt
pirl=$(rate < /tmp/compare_td3.pirl.txt)
peer_cpu=$(cpu_of /usr/bin/python3 "$PEER" --steps "$STEPS" --threads 1)
peer_cpu0=$(cpu_of /usr/bin/python3 "$PEER" --steps 1 --threads 1)
peer_cpu_rate=$(echo "($STEPS - 1) / ($peer_cpu - $peer_cpu0)" | bc -l)
ours_cpu_rate=$(grep -E '^steps_per_cpu_s:' /tmp/compare_td3.valverl.txt | awk '{print $2}')
pirl_cpu_rate=$(grep -E '^steps_per_cpu_s:' /tmp/compare_td3.pirl.txt | awk '{print $2}')
echo
printf "per CPU second: valverl td3 %.1f, pirl %.1f (%.2f of td3), peer %.1f -> ratio %.2fx\n" \
  "$ours_cpu_rate" "$pirl_cpu_rate" "$(echo "$pirl_cpu_rate / $ours_cpu_rate" | bc -l)" "$peer_cpu_rate" \
  "$(echo "$ours_cpu_rate / $peer_cpu_rate" | bc -l)"
printf "valverl td3   %10.1f steps/s\n" "$ours"
printf "valverl pirl  %10.1f steps/s  (%.2f of td3)\n" "$pirl" "$(echo "$pirl / $ours" | bc -l)"
printf "peer (torch)  %10.1f steps/s\n" "$peer"
printf "ratio valverl td3 / peer: %.2fx\n" "$(echo "$ours / $peer" | bc -l)"
