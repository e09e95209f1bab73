#!/usr/bin/env bash
# Training throughput of every learner, valverl beside the plain-PyTorch peer, on one machine:
#   benchmarks/compare_learners.sh [STEPS] [VALVERL_BINARY]
# Same work on every side: one env step and one gradient step per step after 1000 random
# steps, batch 256, 2 x 64 networks (every learner: `bench train --hidden 64,64`), one
# thread. valverl's learners run in one `bench train` invocation, in turns (TD3, PI-RL, PAG
# over TD3, SAC, PAG over SAC, CrossQ), then TD3 on the blas kernels and the peer (a plain
# PyTorch TD3, PEER=FILE); ROUNDS (default 2) times over, so that a neighbour's load hits
# every side alike. Rates per CPU second of the training thread (the machine is shared), the
# median over the rounds; "% floor" is against the core's peak (study/throughput.h: the
# largest of its FMA peak and the native kernels' rates, FLOP counted dense).
set -euo pipefail
STEPS=${1:-5000}
ROUNDS=${ROUNDS:-2}
LEARNERS=${LEARNERS:-td3,pirl,pag,sac,pag:sac,crossq}
HERE=$(cd "$(dirname "$0")" && pwd)
VALVERL=${2:-${VALVERL:-$HERE/../build/experiments/valverl}}
PEER=${PEER:-$HERE/../../shared/peers/td3_reference.py}
[ -f "$PEER" ] || PEER=/work/shared/peers/td3_reference.py
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
OUT=$(mktemp -d /tmp/compare_learners.XXXXXX)

echo "machine: $(getconf _NPROCESSORS_ONLN) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2-)"
echo "load at start: $(cut -d' ' -f1-3 /proc/loadavg)"
for r in $(seq 1 "$ROUNDS"); do
  "$VALVERL" bench train --agent "$LEARNERS" --steps "$STEPS" --json > "$OUT/native_$r.json"
  "$VALVERL" bench train --agent td3 --kernels blas --steps "$STEPS" --json > "$OUT/blas_$r.json"
  # The peer's CPU time: its whole process minus a --steps 1 run (start-up, warm-up).
  /usr/bin/time -f "%U %S" -o "$OUT/peer_$r.time" /usr/bin/python3 "$PEER" --steps "$STEPS" \
    --threads 1 > "$OUT/peer_$r.txt"
  /usr/bin/time -f "%U %S" -o "$OUT/peer0_$r.time" /usr/bin/python3 "$PEER" --steps 1 \
    --threads 1 > /dev/null
done
echo "load at end: $(cut -d' ' -f1-3 /proc/loadavg)"

/usr/bin/python3 - "$OUT" "$ROUNDS" "$STEPS" <<'PY'
import json, statistics, sys
out, rounds, steps = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
rows = {}  # label -> list of records
for r in range(1, rounds + 1):
    for name in (f"native_{r}", f"blas_{r}"):
        recs = json.load(open(f"{out}/{name}.json"))
        for rec in recs if isinstance(recs, list) else [recs]:
            label = rec["agent"] + (":" + rec["base"] if rec["base"] else "")
            if name.startswith("blas"):
                label += " (blas)"
            rows.setdefault(label, []).append(rec)
peer = []
for r in range(1, rounds + 1):
    cpu = sum(map(float, open(f"{out}/peer_{r}.time").read().split()))
    cpu0 = sum(map(float, open(f"{out}/peer0_{r}.time").read().split()))
    peer.append((steps - 1) / (cpu - cpu0))
peer_rate = statistics.median(peer)
first = next(iter(rows.values()))[0]
print(f"\ncore peak {first['peak_gflops']:.1f} GFLOP/s ({first['peak_source']}; FMA "
      f"{first['fma_peak_gflops']:.1f} at {first['clock_ghz']:.2f} GHz x {first['lanes']} lanes x "
      f"{first['fma_units']} units, FMA loop {first['fma_loop_gflops']:.1f}, native dense "
      f"{first['native_dense_gflops']:.1f}, ReLU-sparse {first['native_sparse_gflops']:.1f}, "
      f"sgemm {first['sgemm_peak_gflops']:.1f}); {rounds} rounds of {steps} steps, medians")
td3 = statistics.median(x["steps_per_cpu_s"] for x in rows["td3"])
print(f"{'run':<16} {'steps/cpu-s':>11} {'range':>13} {'MFLOP':>7} {'% floor':>8} {'x td3':>6} {'x peer':>7}")
for label, recs in rows.items():
    rate = statistics.median(x["steps_per_cpu_s"] for x in recs)
    lo, hi = min(x["steps_per_cpu_s"] for x in recs), max(x["steps_per_cpu_s"] for x in recs)
    pct = 100 * rate / recs[0]["floor_steps_per_s"] if recs[0]["floor_steps_per_s"] else 0
    print(f"{label:<16} {rate:>11.1f} {lo:>6.0f}-{hi:<6.0f} {recs[0]['flop_per_step'] / 1e6:>7.2f} "
          f"{pct:>8.1f} {rate / td3:>6.2f} {rate / peer_rate:>7.2f}")
print(f"{'peer (torch td3)':<16} {peer_rate:>11.1f} {min(peer):>6.0f}-{max(peer):<6.0f} "
      f"{'':>7} {'':>8} {peer_rate / td3:>6.2f} {1:>7.2f}")
print(f"(raw outputs in {out})")
PY
