#!/usr/bin/env bash
# The fit's validation on a valve it is not told (docs/fitting.md, "Validation"): valve 1 with
# friction, spring, latency, inertia and damping moved by 20-40 %, logs from the simulator.
# Fits on one PRBS and one 5-repeat staircase, validates on other seeds and experiments (a PRBS
# at another centre, a staircase, a PI tracking run), and tracks the paper's PI on the fitted,
# the true and the base valve on the same references.
#   tools/fit/validate_sim.sh [BUILD_DIR] [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/../.."
BUILD=${1:-build}
OUT=${2:-runs/fit_validate}
V="nice -n 10 $BUILD/experiments/valverl"
mkdir -p "$OUT"
cat > "$OUT/moved.yaml" <<'YAML'
# valve 1 with friction, spring, latency, inertia and damping moved by 20-40 %
base: valve1
name: valve1_moved
plant:
  inertia: 0.002835          # x1.35
  viscous: 0.0799648         # x1.3
  spring_preload: 0.2844     # x1.2
  spring_rise: 1.158832      # x0.8
  coulomb_opening: 0.035     # x1.4
  coulomb_closing: 0.0375    # x0.75
  latency_s: 0.02527         # x1.3
YAML
T="$OUT/moved.yaml"
# Logs to fit on.
$V identify --valve "$T" --seed 1 --out "$OUT/prbs_fit.h5" > /dev/null
$V hysteresis --valve "$T" --seed 2 --repeats 5 --out "$OUT/stair_fit.h5" > /dev/null
# Logs to validate on: other seeds, another operating point, another experiment.
$V identify --valve "$T" --seed 11 --centre 0.25 --out "$OUT/prbs_val.h5" > /dev/null
$V hysteresis --valve "$T" --seed 12 --repeats 3 --out "$OUT/stair_val.h5" > /dev/null
$V eval --valve "$T" --initial rest --schedule 5s --steps 400 --episodes 3 --seed 13 \
  --out "$OUT/steps_val.h5" > /dev/null
$V fit "$OUT/prbs_fit.h5" "$OUT/stair_fit.h5" --base valve1 --truth "$T" \
  --validate "$OUT/prbs_val.h5" --validate "$OUT/stair_val.h5" --validate "$OUT/steps_val.h5" \
  --out "$OUT/fitted.yaml" --json > "$OUT/fit.json"
echo "fit report: $OUT/fitted_report/fit.md"
# The paper's PI on the same references (10 episodes, 5 s schedule, seed 0).
for v in "$T" "$OUT/fitted.yaml" valve1; do
  printf '%s: ' "$v"
  $V eval --valve "$v" --schedule 5s --episodes 10 --seed 0 --json | /usr/bin/python3 -c \
    'import json,sys; print("PI mse %.6f" % json.load(sys.stdin)["mse"])'
done
