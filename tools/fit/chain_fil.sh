#!/usr/bin/env bash
# The whole chain for a valve of one's own, in the firmware-in-the-loop emulator (the real
# firmware in simavr driving a simulated valve the host is not told: valve 1 moved by 20-45 %):
# record the paper's experiments over the serial link, fit a valve file, train the paper's
# PI-RL on it, export the actor, upload it to the board and evaluate it on the board.
#   EPISODES=150 tools/fit/chain_fil.sh [BUILD_DIR] [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/../.."
BUILD=${1:-build}
OUT=${2:-runs/fit_chain}
EPISODES=${EPISODES:-150}
V="nice -n 10 $BUILD/experiments/valverl"
mkdir -p "$OUT"
cat > "$OUT/moved.yaml" <<'YAML'
base: valve1
name: valve1_moved
plant: {inertia: 0.002835, viscous: 0.0799648, spring_preload: 0.2844, spring_rise: 1.158832,
        coulomb_opening: 0.035, coulomb_closing: 0.0375, latency_s: 0.02527}
YAML
# The emulated bench: its valve is moved.yaml; the host only ever names valve1's range.
nice -n 10 "$BUILD/tools/fil/valve_fil" --elf "$BUILD/firmware/valve_firmware.elf" \
  --boot "$BUILD/firmware/boot_spm.elf" --valve "$OUT/moved.yaml" --virtual --lockstep-ms 60000 \
  --seed 7 --link-delay-ms 18.4 > "$OUT/fil.out" 2>&1 &
FIL=$!
trap 'kill $FIL 2>/dev/null || true' EXIT
for _ in $(seq 100); do grep -q "valve_fil: pty" "$OUT/fil.out" && break; sleep 0.2; done
PORT=$(grep -o "valve_fil: pty [^ ]*" "$OUT/fil.out" | cut -d' ' -f3)
echo "== emulated bench on $PORT"
echo "== record"
$V board record --port "$PORT" --valve valve1 --experiment prbs --out "$OUT/prbs.h5"
$V board record --port "$PORT" --valve valve1 --experiment staircase --repeats 3 --out "$OUT/stair.h5"
$V board record --port "$PORT" --valve valve1 --experiment steps --out "$OUT/steps.h5"
echo "== fit"
$V fit "$OUT/prbs.h5" "$OUT/stair.h5" --validate "$OUT/steps.h5" --base valve1 \
  --truth "$OUT/moved.yaml" --out "$OUT/fitted.yaml"
echo "== train PI-RL ($EPISODES episodes) on the fitted valve"
rm -rf "$OUT/pirl"
$V train experiments/pirl_paper_valve1.yaml --set env.valve="$OUT/fitted.yaml" \
  --episodes "$EPISODES" --seed 0 --quiet --out "$OUT/pirl"
echo "== export and upload"
$V export "$OUT/pirl" --out "$OUT/pirl.model"
$V board upload-policy "$OUT/pirl" --port "$PORT"
echo "== on-board evaluation on the emulated (true) valve, 5 s schedule, 4 episodes of 20 s"
$V board run --port "$PORT" --valve valve1 --schedule 5s --steps 400 --episodes 4 --seed 0
echo "== the same policy from the host on the simulated true valve, and the paper's PI there"
$V eval --policy "$OUT/pirl" --valve "$OUT/moved.yaml" --schedule 5s --steps 400 --episodes 4 --seed 0
$V eval --valve "$OUT/moved.yaml" --schedule 5s --steps 400 --episodes 4 --seed 0
