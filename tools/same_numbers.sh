#!/usr/bin/env bash
# Do two valverl binaries train to the same numbers? For a change that must not alter
# published results (a faster kernel, a refactor):
#   tools/same_numbers.sh BINARY_A BINARY_B [OUT_DIR]
# Runs the same experiments with both binaries and compares every column of every run's
# train and eval tables (wall time excepted) bit for bit:
#   - 30-episode TD3 and PI-RL runs on valve 1 (seconds; they catch most changes),
#   - one 2500-episode TD3 run on valve 2, seed 0 (the paper study's budget, ~1-3 min):
#     a difference in a path taken rarely or late shows only in a long run.
# SHORT=1 skips the long run. Exit status 0 only if every run is identical.
set -euo pipefail
cd "$(dirname "$0")/.."
A=${1:?usage: tools/same_numbers.sh BINARY_A BINARY_B [OUT_DIR]}
B=${2:?usage: tools/same_numbers.sh BINARY_A BINARY_B [OUT_DIR]}
OUT=${3:-$(mktemp -d /tmp/same_numbers.XXXXXX)}
mkdir -p "$OUT"

runs=("td3_valve1 experiments/td3_valve1.yaml --set episodes=30 --set eval.every=10"
      "pirl_paper_valve1 experiments/pirl_paper_valve1.yaml --set episodes=30 --set eval.every=10")
[ "${SHORT:-0}" = 1 ] || runs+=("td3_valve2_2500 experiments/td3_valve2.yaml --set seed=0 --set eval.every=5")

status=0
for r in "${runs[@]}"; do
  read -r name args <<< "$r"
  for side in a b; do
    bin=$A; [ $side = b ] && bin=$B
    rm -rf "$OUT/$name.$side"
    # shellcheck disable=SC2086
    "$bin" train $args --out "$OUT/$name.$side" --quiet > "$OUT/$name.$side.log" 2>&1 ||
      { echo "$name: $bin failed, see $OUT/$name.$side.log"; exit 2; }
  done
  /usr/bin/python3 - "$name" "$OUT/$name.a/run.h5" "$OUT/$name.b/run.h5" <<'PY' || status=1
import sys
import h5py
import numpy as np
name, a, b = sys.argv[1], h5py.File(sys.argv[2], "r"), h5py.File(sys.argv[3], "r")
diff = []
for t in ("train", "eval"):
    ca, cb = set(a["tables"][t].keys()), set(b["tables"][t].keys())
    if ca != cb:
        diff.append(f"{t}: columns differ ({sorted(ca ^ cb)})")
    for c in sorted((ca & cb) - {"wall_s"}):
        x, y = np.asarray(a["tables"][t][c]), np.asarray(b["tables"][t][c])
        if x.shape != y.shape or not np.array_equal(x, y, equal_nan=True):
            diff.append(f"{t}.{c}")
mse = lambda f: float(f["tables"]["eval"]["mse"][-1])
print(f"{name}: {'identical' if not diff else 'DIFFERENT: ' + ', '.join(diff)}"
      f" (final eval MSE {mse(a)!r} vs {mse(b)!r})")
sys.exit(1 if diff else 0)
PY
done
echo "runs in $OUT"
exit $status
