#!/usr/bin/env bash
# Where a learner's training step spends its time, phase by phase, in microseconds of CPU time
# per step:
#   benchmarks/profile_learners.sh [STEPS] [VALVERL_BINARY]
# For each learner (LEARNERS, default td3,sac,crossq) `perf record -e cpu-clock` samples one
# `valverl bench train` process (2 x 64 networks, batch 256, one thread, as
# compare_learners.sh), and the samples of the training loop (from the first one in a learner's
# code to the first one of the floor's measurement, which bench runs after it) are put into
# phases by their function's name (the table below; a sample is the function it is in, not its
# callers). The bench's own CPU time per step is printed beside, and "training, all" is
# the sum of the phases: it also holds the 1000 random steps before the measured ones (env and
# acting only).
set -euo pipefail
STEPS=${1:-20000}
LEARNERS=${LEARNERS:-td3,sac,crossq}
FREQ=${FREQ:-4000}
HERE=$(cd "$(dirname "$0")" && pwd)
VALVERL=${2:-${VALVERL:-$HERE/../build/experiments/valverl}}
command -v perf > /dev/null || { echo "profile_learners.sh: needs perf (apt-get install linux-perf)" >&2; exit 2; }
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
OUT=$(mktemp -d /tmp/profile_learners.XXXXXX)
echo "load at start: $(cut -d' ' -f1-3 /proc/loadavg)"
IFS=, read -ra agents <<< "$LEARNERS"
for a in "${agents[@]}"; do
  perf record -q -e cpu-clock -F "$FREQ" -o "$OUT/$a.data" \
    "$VALVERL" bench train --agent "$a" --steps "$STEPS" --json > "$OUT/$a.json" 2> /dev/null
  perf script -i "$OUT/$a.data" -F ip,sym 2> /dev/null | sed -E 's/^ *[0-9a-f]+ //' > "$OUT/$a.syms"
done
echo "load at end: $(cut -d' ' -f1-3 /proc/loadavg)"

/usr/bin/python3 - "$OUT" "$STEPS" "$FREQ" "${agents[@]}" <<'PY'
import json, re, sys
out, steps, freq, agents = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), sys.argv[4:]
# First match wins. The products include their fused epilogues (bias, ReLU, its backward's
# mask) and the transposes they read; "layer glue" is the per-layer code around them
# (MlpKernel, BatchRenormMlpKernel, the nets' own loops: copies, masks, sums).
PHASES = [
    ("products", r"simd::\w+::(gemm|tile<|column_block|dot_rows|lane_tree|V::row_tree|"
                 r"V::transpose|transpose)"),
    ("normalisation", r"simd::\w+::(col_sums|col_sq_dev|affine_)|BatchRenormMlpKernel::normalise"),
    ("tanh, squash, log-prob", r"simd::\w+::(tanh|squash)"),
    ("noise", r"::noise\b|normal_distribution|mersenne|__ieee754_(log|exp)|__sincos|sincos"),
    ("Adam", r"simd::\w+::adam"),
    ("target (Polyak)", r"simd::\w+::polyak"),
    ("replay sampling", r"ReplayBuffer::"),
    ("layer glue", r"MlpKernel::|BatchRenormMlpKernel::|Fast\w*Nets::|winner|gather_rows|"
                   r"scatter_column|nonzero_rows|compute_targets|Agent::|memmove|memset|memcpy"),
    ("env", r"Valve|Plant|Task|Schedule|Env"),
]
START = re.compile(r"simd::|MlpKernel|BatchRenorm|ReplayBuffer")
STOP = re.compile(r"fma_loop|core_peak|sgemm_kernel")
rows, bench = {}, {}
for a in agents:
    syms = [l.strip() for l in open(f"{out}/{a}.syms")]
    start = next(i for i, s in enumerate(syms) if START.search(s))
    stop = next((i for i, s in enumerate(syms) if STOP.search(s)), len(syms))
    counts = {}
    for s in syms[start:stop]:
        phase = next((p for p, rx in PHASES if re.search(rx, s)), "other")
        counts[phase] = counts.get(phase, 0) + 1
    us = 1e6 / freq / steps
    rows[a] = {p: c * us for p, c in counts.items()}
    rec = json.load(open(f"{out}/{a}.json"))
    rec = rec[0] if isinstance(rec, list) else rec
    bench[a] = 1e6 / rec["steps_per_cpu_s"]
names = [p for p, _ in PHASES] + ["other"]
print(f"\n{steps} measured steps, perf at {freq:.0f} Hz; us of CPU time per step\n")
print("| phase | " + " | ".join(agents) + " |")
print("|---|" + "---|" * len(agents))
for p in names:
    print(f"| {p} | " + " | ".join(f"{rows[a].get(p, 0):.1f}" for a in agents) + " |")
print("| **training, all** | " + " | ".join(f"**{sum(rows[a].values()):.1f}**" for a in agents) + " |")
print("| bench's CPU time per measured step | " + " | ".join(f"{bench[a]:.1f}" for a in agents) + " |")
PY
echo "samples in $OUT"
