#!/usr/bin/env bash
# Retrains the shipped YOLO-OBB detector from scratch on CPU (issue 7):
#   1. builds the extension (the generator rasterises through bevstruct.Rasterizer),
#   2. generates the seeded synthetic dataset (bevstruct.train.synth),
#   3. trains the two model sizes (seeded, resumable: rerun to continue),
#   4. evaluates on the held-out split and exports models/yolo_obb.onnx (+ the other size).
# Usage: tools/train_yolo.sh [WORK_DIR]   (default /tmp/bevstruct_yolo; ~70 min on 2 cores)
# Env: SIZES="s xs" EPOCHS_s=4 EPOCHS_xs=6 N_TRAIN=4000 N_VAL=500 SEED=7 THREADS=1 (per run; the runs go in parallel)
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
WORK="${1:-/tmp/bevstruct_yolo}"
PY=/usr/bin/python3
SIZES="${SIZES:-s xs}"
N_TRAIN="${N_TRAIN:-4000}"
N_VAL="${N_VAL:-500}"
SEED="${SEED:-7}"
THREADS="${THREADS:-1}"
mkdir -p "$WORK/pkg/bevstruct"

# 1. extension + pure-Python package in a private folder (never into python/bevstruct/)
cmake -S "$ROOT" -B "$WORK/build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DBEVSTRUCT_BUILD_TESTS=OFF \
  -DBEVSTRUCT_BUILD_EXAMPLES=OFF -DBEVSTRUCT_BUILD_BENCHMARKS=OFF -DPYTHON_EXECUTABLE=$PY \
  -DCMAKE_INTERPROCEDURAL_OPTIMIZATION=OFF -DBEVSTRUCT_PYTHON_OUTPUT_DIR="$WORK/pkg/bevstruct" >/dev/null
cmake --build "$WORK/build" --target _core -j2
cp -r "$ROOT"/python/bevstruct/. "$WORK/pkg/bevstruct/"
export PYTHONPATH="$WORK/pkg"

# 2. data (two seeded shards in parallel; resumable)
for k in 0 1; do
  OMP_NUM_THREADS=1 $PY -m bevstruct.train.synth "$WORK/data" --train "$N_TRAIN" --val "$N_VAL" --seed "$SEED" --shard $k 2 &
done
wait

# 3. training (resumable with --resume; the runs go to models/train_runs/<size>)
mkdir -p "$ROOT/models/train_runs"
for s in $SIZES; do
  ep_var="EPOCHS_$s"
  $PY -m bevstruct.train.train_yolo train --data "$WORK/data" --out "$ROOT/models/train_runs/$s" --size "$s" \
    --epochs "${!ep_var:-$([ "$s" = xs ] && echo 6 || echo 4)}" --threads "$THREADS" --seed 0 \
    --eval-every 2 --eval-limit 100 --resume > "$ROOT/models/train_runs/$s.log" 2>&1 &
done
wait

# 4. held-out evaluation and export (the default model is the first size)
first=1
for s in $SIZES; do
  $PY -m bevstruct.train.train_yolo eval --ckpt "$ROOT/models/train_runs/$s/ema_last.pt" --data "$WORK/data" \
    --json "$ROOT/models/train_runs/$s/val_metrics.json"
  $PY -m bevstruct.train.train_yolo export --ckpt "$ROOT/models/train_runs/$s/ema_last.pt" \
    --onnx "$ROOT/models/yolo_obb_$s.onnx" --input-px 320
  if [ $first = 1 ]; then cp "$ROOT/models/yolo_obb_$s.onnx" "$ROOT/models/yolo_obb.onnx"; first=0; fi
done
echo "models/yolo_obb.onnx written"
