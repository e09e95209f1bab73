#!/usr/bin/env bash
# The sim-to-real gap (docs/fitting.md): TD3 and the shipped PI-RL trained on the fitted valve,
# on the true valve and on the nearest shipped valve (valve 1), each evaluated on the true one
# (the paper's 5 s tracking schedule, 10 episodes, seed 0: the same references everywhere).
# Needs tools/fit/validate_sim.sh's OUT_DIR (moved.yaml, fitted.yaml).
#   EPISODES=300 SEEDS=0-1 tools/fit/sim_to_real.sh [BUILD_DIR] [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/../.."
BUILD=${1:-build}
OUT=${2:-runs/fit_validate}
EPISODES=${EPISODES:-300}
SEEDS=${SEEDS:-0-1}
V="nice -n 10 $BUILD/experiments/valverl"
AGENTS=${AGENTS:-td3 pirl}  # experiments/AGENT_valve1.yaml; docs/fitting.md's table: td3 pirl_qfilter
for agent in $AGENTS; do
  for train in fitted moved valve1; do
    valve=$OUT/$train.yaml
    [ "$train" = valve1 ] && valve=valve1
    dir=$OUT/train_${agent}_$train
    [ -d "$dir" ] || $V train experiments/${agent}_valve1.yaml --set env.valve="$valve" \
      --episodes "$EPISODES" --seeds "$SEEDS" --jobs 1 --quiet --out "$dir" > "$dir.log" 2>&1
    for run in "$dir"/*/; do
      printf '%s trained on %s, %s: ' "$agent" "$train" "$(basename "$run")"
      $V eval --policy "$run" --valve "$OUT/moved.yaml" --schedule 5s --episodes 10 --seed 0 \
        --json | /usr/bin/python3 -c 'import json,sys; print("mse %.6f on the true valve" % json.load(sys.stdin)["mse"])'
    done
  done
done
