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
echo "machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
"$VALVERL" bench train --agent td3 --steps "$STEPS" | tee /tmp/compare_td3.valverl.txt
ours=$(rate < /tmp/compare_td3.valverl.txt)
/usr/bin/python3 "$PEER" --steps "$STEPS" --threads 1 | tee /tmp/compare_td3.peer.txt
peer=$(rate < /tmp/compare_td3.peer.txt)
"$VALVERL" bench train --agent pirl --steps "$STEPS" | tee /tmp/compare_td3.pirl.txt
pirl=$(rate < /tmp/compare_td3.pirl.txt)
echo
printf "valverl td3   %10.1f steps/s\n" "$ours"
printf "valverl pirl  %10.1f steps/s  (%.2f of td3)\n" "$pirl" "$(echo "$pirl / $ours" | bc -l)"
printf "peer (torch)  %10.1f steps/s\n" "$peer"
printf "ratio valverl td3 / peer: %.2fx\n" "$(echo "$ours / $peer" | bc -l)"
