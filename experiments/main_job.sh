#!/usr/bin/env bash
# The main job on the simulated valve 1 (no hardware needed): identify the valve from a
# PRBS (section III-A), design its PI (zeta = 1, t_R = 0.8 s), run the staircase test,
# train PI-RL (section IV) around the paper's PI for a short budget, and evaluate the
# trained PI-RL, the paper's PI and the designed PI on the 5 s tracking schedule; writes
# the HDF5 runs and the figures, prints the MSEs.
#   Usage: experiments/main_job.sh [OUT_DIR] [BUILD_DIR] [EPISODES]
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-runs/main}
BUILD=${2:-build}
EPISODES=${3:-300}
VALVERL="$BUILD/experiments/valverl"
PY=/usr/bin/python3
mkdir -p "$OUT"

echo "== identify valve1 (PRBS, 1022 samples around 16 % PWM)"
"$VALVERL" identify --valve valve1 --seed 0 --out "$OUT/identify.h5" --json > "$OUT/identify.json"
read -r A B1 B2 < <($PY -c "import json; d=json.load(open('$OUT/identify.json')); print(d['a'], d['b1'], d['b2'])")
echo "   a=$A b1=$B1 b2=$B2"

echo "== tune the PI (zeta = 1, t_R = 0.8 s)"
"$VALVERL" tune --a "$A" --b1 "$B1" --b2 "$B2" --json > "$OUT/tune.json"
read -r R0 R1 < <($PY -c "import json; d=json.load(open('$OUT/tune.json')); print(d['r0'], d['r1'])")
echo "   r0=$R0 r1=$R1"

echo "== hysteresis (staircase, 5 trials)"
"$VALVERL" hysteresis --valve valve1 --seed 0 --out "$OUT/hysteresis.h5" --json > "$OUT/hysteresis.json"

echo "== train PI-RL on valve1 for $EPISODES episodes (the paper's budget is 2500)"
"$VALVERL" train experiments/pirl_valve1.yaml --episodes "$EPISODES" --seed 0 --out "$OUT/pirl_valve1" --quiet

echo "== PI-RL, the paper's PI and the designed PI on the 5 s tracking schedule (10 episodes of 20 s, seed 0)"
"$VALVERL" eval --valve valve1 --policy "$OUT/pirl_valve1" --schedule 5s --episodes 10 --seed 0 \
  --out "$OUT/eval_pirl.h5" --json > "$OUT/eval_pirl.json"
"$VALVERL" eval --valve valve1 --controller pi --r0 "$R0" --r1 "$R1" --schedule 5s --episodes 10 --seed 0 \
  --out "$OUT/eval_pi_tuned.h5" --json > "$OUT/eval_pi_tuned.json"
"$VALVERL" eval --valve valve1 --controller pi --gains preset --schedule 5s --episodes 10 --seed 0 \
  --out "$OUT/eval_pi_paper.h5" --json > "$OUT/eval_pi_paper.json"

$PY experiments/plots/valverl_plot.py hysteresis "$OUT/hysteresis.h5" -o "$OUT/hysteresis.png" > /dev/null
$PY experiments/plots/valverl_plot.py response "$OUT/eval_pi_tuned.h5" -o "$OUT/response_pi_tuned.png" > /dev/null
$PY experiments/plots/valverl_plot.py response "$OUT/eval_pi_paper.h5" -o "$OUT/response_pi_paper.png" > /dev/null
$PY experiments/plots/valverl_plot.py response "$OUT/eval_pirl.h5" -o "$OUT/response_pirl.png" > /dev/null

$PY - "$OUT" <<'PYEOF'
import json, sys
out = sys.argv[1]
for name in ("pirl", "pi_paper", "pi_tuned"):
    d = json.load(open(f"{out}/eval_{name}.json"))
    print(f"{name:9s} {d['controller'][:40]:40s} MSE {d['mse']:.5f}   L2 {d['l2']:.4f}   mean cost {d['mean_cost']:.4f}")
h = json.load(open(f"{out}/hysteresis.json"))
print(f"hysteresis: closing PWM {h['closing_pwm']:.2f}, largest gap {h['max_gap']:.3f}")
print(f"files in {out}: identify.h5 hysteresis.h5 pirl_valve1/ eval_*.h5 and *.png")
PYEOF
