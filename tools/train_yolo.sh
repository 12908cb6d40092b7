#!/usr/bin/env bash
# Retrains the shipped YOLO-OBB detector from scratch on CPU (issue 7):
#   1. builds the extension (the generator rasterises through bevstruct.Rasterizer),
#   2. generates the seeded dataset rendered from simulated scans (bevstruct.yolo_data, issue 6),
#   3. trains the two model sizes (seeded, resumable: rerun to continue),
#   4. evaluates on the held-out split and exports models/yolo_obb.onnx (+ the other size).
# Usage: tools/train_yolo.sh [WORK_DIR]   (default /tmp/bevstruct_yolo; ~70 min on a busy 2-core machine)
# Env: SIZES="xs s" EPOCHS_s=2 EPOCHS_xs=3 N_TRAIN=8000 N_VAL=800 LIMIT=5000 SEED=7 THREADS=1
#      (THREADS per run; the runs go in parallel; LIMIT = training images used)
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
WORK="${1:-/tmp/bevstruct_yolo}"
PY=/usr/bin/python3
SIZES="${SIZES:-xs s}"
N_TRAIN="${N_TRAIN:-8000}"
N_VAL="${N_VAL:-800}"
LIMIT="${LIMIT:-5000}"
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

# 2. data: the simulator's generator (2 C++ threads); sample i is a pure function of (seed, i)
if [ ! -f "$WORK/data/dataset.json" ]; then
  $PY -c "from bevstruct import yolo_data; yolo_data.write_yolo_dataset('$WORK/data', n_train=$N_TRAIN, n_val=$N_VAL, seed=$SEED, threads=2, progress=False)"
fi

# 3. training (resumable with --resume; the runs go to models/train_runs/<size>)
mkdir -p "$ROOT/models/train_runs"
for s in $SIZES; do
  ep_var="EPOCHS_$s"
  $PY -m bevstruct.train.train_yolo train --data "$WORK/data" --out "$ROOT/models/train_runs/$s" --size "$s" \
    --epochs "${!ep_var:-$([ "$s" = xs ] && echo 3 || echo 2)}" --limit "$LIMIT" --threads "$THREADS" --seed 0 \
    --eval-every 1 --eval-limit 100 --resume > "$ROOT/models/train_runs/$s.log" 2>&1 &
done
wait

# 4. held-out evaluation (first 200 val images) and export (the default model is the first size)
first=1
for s in $SIZES; do
  $PY -m bevstruct.train.train_yolo eval --ckpt "$ROOT/models/train_runs/$s/ema_last.pt" --data "$WORK/data" --limit 200 \
    --json "$ROOT/models/train_runs/$s/val_metrics.json"
  $PY -m bevstruct.train.train_yolo export --ckpt "$ROOT/models/train_runs/$s/ema_last.pt" \
    --onnx "$ROOT/models/yolo_obb_$s.onnx" --input-px 320
  if [ $first = 1 ]; then cp "$ROOT/models/yolo_obb_$s.onnx" "$ROOT/models/yolo_obb.onnx"; first=0; fi
  for px in 256 384; do  # other input sizes, for benchmarks/bench_yolo.cpp only
    mkdir -p "$WORK/bench_models"
    $PY -m bevstruct.train.train_yolo export --ckpt "$ROOT/models/train_runs/$s/ema_last.pt" \
      --onnx "$WORK/bench_models/yolo_obb_${s}_$px.onnx" --input-px $px
  done
done
echo "models/yolo_obb.onnx written"
